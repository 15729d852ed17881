//! `nebula render`: draw a 2D snapshot (CSV, or HDF5: nebula's or SWIFT's) as a map by SPH interpolation, with cuts. The run's
//! `scenario.ron` beside `snapshots/`, when present, gives the kernel, the periodic box and the
//! exact solution for the cut.

use glam::DVec2;
use nebula::io::render::{Picture, draw_particles, extent, render};
use nebula::io::snapshot::{Row, read_csv};
use nebula::kernel::KernelKind;
use nebula::scenario::{self, Colours, FieldKind, MapSpec, Scenario};

/// The command's arguments.
#[derive(clap::Args, Debug, Clone)]
pub struct Request {
    pub snapshot: std::path::PathBuf,
    /// rho, p, u, vx or vy.
    #[arg(long, default_value = "rho")]
    pub field: String,
    /// A cut: y=C1 (plotted above the map) or x=C2 (plotted to its right); repeatable.
    #[arg(long = "cut", value_name = "AXIS=VALUE")]
    pub cuts: Vec<String>,
    /// Output PNG (default: the snapshot's name with .png).
    #[arg(long)]
    pub out: Option<std::path::PathBuf>,
    /// Draw the particles as dots instead of the map.
    #[arg(long)]
    pub particles: bool,
    /// x0,x1,y0,y1 (default: the periodic box, else the particles' extent).
    #[arg(long, value_name = "X0,X1,Y0,Y1")]
    pub window: Option<String>,
    /// Pixels along the longer side.
    #[arg(long, default_value_t = 400)]
    pub pixels: usize,
    /// grey (white = dense, black = vacuum) or viridis.
    #[arg(long, default_value = "grey")]
    pub colours: String,
    /// Top of the colour scale (default: the map's maximum); higher values saturate.
    #[arg(long)]
    pub max: Option<f64>,
}

/// Render a snapshot; the run's `scenario.ron` beside `snapshots/`, when present, gives the
/// periodic box and the exact solution for the cut. Returns the PNG written.
pub fn command(req: &Request) -> Result<std::path::PathBuf, String> {
    let spec = spec_of(req)?;
    let field = spec.field;
    let (rows, file_time) = read_snapshot(&req.snapshot)?;
    if rows.is_empty() {
        return Err(format!("{}: no particles", req.snapshot.display()));
    }
    let run_dir = req.snapshot.parent().and_then(|d| d.parent());
    let scenario = run_dir
        .map(|d| d.join("scenario.ron"))
        .filter(|p| p.exists())
        .and_then(|p| scenario::load(&p, &[]).ok());
    let (periods, default_window, time) = run_context(&req.snapshot, scenario.as_ref());
    let time = file_time.or(time);
    let check = scenario
        .as_ref()
        .and_then(|s| nebula::verify::Check::of(s).ok().flatten())
        .filter(|c| c.along_x());
    let exact = match (check, time) {
        (Some(c), Some(t)) if field == FieldKind::Density => {
            Some(move |x: f64| c.exact.at(x, t).density)
        }
        _ => None,
    };
    let out = req
        .out
        .clone()
        .unwrap_or_else(|| req.snapshot.with_extension("png"));
    let title = format!(
        "{}{}",
        req.snapshot
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_default(),
        time.map(|t| format!(", t = {t}")).unwrap_or_default()
    );
    if req.particles {
        let window = spec
            .window
            .or(default_window)
            .unwrap_or_else(|| extent(&rows));
        draw_particles(&out, &rows, window, &title)?;
    } else {
        let overlay = exact.as_ref().map(|f| f as &dyn Fn(f64) -> f64);
        let kernel = scenario
            .as_ref()
            .map_or(KernelKind::CubicSpline, |s| s.hydro.kernel);
        render(
            &rows,
            kernel,
            &spec,
            default_window,
            periods,
            &Picture {
                title: &title,
                exact_y: overlay,
                map_path: &out,
                particles_path: &out,
            },
        )?;
    }
    Ok(out)
}

/// The map the options ask for, or why they cannot be drawn.
fn spec_of(req: &Request) -> Result<MapSpec, String> {
    let field = FieldKind::parse(&req.field)
        .ok_or_else(|| format!("--field {}: expected rho, p, u, vx or vy", req.field))?;
    let colours = match req.colours.as_str() {
        "grey" | "gray" => Colours::Grey,
        "viridis" => Colours::Viridis,
        other => return Err(format!("--colours {other}: expected grey or viridis")),
    };
    if let Some(max) = req.max
        && !(max.is_finite() && max > 0.0)
    {
        return Err(format!("--max {max}: expected a number > 0"));
    }
    let mut spec = MapSpec {
        field,
        pixels: req.pixels,
        colours,
        max: req.max,
        ..MapSpec::default()
    };
    for cut in &req.cuts {
        let (axis, value) = cut
            .split_once('=')
            .ok_or_else(|| format!("--cut {cut}: expected y=VALUE or x=VALUE"))?;
        let value: f64 = value
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite())
            .ok_or_else(|| format!("--cut {cut}: `{value}` is not a finite number"))?;
        match axis {
            "y" => spec.cut_y = Some(value),
            "x" => spec.cut_x = Some(value),
            _ => return Err(format!("--cut {cut}: the axis is x or y")),
        }
    }
    if let Some(w) = &req.window {
        let v: Vec<f64> = w.split(',').filter_map(|s| s.trim().parse().ok()).collect();
        match v[..] {
            [x0, x1, y0, y1]
                if x0 < x1 && y0 < y1 && (x1 - x0).is_finite() && (y1 - y0).is_finite() =>
            {
                spec.window = Some([x0, x1, y0, y1])
            }
            _ => {
                return Err(format!(
                    "--window {w}: expected finite x0,x1,y0,y1 with x0 < x1, y0 < y1"
                ));
            }
        }
    }
    if spec.pixels == 0 || spec.pixels > 8192 {
        return Err(format!("--pixels {}: expected 1..=8192", spec.pixels));
    }
    Ok(spec)
}

/// A snapshot's rows and, for HDF5, its time: CSV, or an HDF5 snapshot (nebula's or
/// SWIFT's) holding the densities a run computed.
fn read_snapshot(snapshot: &std::path::Path) -> Result<(Vec<Row<DVec2>>, Option<f64>), String> {
    if nebula::io::ics::is_hdf5(snapshot).map_err(|e| format!("{}: {e}", snapshot.display()))? {
        let gas = nebula::io::ics::read::<DVec2>(snapshot)
            .map_err(|e| format!("{}: {e}", snapshot.display()))?;
        if !gas.has_density {
            return Err(format!(
                "{}: no PartType0/Densities and Pressures: initial conditions, not a snapshot \
                 (render interpolates with the densities a run computed)",
                snapshot.display()
            ));
        }
        Ok((gas.rows, gas.time))
    } else {
        Ok((read_csv::<DVec2>(snapshot)?, None))
    }
}

/// What the run's scenario says about its snapshot: the periods of its periodic axes, the
/// periodic box as the default window, and the snapshot's time from its number.
fn run_context(
    snapshot: &std::path::Path,
    scenario: Option<&Scenario>,
) -> ([f64; 2], Option<[f64; 4]>, Option<f64>) {
    let mut periods = [0.0; 2];
    let mut default_window = None;
    let mut time = None;
    if let Some(s) = scenario {
        use nebula::scenario::Boundary;
        let axes = [s.boundaries.x, s.boundaries.y];
        for (a, bc) in axes.iter().enumerate() {
            if let Boundary::Periodic { min, max } = bc {
                periods[a] = max - min;
            }
        }
        if let [
            Boundary::Periodic { min: x0, max: x1 },
            Boundary::Periodic { min: y0, max: y1 },
        ] = axes
        {
            default_window = Some([x0, x1, y0, y1]);
        }
        // snap_NNNN is the NNNN-th output: t = 0, then the output times in order.
        let index = snapshot
            .file_stem()
            .and_then(|s| s.to_str())
            .and_then(|s| s.strip_prefix("snap_"))
            .and_then(|s| s.parse::<usize>().ok());
        time = index.and_then(|k| {
            if k == 0 {
                Some(0.0)
            } else {
                s.output_times().get(k - 1).copied()
            }
        });
    }
    (periods, default_window, time)
}
