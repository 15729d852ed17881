//! Plug-in state in checkpoints: each resource or column a plug-in keeps ([`super::App::keep`],
//! [`super::App::keep_column`]) is one section, named and versioned by its [`Persist`] impl,
//! written and read by the type itself in the layout of [`crate::io::binary`].
//!
//! A checkpoint is resumed only when its sections and the run's kept state match one to one,
//! at the same versions: a section no plug-in of the run keeps (a plug-in dropped, or another
//! build), a kept state with no section, another version, or a section whose bytes do not
//! read back exactly, is refused with its name.

use crate::io::binary::{Reader, Writer};
use crate::resources::EnergyLedger;
use crate::table::{Gas, one_table};
use bevy_ecs::component::{Component, Mutable};
use bevy_ecs::prelude::{Resource, World};

/// State written to and read from a checkpoint section.
pub trait Persist: Sized {
    /// The section's name, unique in a run.
    const SECTION: &'static str;
    /// The layout's version: a checkpoint holding another is refused.
    const VERSION: u32;
    fn save(&self, w: &mut Writer);
    fn load(r: &mut Reader) -> Result<Self, String>;
}

/// The energy that left the gas survives a restart, so the energy budget still closes after
/// it (a core resource, kept by the plug-ins that add to it).
impl Persist for EnergyLedger {
    const SECTION: &'static str = "energy ledger";
    const VERSION: u32 = 2;

    fn save(&self, w: &mut Writer) {
        w.f64(self.accreted);
        w.f64(self.radiated);
    }

    fn load(r: &mut Reader) -> Result<Self, String> {
        Ok(EnergyLedger {
            accreted: r.f64()?,
            radiated: r.f64()?,
        })
    }
}

/// One section of a checkpoint.
#[derive(Clone, Debug, PartialEq)]
pub struct Section {
    pub name: String,
    pub version: u32,
    pub bytes: Vec<u8>,
}

type Save = fn(&mut World, &mut Writer);
type Load = fn(&mut World, &mut Reader) -> Result<(), String>;

#[derive(Clone)]
struct Keeper {
    name: &'static str,
    version: u32,
    save: Save,
    load: Load,
}

/// The state the run's plug-ins keep, in the order they declared it.
#[derive(Resource, Clone, Default)]
pub struct Kept(Vec<Keeper>);

impl Kept {
    /// Keep the resource `R` (once, however many plug-ins ask).
    pub fn resource<R: Resource + Persist>(&mut self) {
        self.add(
            R::SECTION,
            R::VERSION,
            save_resource::<R>,
            load_resource::<R>,
        );
    }

    /// Keep the column `C` of every gas particle, in table order.
    pub fn column<C: Component<Mutability = Mutable> + Persist + Copy>(&mut self) {
        self.add(C::SECTION, C::VERSION, save_column::<C>, load_column::<C>);
    }

    fn add(&mut self, name: &'static str, version: u32, save: Save, load: Load) {
        if !self.0.iter().any(|k| k.name == name) {
            self.0.push(Keeper {
                name,
                version,
                save,
                load,
            });
        }
    }

    /// The sections of the state kept in `world`.
    pub fn sections(&self, world: &mut World) -> Vec<Section> {
        self.0
            .iter()
            .map(|k| {
                let mut w = Writer(Vec::new());
                (k.save)(world, &mut w);
                Section {
                    name: k.name.to_string(),
                    version: k.version,
                    bytes: w.0,
                }
            })
            .collect()
    }

    /// Put `sections` back into `world`, or say which one does not fit this run.
    pub fn restore(&self, world: &mut World, sections: &[Section]) -> Result<(), String> {
        if let Some(s) = sections
            .iter()
            .find(|s| !self.0.iter().any(|k| k.name == s.name))
        {
            return Err(format!(
                "the checkpoint keeps state `{}` that no plug-in of this run keeps",
                s.name
            ));
        }
        for k in &self.0 {
            let Some(s) = sections.iter().find(|s| s.name == k.name) else {
                return Err(format!("the checkpoint has no section `{}`", k.name));
            };
            if s.version != k.version {
                return Err(format!(
                    "the checkpoint's section `{}` is version {}, this nebula reads version {}",
                    k.name, s.version, k.version
                ));
            }
            let mut r = Reader {
                bytes: &s.bytes,
                pos: 0,
            };
            (k.load)(world, &mut r).map_err(|e| format!("section `{}`: {e}", k.name))?;
            if r.pos != s.bytes.len() {
                return Err(format!("section `{}`: damaged: bytes left over", k.name));
            }
        }
        Ok(())
    }
}

fn save_resource<R: Resource + Persist>(world: &mut World, w: &mut Writer) {
    world.resource::<R>().save(w);
}

fn load_resource<R: Resource + Persist>(world: &mut World, r: &mut Reader) -> Result<(), String> {
    world.insert_resource(R::load(r)?);
    Ok(())
}

fn save_column<C: Component<Mutability = Mutable> + Persist + Copy>(
    world: &mut World,
    w: &mut Writer,
) {
    let mut q = world.query_filtered::<&C, Gas>();
    let rows: &[C] = one_table(q.contiguous_iter(world)).unwrap_or(&[]);
    w.list(rows, |w, c| c.save(w));
}

fn load_column<C: Component<Mutability = Mutable> + Persist + Copy>(
    world: &mut World,
    r: &mut Reader,
) -> Result<(), String> {
    let rows = r.list(C::load)?;
    let mut q = world.query_filtered::<&mut C, Gas>();
    let n = q.iter(world).len();
    if rows.len() != n {
        return Err(format!("{} rows for {n} gas particles", rows.len()));
    }
    for (mut c, v) in q.iter_mut(world).zip(rows) {
        *c = v;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dim::DVec1;
    use crate::testing::{lattice_1d, world_with};

    #[derive(Resource, Clone, Debug, PartialEq)]
    struct Log(Vec<f64>);

    impl Persist for Log {
        const SECTION: &'static str = "log";
        const VERSION: u32 = 2;
        fn save(&self, w: &mut Writer) {
            w.list(&self.0, |w, x| w.f64(*x));
        }
        fn load(r: &mut Reader) -> Result<Self, String> {
            r.list(|r| r.f64()).map(Log)
        }
    }

    #[derive(Component, Clone, Copy, Debug, PartialEq)]
    struct Tag(f64);

    impl Persist for Tag {
        const SECTION: &'static str = "tag";
        const VERSION: u32 = 1;
        fn save(&self, w: &mut Writer) {
            w.f64(self.0);
        }
        fn load(r: &mut Reader) -> Result<Self, String> {
            r.f64().map(Tag)
        }
    }

    fn world() -> World {
        let mut world = world_with(
            &lattice_1d(4, 0.25, 1.0, 1.0),
            crate::domain::Domain::<DVec1>::open(),
        );
        let gas: Vec<_> = world
            .query_filtered::<bevy_ecs::prelude::Entity, Gas>()
            .iter(&world)
            .collect();
        for (k, e) in gas.into_iter().enumerate() {
            world.entity_mut(e).insert(Tag(k as f64 + 0.5));
        }
        world.insert_resource(Log(vec![1.0, -2.5]));
        world
    }

    fn kept() -> Kept {
        let mut k = Kept::default();
        k.resource::<Log>();
        k.column::<Tag>();
        k.resource::<Log>();
        k
    }

    #[test]
    fn sections_read_back_to_the_bit() {
        let mut from = world();
        let sections = kept().sections(&mut from);
        assert_eq!(
            sections
                .iter()
                .map(|s| (s.name.as_str(), s.version))
                .collect::<Vec<_>>(),
            vec![("log", 2), ("tag", 1)]
        );
        let mut to = world();
        to.insert_resource(Log(Vec::new()));
        for mut t in to.query::<&mut Tag>().iter_mut(&mut to) {
            t.0 = 0.0;
        }
        kept().restore(&mut to, &sections).unwrap();
        assert_eq!(to.resource::<Log>(), from.resource::<Log>());
        let tags = |w: &mut World| w.query::<&Tag>().iter(w).map(|t| t.0).collect::<Vec<_>>();
        assert_eq!(tags(&mut to), vec![0.5, 1.5, 2.5, 3.5]);
    }

    #[test]
    fn a_section_that_does_not_fit_is_named() {
        let mut w = world();
        let good = kept().sections(&mut w);
        let err = |sections: &[Section]| kept().restore(&mut world(), sections).unwrap_err();
        let mut foreign = good.clone();
        foreign.push(Section {
            name: "heating".into(),
            version: 1,
            bytes: Vec::new(),
        });
        assert!(
            err(&foreign).contains("`heating` that no plug-in"),
            "{}",
            err(&foreign)
        );
        assert!(err(&good[..1]).contains("no section `tag`"));
        let mut old = good.clone();
        old[0].version = 1;
        assert!(err(&old).contains("`log` is version 1, this nebula reads version 2"));
        let mut short = good.clone();
        short[1].bytes.truncate(20);
        assert!(
            err(&short).contains("section `tag`: damaged"),
            "{}",
            err(&short)
        );
        let mut long = good.clone();
        long[0].bytes.push(0);
        assert!(err(&long).contains("section `log`: damaged: bytes left over"));
        let mut rows = good;
        let mut four = Writer(Vec::new());
        four.list(&[1.0, 2.0, 3.0], |w, x| w.f64(*x));
        rows[1].bytes = four.0;
        assert!(
            err(&rows).contains("3 rows for 4 gas particles"),
            "{}",
            err(&rows)
        );
    }
}
