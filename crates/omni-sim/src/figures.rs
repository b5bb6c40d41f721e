//! Figures of a run, as SVG (no fonts or system libraries needed): path, wheel speeds,
//! slip residual with detected events, forces against their limits.

use plotters::prelude::*;

use crate::log::Log;

/// One curve: label, x values, y values, colour index.
pub struct Series<'a> {
    /// Legend text.
    pub label: String,
    /// Abscissae.
    pub x: &'a [f64],
    /// Ordinates.
    pub y: &'a [f64],
}

const COLOURS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) =
        values.filter(|v| v.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-6);
    (lo - pad, hi + pad)
}

/// Writes a line chart to `path` (SVG).
///
/// # Errors
///
/// A message naming `path` when the SVG cannot be drawn or written.
pub fn line_chart(
    path: &std::path::Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    equal_axes: bool,
) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let (w, h) = if equal_axes { (700, 700) } else { (900, 450) };
    let root = SVGBackend::new(path, (w, h)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let (mut x0, mut x1) = range(series.iter().flat_map(|s| s.x.iter().copied()));
    let (mut y0, mut y1) = range(series.iter().flat_map(|s| s.y.iter().copied()));
    if equal_axes {
        let span = (x1 - x0).max(y1 - y0) / 2.0;
        let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        (x0, x1, y0, y1) = (cx - span, cx + span, cy - span, cy + span);
    }
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(&e))?;
    chart.configure_mesh().x_desc(x_label).y_desc(y_label).draw().map_err(|e| err(&e))?;
    for (k, s) in series.iter().enumerate() {
        let colour = COLOURS[k % COLOURS.len()];
        // At most about 2000 points a curve: the figure looks the same, the file stays small.
        let stride = (s.x.len() / 2000).max(1);
        let points =
            s.x.iter()
                .zip(s.y.iter())
                .step_by(stride)
                .filter(|(a, b)| a.is_finite() && b.is_finite())
                .map(|(a, b)| (*a, *b));
        chart
            .draw_series(LineSeries::new(points, colour.stroke_width(2)))
            .map_err(|e| err(&e))?
            .label(s.label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
    }
    chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw().map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))
}

/// The four standard figures of a run.
///
/// # Errors
///
/// A message naming the file when a chart cannot be drawn or written in `out`.
pub fn run_figures(log: &Log, out: &std::path::Path) -> Result<(), String> {
    let col = |n: &str| log.column(n).unwrap_or(&[]);
    let t = col("t");
    let wheels = (0..8).take_while(|k| log.column(&format!("rim_{k}")).is_some()).count();
    line_chart(
        &out.join("path.svg"),
        "path",
        "x (m)",
        "y (m)",
        &[
            Series { label: "robot".into(), x: col("x"), y: col("y") },
            Series { label: "commanded twist integrated open loop".into(), x: col("ideal_x"), y: col("ideal_y") },
        ],
        true,
    )?;
    let rims: Vec<String> = (0..wheels).map(|k| format!("rim_{k}")).collect();
    let wheel_series: Vec<Series> =
        rims.iter().enumerate().map(|(k, n)| Series { label: format!("wheel {}", k + 1), x: t, y: col(n) }).collect();
    line_chart(&out.join("wheels.svg"), "rim speeds", "t (s)", "m/s", &wheel_series, false)?;
    line_chart(
        &out.join("slip.svg"),
        "slip residual level, detected slip, ground truth",
        "t (s)",
        "level / flag",
        &[
            Series { label: "slip level |P m| / rms(m)".into(), x: t, y: col("slip_level") },
            Series { label: "slip flag (controller)".into(), x: t, y: col("slip_flag") },
            Series { label: "slip (ground truth)".into(), x: t, y: col("slip_truth") },
        ],
        false,
    )?;
    let mut names = Vec::new();
    for k in 0..wheels {
        names.push((format!("force_cmd_{k}"), format!("wheel {} force", k + 1)));
    }
    let mut series: Vec<Series> = names.iter().map(|(n, l)| Series { label: l.clone(), x: t, y: col(n) }).collect();
    series.push(Series { label: "traction limit, wheel 0".into(), x: t, y: col("traction_limit_0") });
    line_chart(&out.join("forces.svg"), "commanded wheel forces and the traction limit", "t (s)", "N", &series, false)
}
