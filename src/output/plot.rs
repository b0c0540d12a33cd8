//! Figures for the reports in `paper/`, drawn with [`plotters`] into an RGB [`Image`]:
//! linear or logarithmic axes, lines and markers, a legend with a sample of each series' line
//! and marker, placed in the corner of the plot that holds the fewest data points, a title above
//! the plot and the axis labels beside it (never over each other).
//!
//! Text is set in DejaVu Sans, compiled into the binary ([`FONT`]), so φs, τ, U₀ and the like
//! render on any machine, with or without system fonts.

use super::image::Image;
pub use super::image::{FAMILY, FONT, register_font};
use plotters::coord::Shift;
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::prelude::*;
use std::path::Path;

/// One data series.
#[derive(Clone, Debug)]
pub struct Series {
    /// Its legend entry.
    pub label: String,
    /// `(x, y)` points.
    pub points: Vec<(f64, f64)>,
    /// RGB colour.
    pub color: [u8; 3],
    /// Joined by a line.
    pub line: bool,
    /// Drawn with markers.
    pub marker: bool,
}

/// A figure: axes, series, title and labels. Build with [`Plot::new`] and [`Plot::add`],
/// draw with [`Plot::render`] or [`Plot::write`].
#[derive(Clone, Debug)]
pub struct Plot {
    /// Title above the axes.
    pub title: String,
    /// x-axis label.
    pub xlabel: String,
    /// y-axis label.
    pub ylabel: String,
    /// Logarithmic x axis.
    pub xlog: bool,
    /// Logarithmic y axis.
    pub ylog: bool,
    /// x range (`None`: the data's).
    pub xrange: Option<(f64, f64)>,
    /// y range (`None`: the data's).
    pub yrange: Option<(f64, f64)>,
    /// The series, in legend order.
    pub series: Vec<Series>,
}

/// The series colours, in order (matplotlib's "tab10").
pub const COLORS: [[u8; 3]; 10] = [
    [31, 119, 180],
    [214, 39, 40],
    [44, 160, 44],
    [255, 127, 14],
    [148, 103, 189],
    [0, 0, 0],
    [140, 86, 75],
    [23, 190, 207],
    [227, 119, 194],
    [127, 127, 127],
];

/// A figure that could not be drawn (an empty size, a backend failure).
#[derive(Debug, thiserror::Error)]
#[error("cannot draw the figure: {0}")]
pub struct PlotError(pub String);

impl From<PlotError> for std::io::Error {
    fn from(e: PlotError) -> Self {
        std::io::Error::other(e.0)
    }
}

impl Plot {
    /// An empty figure with linear axes.
    pub fn new(title: &str, xlabel: &str, ylabel: &str) -> Self {
        Self {
            title: title.into(),
            xlabel: xlabel.into(),
            ylabel: ylabel.into(),
            xlog: false,
            ylog: false,
            xrange: None,
            yrange: None,
            series: Vec::new(),
        }
    }

    /// Add a series in the next colour of [`COLORS`], drawn as a line and/or markers.
    pub fn add(&mut self, label: &str, points: Vec<(f64, f64)>, line: bool, marker: bool) -> &mut Self {
        let color = COLORS[self.series.len() % COLORS.len()];
        self.series.push(Series { label: label.into(), points, color, line, marker });
        self
    }

    /// The points a series draws: finite, positive on a logarithmic axis, and within a fixed
    /// range (plotters would pin points outside it to the border).
    fn drawable<'a>(&'a self, s: &'a Series) -> impl Iterator<Item = (f64, f64)> + 'a {
        let within = |v: f64, r: Option<(f64, f64)>| {
            r.is_none_or(|(lo, hi)| v >= lo - 1e-9 * (hi - lo) && v <= hi + 1e-9 * (hi - lo))
        };
        s.points.iter().copied().filter(move |p| {
            p.0.is_finite()
                && p.1.is_finite()
                && (!self.xlog || p.0 > 0.0)
                && (!self.ylog || p.1 > 0.0)
                && within(p.0, self.xrange)
                && within(p.1, self.yrange)
        })
    }

    /// The axis range: fixed, or the data's with a margin (whole decades on a log axis).
    fn range(&self, y: bool) -> (f64, f64) {
        let log = if y { self.ylog } else { self.xlog };
        if let Some(r) = if y { self.yrange } else { self.xrange } {
            return r;
        }
        let vals: Vec<f64> =
            self.series.iter().flat_map(|s| self.drawable(s)).map(|p| if y { p.1 } else { p.0 }).collect();
        let (lo, hi) = vals.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
        if !lo.is_finite() {
            return if log { (1.0, 10.0) } else { (0.0, 1.0) };
        }
        if log {
            let (a, b) = (10f64.powf(lo.log10().floor()), 10f64.powf(hi.log10().ceil()));
            (a, if b <= a { a * 10.0 } else { b })
        } else {
            let pad = 0.05 * (hi - lo).max(1e-12 * hi.abs().max(1.0));
            (lo - pad, hi + pad)
        }
    }

    /// The legend's corner: the one of the four whose third of the plot (in each direction)
    /// holds the fewest data points, upper right on a tie.
    fn legend_corner(&self) -> SeriesLabelPosition {
        let (x0, x1) = self.range(false);
        let (y0, y1) = self.range(true);
        let frac = |v: f64, lo: f64, hi: f64, log: bool| {
            if log { (v.ln() - lo.ln()) / (hi.ln() - lo.ln()) } else { (v - lo) / (hi - lo) }
        };
        let mut count = [0usize; 4]; // upper right, upper left, lower right, lower left
        for s in &self.series {
            let mut pts: Vec<(f64, f64)> =
                self.drawable(s).map(|p| (frac(p.0, x0, x1, self.xlog), frac(p.1, y0, y1, self.ylog))).collect();
            // a line crosses the corners between its points: count points along it too
            if s.line {
                let mid: Vec<(f64, f64)> = pts
                    .windows(2)
                    .flat_map(|w| (1..8).map(move |i| i as f64 / 8.0).map(move |f| lerp(w[0], w[1], f)))
                    .collect();
                pts.extend(mid);
            }
            for (fx, fy) in pts {
                let (right, left, top, bottom) = (fx > 0.55, fx < 0.45, fy > 0.6, fy < 0.4);
                for (k, hit) in [right && top, left && top, right && bottom, left && bottom].into_iter().enumerate() {
                    count[k] += hit as usize;
                }
            }
        }
        let best = (0..4).min_by_key(|&k| count[k]).unwrap_or(0);
        [
            SeriesLabelPosition::UpperRight,
            SeriesLabelPosition::UpperLeft,
            SeriesLabelPosition::LowerRight,
            SeriesLabelPosition::LowerLeft,
        ][best]
            .clone()
    }

    /// Draw into a `width` × `height` image.
    pub fn render(&self, width: usize, height: usize) -> Result<Image, PlotError> {
        if width < 100 || height < 80 {
            return Err(PlotError(format!("{width} × {height} pixels is too small for a figure (≥ 100 × 80)")));
        }
        register_font();
        let mut img = Image::new(width, height, [255, 255, 255]);
        {
            let root = BitMapBackend::with_buffer(&mut img.rgb, (width as u32, height as u32)).into_drawing_area();
            let (x, y) = (self.range(false), self.range(true));
            let r = match (self.xlog, self.ylog) {
                (false, false) => self.draw(&root, x.0..x.1, y.0..y.1),
                (true, false) => self.draw(&root, (x.0..x.1).log_scale(), y.0..y.1),
                (false, true) => self.draw(&root, x.0..x.1, (y.0..y.1).log_scale()),
                (true, true) => self.draw(&root, (x.0..x.1).log_scale(), (y.0..y.1).log_scale()),
            };
            r.map_err(|e| PlotError(e.to_string()))?;
            root.present().map_err(|e| PlotError(e.to_string()))?;
        }
        Ok(img)
    }

    fn draw<X, Y>(
        &self,
        root: &DrawingArea<BitMapBackend<'_>, Shift>,
        xs: X,
        ys: Y,
    ) -> Result<(), Box<dyn std::error::Error + '_>>
    where
        X: AsRangedCoord<Value = f64>,
        Y: AsRangedCoord<Value = f64>,
        X::CoordDescType: ValueFormatter<f64>,
        Y::CoordDescType: ValueFormatter<f64>,
    {
        let (w, h) = root.dim_in_pixel();
        let base = (h.min(w) as f64 / 30.0).clamp(11.0, 18.0);
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, (FAMILY, base * 1.2))
            .margin(10)
            .x_label_area_size(base * 3.0)
            .y_label_area_size(base * 4.6)
            .build_cartesian_2d(xs, ys)?;
        chart
            .configure_mesh()
            .x_desc(&self.xlabel)
            .y_desc(&self.ylabel)
            .axis_desc_style((FAMILY, base))
            .label_style((FAMILY, base * 0.85))
            .x_label_formatter(&|v| fmt_tick(*v))
            .y_label_formatter(&|v| fmt_tick(*v))
            .light_line_style(RGBColor(244, 244, 244))
            .bold_line_style(RGBColor(205, 205, 205))
            .draw()?;
        let size = (base * 0.3).round() as i32;
        let mut labelled = false;
        for s in &self.series {
            let c = RGBColor(s.color[0], s.color[1], s.color[2]);
            let pts: Vec<(f64, f64)> = self.drawable(s).collect();
            let (line, marker) = (s.line, s.marker);
            let dot = |p: (f64, f64)| Circle::new(p, size, c.filled());
            let anno = if line {
                chart.draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))?
            } else {
                chart.draw_series(pts.iter().map(|&p| dot(p)))?
            };
            if !s.label.is_empty() {
                // the legend's sample: the series' line and/or marker
                let stroke = if line { c.stroke_width(2) } else { c.mix(0.0).stroke_width(0) };
                let r = if marker || !line { size } else { 0 };
                anno.label(&s.label).legend(move |(x, y)| {
                    EmptyElement::at((x, y))
                        + PathElement::new(vec![(0, 0), (22, 0)], stroke)
                        + Circle::new((11, 0), r, c.filled())
                });
                labelled = true;
            }
            if line && marker {
                chart.draw_series(pts.iter().map(|&p| dot(p)))?;
            }
        }
        if labelled {
            chart
                .configure_series_labels()
                .position(self.legend_corner())
                .label_font((FAMILY, base * 0.85))
                .background_style(WHITE.mix(0.85))
                .border_style(RGBColor(160, 160, 160))
                .draw()?;
        }
        Ok(())
    }

    /// Render and write a PNG.
    pub fn write(&self, path: &Path, width: usize, height: usize) -> std::io::Result<()> {
        self.render(width, height)?.write_png(path)
    }
}

fn lerp(a: (f64, f64), b: (f64, f64), f: f64) -> (f64, f64) {
    (a.0 + f * (b.0 - a.0), a.1 + f * (b.1 - a.1))
}

/// A tick label: plain for 10⁻³ ≤ |v| < 10⁴, with a superscript power of ten otherwise.
pub(crate) fn fmt_tick(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e4).contains(&a) {
        let e = a.log10().floor() as i32;
        let m = v / 10f64.powi(e);
        let sup = superscript(e);
        if (m.abs() - 1.0).abs() < 1e-9 {
            format!("{}10{sup}", if m < 0.0 { "−" } else { "" })
        } else {
            format!("{m:.1}·10{sup}").replace('-', "−")
        }
    } else {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').replace('-', "−")
    }
}

/// `e` in superscript digits (`-3` → `⁻³`).
pub(crate) fn superscript(e: i32) -> String {
    const D: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut s = String::new();
    if e < 0 {
        s.push('⁻');
    }
    for c in e.unsigned_abs().to_string().chars() {
        s.push(D[c as usize - '0' as usize]);
    }
    s
}

/// Lay `panels` out on a grid of `columns` with `gap` pixels between them.
pub fn grid(panels: &[Image], columns: usize, gap: usize) -> Image {
    let columns = columns.max(1);
    let (w, h) = panels.iter().fold((1, 1), |(w, h), p| (p.width.max(w), p.height.max(h)));
    let rows = panels.len().div_ceil(columns).max(1);
    let mut img = Image::new(columns * (w + gap) - gap, rows * (h + gap) - gap, [255, 255, 255]);
    for (i, p) in panels.iter().enumerate() {
        img.blit(p, (i % columns) * (w + gap), (i / columns) * (h + gap));
    }
    img
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_labels() {
        assert_eq!(fmt_tick(0.25), "0.25");
        assert_eq!(fmt_tick(1e-5), "10⁻⁵");
        assert_eq!(fmt_tick(-2.5e6), "−2.5·10⁶");
        assert_eq!(fmt_tick(-3.0), "−3");
    }

    #[test]
    fn legend_avoids_the_data() {
        let mut p = Plot::new("t", "x", "y");
        // a rising line fills the lower-left and upper-right corners
        p.add("a", (0..20).map(|i| (i as f64, i as f64)).collect(), true, false);
        let c = p.legend_corner();
        assert!(matches!(c, SeriesLabelPosition::UpperLeft | SeriesLabelPosition::LowerRight), "{c:?}");
    }
}
