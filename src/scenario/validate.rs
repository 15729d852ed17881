//! Refuse unphysical or inconsistent scenarios before anything runs.

use super::profile::{Definitions, Profile};
use super::schema::*;
use crate::problem::{Path, Problem, below, length, non_negative, num, positive};

/// The longest scenario name: a file name's limit on every common file system.
pub const MAX_NAME: usize = 255;

/// The name names the output folder: a file name's characters and length.
fn name_problems(s: &Scenario, out: &mut Vec<Problem>) {
    if s.name.len() > MAX_NAME {
        out.push(Problem {
            path: Path::default().field("name"),
            message: format!(
                "name is {} bytes long, at most {MAX_NAME} (it names the output folder and the \
                 pictures' titles): {:?}...",
                s.name.len(),
                s.name.chars().take(40).collect::<String>()
            ),
        });
    } else if !s
        .name
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
        || s.name.is_empty()
        || s.name.starts_with('.')
    {
        out.push(Problem {
            path: Path::default().field("name"),
            message: format!(
                "name {:?} must be letters, digits, '-', '_' or '.', not starting with '.' \
                 (it names the output folder)",
                s.name
            ),
        });
    }
}

/// The `eos` section's constants, and what needs an energy equation when its law has none:
/// conduction (it diffuses `u`), cooling (it takes `u` away) and the exact solutions of
/// `verify` (the ideal gas's).
fn eos_problems(s: &Scenario, out: &mut Vec<Problem>) {
    let Some(eos) = s.eos else {
        return;
    };
    let root = Path::default();
    for (field, message) in eos.problems() {
        out.push(Problem {
            path: root.field("eos").field(field),
            message,
        });
    }
    if eos.evolves_energy() {
        return;
    }
    let name = eos.name();
    if s.hydro.conductivity.is_some() {
        out.push(Problem {
            path: root.field("hydro").field("conductivity"),
            message: format!("conduction diffuses u, and the {name} gas has no energy equation"),
        });
    }
    for (k, p) in s.physics.iter().enumerate() {
        if p.needs_energy() {
            out.push(Problem {
                path: root.field("physics").index(k),
                message: format!(
                    "{} changes u, and the {name} gas has no energy equation",
                    p.name()
                ),
            });
        }
    }
    let isothermal_riemann = matches!(
        (eos, &s.verify),
        (Eos::Isothermal { .. }, Some(Verify::Riemann { .. }))
    );
    if s.verify.is_some() && !isothermal_riemann {
        out.push(Problem {
            path: root.field("verify"),
            message: format!(
                "verify's exact solutions are the ideal gas's (and Riemann the isothermal \
                 gas's too), and this gas is {name}"
            ),
        });
    }
}

/// Most snapshot times a scenario may ask for.
pub const MAX_OUTPUTS: f64 = 100_000.0;

/// An upper estimate of the particles a region makes, from its bounding box and spacing (a
/// file's count from its header), before any is generated (infinite when the box is not
/// finite, 0 when the region cannot be sized).
pub fn estimated_particles(r: &Region, dim: usize) -> f64 {
    if let Shape::FromFile { path } = &r.shape {
        return crate::io::ics::inspect(std::path::Path::new(path)).map_or(0.0, |h| h.count as f64);
    }
    let (Some((min, max)), Some(spacing)) = (r.shape.bounds(), r.spacing) else {
        return 0.0;
    };
    (0..dim).fold(1.0, |n, a| {
        let (lo, hi) = (
            min.get(a).copied().unwrap_or(0.0),
            max.get(a).copied().unwrap_or(0.0),
        );
        let count = ((hi - lo) / spacing).ceil() + 1.0;
        if count.is_finite() {
            n * count.max(0.0)
        } else {
            f64::INFINITY
        }
    })
}

/// [`estimated_particles`] summed over the scenario's regions.
pub fn estimated_total(s: &Scenario) -> f64 {
    let dim = s.dimension as usize;
    s.regions.iter().map(|r| estimated_particles(r, dim)).sum()
}

/// Every problem found in `s`.
pub fn validate(s: &Scenario) -> Vec<Problem> {
    let mut out = Vec::new();
    let root = Path::default();
    let dim = s.dimension as usize;
    if !(1..=3).contains(&dim) {
        out.push(Problem {
            path: root.field("dimension"),
            message: format!("dimension must be 1, 2 or 3, got {}", s.dimension),
        });
        return out;
    }
    scalars(s, &mut out);
    regions(s, &mut out);
    boundaries(&mut out, root.field("boundaries"), &s.boundaries, dim);
    if let Some(g) = &s.gravity {
        gravity(&mut out, root.field("gravity"), g, s);
    }
    collapse(
        &mut out,
        root.field("collapse"),
        &s.collapse,
        s.gravity.is_some(),
    );
    s.hydro.problems(&root.field("hydro"), &mut out);
    s.integrator.problems(&root.field("integrator"), &mut out);
    block_steps_and_switch(s, &mut out);
    outputs_times(s, &mut out);
    if let Some(verify) = &s.verify {
        verify.problems(&root.field("verify"), dim, s.gamma, &mut out);
    }
    outputs_pictures(s, &mut out);
    measurements(s, &mut out);
    outputs_checkpoints(s, &mut out);
    units_and_physics(s, &mut out);
    if s.outputs.profile_plot && dim != 1 {
        out.push(Problem {
            path: Path::default().field("outputs").field("profile_plot"),
            message: "profile plots are drawn for dimension 1 only".into(),
        });
    }
    out
}

/// The top-level numbers, the equation of state, the name, and that there is gas at all.
fn scalars(s: &Scenario, out: &mut Vec<Problem>) {
    let root = Path::default();
    if !(s.gamma.is_finite() && s.gamma > 1.0) {
        out.push(Problem {
            path: root.field("gamma"),
            message: format!("gamma must be > 1, got {}", num(s.gamma)),
        });
    }
    positive(out, root.field("end_time"), "end_time", s.end_time);
    eos_problems(s, out);
    if s.regions.is_empty() {
        out.push(Problem {
            path: root.field("regions"),
            message: "no regions: the scenario has no gas".into(),
        });
    }
    name_problems(s, out);
}

/// Each region, its place inside the boundaries and beside the others, and the particle
/// count they make together (estimated once every region is sound).
fn regions(s: &Scenario, out: &mut Vec<Problem>) {
    let root = Path::default();
    let dim = s.dimension as usize;
    let defs = match Definitions::new(&s.definitions) {
        Ok(d) => d,
        Err(e) => {
            out.push(Problem {
                path: root.field("definitions"),
                message: format!(
                    "{}: {}",
                    e.field.trim_start_matches("definitions."),
                    e.message
                ),
            });
            Definitions::default()
        }
    };
    for (k, r) in s.regions.iter().enumerate() {
        let path = root.field("regions").index(k);
        region(out, path.clone(), r, s, &defs);
        inside_boundaries(out, path.field("shape"), r, &s.boundaries, dim);
        if let Some(j) = s.regions[..k]
            .iter()
            .position(|q| !(q.superpose || r.superpose) && q.shape.overlaps(&r.shape))
        {
            out.push(Problem {
                path: path.field("shape"),
                message: format!(
                    "overlaps regions[{j}]: overlapping regions would double the gas there \
                     (say `superpose: true` in one of them to add their densities)"
                ),
            });
        }
    }
    if out.is_empty() {
        let estimate = estimated_total(s);
        let limit = crate::domain::MAX_PARTICLES as f64;
        if !estimate.is_finite() {
            out.push(Problem {
                path: root.field("regions"),
                message: "a region is too large for its spacing: no finite particle count".into(),
            });
        } else if estimate > limit {
            out.push(Problem {
                path: root.field("regions"),
                message: format!(
                    "the regions would make about {estimate:.3e} particles: at most {limit} are supported"
                ),
            });
        }
    }
}

/// Individual time steps refuse the Morris-Monaghan switch.
fn block_steps_and_switch(s: &Scenario, out: &mut Vec<Problem>) {
    let root = Path::default();
    if s.integrator.is_block()
        && matches!(s.hydro.viscosity.switch, SwitchKind::MorrisMonaghan { .. })
    {
        // Its alpha grows only as fast as its particle's steps come to an end, so it lags the
        // shocks: on Toro 5 at 800, L1 rho 0.143 against 0.059 with global steps.
        out.push(Problem {
            path: root.field("integrator").field("block"),
            message: "individual time steps (block: true) lag the Morris-Monaghan switch behind \
                shocks: use CullenDehnen(...), which works with them, or block: false"
                .to_string(),
        });
    }
}

/// `measure`: dimension 2, and each measurement's own settings.
fn measurements(s: &Scenario, out: &mut Vec<Problem>) {
    let root = Path::default();
    let dim = s.dimension as usize;
    for (k, m) in s.measure.iter().enumerate() {
        let mp = root.field("measure").index(k);
        if dim != 2 {
            out.push(Problem {
                path: mp.clone(),
                message: "measurements are taken in dimension 2 only".into(),
            });
        }
        m.problems(&mp, out);
    }
}

/// `units` and the `physics` plug-ins: each once, each checking its own settings.
fn units_and_physics(s: &Scenario, out: &mut Vec<Problem>) {
    let root = Path::default();
    if let Some(u) = &s.units {
        for (field, message) in u.problems() {
            out.push(Problem {
                path: root.field("units").field(field),
                message,
            });
        }
    }
    for (k, p) in s.physics.iter().enumerate() {
        let pp = root.field("physics").index(k);
        if let Some(first) = s.physics[..k].iter().position(|q| q.name() == p.name()) {
            out.push(Problem {
                path: pp.clone(),
                message: format!("{} is given twice (first as physics[{first}])", p.name()),
            });
        }
        for (field, message) in p.problems() {
            out.push(Problem {
                path: pp.field(field),
                message,
            });
        }
    }
}

/// `outputs.every` and `outputs.times`: snapshot times a run can write, within the run.
fn outputs_times(s: &Scenario, out: &mut Vec<Problem>) {
    let o = Path::default().field("outputs");
    if let Some(every) = s.outputs.every {
        positive(out, o.field("every"), "outputs.every", every);
        let count = s.end_time / every;
        if every > 0.0 && (count.is_nan() || count > MAX_OUTPUTS) {
            out.push(Problem {
                path: o.field("every"),
                message: format!(
                    "outputs.every {every:e} asks for {count:.3e} snapshots: at most {MAX_OUTPUTS} are written"
                ),
            });
        }
    }
    for (k, &t) in s.outputs.times.iter().enumerate() {
        if !(t.is_finite() && t >= 0.0 && t <= s.end_time) {
            out.push(Problem {
                path: o.field("times").index(k),
                message: format!("output time {t} is outside [0, end_time = {}]", s.end_time),
            });
        }
    }
}

/// `outputs.maps` (dimension 2) and each map's own settings.
fn outputs_pictures(s: &Scenario, out: &mut Vec<Problem>) {
    let dim = s.dimension as usize;
    if !s.outputs.maps.is_empty() && dim != 2 {
        out.push(Problem {
            path: Path::default().field("outputs").field("maps"),
            message: "maps are drawn for dimension 2 only".into(),
        });
    }
    for (k, m) in s.outputs.maps.iter().enumerate() {
        m.problems(
            &Path::default().field("outputs").field("maps").index(k),
            out,
        );
    }
}

/// `outputs.checkpoint_every`: a positive interval.
fn outputs_checkpoints(s: &Scenario, out: &mut Vec<Problem>) {
    match s.outputs.checkpoint_every {
        Some(CheckpointEvery::Time(dt)) => positive(
            out,
            Path::default().field("outputs").field("checkpoint_every"),
            "checkpoint_every Time",
            dt,
        ),
        Some(CheckpointEvery::WallMinutes(m)) => positive(
            out,
            Path::default().field("outputs").field("checkpoint_every"),
            "checkpoint_every WallMinutes",
            m,
        ),
        None => {}
    }
}

/// A path to a profile's field (`density`, `velocity[1]`) under `state`.
pub(crate) fn state_field(st: &Path, field: &str) -> Path {
    match field.strip_suffix(']').and_then(|f| f.split_once('[')) {
        Some((_, k)) => st.field("velocity").index(k.parse().unwrap_or(0)),
        None => match field {
            "density" => st.field("density"),
            "pressure" => st.field("pressure"),
            "internal_energy" => st.field("internal_energy"),
            _ => st.clone(),
        },
    }
}

/// A file region: no lattice settings, a readable file whose header agrees with the scenario.
fn file_region(out: &mut Vec<Problem>, path: Path, r: &Region, file: &str, s: &Scenario) {
    let dim = s.dimension as usize;
    for (given, field) in [
        (r.spacing.is_some(), "spacing"),
        (r.state.is_some(), "state"),
        (r.lattice != Lattice::default(), "lattice"),
    ] {
        if given {
            out.push(Problem {
                path: path.field(field),
                message: format!(
                    "a file region takes its particles from the file: `{field}` is not used"
                ),
            });
        }
    }
    let at = path.field("shape").field("path");
    let header = match crate::io::ics::inspect(std::path::Path::new(file)) {
        Ok(h) => h,
        Err(e) => {
            out.push(Problem {
                path: at,
                message: format!("{file}: {e}"),
            });
            return;
        }
    };
    if let Some(d) = header.dimension
        && d != dim
    {
        out.push(Problem {
            path: at.clone(),
            message: format!("{file}: the file is {d}-dimensional, the scenario {dim}-dimensional"),
        });
    }
    let b = &s.boundaries;
    for (a, (name, bc)) in [("x", b.x), ("y", b.y), ("z", b.z)]
        .into_iter()
        .enumerate()
        .take(dim)
    {
        if let (Boundary::Periodic { min, max }, Some(size)) = (bc, header.box_size)
            && (size[a] - (max - min)).abs() > 1e-9 * (max - min).abs()
        {
            out.push(Problem {
                path: at.clone(),
                message: format!(
                    "{file}: BoxSize along {name} is {}, the periodic box [{min}, {max}) is {} long",
                    size[a],
                    max - min
                ),
            });
        }
    }
}

fn region(out: &mut Vec<Problem>, path: Path, r: &Region, s: &Scenario, defs: &Definitions) {
    let dim = s.dimension as usize;
    if let Shape::FromFile { path: file } = &r.shape {
        file_region(out, path, r, file, s);
        return;
    }
    let st = path.field("state");
    let Some(spacing) = r.spacing else {
        out.push(Problem {
            path: path.field("spacing"),
            message: "a lattice region needs a spacing".into(),
        });
        return;
    };
    let Some(state) = &r.state else {
        out.push(Problem {
            path: st,
            message: "a lattice region needs a state (density, velocity, pressure)".into(),
        });
        return;
    };
    if let Some(rho) = state.density.value() {
        positive(out, st.field("density"), "density", rho);
    }
    for (field, q) in [
        ("pressure", &state.pressure),
        ("internal_energy", &state.internal_energy),
    ] {
        if let Some(v) = q.as_ref().and_then(Quantity::value) {
            non_negative(out, st.field(field), field, v);
        }
    }
    if let Err(e) = Profile::new(state, defs, dim, s.gamma) {
        out.push(Problem {
            path: state_field(&st, &e.field),
            message: e.message,
        });
    }
    length(
        out,
        st.field("velocity"),
        "velocity",
        state.velocity.len(),
        dim,
    );
    if !state.centre.is_empty() {
        length(out, st.field("centre"), "centre", state.centre.len(), dim);
    }
    positive(out, path.field("spacing"), "spacing", spacing);
    if let Some(rho) = state.density.value() {
        let mass = rho * spacing.powi(dim as i32);
        if rho > 0.0 && spacing > 0.0 && !mass.is_normal() {
            out.push(Problem {
                path: st.field("density"),
                message: format!(
                    "the particle mass density x spacing^{dim} = {mass:e} is not a normal positive number"
                ),
            });
        }
    }
    for (a, v) in state.velocity.iter().enumerate() {
        if let Some(v) = v.value()
            && !v.is_finite()
        {
            out.push(Problem {
                path: st.field("velocity").index(a),
                message: format!("velocity must be finite, got {}", num(v)),
            });
        }
    }
    if let Lattice::StaggeredRandom { fraction, .. } = r.lattice
        && !(0.0..=1.0).contains(&fraction)
    {
        out.push(Problem {
            path: path.field("lattice").field("fraction"),
            message: format!(
                "fraction must be in [0, 1] (of a spacing), got {}",
                num(fraction)
            ),
        });
    }
    if !lattice_shape(out, path.field("shape"), r, spacing, dim) {
        return;
    }
    if let Some(rot) = &state.rotation {
        rotation(out, st.field("rotation"), rot, dim);
    }
}

/// A lattice region's shape: finite bounds (false if not: nothing more can be checked), the
/// dimension's coordinates, and room for at least one particle at `spacing`.
fn lattice_shape(
    out: &mut Vec<Problem>,
    shape: Path,
    r: &Region,
    spacing: f64,
    dim: usize,
) -> bool {
    let (lo, hi) = r.shape.bounds().expect("a lattice shape has bounds");
    if lo.iter().chain(&hi).any(|c| !c.is_finite()) {
        out.push(Problem {
            path: shape,
            message: format!("the shape's bounds must be finite, got {lo:?} to {hi:?}"),
        });
        return false;
    }
    match &r.shape {
        Shape::Box { min, max } => {
            let ok = length(out, shape.field("min"), "min", min.len(), dim)
                & length(out, shape.field("max"), "max", max.len(), dim);
            if ok && spacing > 0.0 {
                for a in 0..dim {
                    // The lattice puts particles at min + (k + 1/2) spacing < max.
                    if !below(0.5 * spacing, max[a] - min[a]) {
                        out.push(Problem {
                            path: shape.clone(),
                            message: format!(
                                "empty region: axis {a} spans [{}, {}], no particle fits at spacing {spacing}",
                                min[a], max[a]
                            ),
                        });
                        break;
                    }
                }
            }
        }
        Shape::Ball { centre, radius } => {
            length(out, shape.field("centre"), "centre", centre.len(), dim);
            positive(out, shape.field("radius"), "radius", *radius);
            if *radius > 0.0 && spacing > 0.0 && !below(0.5 * spacing, *radius) {
                out.push(Problem {
                    path: shape.field("radius"),
                    message: format!(
                        "empty region: radius {radius} holds no particle at spacing {spacing}"
                    ),
                });
            }
        }
        Shape::Annulus {
            centre,
            inner,
            outer,
        }
        | Shape::Shell {
            centre,
            inner,
            outer,
        } => {
            let (name, needs) = if matches!(r.shape, Shape::Annulus { .. }) {
                ("an annulus", 2)
            } else {
                ("a shell", 3)
            };
            if dim != needs {
                out.push(Problem {
                    path: shape.clone(),
                    message: format!(
                        "{name} is for dimension {needs} (Annulus in 2D, Shell in 3D), got {dim}"
                    ),
                });
            }
            length(out, shape.field("centre"), "centre", centre.len(), dim);
            non_negative(out, shape.field("inner"), "inner", *inner);
            if !(below(*inner, *outer) && outer.is_finite()) {
                out.push(Problem {
                    path: shape.field("outer"),
                    message: format!(
                        "outer must be finite and > inner ({}), got {}",
                        num(*inner),
                        num(*outer)
                    ),
                });
            } else if spacing > 0.0 && !below(0.5 * spacing, outer - inner) {
                out.push(Problem {
                    path: shape.field("outer"),
                    message: format!(
                        "empty region: the width {} holds no particle at spacing {spacing}",
                        outer - inner
                    ),
                });
            }
        }
        // Checked by `file_region`.
        Shape::FromFile { .. } => {}
    }
    true
}

/// A region's rotation: a plane to turn in, a finite rate, a centre of the dimension.
fn rotation(out: &mut Vec<Problem>, at: Path, rot: &Rotation, dim: usize) {
    if dim < 2 {
        out.push(Problem {
            path: at.clone(),
            message: "a rotation needs dimension 2 or 3".into(),
        });
    }
    if !rot.omega.is_finite() {
        out.push(Problem {
            path: at.field("omega"),
            message: format!("omega must be finite, got {}", num(rot.omega)),
        });
    }
    if !rot.centre.is_empty() {
        length(out, at.field("centre"), "centre", rot.centre.len(), dim);
    }
    if let Some(p) = rot.perturbation {
        non_negative(
            out,
            at.field("perturbation").field("amplitude"),
            "amplitude",
            p.amplitude,
        );
    }
}

/// A region must lie inside its periodic box and on the gas side of its walls: outside, the
/// periodic images or the mirrors of its particles would land on other particles.
fn inside_boundaries(out: &mut Vec<Problem>, path: Path, r: &Region, b: &Boundaries, dim: usize) {
    let Some((lo, hi)) = r.shape.bounds() else {
        return;
    };
    if lo.len() < dim || hi.len() < dim {
        return;
    }
    for (a, (name, bc)) in [("x", b.x), ("y", b.y), ("z", b.z)]
        .into_iter()
        .enumerate()
        .take(dim)
    {
        let (min, max, what) = match bc {
            Boundary::Open => continue,
            Boundary::Periodic { min, max } => (Some(min), Some(max), "periodic box"),
            Boundary::Wall { min, max } => (min, max, "walls"),
        };
        let slack = 1e-12 * (hi[a] - lo[a]).abs().max(1.0);
        let below = min.is_some_and(|m| lo[a] < m - slack);
        let above = max.is_some_and(|m| hi[a] > m + slack);
        if below || above {
            let show = |v: Option<f64>| v.map_or("open".to_string(), |v| v.to_string());
            out.push(Problem {
                path: path.clone(),
                message: format!(
                    "the region spans [{}, {}] along {name}, outside its {what} [{}, {}]",
                    lo[a],
                    hi[a],
                    show(min),
                    show(max)
                ),
            });
        }
    }
}

/// The checks of the `gravity` section that look beyond it: no periodic axis.
fn gravity(out: &mut Vec<Problem>, path: Path, g: &Gravity, s: &Scenario) {
    g.problems(&path, s.dimension as usize, out);
    let b = &s.boundaries;
    for (name, bc) in [("x", b.x), ("y", b.y), ("z", b.z)] {
        if matches!(bc, Boundary::Periodic { .. }) {
            out.push(Problem {
                path: path.clone(),
                message: format!(
                    "gravity needs open or wall boundaries: axis {name} is periodic (no Ewald sums)"
                ),
            });
        }
    }
}

/// The checks of the `collapse` section that look beyond it: sinks need gravity.
fn collapse(out: &mut Vec<Problem>, path: Path, c: &Collapse, has_gravity: bool) {
    c.problems(&path, out);
    if c.sinks.is_some() && !has_gravity {
        out.push(Problem {
            path: path.field("sinks"),
            message: "sinks need gravity (a `gravity` section)".into(),
        });
    }
}

fn boundaries(out: &mut Vec<Problem>, path: Path, b: &Boundaries, dim: usize) {
    for (a, (name, bc)) in [("x", b.x), ("y", b.y), ("z", b.z)].into_iter().enumerate() {
        let p = path.field(name);
        if a >= dim && bc != Boundary::Open {
            out.push(Problem {
                path: p,
                message: format!("axis {name} does not exist in dimension {dim}"),
            });
            continue;
        }
        match bc {
            Boundary::Periodic { min, max } if !below(min, max) => out.push(Problem {
                path: p,
                message: format!("periodic axis needs min < max, got [{min}, {max})"),
            }),
            Boundary::Wall {
                min: Some(lo),
                max: Some(hi),
            } if !below(lo, hi) => out.push(Problem {
                path: p,
                message: format!("walls need min < max, got {lo} and {hi}"),
            }),
            Boundary::Wall {
                min: None,
                max: None,
            } => out.push(Problem {
                path: p,
                message: "a wall boundary needs min, max or both".into(),
            }),
            _ => {}
        }
    }
}
