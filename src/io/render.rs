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
use crate::io::map_spec::Colours;
use crate::io::map_spec::FieldKind;
use crate::io::map_spec::MapSpec;
use crate::kernel::{Kernel, KernelKind};
use crate::with_kernel;
use glam::DVec2;
use plotters::prelude::*;
use std::path::Path;

/// The value of `field` at a particle.
fn value_of(field: FieldKind, r: &Row<DVec2>) -> f64 {
    match field {
        FieldKind::Density => r.rho,
        FieldKind::Pressure => r.p,
        FieldKind::InternalEnergy => r.u,
        FieldKind::SpeedX => r.v.x,
        FieldKind::SpeedY => r.v.y,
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

/// Interpolate `field` of the particles onto `nx x ny` pixels over `window` with the kernel
/// `K`; `periods` are the periods of x and y (0 where not periodic).
pub fn interpolate<K: Kernel>(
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
        let reach = K::support(2) * h;
        let value = value_of(field, r);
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
                        let w = K::value::<DVec2>((DVec2::new(px, py) - c).length(), 1.0 / h);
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
    // The cut panels take room only when there are cuts; the map keeps its window's aspect.
    let (side, panel) = (760u32, 260u32);
    let [x0, x1, y0, y1] = map.window;
    let aspect = ((y1 - y0) / (x1 - x0)).clamp(0.25, 2.0);
    let (map_w, map_h) = if aspect <= 1.0 {
        (side, (side as f64 * aspect).round() as u32)
    } else {
        ((side as f64 / aspect).round() as u32, side)
    };
    let top_h = if fig.cut_y.is_some() { panel } else { 0 };
    let right_w = if fig.cut_x.is_some() { panel } else { 0 };
    let size = (map_w + right_w + 40, map_h + top_h + 40);
    draw_png(path, size, &fig.title, 22, |root| {
        let (top, bottom) = root.split_vertically(top_h);
        let (map_area, right) = bottom.split_horizontally(map_w);
        let (top_left, _) = top.split_horizontally(map_w);
        let vmax = fig
            .max
            .unwrap_or_else(|| map.values.iter().cloned().fold(0.0, f64::max))
            .max(1e-300);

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

/// Where a map goes and what it shows besides the field: its title, the exact solution on the
/// horizontal cut, and the files of the map and of the particles' picture.
#[derive(Clone, Copy)]
pub struct Picture<'a> {
    pub title: &'a str,
    pub exact_y: Option<&'a dyn Fn(f64) -> f64>,
    pub map_path: &'a Path,
    pub particles_path: &'a Path,
}

/// Draw what `spec` asks for into `picture`'s files, interpolating with `kernel` over
/// `spec.window` (else `default_window`, else the particles' extent) with periods `periods`;
/// returns the files.
pub fn render(
    rows: &[Row<DVec2>],
    kernel: KernelKind,
    spec: &MapSpec,
    default_window: Option<[f64; 4]>,
    periods: [f64; 2],
    picture: &Picture,
) -> Result<Vec<std::path::PathBuf>, String> {
    let Picture {
        title,
        exact_y,
        map_path,
        particles_path,
    } = *picture;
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
    let map =
        with_kernel!(kernel, K => interpolate::<K>(rows, spec.field, window, nx, ny, periods));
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::CubicSpline;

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
        let map = interpolate::<CubicSpline>(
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
        let p = interpolate::<CubicSpline>(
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
        let map = interpolate::<CubicSpline>(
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
