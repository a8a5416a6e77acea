//! The report's plots, drawn with plotters as PNG and SVG: line charts with 90% bands (one
//! series — one line — per configuration) and grouped bar charts with interval whiskers.
//!
//! Text uses DejaVu Sans embedded in the binary (the `dejavu` crate, through plotters'
//! `ab_glyph` feature), so plots look the same on every machine and need no system fonts.
//! Files are written whole to a temporary name and renamed.

use crate::files::write_atomic;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::FontStyle;
use std::path::Path;
use std::sync::Once;

/// Pixel size of every plot.
const SIZE: (u32, u32) = (900, 520);

/// One line with its band: points (x, y, band low, band high).
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// The points, in x order.
    pub points: Vec<(f64, f64, f64, f64)>,
}

/// A line chart.
#[derive(Debug, Clone)]
pub struct LineChart {
    /// Caption.
    pub title: String,
    /// x axis.
    pub x_label: String,
    /// y axis.
    pub y_label: String,
    /// One series per configuration.
    pub series: Vec<Series>,
}

/// One group of bars: per bar (name, value, (low, high)).
#[derive(Debug, Clone)]
pub struct Bar {
    /// The group's label (a configuration).
    pub label: String,
    /// Its bars.
    pub values: Vec<(String, f64, (f64, f64))>,
}

/// One series of a categorical chart: per category (mean, interval low, high, the seeds'
/// values).
#[derive(Debug, Clone)]
pub struct CategorySeries {
    /// Legend text.
    pub label: String,
    /// Per category, in the chart's category order.
    pub values: Vec<(f64, f64, f64, Vec<f64>)>,
}

/// A chart with a categorical x axis (e.g. β values, evenly spaced whatever their size): a
/// marker with its interval per series and category, and every seed's value as a small dot.
#[derive(Debug, Clone)]
pub struct CategoryChart {
    /// Caption.
    pub title: String,
    /// x axis.
    pub x_label: String,
    /// y axis.
    pub y_label: String,
    /// The categories, left to right.
    pub categories: Vec<String>,
    /// The series.
    pub series: Vec<CategorySeries>,
    /// The distance between neighbouring series' markers within a category (0.25 suits up to
    /// four series; a category is 1 wide).
    pub spread: f64,
}

/// One row of a forest plot: label, estimate, interval, colour group.
#[derive(Debug, Clone)]
pub struct ForestRow {
    /// Row label.
    pub label: String,
    /// The estimate.
    pub estimate: f64,
    /// Its interval.
    pub interval: (f64, f64),
    /// Colour group (e.g. the baseline compared with).
    pub group: usize,
}

fn register_font() {
    static FONT: Once = Once::new();
    FONT.call_once(|| {
        // DejaVu Sans is a valid TrueType font: registration cannot fail.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

fn color(i: usize) -> RGBColor {
    const COLORS: [RGBColor; 10] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
    ];
    COLORS[i % COLORS.len()]
}

fn err<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

/// Render with both backends and write `stem.svg` and `stem.png`.
fn save(
    out: &Path,
    stem: &str,
    size: (u32, u32),
    svg: impl FnOnce(DrawingArea<SVGBackend<'_>, Shift>) -> Result<(), String>,
    png: impl FnOnce(DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(), String>,
) -> anyhow::Result<()> {
    register_font();
    let mut text = String::new();
    svg(SVGBackend::with_string(&mut text, size).into_drawing_area())
        .map_err(|e| anyhow::anyhow!("drawing {stem}.svg: {e}"))?;
    write_atomic(&out.join(format!("{stem}.svg")), text.as_bytes())?;
    let mut rgb = vec![0u8; (size.0 * size.1 * 3) as usize];
    png(BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area())
        .map_err(|e| anyhow::anyhow!("drawing {stem}.png: {e}"))?;
    let mut bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut bytes, size.0, size.1);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header()?;
        writer.write_image_data(&rgb)?;
        writer.finish()?;
    }
    write_atomic(&out.join(format!("{stem}.png")), &bytes)?;
    Ok(())
}

/// The axis range `lo..hi` with 5% room each side; (0, 1) where there is no range to show
/// (no finite value was seen, so `lo > hi`, or a span beyond f64): plotters would otherwise
/// lay out ticks over an inverted or infinite range without end.
fn padded(lo: f64, hi: f64) -> (f64, f64) {
    let (lo, hi) = if lo.is_finite() && hi.is_finite() && lo <= hi && (hi - lo).is_finite() {
        (lo, hi)
    } else {
        (0.0, 1.0)
    };
    let pad = ((hi - lo) * 0.05).max(1e-9);
    (lo - pad, hi + pad)
}

type Chart2d<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The legend (lower right) and the finished drawing.
fn legend_and_present<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart2d<'a, DB>,
    root: &DrawingArea<DB, Shift>,
) -> Result<(), String> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .position(SeriesLabelPosition::LowerRight)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)
}

fn draw_lines<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    c: &LineChart,
) -> Result<(), String> {
    root.fill(&WHITE).map_err(err)?;
    // points with a NaN or infinite coordinate are left out (and said so when none is left)
    let finite = |p: &&(f64, f64, f64, f64)| {
        p.0.is_finite() && p.1.is_finite() && p.2.is_finite() && p.3.is_finite()
    };
    let pts = c.series.iter().flat_map(|s| s.points.iter()).filter(finite);
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    let mut any = false;
    for &(x, y, lo, hi) in pts {
        any = true;
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(lo.min(y));
        y1 = y1.max(hi.max(y));
    }
    let (x0, x1) = padded(x0, x1);
    let (y0, y1) = padded(y0, y1);
    let title = if any {
        c.title.clone()
    } else {
        format!("{} (no finite values to plot)", c.title)
    };
    let mut chart = ChartBuilder::on(&root)
        .caption(&title, ("sans-serif", 16))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(&c.x_label)
        .y_desc(&c.y_label)
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(err)?;
    for (i, s) in c.series.iter().enumerate() {
        let col = color(i);
        // the band: upper edge forward, lower edge back
        let band: Vec<(f64, f64)> = s
            .points
            .iter()
            .filter(finite)
            .map(|p| (p.0, p.3))
            .chain(s.points.iter().rev().filter(finite).map(|p| (p.0, p.2)))
            .collect();
        chart
            .draw_series(std::iter::once(Polygon::new(band, col.mix(0.18).filled())))
            .map_err(err)?;
        chart
            .draw_series(LineSeries::new(
                s.points.iter().filter(finite).map(|p| (p.0, p.1)),
                col.stroke_width(2),
            ))
            .map_err(err)?
            .label(&s.label)
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 18, y + 5)], col.filled()));
    }
    legend_and_present(&mut chart, &root)
}

/// A chart of horizontal rows, one per label (top to bottom, the label on the left), over the
/// value range `v0..v1`, its mesh drawn.
fn rows_chart<'a, DB: DrawingBackend>(
    root: &'a DrawingArea<DB, Shift>,
    title: &str,
    x_label: &str,
    (v0, v1): (f64, f64),
    labels: &[String],
    max_label_area: u32,
) -> Result<Chart2d<'a, DB>, String> {
    let n = labels.len();
    let longest = labels.iter().map(|l| l.chars().count()).max().unwrap_or(4);
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 16))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size((longest as u32 * 7 + 16).min(max_label_area))
        .build_cartesian_2d(v0..v1, (n as f64 - 0.5)..-0.5)
        .map_err(err)?;
    let fmt = |y: &f64| {
        let i = y.round();
        if (y - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < n {
            labels[i as usize].clone()
        } else {
            String::new()
        }
    };
    chart
        .configure_mesh()
        .disable_y_mesh()
        .y_labels(n.max(1) * 2 + 1)
        .y_label_formatter(&fmt)
        .label_style(("sans-serif", 12))
        .x_desc(x_label)
        .draw()
        .map_err(err)?;
    Ok(chart)
}

fn draw_bars<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    value_label: &str,
    groups: &[Bar],
) -> Result<(), String> {
    // Horizontal bars: one row per configuration, its label on the left.
    root.fill(&WHITE).map_err(err)?;
    let (mut v0, mut v1) = (0.0f64, 0.0f64);
    for g in groups {
        for (_, v, (lo, hi)) in &g.values {
            v0 = v0.min(lo.min(*v));
            v1 = v1.max(hi.max(*v));
        }
    }
    let labels: Vec<String> = groups.iter().map(|g| g.label.clone()).collect();
    let mut chart = rows_chart(&root, title, value_label, padded(v0, v1), &labels, 260)?;
    let height = 0.8;
    let k_max = groups.iter().map(|g| g.values.len()).max().unwrap_or(1);
    let bar_h = height / k_max as f64;
    for k in 0..k_max {
        let col = color(k);
        let name = groups
            .iter()
            .find_map(|g| g.values.get(k).map(|v| v.0.clone()))
            .unwrap_or_default();
        let top = |i: usize| i as f64 - height / 2.0 + k as f64 * bar_h;
        chart
            .draw_series(groups.iter().enumerate().filter_map(|(i, g)| {
                g.values.get(k).map(|(_, v, _)| {
                    Rectangle::new(
                        [(0.0, top(i)), (*v, top(i) + bar_h * 0.9)],
                        col.mix(0.85).filled(),
                    )
                })
            }))
            .map_err(err)?
            .label(name)
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 18, y + 5)], col.filled()));
        // the interval as a thin black bar across the middle of the bar
        chart
            .draw_series(groups.iter().enumerate().filter_map(|(i, g)| {
                g.values.get(k).map(|(_, _, (lo, hi))| {
                    let y = top(i) + bar_h * 0.45;
                    Rectangle::new([(*lo, y - 0.015), (*hi, y + 0.015)], BLACK.filled())
                })
            }))
            .map_err(err)?;
    }
    legend_and_present(&mut chart, &root)
}

/// A line chart as `stem.svg` and `stem.png` in `out`.
pub fn line_chart(out: &Path, stem: &str, chart: &LineChart) -> anyhow::Result<()> {
    save(
        out,
        stem,
        SIZE,
        |r| draw_lines(r, chart),
        |r| draw_lines(r, chart),
    )
}

/// A grouped bar chart with interval whiskers as `stem.svg` and `stem.png` in `out`.
pub fn bar_chart(
    out: &Path,
    stem: &str,
    title: &str,
    y_label: &str,
    groups: &[Bar],
) -> anyhow::Result<()> {
    let height = (groups.len() as u32 * 22 + 120).max(SIZE.1);
    save(
        out,
        stem,
        (SIZE.0, height),
        |r| draw_bars(r, title, y_label, groups),
        |r| draw_bars(r, title, y_label, groups),
    )
}

fn draw_categories<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    c: &CategoryChart,
) -> Result<(), String> {
    root.fill(&WHITE).map_err(err)?;
    let (mut y0, mut y1) = (f64::MAX, f64::MIN);
    for s in &c.series {
        for (m, lo, hi, seeds) in &s.values {
            for v in seeds.iter().chain([m, lo, hi]) {
                y0 = y0.min(*v);
                y1 = y1.max(*v);
            }
        }
    }
    let (y0, y1) = padded(y0, y1);
    let n = c.categories.len();
    let mut chart = ChartBuilder::on(&root)
        .caption(&c.title, ("sans-serif", 16))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(-0.5..(n as f64 - 0.5), y0..y1)
        .map_err(err)?;
    let cats = c.categories.clone();
    let fmt = move |x: &f64| {
        let i = x.round();
        if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < cats.len() {
            cats[i as usize].clone()
        } else {
            String::new()
        }
    };
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n.max(1) * 2 + 1)
        .x_label_formatter(&fmt)
        .x_desc(&c.x_label)
        .y_desc(&c.y_label)
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(err)?;
    let k = c.series.len().max(1) as f64;
    for (si, s) in c.series.iter().enumerate() {
        let col = color(si);
        let offset = |i: usize| i as f64 + (si as f64 - (k - 1.0) / 2.0) * c.spread;
        // every seed, spread a little across the slot
        chart
            .draw_series(
                s.values
                    .iter()
                    .enumerate()
                    .flat_map(|(i, (_, _, _, seeds))| {
                        let m = seeds.len().max(2) as f64;
                        seeds.iter().enumerate().map(move |(j, &v)| {
                            let x = offset(i) + (j as f64 / (m - 1.0) - 0.5) * 0.16;
                            Circle::new((x, v), 2, col.mix(0.45).filled())
                        })
                    }),
            )
            .map_err(err)?;
        chart
            .draw_series(s.values.iter().enumerate().map(|(i, (_, lo, hi, _))| {
                PathElement::new(
                    vec![(offset(i), *lo), (offset(i), *hi)],
                    BLACK.stroke_width(2),
                )
            }))
            .map_err(err)?;
        chart
            .draw_series(
                s.values
                    .iter()
                    .enumerate()
                    .map(|(i, (m, _, _, _))| Circle::new((offset(i), *m), 5, col.filled())),
            )
            .map_err(err)?
            .label(&s.label)
            .legend(move |(x, y)| Circle::new((x + 9, y), 5, col.filled()));
    }
    legend_and_present(&mut chart, &root)
}

fn draw_forest<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    x_label: &str,
    rows: &[ForestRow],
    groups: &[String],
    margin: Option<f64>,
) -> Result<(), String> {
    root.fill(&WHITE).map_err(err)?;
    let (mut v0, mut v1) = (0.0f64, 0.0f64);
    for r in rows {
        v0 = v0.min(r.interval.0.min(r.estimate));
        v1 = v1.max(r.interval.1.max(r.estimate));
    }
    if let Some(m) = margin {
        v0 = v0.min(-m);
        v1 = v1.max(m);
    }
    let n = rows.len();
    let labels: Vec<String> = rows.iter().map(|r| r.label.clone()).collect();
    let mut chart = rows_chart(&root, title, x_label, padded(v0, v1), &labels, 360)?;
    let vline =
        |x: f64, style: ShapeStyle| PathElement::new(vec![(x, -0.5), (x, n as f64 - 0.5)], style);
    chart
        .draw_series(std::iter::once(vline(0.0, BLACK.stroke_width(1))))
        .map_err(err)?;
    if let Some(m) = margin {
        let grey = RGBColor(150, 150, 150).stroke_width(1);
        chart
            .draw_series([vline(-m, grey), vline(m, grey)])
            .map_err(err)?;
    }
    for (g, name) in groups.iter().enumerate() {
        let col = color(g);
        let of: Vec<(usize, &ForestRow)> = rows
            .iter()
            .enumerate()
            .filter(|(_, r)| r.group == g)
            .collect();
        chart
            .draw_series(of.iter().map(|(i, r)| {
                PathElement::new(
                    vec![(r.interval.0, *i as f64), (r.interval.1, *i as f64)],
                    col.stroke_width(2),
                )
            }))
            .map_err(err)?;
        chart
            .draw_series(
                of.iter()
                    .map(|(i, r)| Circle::new((r.estimate, *i as f64), 4, col.filled())),
            )
            .map_err(err)?
            .label(name)
            .legend(move |(x, y)| Circle::new((x + 9, y), 4, col.filled()));
    }
    legend_and_present(&mut chart, &root)
}

/// A categorical chart as `stem.svg` and `stem.png` in `out`.
pub fn category_chart(out: &Path, stem: &str, chart: &CategoryChart) -> anyhow::Result<()> {
    save(
        out,
        stem,
        SIZE,
        |r| draw_categories(r, chart),
        |r| draw_categories(r, chart),
    )
}

/// A forest plot (one row per comparison: estimate and interval, a line at 0, the margin's
/// lines when given) as `stem.svg` and `stem.png` in `out`; `groups` names the colours.
pub fn forest_plot(
    out: &Path,
    stem: &str,
    title: &str,
    x_label: &str,
    rows: &[ForestRow],
    groups: &[String],
    margin: Option<f64>,
) -> anyhow::Result<()> {
    let height = (rows.len() as u32 * 18 + 120).max(SIZE.1);
    save(
        out,
        stem,
        (SIZE.0 + 200, height),
        |r| draw_forest(r, title, x_label, rows, groups, margin),
        |r| draw_forest(r, title, x_label, rows, groups, margin),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A chart whose every value is NaN (an evaluation population whose returns are all NaN)
    /// is drawn, with a note in its title, instead of laying out ticks without end.
    #[test]
    fn a_chart_of_nan_values_is_drawn_and_says_so() {
        let out = tempfile::tempdir().unwrap();
        let chart = LineChart {
            title: "fig".into(),
            x_label: "episode".into(),
            y_label: "return".into(),
            series: vec![Series {
                label: "β = 0".into(),
                points: (0..50)
                    .map(|i| (f64::from(i), f64::NAN, f64::NAN, f64::NAN))
                    .collect(),
            }],
        };
        line_chart(out.path(), "nan", &chart).unwrap();
        let svg = std::fs::read_to_string(out.path().join("nan.svg")).unwrap();
        assert!(svg.contains("no finite values to plot"));
        assert!(out.path().join("nan.png").is_file());
        for (lo, hi) in [(f64::MAX, f64::MIN), (f64::NAN, 1.0), (-1e308, 1e308)] {
            let (a, b) = padded(lo, hi);
            assert!(
                a.is_finite() && b.is_finite() && a < b,
                "{lo} {hi}: {a} {b}"
            );
        }
        assert_eq!(padded(0.0, 10.0), (-0.5, 10.5));
    }
}
