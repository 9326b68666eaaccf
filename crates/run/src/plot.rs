//! Plots (SVG and PNG, chosen by file extension) with an embedded font, so no system font library
//! is needed.

use crate::records::HistogramRow;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

fn register_font() {
    REGISTER.call_once(|| {
        // The embedded font is a valid TTF; a failure would only lose text, never data.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// A boxed error from the plotting backend, as text.
pub type PlotError = String;

fn err(e: impl std::fmt::Display) -> PlotError {
    e.to_string()
}

/// An axis range plotters can divide into ticks: `lo..hi` widened by `pad.0` of its span below
/// and `pad.1` above. A range that is empty or narrower than 10⁻⁹ of its magnitude becomes its
/// centre ± 5 % of that magnitude (± 1 about 0), one that is not finite 0..1: plotters steps
/// through a range that narrow below the numbers' resolution and never finishes (a deterministic
/// run's φ histogram, 10⁻¹⁴ wide about 0.4, hung the run after its summary was written).
pub fn axis_range(lo: f64, hi: f64, pad: (f64, f64)) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    let scale = lo.abs().max(hi.abs());
    if hi - lo <= 1e-9 * scale || hi <= lo {
        let mid = 0.5 * (lo + hi);
        let half = if scale > 0.0 { 0.05 * scale } else { 1.0 };
        return (mid - half, mid + half);
    }
    let span = hi - lo;
    (lo - pad.0 * span, hi + pad.1 * span)
}

/// Something that can draw itself on any plotters backend.
pub trait Figure {
    /// Draw onto `root` (already filled white).
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError>;
}

/// Draw `fig` with a backend chosen by the extension of `path` (`.png`, else SVG).
pub fn draw_to(path: &Path, size: (u32, u32), fig: &impl Figure) -> Result<(), PlotError> {
    register_font();
    match path.extension().and_then(|e| e.to_str()) {
        Some("png") => {
            let root = BitMapBackend::new(path, size).into_drawing_area();
            root.fill(&WHITE).map_err(err)?;
            fig.draw(&root)?;
            root.present().map_err(err)
        }
        _ => {
            let root = SVGBackend::new(path, size).into_drawing_area();
            root.fill(&WHITE).map_err(err)?;
            fig.draw(&root)?;
            root.present().map_err(err)
        }
    }
}

/// Draw the series legend in the plain style the validation figures share (upper right, white
/// translucent box, black border).
pub fn draw_legend<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
) -> Result<(), PlotError> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)
}

/// Draw the series legend at `position` in the style of the validation figures' multi-panel
/// plots (white translucent box, black border, 11-point labels).
pub fn draw_legend_at<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> Result<(), PlotError> {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 11))
        .draw()
        .map_err(err)
}

/// Draw `(x, y, σ)` points with ±σ vertical error bars in `color`, labelled `label` in the
/// legend (a dot), as the validation figures show measurements.
pub fn draw_error_bars<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<
        'a,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    points: impl IntoIterator<Item = (f64, f64, f64)>,
    color: RGBColor,
    label: impl Into<String>,
) -> Result<(), PlotError> {
    chart
        .draw_series(
            points
                .into_iter()
                .map(|(x, y, s)| ErrorBar::new_vertical(x, y - s, y, y + s, color.filled(), 6)),
        )
        .map_err(err)?
        .label(label)
        .legend(move |(x, y)| Circle::new((x + 10, y), 3, color.filled()));
    Ok(())
}

/// One group's histogram.
#[derive(Debug, Clone)]
pub struct HistogramSeries {
    /// Legend label.
    pub label: String,
    /// Rows.
    pub rows: Vec<HistogramRow>,
}

/// The colours of the figures' series, in order (matplotlib's first four).
pub const PALETTE: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

struct HistogramFigure<'a> {
    title: &'a str,
    series: &'a [HistogramSeries],
}

impl Figure for HistogramFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        histogram_chart(root, self.title, self.series)
    }
}

fn histogram_chart<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    series: &[HistogramSeries],
) -> Result<(), PlotError> {
    let all = series.iter().flat_map(|s| s.rows.iter());
    let (mut x0, mut x1, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
    for r in all {
        x0 = x0.min(r.phi);
        x1 = x1.max(r.phi);
        // Only finite densities set the axis: a run without noise has bins narrower than the
        // resolution of φ and an infinite density in them.
        for y in [r.density, r.gaussian_eq31, r.exact] {
            if y.is_finite() {
                y1 = y1.max(y);
            }
        }
    }
    (x0, x1) = axis_range(x0, x1, (0.0, 0.0));
    if y1 <= 0.0 {
        y1 = 1.0;
    }
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, 0.0..1.08 * y1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("solute mass fraction φ")
        .y_desc("probability density")
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    for (k, s) in series.iter().enumerate() {
        let c = PALETTE[k % PALETTE.len()];
        chart
            .draw_series(
                s.rows
                    .iter()
                    .map(|r| Circle::new((r.phi, r.density), 3, c.filled())),
            )
            .map_err(err)?
            .label(format!("{} measured", s.label))
            .legend(move |(x, y)| Circle::new((x + 10, y), 3, c.filled()));
        chart
            .draw_series(LineSeries::new(
                s.rows.iter().map(|r| (r.phi, r.exact)),
                c.stroke_width(2),
            ))
            .map_err(err)?
            .label(format!("{} exact law", s.label))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        chart
            .draw_series(DashedLineSeries::new(
                s.rows.iter().map(|r| (r.phi, r.gaussian_eq31)),
                6,
                4,
                BLACK.mix(0.7).stroke_width(1),
            ))
            .map_err(err)?
            .label(format!("{} Gaussian, Eq. (31)", s.label))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.7)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()
        .map_err(err)?;
    Ok(())
}

/// Histogram of φ per group against Eq. (31)'s Gaussian and the exact stationary law.
pub fn histogram_plot(
    path: &Path,
    title: &str,
    series: &[HistogramSeries],
) -> Result<(), PlotError> {
    draw_to(path, (900, 600), &HistogramFigure { title, series })
}

struct ThermoFigure<'a> {
    rows: &'a [crate::records::ThermoRow],
}

impl Figure for ThermoFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let panels = root.split_evenly((3, 1));
        let t_end = self.rows.last().map_or(1.0, |r| r.time).max(1e-12);
        type Pick = fn(&crate::records::ThermoRow) -> f64;
        let series: [(&str, Pick); 3] = [
            ("kinetic temperature", |r| r.temperature),
            ("mean pressure", |r| r.pressure),
            ("relative density std", |r| r.density_std / r.density_mean),
        ];
        for (panel, (name, pick)) in panels.iter().zip(series) {
            let ys: Vec<f64> = self.rows.iter().map(pick).collect();
            let lo = ys.iter().cloned().fold(f64::INFINITY, f64::min);
            let hi = ys.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let (lo, hi) = axis_range(lo, hi, (0.05, 0.05));
            let mut chart = ChartBuilder::on(panel)
                .margin(8)
                .x_label_area_size(30)
                .y_label_area_size(60)
                .build_cartesian_2d(0.0..t_end, lo..hi)
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc("time")
                .y_desc(name)
                .label_style(("sans-serif", 12))
                .draw()
                .map_err(err)?;
            chart
                .draw_series(LineSeries::new(
                    self.rows.iter().map(|r| (r.time, pick(r))),
                    PALETTE[0].stroke_width(1),
                ))
                .map_err(err)?;
        }
        Ok(())
    }
}

/// Kinetic temperature, pressure and density spread against time.
pub fn thermo_plot(path: &Path, rows: &[crate::records::ThermoRow]) -> Result<(), PlotError> {
    draw_to(path, (900, 800), &ThermoFigure { rows })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axis_ranges_are_never_too_narrow_to_tick() {
        // A normal range is padded; an empty, sub-resolution, zero or non-finite one is widened.
        assert_eq!(axis_range(1.0, 3.0, (0.5, 0.25)), (0.0, 3.5));
        let (lo, hi) = axis_range(0.4, 0.4 + 1e-14, (0.0, 0.0));
        assert!(lo < 0.39 && hi > 0.41, "{lo} {hi}");
        assert_eq!(axis_range(0.0, 0.0, (0.05, 0.05)), (-1.0, 1.0));
        assert_eq!(axis_range(f64::NAN, 1.0, (0.0, 0.0)), (0.0, 1.0));
        let (lo, hi) = axis_range(2.0, 1.0, (0.0, 0.0));
        assert!(
            (lo - 1.4).abs() < 1e-12 && (hi - 1.6).abs() < 1e-12,
            "{lo} {hi}"
        );
    }

    #[test]
    fn a_histogram_of_a_deterministic_run_is_drawn() {
        // Noise off (molecule mass 10⁻³⁰): φ does not fluctuate, the histogram's range about 0.4
        // is ~10⁻¹⁶ wide, its bin centres fall on 0.4 and the next two floats, and the density
        // of the one full bin is infinite. plotters used to loop forever dividing the axes
        // into ticks.
        let ulp = f64::from_bits(0.4f64.to_bits() + 1) - 0.4;
        let rows = (0..60)
            .map(|k| HistogramRow {
                phi: 0.4 + ulp * (k * 3 / 60) as f64,
                count: u64::from(k == 0),
                density: if k == 0 { f64::INFINITY } else { 0.0 },
                gaussian_eq31: 8.7e8,
                exact: 0.0,
            })
            .collect();
        let series = [HistogramSeries {
            label: "m = 100".into(),
            rows,
        }];
        let dir = tempfile::tempdir().unwrap();
        for ext in ["svg", "png"] {
            let path = dir.path().join(format!("h.{ext}"));
            histogram_plot(&path, "deterministic", &series).unwrap();
            assert!(path.metadata().unwrap().len() > 0);
        }
    }
}
