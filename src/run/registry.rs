//! The one place that turns a scenario into its plug-ins, in schedule order: the `gravity`
//! section gives self-gravity and point masses, the `collapse` section (and point masses that
//! accrete) sinks and the collapse guard, and the `physics` list the rest.

use crate::dim::Vector;
use crate::gravity::Method;
use crate::plugins::Plugin;
use crate::plugins::collapse_guard::CollapseGuard;
use crate::plugins::point_masses::PointMasses;
use crate::plugins::self_gravity::SelfGravity;
use crate::plugins::sinks::SinkParticles;
use crate::scenario::Scenario;

/// The plug-ins `s` asks for.
pub fn plugins<V: Vector>(s: &Scenario) -> Vec<Box<dyn Plugin<V>>> {
    let mut out: Vec<Box<dyn Plugin<V>>> = Vec::new();
    let accretes = s
        .gravity
        .iter()
        .any(|g| g.point_masses.iter().any(|p| p.accretion_radius.is_some()));
    let sinks = s.collapse.sinks.is_some() || accretes;
    if let Some(g) = &s.gravity {
        if g.self_gravity {
            out.push(Box::new(SelfGravity {
                method: Method {
                    opening: g.opening,
                    quadrupole: g.quadrupole,
                    softening: g.softening,
                },
            }));
        }
        if !g.point_masses.is_empty() || sinks {
            out.push(Box::new(PointMasses {
                bodies: g.point_masses.clone(),
            }));
        }
    }
    if sinks {
        out.push(Box::new(SinkParticles {
            collapse: s.collapse,
        }));
    }
    if s.collapse.max_density.is_some() || s.collapse.min_dt.is_some() {
        out.push(Box::new(CollapseGuard {
            collapse: s.collapse,
        }));
    }
    out.extend(s.physics.iter().map(|p| p.plugin::<V>()));
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plugins::cooling::Cooling;
    use crate::scenario::{Gravity, Physics, PointMassSpec, Sinks as SinkRule};
    use glam::DVec2;

    fn names(s: &Scenario) -> Vec<&'static str> {
        plugins::<DVec2>(s).iter().map(|p| p.name()).collect()
    }

    #[test]
    fn sections_and_the_physics_list_map_onto_plugins() {
        let src = std::fs::read_to_string("scenarios/vacuum_rows.ron").unwrap();
        let mut s = crate::scenario::parse(std::path::Path::new("v.ron"), &src, &[]).unwrap();
        assert!(names(&s).is_empty());
        s.gravity = Some(Gravity::default());
        assert_eq!(names(&s), vec!["self-gravity"]);
        s.collapse.sinks = Some(SinkRule {
            density: 10.0,
            radius: 0.1,
        });
        s.collapse.max_density = Some(1e3);
        assert_eq!(
            names(&s),
            vec!["self-gravity", "point masses", "sinks", "collapse guard"]
        );
        s.collapse = Default::default();
        s.gravity = Some(Gravity {
            self_gravity: false,
            point_masses: vec![PointMassSpec {
                mass: 1.0,
                position: vec![0.0, 0.0],
                velocity: vec![],
                softening: 0.1,
                live: false,
                accretion_radius: None,
            }],
            ..Gravity::default()
        });
        s.physics = vec![Physics::Cooling(Cooling {
            lambda: 1.0,
            density_exponent: 0.0,
            energy_exponent: 1.0,
            u_min: 0.0,
            timestep: None,
        })];
        assert_eq!(names(&s), vec!["point masses", "cooling"]);
    }
}
