//! Pictures: the four-panel profile plot of a 1D run (rho, u, p, v against x), particles as
//! points and the exact solution as a line. Text is drawn with the DejaVu Sans font shipped
//! in `assets/fonts`, so no system font library is needed.

use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

static FONT: Once = Once::new();

pub fn register_font() {
    FONT.call_once(|| {
        plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            include_bytes!("../../assets/fonts/DejaVuSans.ttf"),
        )
        .unwrap_or_else(|_| panic!("the shipped font is a valid TrueType file"));
    });
}

/// The temporary name a picture is drawn to before it is renamed to `path` (it keeps the
/// `.png` ending the encoder goes by); the folder is created.
pub fn temporary(path: &Path) -> Result<std::path::PathBuf, String> {
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)
        .map_err(|e| format!("{}: cannot create the folder: {e}", dir.display()))?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    Ok(dir.join(format!(".tmp-{name}")))
}

/// The titled drawing area of a picture.
pub type Canvas<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

/// Draw a `size` PNG with `title` on white through `draw`, then move it to `path`: nothing
/// half-drawn is ever seen under the final name.
pub fn draw_png(
    path: &Path,
    size: (u32, u32),
    title: &str,
    title_size: u32,
    draw: impl FnOnce(&Canvas) -> Result<(), String>,
) -> Result<(), String> {
    register_font();
    let tmp = temporary(path)?;
    let drawn = (|| {
        let root = BitMapBackend::new(&tmp, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let root = root
            .titled(title, ("sans-serif", title_size))
            .map_err(|e| e.to_string())?;
        draw(&root)?;
        root.present().map_err(|e| e.to_string())?;
        std::fs::rename(&tmp, path).map_err(|e| e.to_string())
    })();
    drawn.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        format!("{}: cannot write the picture: {e}", path.display())
    })
}

/// A chart over the plane `[x0, x1] x [y0, y1]` with labelled axes and no grid.
pub fn plane_chart<'a, 'b>(
    area: &'a Canvas<'b>,
    [x0, x1, y0, y1]: [f64; 4],
) -> Result<
    ChartContext<
        'a,
        BitMapBackend<'b>,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    String,
> {
    let mut chart = ChartBuilder::on(area)
        .margin(8)
        .x_label_area_size(36)
        .y_label_area_size(54)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x")
        .y_desc("y")
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(|e| e.to_string())?;
    Ok(chart)
}

/// One panel: a name, the particles' values and the exact curve.
pub struct Panel {
    pub name: &'static str,
    pub points: Vec<(f64, f64)>,
    pub exact: Vec<(f64, f64)>,
}

/// The padded range of the finite values, or `None` when there are none or their span
/// overflows (the plotting library would never finish laying out such an axis).
fn range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    let pad = 0.05 * (hi - lo).max(1e-12 * hi.abs().max(1.0));
    let (lo, hi) = (lo - pad, hi + pad);
    ((hi - lo).is_finite() && lo < hi).then_some((lo, hi))
}

/// Draw the panels in a 2 x 2 grid into `path` (PNG), written atomically.
pub fn profiles(
    path: &Path,
    title: &str,
    x_range: (f64, f64),
    panels: &[Panel],
) -> Result<(), String> {
    draw_png(path, (1400, 1000), title, 26, |root| {
        let areas = root.split_evenly((2, 2));
        for (area, panel) in areas.iter().zip(panels) {
            let in_range = |&&(x, _): &&(f64, f64)| x >= x_range.0 && x <= x_range.1;
            let y_range = range(
                panel
                    .points
                    .iter()
                    .filter(in_range)
                    .chain(panel.exact.iter().filter(in_range))
                    .map(|p| p.1),
            )
            .ok_or_else(|| format!("the {} values have no finite range to plot", panel.name))?;
            let mut chart = ChartBuilder::on(area)
                .margin(12)
                .x_label_area_size(36)
                .y_label_area_size(70)
                .build_cartesian_2d(x_range.0..x_range.1, y_range.0..y_range.1)
                .map_err(|e| e.to_string())?;
            chart
                .configure_mesh()
                .x_desc("x")
                .y_desc(panel.name)
                .label_style(("sans-serif", 16))
                .draw()
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(
                    panel
                        .points
                        .iter()
                        .filter(in_range)
                        .map(|&(x, y)| Circle::new((x, y), 2, BLUE.mix(0.6).filled())),
                )
                .map_err(|e| e.to_string())?
                .label("SPH")
                .legend(|(x, y)| Circle::new((x, y), 3, BLUE.filled()));
            if !panel.exact.is_empty() {
                chart
                    .draw_series(LineSeries::new(
                        panel.exact.iter().copied(),
                        BLACK.stroke_width(2),
                    ))
                    .map_err(|e| e.to_string())?
                    .label("exact")
                    .legend(|(x, y)| PathElement::new(vec![(x - 10, y), (x + 10, y)], BLACK));
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 16))
                .draw()
                .map_err(|e| e.to_string())?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_skip_non_finite_values_and_refuse_overflowing_spans() {
        let (lo, hi) = range([1.0, f64::NAN, 3.0, f64::INFINITY].into_iter()).unwrap();
        assert!((lo - 0.9).abs() < 1e-12 && (hi - 3.1).abs() < 1e-12);
        assert_eq!(range([-1e308, 1e308].into_iter()), None);
        assert_eq!(range([f64::NAN].into_iter()), None);
        let (lo, hi) = range([2.0, 2.0].into_iter()).unwrap();
        assert!(lo < 2.0 && hi > 2.0);
    }
}
