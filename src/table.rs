//! The particle table: the gas particles' components are their one state of record.
//!
//! Every gas particle is an entity with the same components ([`crate::components`]), so all of
//! them live in one bevy table, one column per component. The tree rebuild reorders the rows
//! of that table into tree (Morton) order by moving the component values between rows
//! ([`ParticleColumns::reorder`]): after it, row `i` of every column is the particle in tree
//! slot `i`, and the tree's node ranges and the neighbour lists index the columns directly.
//! A pair loop takes the columns it reads and writes as slices through bevy's contiguous query
//! access ([`one_table`], [`component_slice`], [`value_slice`]); nothing is gathered into a second copy and nothing is
//! scattered back. A particle is named by its `ParticleId`, which moves with its values; the
//! `Entity` of a row is only a handle to the row.
//!
//! Particles that are not rows of the table are reached through the neighbour entries' image
//! codes ([`crate::domain`]): periodic and mirror images today, imported particles of another
//! domain later (as further codes over an import buffer).
//!
//! Every component of the gas table must be registered here (the core ones are, plug-ins add
//! theirs with [`ParticleColumns::register`]) so that it is reordered with the rest;
//! [`ParticleColumns::check`] refuses a table holding an unregistered column. A column that
//! every evaluation recomputes before anything reads it (density, pressure, forces, ...) is
//! registered as derived ([`ParticleColumns::register_derived`]): a reorder leaves its values
//! where they are, since they are overwritten before they are read.

use crate::components::*;
use crate::dim::Vector;
use crate::integrator::Integrator;
use crate::ranks::{Bytes, push_values, value_at};
use bevy_ecs::change_detection::ContiguousMut;
use bevy_ecs::component::{Component, ComponentId, Mutable};
use bevy_ecs::prelude::*;
use bevy_ecs::query::QueryNotDenseError;
use rayon::prelude::*;
use std::mem::MaybeUninit;

/// The query filter of gas particles (point masses have no smoothing length; the `Without`
/// lets a system hold gas and body queries that both write a shared component).
pub type Gas = (With<SmoothingLength>, Without<PointMass>);

/// The one table of a contiguous query over the gas: `None` when there is no gas.
///
/// Panics if the query is not dense (a component stored sparsely) or spans more than one
/// table (a component given to some particles only): both break the table's contract.
pub fn one_table<I: Iterator>(chunks: Result<I, QueryNotDenseError>) -> Option<I::Item> {
    let mut chunks = chunks.expect("particle components are stored in tables");
    let first = chunks.next();
    assert!(
        chunks.next().is_none(),
        "the gas particles span more than one table: a component was given to some only"
    );
    first
}

/// A mutable column as a plain slice. The columns are the state itself, so bevy's change
/// ticks (which no system reads) are not kept.
pub fn component_slice<T>(column: ContiguousMut<'_, T>) -> &mut [T] {
    ContiguousMut::bypass_change_detection_split(column).0
}

/// A mutable one-value column as the slice of its plain values (see [`component_slice`]).
pub fn value_slice<C: Column>(c: ContiguousMut<'_, C>) -> &mut [C::Value] {
    values_mut(component_slice(c))
}

type Reorder = fn(&mut World, &[u32]);
type Pack = fn(&mut World, &[u32], &mut Bytes);
type Unpack = fn(&mut World, &[u32], &[MaybeUninit<u8>]) -> usize;

/// One registered column.
#[derive(Clone)]
struct Registered {
    id: ComponentId,
    reorder: Reorder,
    pack: Pack,
    unpack: Unpack,
    /// Bytes of one value.
    size: usize,
    /// Recomputed by every evaluation before it is read: not moved by a reorder.
    derived: bool,
}

/// Every per-particle component, so the tree rebuild can reorder them all.
#[derive(Resource, Clone, Default)]
pub struct ParticleColumns {
    columns: Vec<Registered>,
}

impl ParticleColumns {
    /// The core columns of a run in dimension `V` with `integrator` (RK2's saved state with
    /// RK2 only).
    pub fn core<V: Vector>(world: &mut World, integrator: &Integrator) -> Self {
        let mut c = ParticleColumns::default();
        // The state, and what the next evaluation starts from (h, div v for the h guess).
        c.register::<ParticleId>(world);
        c.register::<Position<V>>(world);
        c.register::<Velocity<V>>(world);
        c.register::<Mass>(world);
        c.register::<InternalEnergy>(world);
        c.register::<SmoothingLength>(world);
        if integrator.is_rk2() {
            c.register::<SavedState<V>>(world);
        }
        c.register::<OpeningRates<V>>(world);
        c.register::<crate::blocks::BlockStep>(world);
        c.register::<VelocityDivergence>(world);
        c.register::<ViscosityAlpha>(world);
        // Set by the density, eos, switch, force and gravity systems of every evaluation.
        c.register_derived::<Density>(world);
        c.register_derived::<Pressure>(world);
        c.register_derived::<GradH>(world);
        c.register_derived::<VelocityCurl>(world);
        c.register_derived::<SoundSpeed>(world);
        c.register_derived::<Acceleration<V>>(world);
        c.register_derived::<EnergyRate>(world);
        c.register_derived::<SwitchFactor>(world);
        c.register_derived::<DivergenceRate>(world);
        c.register_derived::<SignalSpeed>(world);
        c.register_derived::<GravityAcceleration<V>>(world);
        c.register_derived::<Potential>(world);
        c.register_derived::<SofteningZeta>(world);
        c
    }

    /// Make every column move with its particle: with individual time steps an evaluation
    /// sets the derived columns of the active particles only, and the others' values are state.
    pub fn move_all(&mut self) {
        for c in &mut self.columns {
            c.derived = false;
        }
    }

    /// Make `C` a column that moves with its particle.
    pub fn register<C: Component<Mutability = Mutable> + Copy>(&mut self, world: &mut World) {
        self.add::<C>(world, false);
    }

    /// Make `C` a column that every evaluation sets before anything reads it, so a reorder
    /// need not move it (its values are stale from the reorder until the system that sets it
    /// has run).
    pub fn register_derived<C: Component<Mutability = Mutable> + Copy>(
        &mut self,
        world: &mut World,
    ) {
        self.add::<C>(world, true);
    }

    fn add<C: Component<Mutability = Mutable> + Copy>(&mut self, world: &mut World, derived: bool) {
        let id = world.register_component::<C>();
        if !self.columns.iter().any(|c| c.id == id) {
            self.columns.push(Registered {
                id,
                reorder: permute::<C>,
                pack: pack::<C>,
                unpack: unpack::<C>,
                size: std::mem::size_of::<C>(),
                derived,
            });
        }
    }

    /// Move every column's values so that row `i` holds what row `order[i]` held (derived
    /// columns excepted).
    pub fn reorder(&self, world: &mut World, order: &[u32]) {
        for c in self.columns.iter().filter(|c| !c.derived) {
            (c.reorder)(world, order);
        }
    }

    /// Every column's values of `rows` (derived ones too), column by column: what a particle
    /// takes to another rank, or a ghost of it holds there.
    pub fn pack(&self, world: &mut World, rows: &[u32]) -> Bytes {
        let mut out = Bytes::new();
        // Most pairs of ranks share no particles; a column's query costs more than no rows.
        if rows.is_empty() {
            return out;
        }
        for c in &self.columns {
            (c.pack)(world, rows, &mut out);
        }
        out
    }

    /// Bytes of one row's values over every column: what [`Self::pack`] takes per row.
    pub fn row_bytes(&self) -> usize {
        self.columns.iter().map(|c| c.size).sum()
    }

    /// Write what [`Self::pack`] packed into `rows` (as many as were packed).
    pub fn unpack(&self, world: &mut World, rows: &[u32], bytes: &[MaybeUninit<u8>]) {
        let mut at = 0;
        if rows.is_empty() {
            assert!(bytes.is_empty(), "bytes for no rows");
            return;
        }
        for c in &self.columns {
            at += (c.unpack)(world, rows, &bytes[at..]);
        }
        assert_eq!(at, bytes.len(), "packed with other columns");
    }

    /// The gas table's components that are not registered (empty when the table is sound),
    /// by name where bevy knows it (its `debug` feature), else by id.
    pub fn check(&self, world: &mut World) -> Vec<String> {
        let mut q = world.query_filtered::<Entity, Gas>();
        let Some(e) = q.iter(world).next() else {
            return Vec::new();
        };
        world
            .entity(e)
            .archetype()
            .components()
            .iter()
            .filter(|id| !self.columns.iter().any(|c| c.id == **id))
            .map(|&id| {
                world
                    .components()
                    .get_name(id)
                    .map_or_else(|| format!("{id:?}"), |n| n.to_string())
            })
            .collect()
    }
}

/// Rows below this are reordered on the calling thread.
const PARALLEL_MIN: usize = 1 << 14;

fn permute<C: Component<Mutability = Mutable> + Copy>(world: &mut World, order: &[u32]) {
    let mut q = world.query_filtered::<&mut C, Gas>();
    let Some(column) = one_table(q.contiguous_iter_mut(world)) else {
        return;
    };
    let column = component_slice(column);
    let moved: Vec<C> = if order.len() < PARALLEL_MIN {
        order.iter().map(|&k| column[k as usize]).collect()
    } else {
        order.par_iter().map(|&k| column[k as usize]).collect()
    };
    column.copy_from_slice(&moved);
}

fn pack<C: Component<Mutability = Mutable> + Copy>(
    world: &mut World,
    rows: &[u32],
    out: &mut Bytes,
) {
    let mut q = world.query_filtered::<&C, Gas>();
    let column = one_table(q.contiguous_iter(world)).unwrap_or(&[]);
    let values: Vec<C> = rows.iter().map(|&r| column[r as usize]).collect();
    push_values(out, &values);
}

fn unpack<C: Component<Mutability = Mutable> + Copy>(
    world: &mut World,
    rows: &[u32],
    bytes: &[MaybeUninit<u8>],
) -> usize {
    let mut q = world.query_filtered::<&mut C, Gas>();
    let column = one_table(q.contiguous_iter_mut(world)).map_or(&mut [][..], component_slice);
    for (k, &r) in rows.iter().enumerate() {
        column[r as usize] = value_at(bytes, k);
    }
    rows.len() * std::mem::size_of::<C>()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dim::DVec1;
    use crate::testing::{lattice_1d, world_with};

    #[test]
    fn reorder_moves_every_column_with_its_particle() {
        let init = lattice_1d(10, 0.1, 1.0, 1.0);
        let mut world = world_with(&init, crate::domain::Domain::open());
        for (k, mut u) in world
            .query::<&mut InternalEnergy>()
            .iter_mut(&mut world)
            .enumerate()
        {
            u.0 = 100.0 + k as f64;
        }
        let columns = world.resource::<ParticleColumns>().clone();
        assert!(columns.check(&mut world).is_empty());
        let order: Vec<u32> = (0..10).rev().collect();
        columns.reorder(&mut world, &order);
        let rows: Vec<(u64, f64, f64)> = world
            .query::<(&ParticleId, &Position<DVec1>, &InternalEnergy)>()
            .iter(&world)
            .map(|(id, x, u)| (id.0, x.0.0, u.0))
            .collect();
        for (row, &(id, x, u)) in rows.iter().enumerate() {
            let was = 9 - row as u64;
            assert_eq!(id, was);
            assert_eq!(x, (was as f64 + 0.5) * 0.1);
            assert_eq!(u, 100.0 + was as f64);
        }
    }

    #[test]
    fn an_unregistered_column_is_named() {
        #[derive(Component, Copy, Clone)]
        struct Extra;
        let init = lattice_1d(3, 0.1, 1.0, 1.0);
        let mut world = world_with(&init, crate::domain::Domain::<DVec1>::open());
        let entities: Vec<Entity> = world.query::<Entity>().iter(&world).collect();
        for e in entities {
            world.entity_mut(e).insert(Extra);
        }
        let columns = world.resource::<ParticleColumns>().clone();
        assert_eq!(columns.check(&mut world).len(), 1);
        let mut columns = columns;
        columns.register::<Extra>(&mut world);
        assert!(columns.check(&mut world).is_empty());
    }
}
