//! The particle arrays in tree order, through which every pair loop runs.
//!
//! The ECS components are the state of record; [`Particles`] is a cache gathered from them
//! once per derivative evaluation (by the tree rebuild), sorted along the tree so that
//! neighbours are close in memory. Each pair-loop system reads these arrays, writes its result
//! into them and scatters it back to the components in one pass.

use crate::dim::Vector;
use bevy_ecs::prelude::{Entity, Resource};

#[derive(Resource, Clone, Debug, Default)]
pub struct Particles<V: Vector> {
    pub entity: Vec<Entity>,
    pub id: Vec<u64>,
    pub x: Vec<V>,
    pub v: Vec<V>,
    pub m: Vec<f64>,
    pub u: Vec<f64>,
    pub h: Vec<f64>,
    pub rho: Vec<f64>,
    /// Grad-h factor `Omega` (see the density system).
    pub omega: Vec<f64>,
    pub p: Vec<f64>,
    pub c: Vec<f64>,
    /// `div v` and `|curl v|`, from the density pass.
    pub div_v: Vec<f64>,
    pub curl_v: Vec<f64>,
    /// Balsara factor.
    pub f: Vec<f64>,
    pub acc: Vec<V>,
    pub du: Vec<f64>,
    pub vsig: Vec<f64>,
    /// Self-gravity `a` and `phi` (zero when self-gravity is off).
    pub grav: Vec<V>,
    pub phi: Vec<f64>,
    /// `slot_of_row[k]`: the slot of the `k`-th particle in query order.
    pub slot_of_row: Vec<u32>,
    /// Time of the last density evaluation.
    pub evaluated_at: f64,
}

impl<V: Vector> Particles<V> {
    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Visit query items in query order with the slot each particle holds.
    ///
    /// Panics if the query order differs from the one gathered, which would mean particles
    /// were spawned or despawned between the tree rebuild and this system.
    pub fn for_each_row<T>(
        &self,
        items: impl Iterator<Item = (Entity, T)>,
        mut f: impl FnMut(usize, T),
    ) {
        for (row, (entity, item)) in items.enumerate() {
            let slot = self.slot_of_row[row] as usize;
            assert_eq!(
                self.entity[slot], entity,
                "particle set changed since the tree rebuild"
            );
            f(slot, item);
        }
    }

    /// Resize the derived arrays to the particle count.
    pub fn resize_derived(&mut self) {
        let n = self.len();
        for a in [
            &mut self.rho,
            &mut self.omega,
            &mut self.div_v,
            &mut self.curl_v,
            &mut self.p,
            &mut self.c,
            &mut self.du,
            &mut self.vsig,
            &mut self.phi,
        ] {
            a.resize(n, 0.0);
        }
        self.f.resize(n, 1.0);
        self.acc.resize(n, V::ZERO);
        self.grav.resize(n, V::ZERO);
    }
}
