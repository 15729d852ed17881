//! The three schedules with the core systems in their sets ([`crate::sets`]), and the plug-ins'.
//!
//! The driver runs `Derivatives` once at the start, then for every step `Step`, `Derivatives`
//! at the step's end (outputs are written from that consistent state) and `Finish`: two
//! evaluations per RK2 step, one per leapfrog step. Systems run in order on one
//! thread; each parallelises inside itself on rayon's pool. Every set stops running once
//! [`Health`](crate::resources::Health) records an unphysical state, and a system the scenario
//! does not need is not added, or has a run condition that keeps it from running.
//!
//! With several ranks ([`crate::halo`]) the domain exchange runs before the tree rebuild and
//! the halo exchange after the density and after the viscosity switch (and, with block steps,
//! before the step's bins), outside the sets:
//! every rank takes them, healthy or not, and they make the ranks' `Health` agree. An
//! evaluation whose density outgrew the ghosts' reach runs again ([`evaluate`]).
//!
//! The kernel is a type parameter of the pair-loop systems; [`install`] instantiates them for
//! the scenario's kernel once.

use crate::dim::Vector;
use crate::domain::Domain;
use crate::halo::{Halo, HaloReach, NARROW, WIDE, halo_covers};
use crate::hydro::settings::Hydro;
use crate::hydro::settings::SwitchKind;
use crate::integrator::Integrator;
use crate::kernel::Kernel;
use crate::plugins::persist::Kept;
use crate::plugins::{App, Plugin};
use crate::ranks::Ranks;
use crate::resources::{PotentialEnergy, Timings, healthy};
use crate::sets::{Derivatives, Finish, Phase, Step, StepPhase};
use crate::systems::*;
use crate::table::ParticleColumns;
use crate::with_kernel;
use bevy_ecs::prelude::*;

/// One evaluation, the `Derivatives` schedule. With several ranks, when the density found an
/// `h` grown past the ghosts' reach ([`HaloReach`]), the schedule runs again from its start
/// with the ghosts at [`WIDE`]: the density wrote nothing, and the systems after it stood
/// aside.
pub fn evaluate(world: &mut World) {
    world.run_schedule(Derivatives);
    let Some(reach) = world.get_resource::<HaloReach>().copied() else {
        return;
    };
    if reach.outgrown {
        *world.resource_mut::<HaloReach>() = HaloReach {
            factor: WIDE,
            outgrown: false,
            widened: reach.widened + 1,
        };
        world.run_schedule(Derivatives);
        world.resource_mut::<HaloReach>().factor = NARROW;
    }
}

fn bounded<V: Vector>(domain: Res<Domain<V>>) -> bool {
    domain.is_bounded()
}

fn balsara(hydro: Res<Hydro>) -> bool {
    hydro.viscosity.switch == SwitchKind::Balsara
}

fn morris_monaghan(hydro: Res<Hydro>) -> bool {
    matches!(hydro.viscosity.switch, SwitchKind::MorrisMonaghan { .. })
}

fn cullen_dehnen(hydro: Res<Hydro>) -> bool {
    matches!(hydro.viscosity.switch, SwitchKind::CullenDehnen { .. })
}

fn leapfrog(integrator: Res<Integrator>) -> bool {
    integrator.is_leapfrog() && !integrator.is_block()
}

fn block(integrator: Res<Integrator>) -> bool {
    integrator.is_block()
}

fn rk2(integrator: Res<Integrator>) -> bool {
    integrator.is_rk2()
}

/// The core `Derivatives` schedule for dimension `V` and kernel `K`.
pub fn derivatives<V: Vector, K: Kernel>() -> Schedule {
    let mut s = Schedule::new(Derivatives);
    for pair in Phase::ALL.windows(2) {
        s.configure_sets(pair[0].before(pair[1]));
    }
    for phase in Phase::ALL {
        s.configure_sets(phase.run_if(healthy));
    }
    for phase in Phase::ALL.into_iter().skip_while(|p| *p != Phase::Eos) {
        s.configure_sets(phase.run_if(halo_covers));
    }
    s.add_systems((
        boundaries::boundaries::<V>
            .in_set(Phase::Boundaries)
            .run_if(bounded::<V>),
        tree_rebuild::tree_rebuild::<V>.in_set(Phase::TreeRebuild),
        neighbours::neighbours::<V, K>.in_set(Phase::Neighbours),
        density::density::<V, K>.in_set(Phase::Density),
        eos::eos.in_set(Phase::Eos),
        viscosity_switch::viscosity_switch
            .in_set(Phase::ViscositySwitch)
            .run_if(balsara),
        morris_monaghan::morris_monaghan
            .in_set(Phase::ViscositySwitch)
            .run_if(morris_monaghan),
        cullen_dehnen::cullen_dehnen::<V, K>
            .in_set(Phase::ViscositySwitch)
            .run_if(cullen_dehnen),
        hydro_forces::hydro_forces::<V, K>.in_set(Phase::HydroForces),
        reset_forces::reset_forces::<V>
            .in_set(Phase::Reset)
            .run_if(resource_exists::<PotentialEnergy>),
        freeze_energy::freeze_energy
            .in_set(Phase::Remember)
            .run_if(freeze_energy::frozen),
    ));
    s
}

/// The core `Step` schedule for dimension `V`.
pub fn step<V: Vector>() -> Schedule {
    let mut s = Schedule::new(Step);
    for pair in StepPhase::ALL.windows(2) {
        s.configure_sets(pair[0].before(pair[1]));
    }
    for phase in StepPhase::ALL {
        s.configure_sets(phase.run_if(healthy));
    }
    s.add_systems((
        timestep::timestep::<V>
            .in_set(StepPhase::Timestep)
            .run_if(not(block)),
        block_timestep::block_timestep::<V>
            .in_set(StepPhase::Timestep)
            .run_if(block),
        block_drift::block_drift::<V>
            .in_set(StepPhase::Predict)
            .run_if(block),
        save_state::save_state::<V>
            .in_set(StepPhase::SaveState)
            .run_if(rk2),
        rk2_predict::rk2_predict::<V>
            .in_set(StepPhase::Predict)
            .run_if(rk2),
        leapfrog_drift::leapfrog_drift::<V>
            .in_set(StepPhase::Predict)
            .run_if(leapfrog),
        evaluate.in_set(StepPhase::Evaluate).run_if(rk2),
        rk2_correct::rk2_correct::<V>
            .in_set(StepPhase::Correct)
            .run_if(rk2),
    ));
    s
}

/// The core `Finish` schedule for dimension `V`.
pub fn finish<V: Vector>() -> Schedule {
    let mut s = Schedule::new(Finish);
    s.add_systems((
        leapfrog_kick::leapfrog_kick::<V>
            .run_if(healthy)
            .run_if(leapfrog),
        block_kick::block_kick::<V>.run_if(healthy).run_if(block),
    ));
    s
}

/// Names of the core systems in schedule order, so the log lists skipped ones too.
pub const CORE_SYSTEMS: [&str; 20] = [
    boundaries::NAME,
    tree_rebuild::NAME,
    neighbours::NAME,
    density::NAME,
    eos::NAME,
    viscosity_switch::NAME,
    morris_monaghan::NAME,
    cullen_dehnen::NAME,
    hydro_forces::NAME,
    reset_forces::NAME,
    freeze_energy::NAME,
    timestep::NAME,
    save_state::NAME,
    rk2_predict::NAME,
    rk2_correct::NAME,
    leapfrog_drift::NAME,
    leapfrog_kick::NAME,
    block_timestep::NAME,
    block_drift::NAME,
    block_kick::NAME,
];

/// Build the plug-ins into both schedules, add the schedules to `world`, and register every
/// system's name for the timings. The world must hold the particles and the core resources.
///
/// Panics if a plug-in left a component in the particle table that it did not register as a
/// column (it would not move with its particle).
pub fn install<V: Vector>(world: &mut World, plugins: &[Box<dyn Plugin<V>>]) {
    let kernel = world.resource::<Hydro>().kernel;
    let integrator = world.resource::<Integrator>().clone();
    let columns = ParticleColumns::core::<V>(world, &integrator);
    world.insert_resource(columns);
    world.init_resource::<Kept>();
    let block_steps = integrator.is_block();
    let (mut derivatives, mut step) =
        with_kernel!(kernel, K => (derivatives::<V, K>(), step::<V>()));
    for plugin in plugins {
        plugin.build(&mut App {
            world,
            derivatives: &mut derivatives,
            step: &mut step,
            _dim: std::marker::PhantomData,
        });
    }
    if block_steps {
        world.resource_mut::<ParticleColumns>().move_all();
    }
    if world.resource::<Ranks>().shared() {
        world.insert_resource(Halo::default());
        world.insert_resource(HaloReach::default());
        with_kernel!(kernel, K => derivatives.add_systems((
            exchange_domains::exchange_domains::<V, K>
                .after(Phase::Boundaries)
                .before(Phase::TreeRebuild),
            exchange_halo::exchange_halo::<V, K>
                .after(Phase::Density)
                .before(Phase::Eos)
                .run_if(halo_covers),
            exchange_halo::exchange_halo::<V, K>
                .after(Phase::ViscositySwitch)
                .before(Phase::HydroForces)
                .run_if(halo_covers),
        )));
        if block_steps {
            tree_rebuild::add_layout::<V>(world);
            // The block step reads its neighbours' forces and kicked state.
            with_kernel!(kernel, K => step.add_systems(
                exchange_halo::exchange_halo::<V, K>
                    .after(StepPhase::Limit)
                    .before(StepPhase::Timestep),
            ));
        }
        let mut timings = world.resource_mut::<Timings>();
        timings.register(exchange_domains::NAME);
        timings.register(exchange_halo::NAME);
    }
    let unregistered = world.resource::<ParticleColumns>().clone().check(world);
    assert!(
        unregistered.is_empty(),
        "particle components not registered as columns: {unregistered:?}"
    );
    world.add_schedule(derivatives);
    world.add_schedule(step);
    world.add_schedule(finish::<V>());
    let mut timings = world.resource_mut::<Timings>();
    for name in CORE_SYSTEMS {
        timings.register(name);
    }
    for plugin in plugins {
        for name in plugin.systems() {
            timings.register(name);
        }
    }
}
