//! PNG and SVG figures of a run: x–y curves (q–ε_a, u–ε_a, q–p′, descriptors), rose
//! diagrams of contact orientations, and a picture of the assembly coloured by pore
//! pressure with its force chains.
//!
//! Drawing uses `plotters` with an embedded DejaVu Sans font (through `ab_glyph`), so
//! figures look the same on any machine and need no system font library. Every figure is
//! rendered in memory and written atomically; the PNG is encoded with the `png` crate.

use std::io;
use std::path::Path;
use std::sync::Once;

use glam::DVec2;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::atomic::write_atomic;

static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

fn ensure_font() {
    REGISTER.call_once(|| {
        // The bytes are a valid TrueType font shipped with the crate; failure is impossible
        // short of a corrupted build, and then text is simply not drawn.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// One named curve.
#[derive(Clone, Debug, Default)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Points in drawing order.
    pub points: Vec<(f64, f64)>,
    /// Draw markers only (no line): for scattered data such as per-pore values.
    pub markers_only: bool,
}

impl Series {
    /// A line series.
    pub fn line(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.into(),
            points,
            markers_only: false,
        }
    }

    /// A scatter series.
    pub fn scatter(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.into(),
            points,
            markers_only: true,
        }
    }
}

/// An x–y chart with one or more series.
#[derive(Clone, Debug, Default)]
pub struct Chart {
    /// Title above the plot.
    pub title: String,
    /// x-axis label with unit.
    pub x_label: String,
    /// y-axis label with unit.
    pub y_label: String,
    /// Curves.
    pub series: Vec<Series>,
}

const SIZE: (u32, u32) = (900, 650);

fn palette(k: usize) -> RGBColor {
    const COLOURS: [RGBColor; 8] = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(255, 127, 14),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(23, 190, 207),
    ];
    COLOURS[k % COLOURS.len()]
}

fn draw_error<E: std::error::Error + Send + Sync + 'static>(
    e: DrawingAreaErrorKind<E>,
) -> io::Error {
    io::Error::other(format!("drawing failed: {e:?}"))
}

impl Chart {
    fn bounds(&self) -> ((f64, f64), (f64, f64)) {
        let mut x = (f64::INFINITY, f64::NEG_INFINITY);
        let mut y = (f64::INFINITY, f64::NEG_INFINITY);
        for s in &self.series {
            for &(px, py) in &s.points {
                if px.is_finite() && py.is_finite() {
                    x = (x.0.min(px), x.1.max(px));
                    y = (y.0.min(py), y.1.max(py));
                }
            }
        }
        let pad = |r: (f64, f64)| {
            if !r.0.is_finite() {
                (0.0, 1.0)
            } else if r.1 - r.0 <= 0.0 {
                (
                    r.0 - 0.5 * r.0.abs().max(1e-12),
                    r.1 + 0.5 * r.1.abs().max(1e-12),
                )
            } else {
                let m = 0.05 * (r.1 - r.0);
                (r.0 - m, r.1 + m)
            }
        };
        (pad(x), pad(y))
    }

    /// The legend's corner: the one whose box (a fraction of the plot area sized by the
    /// labels) covers the fewest drawn points, lines sampled along their segments, so the
    /// legend hides as little data as it can. Ties go to the upper right, then upper
    /// left, lower right, lower left.
    fn legend_corner(&self, bounds: ((f64, f64), (f64, f64))) -> SeriesLabelPosition {
        let ((x0, x1), (y0, y1)) = bounds;
        let labels: Vec<&str> = self
            .series
            .iter()
            .filter(|s| !s.label.is_empty())
            .map(|s| s.label.as_str())
            .collect();
        let longest = labels.iter().map(|l| l.chars().count()).max().unwrap_or(0);
        // About 9 px per character plus the swatch, on a plot area about 750 × 500 px.
        let width = ((longest as f64 * 9.0 + 50.0) / 750.0).min(0.9);
        let height = ((labels.len() as f64 * 20.0 + 14.0) / 500.0).min(0.9);
        let mut samples = Vec::new();
        let unit = |(x, y): (f64, f64)| ((x - x0) / (x1 - x0), (y - y0) / (y1 - y0));
        for s in &self.series {
            let points: Vec<(f64, f64)> = s
                .points
                .iter()
                .copied()
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .map(unit)
                .collect();
            samples.extend_from_slice(&points);
            if !s.markers_only {
                for w in points.windows(2) {
                    for k in 1..16 {
                        let t = f64::from(k) / 16.0;
                        samples.push((
                            w[0].0 + t * (w[1].0 - w[0].0),
                            w[0].1 + t * (w[1].1 - w[0].1),
                        ));
                    }
                }
            }
        }
        let covered = |left: bool, top: bool| {
            samples
                .iter()
                .filter(|&&(u, v)| {
                    let in_x = if left { u <= width } else { u >= 1.0 - width };
                    let in_y = if top { v >= 1.0 - height } else { v <= height };
                    in_x && in_y
                })
                .count()
        };
        [
            (SeriesLabelPosition::UpperRight, false, true),
            (SeriesLabelPosition::UpperLeft, true, true),
            (SeriesLabelPosition::LowerRight, false, false),
            (SeriesLabelPosition::LowerLeft, true, false),
        ]
        .into_iter()
        .min_by_key(|&(_, left, top)| covered(left, top))
        .map_or(SeriesLabelPosition::UpperRight, |(corner, _, _)| corner)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> io::Result<()>
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE).map_err(draw_error)?;
        let bounds = self.bounds();
        let ((x0, x1), (y0, y1)) = bounds;
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, ("sans-serif", 26))
            .margin(18)
            .x_label_area_size(55)
            .y_label_area_size(85)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(draw_error)?;
        chart
            .configure_mesh()
            .x_desc(&self.x_label)
            .y_desc(&self.y_label)
            .light_line_style(RGBColor(238, 238, 238))
            .label_style(("sans-serif", 16))
            .axis_desc_style(("sans-serif", 19))
            .x_label_formatter(&|v| format_tick(*v))
            .y_label_formatter(&|v| format_tick(*v))
            .draw()
            .map_err(draw_error)?;
        for (k, s) in self.series.iter().enumerate() {
            let colour = palette(k);
            let points: Vec<(f64, f64)> = s
                .points
                .iter()
                .copied()
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .collect();
            let drawn = if s.markers_only {
                chart
                    .draw_series(points.iter().map(|p| Circle::new(*p, 3, colour.filled())))
                    .map_err(draw_error)?
            } else {
                chart
                    .draw_series(LineSeries::new(points, colour.stroke_width(2)))
                    .map_err(draw_error)?
            };
            if !s.label.is_empty() {
                // A scatter series' swatch is its marker, a line's a short line.
                let markers_only = s.markers_only;
                drawn.label(s.label.clone()).legend(move |(x, y)| {
                    if markers_only {
                        EmptyElement::at((x + 11, y))
                            + Circle::new((0, 0), 4, colour.filled())
                            + PathElement::new(vec![(0, 0), (0, 0)], colour.stroke_width(1))
                    } else {
                        EmptyElement::at((x, y))
                            + Circle::new((0, 0), 0, colour.filled())
                            + PathElement::new(vec![(0, 0), (22, 0)], colour.stroke_width(3))
                    }
                });
            }
        }
        if self.series.iter().any(|s| !s.label.is_empty()) {
            chart
                .configure_series_labels()
                .position(self.legend_corner(bounds))
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 16))
                .draw()
                .map_err(draw_error)?;
        }
        root.present().map_err(draw_error)
    }

    /// Write the chart as `<stem>.png` and `<stem>.svg` in `dir`.
    ///
    /// # Errors
    /// Drawing or I/O errors.
    pub fn write(&self, dir: &Path, stem: &str) -> io::Result<()> {
        render_both(
            dir,
            stem,
            SIZE,
            |root| self.draw(root),
            |root| self.draw(root),
        )
    }
}

fn format_tick(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e5).contains(&a) {
        format!("{v:.2e}")
    } else {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        if s.is_empty() || s == "-" {
            "0".into()
        } else {
            s.to_string()
        }
    }
}

/// Render a figure to PNG and SVG with the same drawing code, each written atomically.
fn render_both(
    dir: &Path,
    stem: &str,
    size: (u32, u32),
    draw_png: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> io::Result<()>,
    draw_svg: impl FnOnce(&DrawingArea<SVGBackend<'_>, Shift>) -> io::Result<()>,
) -> io::Result<()> {
    ensure_font();
    let mut pixels = vec![0u8; (size.0 * size.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, size).into_drawing_area();
        draw_png(&root)?;
    }
    write_atomic(
        &dir.join(format!("{stem}.png")),
        &encode_png(&pixels, size)?,
    )?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        draw_svg(&root)?;
    }
    write_atomic(&dir.join(format!("{stem}.svg")), svg.as_bytes())
}

fn encode_png(rgb: &[u8], size: (u32, u32)) -> io::Result<Vec<u8>> {
    let mut out = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut out, size.0, size.1);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header().map_err(io::Error::other)?;
        writer.write_image_data(rgb).map_err(io::Error::other)?;
    }
    Ok(out)
}

/// A rose diagram: the distribution of contact-normal orientations over [0, π) drawn as
/// a polar histogram (mirrored to [π, 2π), since a normal and its opposite are one
/// orientation), with an optional fitted curve `S(θ)` overlaid.
#[derive(Clone, Debug, Default)]
pub struct Rose {
    /// Title.
    pub title: String,
    /// Probability density per bin over [0, π) (bins of equal width).
    pub density: Vec<f64>,
    /// Optional fitted density as a function of θ (evaluated at 360 points over [0, 2π)).
    pub fit: Option<Vec<f64>>,
}

impl Rose {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> io::Result<()>
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE).map_err(draw_error)?;
        let peak = self
            .density
            .iter()
            .chain(self.fit.iter().flatten())
            .copied()
            .filter(|v| v.is_finite())
            .fold(0.0_f64, f64::max)
            .max(1e-300);
        let r = 1.1;
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, ("sans-serif", 24))
            .margin(20)
            .build_cartesian_2d(-r..r, -r..r)
            .map_err(draw_error)?;
        // Reference circles at the isotropic density 1/(2π) and at the peak.
        for level in [1.0 / std::f64::consts::TAU, peak] {
            let radius = level / peak;
            let circle: Vec<(f64, f64)> = (0..=120)
                .map(|k| {
                    let t = std::f64::consts::TAU * k as f64 / 120.0;
                    (radius * t.cos(), radius * t.sin())
                })
                .collect();
            chart
                .draw_series(LineSeries::new(circle, BLACK.mix(0.25)))
                .map_err(draw_error)?;
        }
        let n = self.density.len().max(1);
        let width = std::f64::consts::PI / n as f64;
        for half in [0.0, std::f64::consts::PI] {
            for (k, d) in self.density.iter().enumerate() {
                let radius = d.max(0.0) / peak;
                let (t0, t1) = (half + k as f64 * width, half + (k + 1) as f64 * width);
                let mut wedge = vec![(0.0, 0.0)];
                for j in 0..=8 {
                    let t = t0 + (t1 - t0) * j as f64 / 8.0;
                    wedge.push((radius * t.cos(), radius * t.sin()));
                }
                chart
                    .draw_series(std::iter::once(Polygon::new(
                        wedge.clone(),
                        palette(0).mix(0.55).filled(),
                    )))
                    .map_err(draw_error)?;
                wedge.push((0.0, 0.0));
                chart
                    .draw_series(LineSeries::new(wedge, palette(0)))
                    .map_err(draw_error)?;
            }
        }
        if let Some(fit) = &self.fit {
            let m = fit.len().max(1);
            let curve: Vec<(f64, f64)> = (0..=m)
                .map(|k| {
                    let t = std::f64::consts::TAU * k as f64 / m as f64;
                    let radius = fit[k % m].max(0.0) / peak;
                    (radius * t.cos(), radius * t.sin())
                })
                .collect();
            chart
                .draw_series(LineSeries::new(curve, palette(1).stroke_width(2)))
                .map_err(draw_error)?;
        }
        root.present().map_err(draw_error)
    }

    /// Write the rose as `<stem>.png` and `<stem>.svg` in `dir`.
    ///
    /// # Errors
    /// Drawing or I/O errors.
    pub fn write(&self, dir: &Path, stem: &str) -> io::Result<()> {
        render_both(dir, stem, (700, 720), |r| self.draw(r), |r| self.draw(r))
    }
}

/// A picture of the assembly: pores filled by a colour scale of their pressure, particle
/// outlines on top, and contact force chains as lines whose width grows with the force.
#[derive(Clone, Debug, Default)]
pub struct AssemblyPicture {
    /// Title.
    pub title: String,
    /// Particle and boundary outlines (closed polygons).
    pub outlines: Vec<Vec<DVec2>>,
    /// Pore polygons with their value (pore pressure, Pa).
    pub pores: Vec<(Vec<DVec2>, f64)>,
    /// Force chains: centre-to-centre lines with their normal force (N).
    pub chains: Vec<(DVec2, DVec2, f64)>,
    /// Name and unit of the pore value for the colour-bar caption.
    pub value_label: String,
}

/// Outlines with at most this many points are particles (filled); longer ones (the ring)
/// are drawn as lines only.
pub const PARTICLE_OUTLINE_MAX_POINTS: usize = 64;

/// Blue (low) → white → red (high) diverging colour scale on [−1, 1].
fn diverging(t: f64) -> RGBColor {
    let t = t.clamp(-1.0, 1.0);
    let lerp = |a: f64, b: f64, s: f64| (a + (b - a) * s).round() as u8;
    if t < 0.0 {
        let s = -t;
        RGBColor(
            lerp(247.0, 33.0, s),
            lerp(247.0, 102.0, s),
            lerp(247.0, 172.0, s),
        )
    } else {
        RGBColor(
            lerp(247.0, 178.0, t),
            lerp(247.0, 24.0, t),
            lerp(247.0, 43.0, t),
        )
    }
}

impl AssemblyPicture {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> io::Result<()>
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE).map_err(draw_error)?;
        let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
        for p in self.outlines.iter().flatten() {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        if !lo.is_finite() {
            lo = DVec2::ZERO;
            hi = DVec2::ONE;
        }
        let half = 0.5 * (hi - lo).max_element() * 1.03;
        let mid = 0.5 * (lo + hi);
        // Colours show the deviation from the area-free mean of the pore values, so
        // that small differences stay visible when the pressure is nearly uniform.
        let finite: Vec<f64> = self
            .pores
            .iter()
            .map(|(_, u)| *u)
            .filter(|u| u.is_finite())
            .collect();
        let mean = if finite.is_empty() {
            0.0
        } else {
            finite.iter().sum::<f64>() / finite.len() as f64
        };
        let scale = finite
            .iter()
            .map(|u| (u - mean).abs())
            .fold(0.0_f64, f64::max)
            .max(1e-300);
        // Without pores (a dry sample) there is no colour scale to caption.
        let caption = if finite.is_empty() {
            self.title.clone()
        } else {
            format!(
                "{}  ({}: {} ± {})",
                self.title,
                self.value_label,
                format_tick(mean),
                format_tick(scale)
            )
        };
        let mut chart = ChartBuilder::on(root)
            .caption(caption, ("sans-serif", 22))
            .margin(10)
            .build_cartesian_2d(mid.x - half..mid.x + half, mid.y - half..mid.y + half)
            .map_err(draw_error)?;
        let to_points = |poly: &[DVec2]| poly.iter().map(|p| (p.x, p.y)).collect::<Vec<_>>();
        chart
            .draw_series(self.pores.iter().map(|(poly, u)| {
                Polygon::new(to_points(poly), diverging((u - mean) / scale).filled())
            }))
            .map_err(draw_error)?;
        // Particles are filled over the pore polygons (which run through the crossing
        // points, so they reach under the particles' caps): what stays coloured is the void.
        chart
            .draw_series(
                self.outlines
                    .iter()
                    .filter(|o| o.len() <= PARTICLE_OUTLINE_MAX_POINTS)
                    .map(|o| Polygon::new(to_points(o), RGBColor(225, 225, 225).filled())),
            )
            .map_err(draw_error)?;
        for outline in &self.outlines {
            let mut closed = to_points(outline);
            if let Some(first) = closed.first().copied() {
                closed.push(first);
            }
            chart
                .draw_series(LineSeries::new(closed, BLACK.mix(0.6)))
                .map_err(draw_error)?;
        }
        let peak = self
            .chains
            .iter()
            .map(|c| c.2.abs())
            .fold(0.0_f64, f64::max)
            .max(1e-300);
        for (a, b, f) in &self.chains {
            let width = (1.0 + 4.0 * f.abs() / peak).round() as u32;
            chart
                .draw_series(LineSeries::new(
                    vec![(a.x, a.y), (b.x, b.y)],
                    RGBColor(20, 20, 20).stroke_width(width),
                ))
                .map_err(draw_error)?;
        }
        root.present().map_err(draw_error)
    }

    /// Write the picture as `<stem>.png` and `<stem>.svg` in `dir`.
    ///
    /// # Errors
    /// Drawing or I/O errors.
    pub fn write(&self, dir: &Path, stem: &str) -> io::Result<()> {
        render_both(dir, stem, (1000, 1040), |r| self.draw(r), |r| self.draw(r))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_legend_goes_to_the_corner_with_the_fewest_points() {
        let chart = |series: Vec<Series>| Chart {
            title: String::new(),
            x_label: String::new(),
            y_label: String::new(),
            series,
        };
        // A rising curve fills the lower left and the upper right.
        let rising: Vec<(f64, f64)> = (0..=50).map(|k| (k as f64, k as f64)).collect();
        let c = chart(vec![Series::line("rising", rising.clone())]);
        let corner = c.legend_corner(c.bounds());
        assert!(
            matches!(corner, SeriesLabelPosition::UpperLeft),
            "{corner:?}"
        );
        // Points in the upper left as well: the lower right is the free corner.
        let mut series = vec![Series::line("rising", rising)];
        series.push(Series::scatter(
            "upper left",
            (0..10)
                .map(|k| (k as f64 * 0.5, 50.0 - k as f64 * 0.5))
                .collect(),
        ));
        let c = chart(series);
        let corner = c.legend_corner(c.bounds());
        assert!(
            matches!(corner, SeriesLabelPosition::LowerRight),
            "{corner:?}"
        );
        // A flat line along the bottom: the upper right, the first choice, is free.
        let c = chart(vec![Series::line("flat", vec![(0.0, 0.0), (1.0, 0.0)])]);
        let corner = c.legend_corner(((0.0, 1.0), (0.0, 1.0)));
        assert!(
            matches!(corner, SeriesLabelPosition::UpperRight),
            "{corner:?}"
        );
    }

    #[test]
    fn a_chart_writes_a_decodable_png_and_an_svg() {
        let dir = tempfile::tempdir().unwrap();
        let chart = Chart {
            title: "q against axial strain".into(),
            x_label: "axial strain ε_a [%]".into(),
            y_label: "q [kPa]".into(),
            series: vec![Series::line(
                "run",
                (0..50)
                    .map(|k| (k as f64 * 0.1, (k as f64 * 0.2).sin()))
                    .collect(),
            )],
        };
        chart.write(dir.path(), "q_axial").unwrap();
        let png = std::fs::read(dir.path().join("q_axial.png")).unwrap();
        let decoder = png::Decoder::new(std::io::Cursor::new(png));
        let reader = decoder.read_info().unwrap();
        assert_eq!(reader.info().width, SIZE.0);
        let svg = std::fs::read_to_string(dir.path().join("q_axial.svg")).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("</svg>"));
    }
}
