//! Optional physics as plug-ins.
//!
//! A plug-in is a value built from the scenario ([`crate::run::registry`], one line per
//! plug-in). Its [`Plugin::build`] gets an [`App`]: the world (holding the particles and the
//! core resources) and both schedules, and through them the dimension, the kernel, `G` and
//! whether individual time steps are on, each read from its one home among the core
//! resources. There it inserts its resources and entities and declares, through the `App`:
//! * its per-particle columns ([`App::column`], [`App::derived_column`]), so the tree rebuild
//!   moves them with their particles;
//! * its snapshot fields ([`App::field`]);
//! * what it adds to the end-of-run report ([`App::summary`]: lines for people, entries of
//!   `summary.json`);
//! * the state that must survive a restart ([`App::keep`] for a resource, [`App::keep_column`]
//!   for a column): each is a versioned section of the checkpoint that it writes and reads
//!   itself ([`persist::Persist`]);
//! * its systems, each in one of the sets of either schedule ([`crate::sets`]): forces in
//!   `Phase::Gravity`/`External`/`Sources`, time-step limits in `StepPhase::Limit` (lowering
//!   [`crate::resources::StepLimit`]), operator-split sources in `StepPhase::Sources`, and
//!   end-of-step actions in `StepPhase::Collapse`.
//!
//! Forces always add: `hydro_forces` sets `Acceleration` and `EnergyRate`, and
//! [`crate::systems::reset_forces`] zeroes the gravitational columns (`GravityAcceleration`,
//! `Potential`, the point masses' `Acceleration`, `PotentialEnergy::external`) before the
//! plug-ins' phases, so any number of force plug-ins add in schedule order and none looks for
//! another. The driver knows none of them; the run log names each, and `resume` rebuilds each
//! from the checkpoint's scenario.
//!
//! On several ranks ([`crate::halo`]) the table holds ghost rows besides the rank's own
//! particles: a ghost holds its owner's state, so a per-particle update or limit may run on
//! every row, but a sum over the gas is taken over the own rows and joined over the ranks
//! ([`crate::halo::Share::own_sums`], exact, so it has one process's bits), and anything that
//! removes particles does it on their own rank. The migration and the halos move a plug-in's
//! columns with no code of its own.
//!
//! Self-gravity, point masses, sinks and the collapse guard come from the scenario's `gravity`
//! and `collapse` sections; the others are listed in its `physics` ([`physics`]).

pub mod collapse_guard;
pub mod cooling;
pub mod persist;
pub mod physics;
pub mod point_masses;
pub mod potentials;
pub mod self_gravity;
pub mod sinks;

use crate::dim::Vector;
use crate::hydro::settings::Hydro;
use crate::integrator::Integrator;
use crate::io::fields::{OutputField, OutputFields};
use crate::kernel::KernelKind;
use crate::resources::GravitationalConstant;
use crate::table::{Gas, ParticleColumns};
use bevy_ecs::component::{Component, Mutable};
use bevy_ecs::prelude::{Entity, Resource, Schedule, World};
use persist::{Kept, Persist};

/// What a plug-in builds into.
pub struct App<'a, V: Vector> {
    /// The world, holding the gas particles and the core resources.
    pub world: &'a mut World,
    pub derivatives: &'a mut Schedule,
    pub step: &'a mut Schedule,
    pub(crate) _dim: std::marker::PhantomData<V>,
}

impl<V: Vector> App<'_, V> {
    /// The dimension of the run.
    pub fn dimension(&self) -> usize {
        V::D
    }

    /// The hydro kernel (the scenario's `hydro.kernel`), for systems that take it as a type.
    pub fn kernel(&self) -> KernelKind {
        self.world.resource::<Hydro>().kernel
    }

    /// Individual time steps are on: only the active particles are evaluated.
    pub fn block_steps(&self) -> bool {
        self.world.resource::<Integrator>().is_block()
    }

    /// The gravitational constant `G`.
    pub fn g(&self) -> f64 {
        self.world.resource::<GravitationalConstant>().0
    }

    /// Give every gas particle the column `C`, starting at `value`, moved with its particle.
    pub fn column<C: Component<Mutability = Mutable> + Copy>(&mut self, value: C) {
        self.insert_column(value, false);
    }

    /// Give every gas particle the column `C`, which every evaluation sets before anything
    /// reads it (a reorder leaves its values where they are).
    pub fn derived_column<C: Component<Mutability = Mutable> + Copy>(&mut self, value: C) {
        self.insert_column(value, true);
    }

    fn insert_column<C: Component<Mutability = Mutable> + Copy>(
        &mut self,
        value: C,
        derived: bool,
    ) {
        let gas: Vec<Entity> = self
            .world
            .query_filtered::<Entity, Gas>()
            .iter(self.world)
            .collect();
        self.world.insert_batch(gas.into_iter().map(|e| (e, value)));
        self.world.resource_scope(
            |world, mut columns: bevy_ecs::prelude::Mut<ParticleColumns>| {
                if derived {
                    columns.register_derived::<C>(world);
                } else {
                    columns.register::<C>(world);
                }
            },
        );
    }

    /// Write `field` to every HDF5 snapshot (once, however many plug-ins add it).
    pub fn field(&mut self, field: OutputField) {
        self.world.get_resource_or_init::<OutputFields>().add(field);
    }

    /// Add `summary`'s lines and entries to the end-of-run report (in plug-in order).
    pub fn summary(&mut self, summary: fn(&mut World) -> Summary) {
        self.world
            .get_resource_or_init::<Summaries>()
            .0
            .push(summary);
    }

    /// Keep the resource `R` in the checkpoint, as its own section.
    pub fn keep<R: Resource + Persist>(&mut self) {
        self.world.get_resource_or_init::<Kept>().resource::<R>();
    }

    /// Keep the column `C` of every gas particle in the checkpoint, as its own section.
    pub fn keep_column<C: Component<Mutability = Mutable> + Persist + Copy>(&mut self) {
        self.world.get_resource_or_init::<Kept>().column::<C>();
    }
}

/// A plug-in's part of the end-of-run report: lines for people (without indent) and entries
/// of `summary.json`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Summary {
    pub lines: Vec<String>,
    pub entries: Vec<(&'static str, serde_json::Value)>,
}

/// The plug-ins' report hooks ([`App::summary`]), in the order they were added.
#[derive(Resource, Clone, Default)]
pub struct Summaries(pub Vec<fn(&mut World) -> Summary>);

impl Summaries {
    /// Every plug-in's part of the report on `world`.
    pub fn of(world: &mut World) -> Vec<Summary> {
        let hooks = world
            .get_resource::<Summaries>()
            .cloned()
            .unwrap_or_default();
        hooks.0.iter().map(|f| f(world)).collect()
    }
}

/// What the scenario's `physics` list needs of a plug-in's settings besides being its
/// plug-in ([`physics`]).
pub trait PhysicsSettings: serde::Serialize + serde::de::DeserializeOwned {
    /// What is wrong with the settings: `(field, message)` pairs, none when they are sound.
    fn problems(&self) -> Vec<(&'static str, String)>;

    /// The plug-in changes `u`, so a gas without an energy equation cannot have it.
    fn needs_energy(&self) -> bool {
        false
    }
}

pub trait Plugin<V: Vector>: Send + Sync {
    /// Name shown in the run log.
    fn name(&self) -> &'static str;

    /// Names of its systems (as they record their timings), for the run report.
    fn systems(&self) -> Vec<&'static str>;

    /// Insert resources and entities, declare columns, fields and kept state, and add
    /// systems to the schedules, each in one of their sets.
    fn build(&self, app: &mut App<V>);
}
