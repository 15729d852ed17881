//! Density maps: a field interpolated onto a pixel grid by SPH, drawn in grey (white = dense,
//! black = vacuum, as in the paper) or a colour map, with the paper's cuts (a horizontal cut
//! `y = C1` plotted above the map, a vertical cut `x = C2` to its right), or the particles
//! themselves as dots.
//!
//! Interpolation: every particle spreads its kernel over the pixels it covers,
//! `rho(r) = sum_j m_j W(r - r_j, h_j)` for the density and
//! `A(r) = sum_j (m_j/rho_j) A_j W / sum_j (m_j/rho_j) W` (normalised) for other fields; a
//! kernel narrower than a pixel is widened to one pixel so no particle falls between pixel
//! centres. Periodic axes wrap.

use super::plot::{draw_png, plane_chart};
use super::snapshot::Row;
use crate::kernel::{SUPPORT, kernel_value};
use glam::DVec2;
use plotters::prelude::*;
use std::path::Path;

/// The quantity a map shows.
#[derive(Copy, Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize, Default)]
pub enum FieldKind {
    #[default]
    Density,
    Pressure,
    InternalEnergy,
    SpeedX,
    SpeedY,
}

impl FieldKind {
    pub fn parse(s: &str) -> Option<FieldKind> {
        Some(match s {
            "rho" | "density" => FieldKind::Density,
            "p" | "pressure" => FieldKind::Pressure,
            "u" | "e" | "energy" => FieldKind::InternalEnergy,
            "vx" => FieldKind::SpeedX,
            "vy" => FieldKind::SpeedY,
            _ => return None,
        })
    }

    pub fn label(self) -> &'static str {
        match self {
            FieldKind::Density => "rho",
            FieldKind::Pressure => "p",
            FieldKind::InternalEnergy => "u",
            FieldKind::SpeedX => "vx",
            FieldKind::SpeedY => "vy",
        }
    }

    fn of(self, r: &Row<DVec2>) -> f64 {
        match self {
            FieldKind::Density => r.rho,
            FieldKind::Pressure => r.p,
            FieldKind::InternalEnergy => r.u,
            FieldKind::SpeedX => r.v.x,
            FieldKind::SpeedY => r.v.y,
        }
    }
}

/// A field on a pixel grid over `[x0, x1] x [y0, y1]`; `values[iy * nx + ix]`.
#[derive(Clone, Debug)]
pub struct Map {
    pub nx: usize,
    pub ny: usize,
    pub window: [f64; 4],
    pub values: Vec<f64>,
}

impl Map {
    pub fn pixel(&self) -> (f64, f64) {
        let [x0, x1, y0, y1] = self.window;
        ((x1 - x0) / self.nx as f64, (y1 - y0) / self.ny as f64)
    }

    /// The line of pixels nearest `at` on `axis` (0: the column at `x = at`, 1: the row at
    /// `y = at`), as `(position along the line, value)`.
    fn cut(&self, axis: usize, at: f64) -> Vec<(f64, f64)> {
        let (dx, dy) = self.pixel();
        let (step, lo, n) = [(dx, self.window[0], self.nx), (dy, self.window[2], self.ny)][axis];
        let (along_step, along_lo, along_n) =
            [(dy, self.window[2], self.ny), (dx, self.window[0], self.nx)][axis];
        let k = (((at - lo) / step) as usize).min(n - 1);
        (0..along_n)
            .map(|i| {
                let index = if axis == 0 {
                    i * self.nx + k
                } else {
                    k * self.nx + i
                };
                (along_lo + (i as f64 + 0.5) * along_step, self.values[index])
            })
            .collect()
    }

    /// The row of pixels nearest `y`, as `(x, value)`.
    pub fn cut_y(&self, y: f64) -> Vec<(f64, f64)> {
        self.cut(1, y)
    }

    /// The column of pixels nearest `x`, as `(y, value)`.
    pub fn cut_x(&self, x: f64) -> Vec<(f64, f64)> {
        self.cut(0, x)
    }
}

/// Interpolate `field` of the particles onto `nx x ny` pixels over `window`; `periods` are
/// the periods of x and y (0 where not periodic).
pub fn interpolate(
    rows: &[Row<DVec2>],
    field: FieldKind,
    window: [f64; 4],
    nx: usize,
    ny: usize,
    periods: [f64; 2],
) -> Map {
    let [x0, x1, y0, y1] = window;
    let (dx, dy) = ((x1 - x0) / nx as f64, (y1 - y0) / ny as f64);
    let mut sum = vec![0.0; nx * ny];
    let mut weight = vec![0.0; nx * ny];
    let normalised = field != FieldKind::Density;
    for r in rows {
        let h = r.h.max(0.5 * dx.max(dy));
        let reach = SUPPORT * h;
        let value = field.of(r);
        let volume = r.m / r.rho;
        for sx in image_shifts(r.x.x, reach, x0, x1, periods[0]) {
            for sy in image_shifts(r.x.y, reach, y0, y1, periods[1]) {
                let c = DVec2::new(r.x.x + sx, r.x.y + sy);
                let ix0 = (((c.x - reach - x0) / dx).floor().max(0.0)) as usize;
                let ix1 = (((c.x + reach - x0) / dx).ceil().max(0.0) as usize).min(nx);
                let iy0 = (((c.y - reach - y0) / dy).floor().max(0.0)) as usize;
                let iy1 = (((c.y + reach - y0) / dy).ceil().max(0.0) as usize).min(ny);
                for iy in iy0..iy1 {
                    let py = y0 + (iy as f64 + 0.5) * dy;
                    for ix in ix0..ix1 {
                        let px = x0 + (ix as f64 + 0.5) * dx;
                        let w = kernel_value::<DVec2>((DVec2::new(px, py) - c).length(), 1.0 / h);
                        if w > 0.0 {
                            let k = iy * nx + ix;
                            if normalised {
                                sum[k] += volume * value * w;
                                weight[k] += volume * w;
                            } else {
                                sum[k] += r.m * w;
                            }
                        }
                    }
                }
            }
        }
    }
    let values = if normalised {
        sum.iter()
            .zip(&weight)
            .map(|(s, w)| if *w > 0.0 { s / w } else { 0.0 })
            .collect()
    } else {
        sum
    };
    Map {
        nx,
        ny,
        window,
        values,
    }
}

/// Shifts by which a particle's periodic images reach into `[lo, hi]`.
fn image_shifts(x: f64, reach: f64, lo: f64, hi: f64, period: f64) -> Vec<f64> {
    if period <= 0.0 {
        return vec![0.0];
    }
    [-period, 0.0, period]
        .into_iter()
        .filter(|s| x + s + reach > lo && x + s - reach < hi)
        .collect()
}

/// Colour scale of a map.
#[derive(Copy, Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize, Default)]
pub enum Colours {
    /// White = high, black = zero (the paper's figures).
    #[default]
    Grey,
    /// A perceptual blue-green-yellow scale.
    Viridis,
}

fn colour(scale: Colours, f: f64) -> RGBColor {
    let f = f.clamp(0.0, 1.0);
    match scale {
        Colours::Grey => {
            let g = (255.0 * f).round() as u8;
            RGBColor(g, g, g)
        }
        Colours::Viridis => {
            // Piecewise-linear through five viridis anchors.
            const A: [(f64, f64, f64); 5] = [
                (68.0, 1.0, 84.0),
                (59.0, 82.0, 139.0),
                (33.0, 145.0, 140.0),
                (94.0, 201.0, 98.0),
                (253.0, 231.0, 37.0),
            ];
            let t = f * 4.0;
            let k = (t.floor() as usize).min(3);
            let s = t - k as f64;
            let mix = |a: f64, b: f64| (a + (b - a) * s).round() as u8;
            RGBColor(
                mix(A[k].0, A[k + 1].0),
                mix(A[k].1, A[k + 1].1),
                mix(A[k].2, A[k + 1].2),
            )
        }
    }
}

/// What to draw.
pub struct Figure<'a> {
    pub title: String,
    pub field: FieldKind,
    pub colours: Colours,
    /// `y = C1`: the horizontal cut, plotted above the map.
    pub cut_y: Option<f64>,
    /// `x = C2`: the vertical cut, plotted to the right of the map.
    pub cut_x: Option<f64>,
    /// Exact values along the horizontal cut, drawn as a line with it.
    pub exact_y: Option<&'a dyn Fn(f64) -> f64>,
    /// Fixed top of the scale.
    pub max: Option<f64>,
}

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

/// Draw a map with its cuts into `path` (PNG, written atomically).
pub fn draw_map(path: &Path, map: &Map, fig: &Figure) -> Result<(), String> {
    let (side, panel) = (760u32, 260u32);
    let size = (side + panel + 40, side + panel + 40);
    draw_png(path, size, &fig.title, 22, |root| {
        let (top, bottom) = root.split_vertically(panel);
        let (map_area, right) = bottom.split_horizontally(side);
        let (top_left, _) = top.split_horizontally(side);
        let vmax = fig
            .max
            .unwrap_or_else(|| map.values.iter().cloned().fold(0.0, f64::max))
            .max(1e-300);
        let [x0, x1, y0, y1] = map.window;

        let mut chart = plane_chart(&map_area, map.window)?;
        let (dx, dy) = map.pixel();
        chart
            .draw_series((0..map.ny).flat_map(|iy| {
                (0..map.nx).map(move |ix| {
                    let v = map.values[iy * map.nx + ix] / vmax;
                    let (px, py) = (x0 + ix as f64 * dx, y0 + iy as f64 * dy);
                    Rectangle::new(
                        [(px, py), (px + dx, py + dy)],
                        colour(fig.colours, v).filled(),
                    )
                })
            }))
            .map_err(err)?;
        if let Some(c) = fig.cut_y {
            chart
                .draw_series(LineSeries::new([(x0, c), (x1, c)], RED.stroke_width(1)))
                .map_err(err)?;
        }
        if let Some(c) = fig.cut_x {
            chart
                .draw_series(LineSeries::new([(c, y0), (c, y1)], RED.stroke_width(1)))
                .map_err(err)?;
        }

        let label = fig.field.label();
        if let Some(c) = fig.cut_y {
            let cut = map.cut_y(c);
            // A fixed colour scale may saturate; the cut keeps its own peak.
            let top_max = if fig.max.is_some() {
                cut.iter().map(|p| p.1).fold(0.0, f64::max).max(1e-300)
            } else {
                vmax
            };
            let mut top = ChartBuilder::on(&top_left)
                .margin(8)
                .x_label_area_size(30)
                .y_label_area_size(54)
                .caption(format!("{label}(x, y = {c})"), ("sans-serif", 16))
                .build_cartesian_2d(x0..x1, 0.0..top_max * 1.1)
                .map_err(err)?;
            top.configure_mesh()
                .label_style(("sans-serif", 13))
                .draw()
                .map_err(err)?;
            if let Some(exact) = fig.exact_y {
                top.draw_series(LineSeries::new(
                    (0..=1000).map(|k| {
                        let x = x0 + (x1 - x0) * k as f64 / 1000.0;
                        (x, exact(x))
                    }),
                    RED.stroke_width(1),
                ))
                .map_err(err)?;
            }
            top.draw_series(LineSeries::new(cut, BLACK.stroke_width(2)))
                .map_err(err)?;
        }
        if let Some(c) = fig.cut_x {
            let cut = map.cut_x(c);
            let (lo, hi) = cut.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| {
                (a.min(p.1), b.max(p.1))
            });
            let pad = 0.05 * (hi - lo).max(1e-3 * hi.abs().max(1e-300));
            let mut side_chart = ChartBuilder::on(&right)
                .margin(8)
                .x_label_area_size(36)
                .y_label_area_size(40)
                .caption(format!("{label}(x = {c}, y)"), ("sans-serif", 16))
                .build_cartesian_2d((lo - pad)..(hi + pad), y0..y1)
                .map_err(err)?;
            side_chart
                .configure_mesh()
                .x_labels(3)
                .label_style(("sans-serif", 13))
                .draw()
                .map_err(err)?;
            side_chart
                .draw_series(LineSeries::new(
                    cut.into_iter().map(|(y, v)| (v, y)),
                    BLACK.stroke_width(2),
                ))
                .map_err(err)?;
        }
        Ok(())
    })
}

/// Draw the particles inside `window` as dots into `path` (PNG, written atomically).
pub fn draw_particles(
    path: &Path,
    rows: &[Row<DVec2>],
    window: [f64; 4],
    title: &str,
) -> Result<(), String> {
    draw_png(path, (800, 840), title, 22, |root| {
        let [x0, x1, y0, y1] = window;
        let mut chart = plane_chart(root, window)?;
        let inside: Vec<DVec2> = rows
            .iter()
            .map(|r| r.x)
            .filter(|x| x.x >= x0 && x.x <= x1 && x.y >= y0 && x.y <= y1)
            .collect();
        let size = match inside.len() {
            n if n > 20_000 => 1,
            n if n > 2_000 => 2,
            _ => 3,
        };
        chart
            .draw_series(
                inside
                    .iter()
                    .map(|x| Circle::new((x.x, x.y), size, BLACK.filled())),
            )
            .map_err(err)?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lattice(n: usize, rho: f64) -> Vec<Row<DVec2>> {
        let dx = 1.0 / n as f64;
        let mut rows = Vec::new();
        for i in 0..n {
            for j in 0..n {
                rows.push(Row {
                    id: rows.len() as u64,
                    x: DVec2::new((i as f64 + 0.5) * dx, (j as f64 + 0.5) * dx),
                    v: DVec2::new(1.0, 0.0),
                    m: rho * dx * dx,
                    h: 1.2 * dx,
                    rho,
                    p: 2.0,
                    u: 3.0,
                });
            }
        }
        rows
    }

    #[test]
    fn a_uniform_periodic_lattice_maps_to_its_density() {
        let rows = lattice(40, 2.5);
        let map = interpolate(
            &rows,
            FieldKind::Density,
            [0.0, 1.0, 0.0, 1.0],
            64,
            64,
            [1.0, 1.0],
        );
        for v in &map.values {
            assert!((v / 2.5 - 1.0).abs() < 5e-3, "{v}");
        }
        let p = interpolate(
            &rows,
            FieldKind::Pressure,
            [0.0, 1.0, 0.0, 1.0],
            32,
            32,
            [1.0, 1.0],
        );
        assert!(p.values.iter().all(|v| (v - 2.0).abs() < 1e-12));
        assert_eq!(map.cut_y(0.5).len(), 64);
        assert_eq!(map.cut_x(0.5).len(), 64);
    }

    #[test]
    fn mass_is_kept_on_the_grid() {
        let rows = lattice(20, 1.0);
        // Open boundaries, a window wide enough to hold every kernel.
        let map = interpolate(
            &rows,
            FieldKind::Density,
            [-0.2, 1.2, -0.2, 1.2],
            140,
            140,
            [0.0, 0.0],
        );
        let (dx, dy) = map.pixel();
        let mass: f64 = map.values.iter().sum::<f64>() * dx * dy;
        assert!((mass - 1.0).abs() < 2e-3, "{mass}");
    }

    #[test]
    fn vacuum_is_black_and_dense_is_white() {
        assert_eq!(colour(Colours::Grey, 0.0), RGBColor(0, 0, 0));
        assert_eq!(colour(Colours::Grey, 1.0), RGBColor(255, 255, 255));
        assert_eq!(colour(Colours::Viridis, 1.0), RGBColor(253, 231, 37));
    }
}

/// A map the scenario asks for at every snapshot (`outputs.maps`), or the command line.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MapSpec {
    pub field: FieldKind,
    /// `y = C1` of the horizontal cut.
    pub cut_y: Option<f64>,
    /// `x = C2` of the vertical cut.
    pub cut_x: Option<f64>,
    /// Pixels along the longer side.
    pub pixels: usize,
    pub colours: Colours,
    /// Also draw the particles as dots.
    pub particles: bool,
    /// `[x0, x1, y0, y1]` of the map (default: the periodic box, else the particles' extent)
    pub window: Option<[f64; 4]>,
    /// Window of the particle plot (default: the map's).
    pub particle_window: Option<[f64; 4]>,
    /// Top of the colour scale and of the cuts (default: the map's maximum); higher values
    /// saturate, so every snapshot of a run can share one scale.
    pub max: Option<f64>,
}

impl Default for MapSpec {
    fn default() -> Self {
        MapSpec {
            field: FieldKind::Density,
            cut_y: None,
            cut_x: None,
            pixels: 400,
            colours: Colours::Grey,
            particles: false,
            window: None,
            particle_window: None,
            max: None,
        }
    }
}

/// The particles' extent, padded by 2%.
pub fn extent(rows: &[Row<DVec2>]) -> [f64; 4] {
    let mut w = [
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    for r in rows {
        w = [
            w[0].min(r.x.x),
            w[1].max(r.x.x),
            w[2].min(r.x.y),
            w[3].max(r.x.y),
        ];
    }
    let (px, py) = (
        0.02 * (w[1] - w[0]).max(1e-9),
        0.02 * (w[3] - w[2]).max(1e-9),
    );
    [w[0] - px, w[1] + px, w[2] - py, w[3] + py]
}

/// Draw what `spec` asks for into `stem_map.png` (and `stem_particles.png`); returns the files.
#[allow(clippy::too_many_arguments)]
pub fn render(
    rows: &[Row<DVec2>],
    spec: &MapSpec,
    default_window: Option<[f64; 4]>,
    periods: [f64; 2],
    title: &str,
    exact_y: Option<&dyn Fn(f64) -> f64>,
    map_path: &Path,
    particles_path: &Path,
) -> Result<Vec<std::path::PathBuf>, String> {
    let window = spec
        .window
        .or(default_window)
        .unwrap_or_else(|| extent(rows));
    let (w, h) = (window[1] - window[0], window[3] - window[2]);
    if !(w > 0.0 && h > 0.0) || spec.pixels == 0 {
        return Err(format!("empty map window {window:?}"));
    }
    let (nx, ny) = if w >= h {
        (
            spec.pixels,
            ((spec.pixels as f64 * h / w).round() as usize).max(1),
        )
    } else {
        (
            ((spec.pixels as f64 * w / h).round() as usize).max(1),
            spec.pixels,
        )
    };
    let map = interpolate(rows, spec.field, window, nx, ny, periods);
    let figure = Figure {
        title: title.to_string(),
        field: spec.field,
        colours: spec.colours,
        cut_y: spec.cut_y,
        cut_x: spec.cut_x,
        exact_y,
        max: spec.max,
    };
    draw_map(map_path, &map, &figure)?;
    let mut written = vec![map_path.to_path_buf()];
    if spec.particles {
        draw_particles(
            particles_path,
            rows,
            spec.particle_window.unwrap_or(window),
            title,
        )?;
        written.push(particles_path.to_path_buf());
    }
    Ok(written)
}

/// `nebula render`: draw a 2D CSV snapshot as a map by SPH interpolation, with cuts.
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

/// Render a CSV snapshot; the run's `scenario.ron` beside `snapshots/`, when present, gives the
/// periodic box and the exact solution for the cut. Returns the PNG written.
pub fn command(req: &Request) -> Result<std::path::PathBuf, String> {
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
            .map_err(|_| format!("--cut {cut}: `{value}` is not a number"))?;
        match axis {
            "y" => spec.cut_y = Some(value),
            "x" => spec.cut_x = Some(value),
            _ => return Err(format!("--cut {cut}: the axis is x or y")),
        }
    }
    if let Some(w) = &req.window {
        let v: Vec<f64> = w.split(',').filter_map(|s| s.trim().parse().ok()).collect();
        match v[..] {
            [x0, x1, y0, y1] if x0 < x1 && y0 < y1 => spec.window = Some([x0, x1, y0, y1]),
            _ => {
                return Err(format!(
                    "--window {w}: expected x0,x1,y0,y1 with x0 < x1, y0 < y1"
                ));
            }
        }
    }
    if spec.pixels == 0 || spec.pixels > 8192 {
        return Err(format!("--pixels {}: expected 1..=8192", spec.pixels));
    }
    let rows = super::snapshot::read_csv::<DVec2>(&req.snapshot)?;
    if rows.is_empty() {
        return Err(format!("{}: no particles", req.snapshot.display()));
    }
    let run_dir = req.snapshot.parent().and_then(|d| d.parent());
    let scenario = run_dir
        .map(|d| d.join("scenario.ron"))
        .filter(|p| p.exists())
        .and_then(|p| crate::scenario::load(&p, &[]).ok());
    let mut periods = [0.0; 2];
    let mut default_window = None;
    let mut time = None;
    if let Some(s) = &scenario {
        use crate::scenario::Boundary;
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
        let index = req
            .snapshot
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
    let check = scenario
        .as_ref()
        .and_then(|s| crate::verify::Check::of(s).ok().flatten());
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
        render(
            &rows,
            &spec,
            default_window,
            periods,
            &title,
            overlay,
            &out,
            &out,
        )?;
    }
    Ok(out)
}
