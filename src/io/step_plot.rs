//! `timesteps.png`: the wall time of each step against its density solves, on log axes,
//! with the least-squares line `wall = a + b n` ([`fit`]). A step that costs in proportion to
//! its active particles lies on the line's slope; `a` is what every step pays whatever it
//! solves.

use crate::io::plot::draw_png;
use plotters::prelude::*;
use std::path::Path;

/// The least-squares `(a, b)` of `wall = a + b n` over the steps `(n, wall)`; `None` for
/// fewer than two distinct `n`.
pub fn fit(points: &[(f64, f64)]) -> Option<(f64, f64)> {
    let k = points.len() as f64;
    let (sn, sw) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), &(n, w)| (a + n, b + w));
    let (mn, mw) = (sn / k, sw / k);
    let (snn, snw) = points.iter().fold((0.0, 0.0), |(a, b), &(n, w)| {
        (a + (n - mn) * (n - mn), b + (n - mn) * (w - mw))
    });
    (snn > 0.0).then(|| {
        let b = snw / snn;
        (mw - b * mn, b)
    })
}

/// Draw the steps `(updates, wall seconds)` into `path`, titled with `name`.
pub fn draw(path: &Path, name: &str, points: &[(f64, f64)]) -> Result<(), String> {
    let shown: Vec<(f64, f64)> = points
        .iter()
        .copied()
        .filter(|&(n, w)| n >= 1.0 && w > 0.0)
        .collect();
    let Some((a, b)) = fit(&shown) else {
        return Ok(());
    };
    let bound = |f: fn(f64, f64) -> f64, start: f64, pick: fn(&(f64, f64)) -> f64| {
        shown.iter().map(pick).fold(start, f)
    };
    let (n0, n1) = (
        bound(f64::min, f64::INFINITY, |p| p.0),
        bound(f64::max, 0.0, |p| p.0),
    );
    let (w0, w1) = (
        bound(f64::min, f64::INFINITY, |p| p.1),
        bound(f64::max, 0.0, |p| p.1),
    );
    let title = format!("{name}: wall per step = {:.3e} s + {:.3e} s x solves", a, b);
    draw_png(path, (1000, 700), &title, 22, |root| {
        let mut chart = ChartBuilder::on(root)
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(80)
            .build_cartesian_2d(
                (n0 * 0.8..n1 * 1.25).log_scale(),
                (w0 * 0.8..w1 * 1.25).log_scale(),
            )
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("density solves in the step")
            .y_desc("wall seconds of the step")
            .x_label_formatter(&|n| format!("{n:.0}"))
            .y_label_formatter(&|w| format!("{w:.1e}"))
            .label_style(("sans-serif", 15))
            .draw()
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(
                shown
                    .iter()
                    .map(|&p| Circle::new(p, 2, BLUE.mix(0.3).filled())),
            )
            .map_err(|e| e.to_string())?;
        let line = (0..=64).map(|k| {
            let n = n0 * (n1 / n0).powf(k as f64 / 64.0);
            (n, a + b * n)
        });
        chart
            .draw_series(LineSeries::new(
                line.filter(|p| p.1 > 0.0),
                RED.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fit_recovers_a_line_and_refuses_one_abscissa() {
        let points: Vec<(f64, f64)> = (1..20)
            .map(|n| (n as f64, 2e-4 + 3e-6 * n as f64))
            .collect();
        let (a, b) = fit(&points).unwrap();
        approx::assert_relative_eq!(a, 2e-4, max_relative = 1e-9);
        approx::assert_relative_eq!(b, 3e-6, max_relative = 1e-9);
        assert_eq!(fit(&[(5.0, 1.0), (5.0, 2.0)]), None);
    }
}
