//! Refuse unphysical or inconsistent scenarios before anything runs.

use super::locate::Path;
use super::profile::{Definitions, Profile};
use super::schema::*;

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

/// One thing wrong with a scenario, at a path into it.
#[derive(Clone, Debug, PartialEq)]
pub struct Problem {
    pub path: Path,
    pub message: String,
}

/// A number as a message shows it: plain when moderate, in exponent form otherwise (so that
/// 1e308 is not printed with 300 digits).
pub fn num(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-4..1e6).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// `a < b`, false when either is NaN.
fn below(a: f64, b: f64) -> bool {
    a < b
}

fn positive(out: &mut Vec<Problem>, path: Path, what: &str, value: f64) {
    if !(value.is_finite() && value > 0.0) {
        out.push(Problem {
            path,
            message: format!("{what} must be > 0, got {}", num(value)),
        });
    }
}

fn non_negative(out: &mut Vec<Problem>, path: Path, what: &str, value: f64) {
    if !(value.is_finite() && value >= 0.0) {
        out.push(Problem {
            path,
            message: format!("{what} must be >= 0, got {}", num(value)),
        });
    }
}

fn length(out: &mut Vec<Problem>, path: Path, what: &str, got: usize, dim: usize) -> bool {
    if got != dim {
        out.push(Problem {
            path,
            message: format!("{what} needs {dim} entries (dimension {dim}), got {got}"),
        });
        return false;
    }
    true
}

/// The range of `hydro.eta` (in the cubic spline's units; another kernel scales it by its
/// `ETA_SCALE`): below 0.8 a particle has too few neighbours for a positive density
/// derivative and the forces go NaN (0.6 does at t = 0), above 3 the neighbour lists grow
/// past a thousand in 3D for no gain in accuracy.
pub const ETA_RANGE: (f64, f64) = (0.8, 3.0);

/// Most snapshot times a scenario may ask for.
pub const MAX_OUTPUTS: f64 = 100_000.0;
/// Most bins, rings x sectors, or modes a measurement may ask for.
const MAX_BINS: usize = 1_000_000;
const MAX_MODES: u32 = 1000;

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
    if !(s.gamma.is_finite() && s.gamma > 1.0) {
        out.push(Problem {
            path: root.field("gamma"),
            message: format!("gamma must be > 1, got {}", num(s.gamma)),
        });
    }
    positive(&mut out, root.field("end_time"), "end_time", s.end_time);
    eos_problems(s, &mut out);
    if s.regions.is_empty() {
        out.push(Problem {
            path: root.field("regions"),
            message: "no regions: the scenario has no gas".into(),
        });
    }
    name_problems(s, &mut out);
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
        region(&mut out, path.clone(), r, s, &defs);
        inside_boundaries(&mut out, path.field("shape"), r, &s.boundaries, dim);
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
    let h = root.field("hydro");
    let (lo, hi) = ETA_RANGE;
    if !(lo..=hi).contains(&s.hydro.eta) {
        let scale = s.hydro.kernel.eta_scale();
        out.push(Problem {
            path: h.field("eta"),
            message: format!(
                "eta must be in [{lo}, {hi}] (for the {} kernel, whose eta is scaled by {scale}: \
                 h from {:.3} to {:.3} (m/rho)^(1/D)), got {}",
                s.hydro.kernel.name(),
                lo * scale,
                hi * scale,
                num(s.hydro.eta)
            ),
        });
    }
    positive(
        &mut out,
        h.field("h_tolerance"),
        "h_tolerance",
        s.hydro.h_tolerance,
    );
    non_negative(
        &mut out,
        h.field("neighbour_margin"),
        "neighbour_margin",
        s.hydro.neighbour_margin,
    );
    if let Some(u) = s.hydro.u_min {
        positive(&mut out, h.field("u_min"), "u_min", u);
    }
    if let Some(rho) = s.hydro.rho_min {
        positive(&mut out, h.field("rho_min"), "rho_min", rho);
    }
    let v = h.field("viscosity");
    non_negative(&mut out, v.field("alpha"), "alpha", s.hydro.viscosity.alpha);
    non_negative(&mut out, v.field("beta"), "beta", s.hydro.viscosity.beta);
    positive(
        &mut out,
        v.field("epsilon"),
        "epsilon",
        s.hydro.viscosity.epsilon,
    );
    if let Some((alpha_min, decay)) = s.hydro.viscosity.switch.time_dependent() {
        let alpha = s.hydro.viscosity.alpha;
        if alpha.is_nan() || alpha <= 0.0 {
            out.push(Problem {
                path: v.field("alpha"),
                message: format!(
                    "a time-dependent switch needs alpha > 0 (its full strength), got {}",
                    num(alpha)
                ),
            });
        }
        let sw = v.field("switch");
        if !(alpha_min >= 0.0 && alpha_min <= alpha) {
            out.push(Problem {
                path: sw.field("alpha_min"),
                message: format!(
                    "alpha_min must be in [0, alpha = {}], got {}",
                    num(alpha),
                    num(alpha_min)
                ),
            });
        }
        positive(&mut out, sw.field("decay"), "decay", decay);
    }
    if let Some(c) = s.hydro.conductivity {
        non_negative(
            &mut out,
            h.field("conductivity").field("alpha_u"),
            "alpha_u",
            c.alpha_u,
        );
    }
    let integrator = &s.integrator;
    let (courant, acceleration) = (integrator.courant(), integrator.acceleration());
    let (energy, min_dt) = (integrator.energy(), integrator.min_dt());
    let i = root.field("integrator");
    positive(&mut out, i.field("courant"), "courant", courant);
    if courant > 1.0 {
        out.push(Problem {
            path: i.field("courant"),
            message: format!("courant must be <= 1 for stability, got {}", num(courant)),
        });
    }
    positive(
        &mut out,
        i.field("acceleration"),
        "acceleration",
        acceleration,
    );
    positive(&mut out, i.field("energy"), "energy", energy);
    if energy >= 1.0 {
        out.push(Problem {
            path: i.field("energy"),
            message: format!(
                "energy must be < 1 (a step may not take all of a particle's u), got {}",
                num(energy)
            ),
        });
    }
    positive(&mut out, i.field("min_dt"), "min_dt", min_dt);
    if integrator.is_block()
        && matches!(s.hydro.viscosity.switch, SwitchKind::MorrisMonaghan { .. })
    {
        // Its alpha grows only as fast as its particle's steps come to an end, so it lags the
        // shocks: on Toro 5 at 800, L1 rho 0.143 against 0.059 with global steps.
        out.push(Problem {
            path: i.field("block"),
            message: "individual time steps (block: true) lag the Morris-Monaghan switch behind \
                shocks: use CullenDehnen(...), which works with them, or block: false"
                .to_string(),
        });
    }
    let o = root.field("outputs");
    if let Some(every) = s.outputs.every {
        positive(&mut out, o.field("every"), "outputs.every", every);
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
    let vpath = root.field("verify");
    match &s.verify {
        None => {}
        Some(Verify::Riemann {
            left,
            right,
            interval,
            ..
        }) => {
            for (side, st) in [("left", left), ("right", right)] {
                positive(
                    &mut out,
                    vpath.field(side).field("density"),
                    "density",
                    st.density,
                );
                non_negative(
                    &mut out,
                    vpath.field(side).field("pressure"),
                    "pressure",
                    st.pressure,
                );
                if !st.velocity.is_finite() {
                    out.push(Problem {
                        path: vpath.field(side).field("velocity"),
                        message: format!("velocity must be finite, got {}", num(st.velocity)),
                    });
                }
            }
            ordered(&mut out, vpath.field("interval"), "interval", *interval);
            let exact = crate::exact::Riemann::new(*left, *right, s.gamma);
            let star = exact.star;
            let finite = exact.vacuum.map_or(
                star.p.is_finite()
                    && star.u.is_finite()
                    && star.rho_left.is_finite()
                    && star.rho_right.is_finite(),
                |(a, b)| a.is_finite() && b.is_finite(),
            );
            if out.is_empty() && !finite {
                out.push(Problem {
                    path: vpath.clone(),
                    message: "the exact solution of these states is not finite (a value overflows)"
                        .into(),
                });
            }
        }
        Some(Verify::VacuumFan {
            density,
            pressure,
            interval,
            bins,
            flat,
            ..
        }) => {
            positive(&mut out, vpath.field("density"), "density", *density);
            positive(&mut out, vpath.field("pressure"), "pressure", *pressure);
            ordered(&mut out, vpath.field("interval"), "interval", *interval);
            if let Some(band) = flat {
                ordered(&mut out, vpath.field("flat"), "flat", *band);
            }
            bins_in_range(&mut out, vpath.field("bins"), *bins);
        }
        Some(Verify::Sedov {
            energy,
            density,
            centre,
            interval,
            bins,
        }) => {
            positive(&mut out, vpath.field("energy"), "energy", *energy);
            positive(&mut out, vpath.field("density"), "density", *density);
            if centre.len() != dim || !centre.iter().all(|c| c.is_finite()) {
                out.push(Problem {
                    path: vpath.field("centre"),
                    message: format!(
                        "centre must be {dim} finite coordinates, got {}",
                        centre.len()
                    ),
                });
            }
            ordered(&mut out, vpath.field("interval"), "interval", *interval);
            if interval.0 < 0.0 {
                out.push(Problem {
                    path: vpath.field("interval"),
                    message: format!("a distance from the centre cannot be {}", interval.0),
                });
            }
            bins_in_range(&mut out, vpath.field("bins"), *bins);
            if out.is_empty()
                && let Err(e) = crate::exact::Sedov::new(s.gamma, dim, *energy, *density)
            {
                out.push(Problem {
                    path: vpath.clone(),
                    message: e,
                });
            }
        }
    }
    if !s.outputs.maps.is_empty() && dim != 2 {
        out.push(Problem {
            path: root.field("outputs").field("maps"),
            message: "maps are drawn for dimension 2 only".into(),
        });
    }
    for (k, m) in s.outputs.maps.iter().enumerate() {
        let mp = root.field("outputs").field("maps").index(k);
        if m.pixels == 0 || m.pixels > 8192 {
            out.push(Problem {
                path: mp.field("pixels"),
                message: format!("pixels must be in 1..=8192, got {}", m.pixels),
            });
        }
        for (name, w) in [("window", m.window), ("particle_window", m.particle_window)] {
            if let Some([x0, x1, y0, y1]) = w {
                ordered(&mut out, mp.field(name), name, (x0, x1));
                ordered(&mut out, mp.field(name), name, (y0, y1));
            }
        }
    }
    for (k, m) in s.measure.iter().enumerate() {
        let mp = root.field("measure").index(k);
        if dim != 2 {
            out.push(Problem {
                path: mp.clone(),
                message: "measurements are taken in dimension 2 only".into(),
            });
        }
        match *m {
            crate::measure::Measure::Isotropy {
                radius,
                rings,
                sectors,
                ..
            } => {
                positive(&mut out, mp.field("radius"), "radius", radius);
                if rings == 0 || sectors == 0 || rings.saturating_mul(sectors) > MAX_BINS {
                    out.push(Problem {
                        path: mp,
                        message: format!(
                            "rings and sectors must be at least 1, rings x sectors at most {MAX_BINS}, got {rings} x {sectors}"
                        ),
                    });
                }
            }
            crate::measure::Measure::Modes {
                r_min,
                r_max,
                m_max,
                ..
            } => {
                ordered(&mut out, mp.clone(), "(r_min, r_max)", (r_min, r_max));
                if !(1..=MAX_MODES).contains(&m_max) {
                    out.push(Problem {
                        path: mp.field("m_max"),
                        message: format!("m_max must be in 1..={MAX_MODES}, got {m_max}"),
                    });
                }
            }
            crate::measure::Measure::Central { radius, .. } => {
                positive(&mut out, mp.field("radius"), "radius", radius)
            }
            crate::measure::Measure::Radial {
                ref exact, r_max, ..
            } => {
                positive(&mut out, mp.field("r_max"), "r_max", r_max);
                if let Err(e) = crate::measure::radial_exact(exact) {
                    out.push(Problem {
                        path: mp.field("exact"),
                        message: e,
                    });
                }
            }
        }
    }
    match s.outputs.checkpoint_every {
        Some(CheckpointEvery::Time(dt)) => positive(
            &mut out,
            root.field("outputs").field("checkpoint_every"),
            "checkpoint_every Time",
            dt,
        ),
        Some(CheckpointEvery::WallMinutes(m)) => positive(
            &mut out,
            root.field("outputs").field("checkpoint_every"),
            "checkpoint_every WallMinutes",
            m,
        ),
        None => {}
    }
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
    if s.outputs.profile_plot && dim != 1 {
        out.push(Problem {
            path: root.field("outputs").field("profile_plot"),
            message: "profile plots are drawn for dimension 1 only".into(),
        });
    }
    out
}

fn bins_in_range(out: &mut Vec<Problem>, path: Path, bins: usize) {
    if !(1..=MAX_BINS).contains(&bins) {
        out.push(Problem {
            path,
            message: format!("bins must be in 1..={MAX_BINS}, got {bins}"),
        });
    }
}

fn ordered(out: &mut Vec<Problem>, path: Path, what: &str, (lo, hi): (f64, f64)) {
    if !(below(lo, hi) && (hi - lo).is_finite()) {
        out.push(Problem {
            path,
            message: format!("{what} must be finite with min < max, got ({lo}, {hi})"),
        });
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
    let shape = path.field("shape");
    let (lo, hi) = r.shape.bounds().expect("a lattice shape has bounds");
    if lo.iter().chain(&hi).any(|c| !c.is_finite()) {
        out.push(Problem {
            path: shape,
            message: format!("the shape's bounds must be finite, got {lo:?} to {hi:?}"),
        });
        return;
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
    if let Some(rot) = &state.rotation {
        let rp = st.field("rotation");
        if dim < 2 {
            out.push(Problem {
                path: rp.clone(),
                message: "a rotation needs dimension 2 or 3".into(),
            });
        }
        if !rot.omega.is_finite() {
            out.push(Problem {
                path: rp.field("omega"),
                message: format!("omega must be finite, got {}", num(rot.omega)),
            });
        }
        if !rot.centre.is_empty() {
            length(out, rp.field("centre"), "centre", rot.centre.len(), dim);
        }
        if let Some(p) = rot.perturbation {
            non_negative(
                out,
                rp.field("perturbation").field("amplitude"),
                "amplitude",
                p.amplitude,
            );
        }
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

/// The opening's `theta`, refused unless finite and `inside` the interval `shown`.
fn opening_angle(out: &mut Vec<Problem>, path: &Path, theta: f64, inside: bool, shown: &str) {
    if !(theta.is_finite() && inside) {
        out.push(Problem {
            path: path.field("opening"),
            message: format!("theta must be in {shown}, got {}", num(theta)),
        });
    }
}

fn gravity(out: &mut Vec<Problem>, path: Path, g: &Gravity, s: &Scenario) {
    let dim = s.dimension as usize;
    positive(out, path.field("constant"), "constant", g.constant);
    match g.opening {
        crate::gravity::Opening::Auto => {}
        crate::gravity::Opening::Geometric { theta } => {
            opening_angle(out, &path, theta, (0.0..=1.0).contains(&theta), "[0, 1]")
        }
        crate::gravity::Opening::Relative { alpha } => {
            positive(out, path.field("opening"), "alpha", alpha)
        }
        crate::gravity::Opening::Fmm { alpha, theta } => {
            positive(out, path.field("opening"), "alpha", alpha);
            opening_angle(out, &path, theta, theta > 0.0 && theta < 1.0, "(0, 1)");
        }
    }
    if let crate::gravity::Softening::Fixed(e) = g.softening {
        positive(out, path.field("softening"), "softening length", e);
    }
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
    for (k, pm) in g.point_masses.iter().enumerate() {
        let pp = path.field("point_masses").index(k);
        positive(out, pp.field("mass"), "mass", pm.mass);
        positive(out, pp.field("softening"), "softening", pm.softening);
        length(
            out,
            pp.field("position"),
            "position",
            pm.position.len(),
            dim,
        );
        if !pm.velocity.is_empty() {
            length(
                out,
                pp.field("velocity"),
                "velocity",
                pm.velocity.len(),
                dim,
            );
            if !pm.live && pm.velocity.iter().any(|&v| v != 0.0) {
                out.push(Problem {
                    path: pp.field("velocity"),
                    message: "a fixed point mass (live: false) must be at rest".into(),
                });
            }
        }
        if let Some(r) = pm.accretion_radius {
            positive(out, pp.field("accretion_radius"), "accretion_radius", r);
        }
    }
}

fn collapse(out: &mut Vec<Problem>, path: Path, c: &Collapse, has_gravity: bool) {
    if let Some(rho) = c.max_density {
        positive(out, path.field("max_density"), "max_density", rho);
    }
    if let Some(dt) = c.min_dt {
        positive(out, path.field("min_dt"), "min_dt", dt);
    }
    if let Some(sinks) = c.sinks {
        let sp = path.field("sinks");
        positive(out, sp.field("density"), "density", sinks.density);
        positive(out, sp.field("radius"), "radius", sinks.radius);
        if !has_gravity {
            out.push(Problem {
                path: sp,
                message: "sinks need gravity (a `gravity` section)".into(),
            });
        }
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
