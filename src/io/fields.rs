//! Per-particle fields that plug-ins add to the HDF5 snapshots (`/PartType0`), besides the
//! core ones: a plug-in registers each in [`OutputFields`] with its SWIFT-style metadata and a
//! reader of its column.

use crate::components::{Column, ParticleId, values};
use crate::dim::Vector;
use crate::halo::own;
use crate::ranks::Ranks;
use crate::table::{Gas, one_table};
use bevy_ecs::prelude::*;
use std::ops::Range;

/// A dataset's name, description and SWIFT unit exponents `(U_M, U_L, U_t)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FieldInfo {
    pub name: &'static str,
    pub description: &'static str,
    pub units: (f64, f64, f64),
}

/// A field's values, one per gas particle in id order.
#[derive(Clone, Debug, PartialEq)]
pub enum FieldValues {
    Scalars(Vec<f64>),
    /// Zero-padded to three components below 3D.
    Vectors(Vec<[f64; 3]>),
}

impl FieldValues {
    /// The values of `rows` on every rank, concatenated in rank order on the first rank (a
    /// collective operation, [`Ranks::gather_root`]).
    pub fn gather_root(&self, rows: Range<usize>, ranks: &Ranks) -> Self {
        match self {
            Self::Scalars(v) => Self::Scalars(ranks.gather_root(&v[rows])),
            Self::Vectors(v) => Self::Vectors(ranks.gather_root(&v[rows])),
        }
    }
}

/// A snapshot field: its metadata and how to read this rank's own particles' values from the
/// world, in id order.
#[derive(Clone, Copy, Debug)]
pub struct OutputField {
    pub info: FieldInfo,
    pub read: fn(&mut World) -> FieldValues,
}

/// The fields the plug-ins of a run add, in registration order.
#[derive(Resource, Clone, Debug, Default)]
pub struct OutputFields(pub Vec<OutputField>);

impl OutputFields {
    /// Add `field` unless one of that name is there already.
    pub fn add(&mut self, field: OutputField) {
        if !self.0.iter().any(|f| f.info.name == field.info.name) {
            self.0.push(field);
        }
    }
}

/// The values of column `C` of this rank's own gas particles (every one, alone), in id order.
pub fn by_id<C: Column>(world: &mut World) -> Vec<C::Value> {
    let mut q = world.query_filtered::<(&ParticleId, &C), Gas>();
    let (id, c) = one_table(q.contiguous_iter(world)).unwrap_or((&[], &[]));
    let pairs = values(id).iter().copied().zip(values(c).iter().copied());
    let mut rows = own(world, pairs);
    rows.sort_by_key(|r| r.0);
    rows.into_iter().map(|r| r.1).collect()
}

/// The scalar column `C` as a field.
pub fn scalars<C: Column<Value = f64>>(world: &mut World) -> FieldValues {
    FieldValues::Scalars(by_id::<C>(world))
}

/// The vector column `C` as a field.
pub fn vectors<V: Vector, C: Column<Value = V>>(world: &mut World) -> FieldValues {
    FieldValues::Vectors(
        by_id::<C>(world)
            .into_iter()
            .map(|v| [0, 1, 2].map(|a| if a < V::D { v.get(a) } else { 0.0 }))
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::components::{Acceleration, InternalEnergy};
    use crate::testing::{lattice_2d, world_with};
    use glam::DVec2;

    #[test]
    fn fields_are_read_in_id_order() {
        let mut init = lattice_2d(2, 0.5, 1.0, 1.0, |x| x);
        init.reverse();
        for (k, p) in init.iter_mut().enumerate() {
            p.u = k as f64;
        }
        let mut world = world_with(&init, crate::domain::Domain::open());
        for (mut a, u) in world
            .query::<(&mut Acceleration<DVec2>, &InternalEnergy)>()
            .iter_mut(&mut world)
        {
            a.0 = DVec2::new(u.0, -u.0);
        }
        assert_eq!(
            scalars::<InternalEnergy>(&mut world),
            FieldValues::Scalars(vec![3.0, 2.0, 1.0, 0.0])
        );
        let FieldValues::Vectors(v) = vectors::<DVec2, Acceleration<DVec2>>(&mut world) else {
            panic!("a vector field")
        };
        assert_eq!(v[0], [3.0, -3.0, 0.0]);
        let mut fields = OutputFields::default();
        let f = OutputField {
            info: FieldInfo {
                name: "InternalEnergies",
                description: "",
                units: (0.0, 2.0, -2.0),
            },
            read: scalars::<InternalEnergy>,
        };
        fields.add(f);
        fields.add(f);
        assert_eq!(fields.0.len(), 1);
    }
}
