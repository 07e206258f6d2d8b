//! Plots for people (plotters, PNG): joint angles over time, tcp paths in two projections,
//! bar charts, top-view maps and histograms. Text uses DejaVu Sans from the system
//! (`fonts-dejavu-core`, installed by scripts/setup); without it the plots are drawn unlabelled.

use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

/// Errors drawing a plot.
#[derive(Debug, thiserror::Error)]
#[error("cannot draw {path}: {message}")]
pub struct PlotError {
    /// Target file.
    pub path: String,
    /// Backend message.
    pub message: String,
}

pub(super) fn err(path: &Path, e: impl std::fmt::Display) -> PlotError {
    PlotError { path: path.display().to_string(), message: e.to_string() }
}

static FONT: OnceLock<bool> = OnceLock::new();

/// Registers a sans-serif font once; false when none was found.
pub fn fonts_available() -> bool {
    *FONT.get_or_init(|| {
        const CANDIDATES: [&str; 3] = [
            "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
            "/usr/share/fonts/dejavu/DejaVuSans.ttf",
            "/usr/share/fonts/TTF/DejaVuSans.ttf",
        ];
        for p in CANDIDATES {
            if let Ok(bytes) = std::fs::read(p) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        false
    })
}

/// Colours for series.
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

pub(super) fn bounds(series: &[(String, Vec<(f64, f64)>)]) -> ((f64, f64), (f64, f64)) {
    let mut x = (f64::INFINITY, f64::NEG_INFINITY);
    let mut y = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, s) in series {
        for &(a, b) in s {
            if a.is_finite() && b.is_finite() {
                x = (x.0.min(a), x.1.max(a));
                y = (y.0.min(b), y.1.max(b));
            }
        }
    }
    if !x.0.is_finite() {
        x = (0.0, 1.0);
        y = (0.0, 1.0);
    }
    let pad = |r: (f64, f64)| {
        let d = (r.1 - r.0).max(1e-6) * 0.05;
        (r.0 - d, r.1 + d)
    };
    (pad(x), pad(y))
}

/// The strokes of a series: its runs of finite points, in order. A non-finite point (NaN) is a
/// break between strokes and is never drawn: plotters' `LineSeries` would draw it at the chart's
/// lower-left corner and join it to its neighbours.
pub fn strokes(points: &[(f64, f64)]) -> Vec<&[(f64, f64)]> {
    points.split(|&(x, y)| !(x.is_finite() && y.is_finite())).filter(|s| !s.is_empty()).collect()
}

/// Line plot of several series; a non-finite point breaks a series into separate strokes.
pub fn line_plot(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[(String, Vec<(f64, f64)>)],
) -> Result<(), PlotError> {
    let text = fonts_available();
    let root = BitMapBackend::new(path, (900, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let ((x0, x1), (y0, y1)) = bounds(series);
    let mut b = ChartBuilder::on(&root);
    b.margin(12).x_label_area_size(if text { 40 } else { 5 }).y_label_area_size(if text { 60 } else { 5 });
    if text {
        b.caption(title, ("sans-serif", 22));
    }
    let mut chart = b.build_cartesian_2d(x0..x1, y0..y1).map_err(|e| err(path, e))?;
    if text {
        chart.configure_mesh().x_desc(x_label).y_desc(y_label).draw().map_err(|e| err(path, e))?;
    }
    for (k, (name, s)) in series.iter().enumerate() {
        let c = PALETTE[k % PALETTE.len()];
        for (i, stroke) in strokes(s).into_iter().enumerate() {
            let drawn = chart
                .draw_series(LineSeries::new(stroke.iter().copied(), c.stroke_width(2)))
                .map_err(|e| err(path, e))?;
            if text && i == 0 {
                drawn
                    .label(name.clone())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
            }
        }
    }
    if text && series.len() > 1 {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(path, e))?;
    }
    root.present().map_err(|e| err(path, e))
}

/// Paths in two projections side by side (top view x–y and side view x–z), e.g. tcp paths.
pub fn paths_two_views(path: &Path, title: &str, paths: &[(String, Vec<[f64; 3]>)]) -> Result<(), PlotError> {
    let text = fonts_available();
    let root = BitMapBackend::new(path, (1200, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let (top, body) = if text { root.split_vertically(36) } else { root.split_vertically(0) };
    if text {
        top.titled(title, ("sans-serif", 22)).map_err(|e| err(path, e))?;
    }
    let panels = body.split_evenly((1, 2));
    for (pi, panel) in panels.iter().enumerate() {
        let (a, b, la, lb) = if pi == 0 { (0, 1, "x (m)", "y (m)") } else { (0, 2, "x (m)", "z (m)") };
        let series: Vec<(String, Vec<(f64, f64)>)> =
            paths.iter().map(|(n, p)| (n.clone(), p.iter().map(|q| (q[a], q[b])).collect())).collect();
        let ((x0, x1), (y0, y1)) = bounds(&series);
        // equal scale on both axes
        let span = (x1 - x0).max(y1 - y0);
        let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        let mut bld = ChartBuilder::on(panel);
        bld.margin(12).x_label_area_size(if text { 36 } else { 5 }).y_label_area_size(if text { 56 } else { 5 });
        if text {
            bld.caption(if pi == 0 { "top view" } else { "side view" }, ("sans-serif", 16));
        }
        let mut chart = bld
            .build_cartesian_2d((cx - span / 2.0)..(cx + span / 2.0), (cy - span / 2.0)..(cy + span / 2.0))
            .map_err(|e| err(path, e))?;
        if text {
            chart.configure_mesh().x_desc(la).y_desc(lb).draw().map_err(|e| err(path, e))?;
        }
        for (k, (_, s)) in series.iter().enumerate() {
            let c = PALETTE[k % PALETTE.len()];
            for stroke in strokes(s) {
                chart
                    .draw_series(LineSeries::new(stroke.iter().copied(), c.stroke_width(2)))
                    .map_err(|e| err(path, e))?;
            }
            if let Some(&p0) = strokes(s).first().and_then(|s| s.first()) {
                chart.draw_series(std::iter::once(Circle::new(p0, 4, c.filled()))).map_err(|e| err(path, e))?;
            }
        }
    }
    root.present().map_err(|e| err(path, e))
}

/// Bar chart of labelled values in [0, 1] (e.g. success rate by object kind).
pub fn bar_chart(path: &Path, title: &str, y_label: &str, bars: &[(String, f64)]) -> Result<(), PlotError> {
    use plotters::style::text_anchor::{HPos, Pos, VPos};
    let text = fonts_available();
    let root = BitMapBackend::new(path, (700, 460)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let n = bars.len().max(1) as f64;
    let mut b = ChartBuilder::on(&root);
    b.margin(12).x_label_area_size(if text { 40 } else { 5 }).y_label_area_size(if text { 56 } else { 5 });
    if text {
        b.caption(title, ("sans-serif", 22));
    }
    // bar i is centred on x = i
    let mut chart = b.build_cartesian_2d(-0.5..(n - 0.5), 0.0..1.05).map_err(|e| err(path, e))?;
    if text {
        chart.configure_mesh().disable_x_mesh().x_labels(0).y_desc(y_label).draw().map_err(|e| err(path, e))?;
        let style = ("sans-serif", 14).into_font().color(&BLACK).pos(Pos::new(HPos::Center, VPos::Top));
        for (i, (label, _)) in bars.iter().enumerate() {
            let (x, y) = chart.backend_coord(&(i as f64, 0.0));
            root.draw(&Text::new(label.clone(), (x, y + 6), style.clone())).map_err(|e| err(path, e))?;
        }
    }
    chart
        .draw_series(bars.iter().enumerate().map(|(i, (_, v))| {
            let x = i as f64;
            Rectangle::new([(x - 0.4, 0.0), (x + 0.4, *v)], PALETTE[i % PALETTE.len()].filled())
        }))
        .map_err(|e| err(path, e))?;
    root.present().map_err(|e| err(path, e))
}

/// A chart of [`top_view_chart`].
type TopView<'a, 'b> = ChartContext<
    'a,
    BitMapBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// A top-view chart (metres, equal scales) on `area` over the extent `(x, y)` (the table's
/// neighbourhood when empty) grown `grow` times, titled `title`, with axes and, when `grid`,
/// the light grid lines.
fn top_view_chart<'a, 'b>(
    area: &'a DrawingArea<BitMapBackend<'b>, plotters::coord::Shift>,
    path: &Path,
    title: &str,
    (mut x, mut y): ((f64, f64), (f64, f64)),
    grow: f64,
    grid: bool,
) -> Result<TopView<'a, 'b>, PlotError> {
    let text = fonts_available();
    if !x.0.is_finite() {
        x = (-1.0, 0.0);
        y = (-0.5, 0.5);
    }
    let span = (x.1 - x.0).max(y.1 - y.0) * grow;
    let (cx, cy) = ((x.0 + x.1) / 2.0, (y.0 + y.1) / 2.0);
    let mut b = ChartBuilder::on(area);
    b.margin(12).x_label_area_size(if text { 36 } else { 5 }).y_label_area_size(if text { 56 } else { 5 });
    if text {
        b.caption(title, ("sans-serif", 20));
    }
    let mut chart = b
        .build_cartesian_2d((cx - span / 2.0)..(cx + span / 2.0), (cy - span / 2.0)..(cy + span / 2.0))
        .map_err(|e| err(path, e))?;
    if text {
        let mut mesh = chart.configure_mesh();
        if !grid {
            mesh.disable_mesh();
        }
        mesh.x_desc("x (m)").y_desc("y (m)").draw().map_err(|e| err(path, e))?;
    }
    Ok(chart)
}

/// Top-view map: points coloured green (success) or red (failure), with rectangles drawn as
/// outlines (the table, the bin) and rectangles `shaded` filled in a pale colour (a region).
pub fn top_view_map(
    path: &Path,
    title: &str,
    outlines: &[[f64; 4]],
    shaded: &[[f64; 4]],
    points: &[(f64, f64, bool)],
) -> Result<(), PlotError> {
    let root = BitMapBackend::new(path, (700, 760)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let mut x = (f64::INFINITY, f64::NEG_INFINITY);
    let mut y = (f64::INFINITY, f64::NEG_INFINITY);
    for o in outlines {
        x = (x.0.min(o[0]), x.1.max(o[2]));
        y = (y.0.min(o[1]), y.1.max(o[3]));
    }
    for p in points {
        x = (x.0.min(p.0), x.1.max(p.0));
        y = (y.0.min(p.1), y.1.max(p.1));
    }
    let mut chart = top_view_chart(&root, path, title, (x, y), 1.1, true)?;
    chart
        .draw_series(
            shaded.iter().map(|r| Rectangle::new([(r[0], r[1]), (r[2], r[3])], RGBColor(222, 236, 250).filled())),
        )
        .map_err(|e| err(path, e))?;
    for o in outlines {
        chart
            .draw_series(std::iter::once(Rectangle::new([(o[0], o[1]), (o[2], o[3])], BLACK.stroke_width(1))))
            .map_err(|e| err(path, e))?;
    }
    chart
        .draw_series(points.iter().map(|&(px, py, ok)| {
            Circle::new((px, py), 4, if ok { RGBColor(30, 160, 60).filled() } else { RGBColor(220, 30, 30).filled() })
        }))
        .map_err(|e| err(path, e))?;
    root.present().map_err(|e| err(path, e))
}

/// A cell of [`cell_map`]: its rectangle `[x0, y0, x1, y1]` and its value in 0..=1 (`None`:
/// no value, drawn grey).
pub type MapCell = ([f64; 4], Option<f64>);

/// Top-view map of cells shaded from red (0) through yellow to green (1), grey where a cell has
/// no value, with rectangles drawn as outlines (the table, a region) and a colour key.
pub fn cell_map(path: &Path, title: &str, outlines: &[[f64; 4]], cells: &[MapCell]) -> Result<(), PlotError> {
    let text = fonts_available();
    let root = BitMapBackend::new(path, (700, 820)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let (main, key) = root.split_vertically(760);
    let mut x = (f64::INFINITY, f64::NEG_INFINITY);
    let mut y = (f64::INFINITY, f64::NEG_INFINITY);
    for r in outlines.iter().chain(cells.iter().map(|c| &c.0)) {
        x = (x.0.min(r[0]), x.1.max(r[2]));
        y = (y.0.min(r[1]), y.1.max(r[3]));
    }
    let mut chart = top_view_chart(&main, path, title, (x, y), 1.05, false)?;
    let shade = |v: Option<f64>| match v {
        None => RGBColor(215, 215, 215),
        Some(v) => {
            let v = v.clamp(0.0, 1.0);
            // red -> yellow -> green
            let (r, g) = if v < 0.5 { (220.0, 40.0 + 360.0 * v) } else { (220.0 - 380.0 * (v - 0.5), 220.0) };
            RGBColor(r as u8, g as u8, 50)
        }
    };
    chart
        .draw_series(cells.iter().map(|(r, v)| Rectangle::new([(r[0], r[1]), (r[2], r[3])], shade(*v).filled())))
        .map_err(|e| err(path, e))?;
    for o in outlines {
        chart
            .draw_series(std::iter::once(Rectangle::new([(o[0], o[1]), (o[2], o[3])], BLACK.stroke_width(2))))
            .map_err(|e| err(path, e))?;
    }
    // the key: 0 .. 1 in ten steps, then "no value"
    for k in 0..=10 {
        let v = k as f64 / 10.0;
        let x0 = 70 + 50 * k;
        key.draw(&Rectangle::new([(x0, 8), (x0 + 46, 30)], shade(Some(v)).filled())).map_err(|e| err(path, e))?;
        if text {
            key.draw(&Text::new(format!("{v:.1}"), (x0 + 12, 36), ("sans-serif", 14))).map_err(|e| err(path, e))?;
        }
    }
    key.draw(&Rectangle::new([(630, 8), (676, 30)], shade(None).filled())).map_err(|e| err(path, e))?;
    if text {
        key.draw(&Text::new("none", (636, 36), ("sans-serif", 14))).map_err(|e| err(path, e))?;
    }
    root.present().map_err(|e| err(path, e))
}

/// Histogram of values with `bins` equal bins.
pub fn histogram(path: &Path, title: &str, x_label: &str, values: &[f64], bins: usize) -> Result<(), PlotError> {
    let text = fonts_available();
    let root = BitMapBackend::new(path, (700, 460)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    let (lo, hi) = v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(*x), b.max(*x)));
    let (lo, hi) = if lo.is_finite() { (lo.min(0.0), hi.max(lo + 1e-9)) } else { (0.0, 1.0) };
    let bins = bins.max(1);
    let w = (hi - lo) / bins as f64;
    let mut counts = vec![0usize; bins];
    for x in &v {
        let k = (((x - lo) / w) as usize).min(bins - 1);
        counts[k] += 1;
    }
    let cmax = counts.iter().copied().max().unwrap_or(1).max(1);
    let mut b = ChartBuilder::on(&root);
    b.margin(12).x_label_area_size(if text { 40 } else { 5 }).y_label_area_size(if text { 50 } else { 5 });
    if text {
        b.caption(title, ("sans-serif", 20));
    }
    let mut chart = b.build_cartesian_2d(lo..hi, 0.0..(cmax as f64 * 1.1)).map_err(|e| err(path, e))?;
    if text {
        chart.configure_mesh().x_desc(x_label).y_desc("count").draw().map_err(|e| err(path, e))?;
    }
    chart
        .draw_series(counts.iter().enumerate().map(|(i, c)| {
            let x0 = lo + w * i as f64;
            Rectangle::new([(x0, 0.0), (x0 + w * 0.95, *c as f64)], PALETTE[0].filled())
        }))
        .map_err(|e| err(path, e))?;
    root.present().map_err(|e| err(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Pixels of `img` in the box [u0, u1) x [v0, v1) whose colour is one of `colours`.
    fn count_colour(img: &image::RgbImage, (u0, u1, v0, v1): (u32, u32, u32, u32), colours: &[RGBColor]) -> usize {
        let mut n = 0;
        for v in v0..v1 {
            for u in u0..u1 {
                let p = img.get_pixel(u, v).0;
                n += usize::from(colours.iter().any(|c| [c.0, c.1, c.2] == p));
            }
        }
        n
    }

    #[test]
    fn strokes_split_at_breaks_and_drop_empty_ones() {
        let nan = f64::NAN;
        let s = [(nan, nan), (0.0, 1.0), (1.0, 2.0), (nan, nan), (nan, 0.0), (2.0, 3.0), (nan, nan)];
        assert_eq!(strokes(&s), vec![&s[1..3], &s[5..6]]);
        assert!(strokes(&[(nan, nan)]).is_empty());
    }

    /// Joint plots carried NaN breaks between plans, and plotters' `LineSeries` drew each
    /// break as a point at the chart's lower-left corner joined to its neighbours: every plan
    /// began with a straight stroke out of the corner. The data below leave the lower-left
    /// third of the chart empty; drawn as one series with its breaks that region is crossed by
    /// the corner strokes (checked here too, so the check can see the defect), drawn by
    /// `line_plot` it holds no pixel of a series colour.
    #[test]
    fn line_plot_draws_no_corner_strokes_at_nan_breaks() {
        let dir = std::env::temp_dir().join(format!("kg-plot-nan-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("tmp");
        let nan = (f64::NAN, f64::NAN);
        let series = vec![
            ("a".to_string(), vec![(0.0, 2.0), (1.0, 3.0), nan, (2.0, 3.0), (3.0, 2.0), nan]),
            ("b".to_string(), vec![(0.0, 3.0), (1.5, 2.5), nan, (2.0, 0.0), (3.0, 1.0), nan]),
        ];
        let colours = [PALETTE[0], PALETTE[1]];
        // the lower-left corner region, inside the plotting area with or without axis labels
        let corner = (80, 300, 340, 460);
        let fixed = dir.join("fixed.png");
        line_plot(&fixed, "t", "x", "y", &series).expect("line plot");
        let img = image::open(&fixed).expect("png").to_rgb8();
        assert_eq!(count_colour(&img, corner, &colours), 0, "a series stroke in the empty corner region");
        assert!(count_colour(&img, (0, img.width(), 0, img.height()), &colours) > 500, "the series are drawn");
        // the defect, reproduced: one LineSeries per series, breaks and all
        let broken = dir.join("broken.png");
        {
            let root = BitMapBackend::new(&broken, (900, 520)).into_drawing_area();
            root.fill(&WHITE).expect("fill");
            let ((x0, x1), (y0, y1)) = bounds(&series);
            let mut b = ChartBuilder::on(&root);
            b.margin(12).x_label_area_size(40).y_label_area_size(60);
            let mut chart = b.build_cartesian_2d(x0..x1, y0..y1).expect("chart");
            for (k, (_, s)) in series.iter().enumerate() {
                chart.draw_series(LineSeries::new(s.iter().copied(), PALETTE[k].stroke_width(2))).expect("series");
            }
            root.present().expect("png");
        }
        let img = image::open(&broken).expect("png").to_rgb8();
        assert!(count_colour(&img, corner, &colours) > 50, "the check would not see the corner strokes");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn plots_write_pngs() {
        let dir = std::env::temp_dir().join(format!("kg-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("tmp");
        let s = vec![("a".to_string(), vec![(0.0, 0.0), (1.0, 1.0)]), ("b".to_string(), vec![(0.0, 1.0), (1.0, 0.5)])];
        line_plot(&dir.join("l.png"), "t", "x", "y", &s).expect("line");
        paths_two_views(&dir.join("p.png"), "t", &[("p".into(), vec![[0.0, 0.0, 0.0], [0.1, 0.2, 0.3]])])
            .expect("paths");
        bar_chart(&dir.join("b.png"), "t", "rate", &[("x".into(), 0.5), ("y".into(), 1.0)]).expect("bars");
        bar_chart(&dir.join("b1.png"), "t", "rate", &[("x".into(), 0.5)]).expect("one bar");
        top_view_map(
            &dir.join("m.png"),
            "t",
            &[[-1.0, -0.5, 0.0, 0.5]],
            &[[-0.8, -0.2, -0.6, 0.2]],
            &[(-0.5, 0.0, true), (-0.4, 0.1, false)],
        )
        .expect("map");
        histogram(&dir.join("h.png"), "t", "x", &[0.1, 0.2, 0.2, 0.5], 10).expect("hist");
        for f in ["l.png", "p.png", "b.png", "b1.png", "m.png", "h.png"] {
            let img = image::open(dir.join(f)).expect("readable PNG");
            assert!(img.width() > 100);
        }
    }
}
