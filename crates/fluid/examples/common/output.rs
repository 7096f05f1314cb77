//! Output of the examples: the command line, atomic file writes, CSV tables and simple
//! SVG charts.
//!
//! The charts are plain SVG written here rather than through `plotters`: SVG text needs
//! no font at drawing time, whereas `plotters` with the workspace's `ab_glyph` feature
//! must be given a font file to lay out any label, and this crate ships none. Every file
//! is written to a temporary file beside its destination and renamed into place, so a
//! reader never sees a half-written figure or table.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use clap::Parser;

/// Command line shared by the three examples.
#[derive(Parser, Debug)]
pub struct Args {
    /// Number of discs in the rectangular assembly (thesis: 10,000).
    #[arg(long, default_value_t = 10_000)]
    pub particles: usize,
    /// Seed of the random placement (and of the initial pressures where there are some).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output directory [default: target/examples/<example>].
    #[arg(long)]
    pub out: Option<PathBuf>,
}

impl Args {
    /// The output directory, created if missing.
    ///
    /// # Errors
    /// If the directory cannot be created.
    pub fn out_dir(&self, example: &str) -> std::io::Result<PathBuf> {
        let dir = self
            .out
            .clone()
            .unwrap_or_else(|| Path::new("target").join("examples").join(example));
        std::fs::create_dir_all(&dir)?;
        Ok(dir)
    }
}

/// Write `bytes` to `path` through a temporary file in the same directory and a rename.
///
/// # Errors
/// Any I/O error; the destination is then untouched.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let name = path
        .file_name()
        .ok_or_else(|| std::io::Error::other(format!("{} has no file name", path.display())))?;
    let temporary = path.with_file_name(format!(".{}.tmp", name.to_string_lossy()));
    std::fs::write(&temporary, bytes)?;
    std::fs::rename(&temporary, path).inspect_err(|_| {
        let _ = std::fs::remove_file(&temporary);
    })
}

/// A CSV table with a header, written atomically.
///
/// # Errors
/// CSV or I/O errors.
pub fn write_csv(
    path: &Path,
    header: &[&str],
    rows: impl IntoIterator<Item = Vec<f64>>,
) -> Result<(), Box<dyn std::error::Error>> {
    let mut writer = csv::Writer::from_writer(Vec::new());
    writer.write_record(header)?;
    for row in rows {
        writer.write_record(row.iter().map(|v| format!("{v:e}")))?;
    }
    write_atomic(path, &writer.into_inner()?)?;
    Ok(())
}

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    /// A polyline through the points.
    Line,
    /// A small circle at each point.
    Markers,
    /// Small, pale dots (many scattered values).
    Dots,
}

/// One series of a chart.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend label (empty: no legend entry).
    pub label: String,
    /// Points in data coordinates.
    pub points: Vec<(f64, f64)>,
    /// Drawing style.
    pub style: Style,
    /// Palette index.
    pub colour: usize,
}

/// An x–y chart.
#[derive(Clone, Debug, Default)]
pub struct Chart {
    /// Title.
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// Logarithmic x axis.
    pub x_log: bool,
    /// Logarithmic y axis.
    pub y_log: bool,
    /// Series in drawing order.
    pub series: Vec<Series>,
}

const PALETTE: [&str; 8] = [
    "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf", "#8c564b", "#e377c2",
];
const WIDTH: f64 = 860.0;
const HEIGHT: f64 = 600.0;
const LEFT: f64 = 90.0;
const RIGHT: f64 = 220.0;
const TOP: f64 = 50.0;
const BOTTOM: f64 = 70.0;

/// An axis: data range in plotted coordinates (log10 for a log axis) and its ticks.
struct Axis {
    log: bool,
    min: f64,
    max: f64,
}

impl Axis {
    fn new(values: impl Iterator<Item = f64>, log: bool) -> Self {
        let (mut min, mut max) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in values {
            let v = if log { v.log10() } else { v };
            if v.is_finite() {
                min = min.min(v);
                max = max.max(v);
            }
        }
        if !min.is_finite() {
            (min, max) = (0.0, 1.0);
        }
        if max - min <= 0.0 {
            (min, max) = (min - 0.5, max + 0.5);
        }
        if log {
            (min, max) = (min.floor(), max.ceil());
        } else {
            let pad = 0.04 * (max - min);
            (min, max) = (min - pad, max + pad);
        }
        Self { log, min, max }
    }

    fn map(&self, v: f64, from: f64, to: f64) -> f64 {
        let v = if self.log { v.log10() } else { v };
        from + (v - self.min) / (self.max - self.min) * (to - from)
    }

    /// Tick values (data units) and their labels.
    fn ticks(&self) -> Vec<(f64, String)> {
        if self.log {
            return (self.min as i32..=self.max as i32)
                .map(|e| (10f64.powi(e), format!("1e{e}")))
                .collect();
        }
        let raw = (self.max - self.min) / 6.0;
        let magnitude = 10f64.powf(raw.log10().floor());
        let step = [1.0, 2.0, 5.0, 10.0]
            .iter()
            .map(|m| m * magnitude)
            .find(|&s| s >= raw)
            .unwrap_or(10.0 * magnitude);
        let mut ticks = Vec::new();
        let mut k = (self.min / step).ceil();
        while k * step <= self.max + 1e-9 * step {
            let v = k * step;
            let v = if v.abs() < 1e-12 * step { 0.0 } else { v };
            ticks.push((v, format!("{}", (v * 1e6).round() / 1e6)));
            k += 1.0;
        }
        ticks
    }
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

impl Chart {
    /// The chart as an SVG document.
    pub fn to_svg(&self) -> String {
        let all = || self.series.iter().flat_map(|s| s.points.iter());
        let x_axis = Axis::new(all().map(|p| p.0), self.x_log);
        let y_axis = Axis::new(all().map(|p| p.1), self.y_log);
        let (x0, x1) = (LEFT, WIDTH - RIGHT);
        let (y0, y1) = (HEIGHT - BOTTOM, TOP);
        let px = |v: f64| x_axis.map(v, x0, x1);
        let py = |v: f64| y_axis.map(v, y0, y1);
        let mut svg = String::new();
        let _ = writeln!(
            svg,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{HEIGHT}" viewBox="0 0 {WIDTH} {HEIGHT}" font-family="DejaVu Sans, Arial, sans-serif" font-size="13">"#
        );
        let _ = writeln!(svg, r#"<rect width="100%" height="100%" fill="white"/>"#);
        let _ = writeln!(
            svg,
            r#"<text x="{}" y="28" text-anchor="middle" font-size="16">{}</text>"#,
            0.5 * (x0 + x1),
            escape(&self.title)
        );
        for (v, label) in x_axis.ticks() {
            let x = px(v);
            let _ = writeln!(
                svg,
                r##"<line x1="{x:.1}" y1="{y1}" x2="{x:.1}" y2="{y0}" stroke="#e0e0e0"/><text x="{x:.1}" y="{:.1}" text-anchor="middle">{label}</text>"##,
                y0 + 18.0
            );
        }
        for (v, label) in y_axis.ticks() {
            let y = py(v);
            let _ = writeln!(
                svg,
                r##"<line x1="{x0}" y1="{y:.1}" x2="{x1}" y2="{y:.1}" stroke="#e0e0e0"/><text x="{:.1}" y="{:.1}" text-anchor="end">{label}</text>"##,
                x0 - 6.0,
                y + 4.0
            );
        }
        let _ = writeln!(
            svg,
            r#"<rect x="{x0}" y="{y1}" width="{}" height="{}" fill="none" stroke="black"/>"#,
            x1 - x0,
            y0 - y1
        );
        let _ = writeln!(
            svg,
            r#"<text x="{}" y="{}" text-anchor="middle">{}</text>"#,
            0.5 * (x0 + x1),
            HEIGHT - 22.0,
            escape(&self.x_label)
        );
        let _ = writeln!(
            svg,
            r#"<text transform="translate(22 {}) rotate(-90)" text-anchor="middle">{}</text>"#,
            0.5 * (y0 + y1),
            escape(&self.y_label)
        );
        let mut legend = 0;
        for series in &self.series {
            let colour = PALETTE[series.colour % PALETTE.len()];
            let finite = series
                .points
                .iter()
                .filter(|p| px(p.0).is_finite() && py(p.1).is_finite());
            match series.style {
                Style::Line => {
                    let points: Vec<String> = finite
                        .map(|&(x, y)| format!("{:.2},{:.2}", px(x), py(y)))
                        .collect();
                    let _ = writeln!(
                        svg,
                        r#"<polyline fill="none" stroke="{colour}" stroke-width="1.6" points="{}"/>"#,
                        points.join(" ")
                    );
                }
                Style::Markers | Style::Dots => {
                    let (radius, opacity) = if series.style == Style::Markers {
                        (3.0, 1.0)
                    } else {
                        (1.2, 0.35)
                    };
                    let _ = writeln!(svg, r#"<g fill="{colour}" fill-opacity="{opacity}">"#);
                    for &(x, y) in finite {
                        let _ = writeln!(
                            svg,
                            r#"<circle cx="{:.2}" cy="{:.2}" r="{radius}"/>"#,
                            px(x),
                            py(y)
                        );
                    }
                    let _ = writeln!(svg, "</g>");
                }
            }
            if !series.label.is_empty() {
                let y = TOP + 12.0 + 20.0 * legend as f64;
                let x = x1 + 14.0;
                let mark = match series.style {
                    Style::Line => format!(
                        r#"<line x1="{x}" y1="{y}" x2="{}" y2="{y}" stroke="{colour}" stroke-width="2"/>"#,
                        x + 22.0
                    ),
                    _ => format!(
                        r#"<circle cx="{}" cy="{y}" r="3.5" fill="{colour}"/>"#,
                        x + 11.0
                    ),
                };
                let _ = writeln!(
                    svg,
                    r#"{mark}<text x="{}" y="{}">{}</text>"#,
                    x + 30.0,
                    y + 4.0,
                    escape(&series.label)
                );
                legend += 1;
            }
        }
        svg.push_str("</svg>\n");
        svg
    }

    /// Write the chart to `path` (SVG), atomically.
    ///
    /// # Errors
    /// I/O errors.
    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        write_atomic(path, self.to_svg().as_bytes())
    }
}
