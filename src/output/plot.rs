//! A small PNG plotter for the reports in `paper/`: linear or logarithmic axes, lines and
//! markers, tick labels and a title in a built-in 5×7 bitmap font. Enough to read a figure
//! without a Python stack.

use super::frames::Image;

/// One data series.
#[derive(Clone, Debug)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub color: [u8; 3],
    pub line: bool,
    pub marker: bool,
}

#[derive(Clone, Debug)]
pub struct Plot {
    pub title: String,
    pub xlabel: String,
    pub ylabel: String,
    pub xlog: bool,
    pub ylog: bool,
    pub xrange: Option<(f64, f64)>,
    pub yrange: Option<(f64, f64)>,
    pub series: Vec<Series>,
}

pub const COLORS: [[u8; 3]; 6] =
    [[31, 119, 180], [214, 39, 40], [44, 160, 44], [255, 127, 14], [148, 103, 189], [0, 0, 0]];

impl Plot {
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

    pub fn add(&mut self, label: &str, points: Vec<(f64, f64)>, line: bool, marker: bool) -> &mut Self {
        let color = COLORS[self.series.len() % COLORS.len()];
        self.series.push(Series { label: label.into(), points, color, line, marker });
        self
    }

    fn range(&self, y: bool) -> (f64, f64) {
        let log = if y { self.ylog } else { self.xlog };
        let fixed = if y { self.yrange } else { self.xrange };
        if let Some(r) = fixed {
            return r;
        }
        let vals = self.series.iter().flat_map(|s| s.points.iter().map(move |p| if y { p.1 } else { p.0 }));
        let vals: Vec<f64> = vals.filter(|v| v.is_finite() && (!log || *v > 0.0)).collect();
        let (mut lo, mut hi) = vals.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
        if !lo.is_finite() {
            return (0.0, 1.0);
        }
        if log {
            lo = 10f64.powf(lo.log10().floor());
            hi = 10f64.powf(hi.log10().ceil());
            if hi <= lo {
                hi = lo * 10.0;
            }
        } else {
            let pad = 0.05 * (hi - lo).max(1e-12);
            lo -= pad;
            hi += pad;
        }
        (lo, hi)
    }

    pub fn render(&self, width: usize, height: usize) -> Image {
        let mut img = Image::new(width, height, [255, 255, 255]);
        let (l, r, t, b) = (70usize, 20usize, 30usize, 50usize);
        let (pw, ph) = (width - l - r, height - t - b);
        let (x0, x1) = self.range(false);
        let (y0, y1) = self.range(true);
        let tx = |v: f64| -> f64 {
            let f = if self.xlog { (v.log10() - x0.log10()) / (x1.log10() - x0.log10()) } else { (v - x0) / (x1 - x0) };
            l as f64 + f * pw as f64
        };
        let ty = |v: f64| -> f64 {
            let f = if self.ylog { (v.log10() - y0.log10()) / (y1.log10() - y0.log10()) } else { (v - y0) / (y1 - y0) };
            (t + ph) as f64 - f * ph as f64
        };
        let grey = [200, 200, 200];
        let black = [0, 0, 0];
        // ticks and grid
        for (log, lo, hi, is_y) in [(self.xlog, x0, x1, false), (self.ylog, y0, y1, true)] {
            for v in ticks(lo, hi, log) {
                let label = fmt_tick(v);
                if is_y {
                    let y = ty(v);
                    line(&mut img, l as f64, y, (l + pw) as f64, y, grey);
                    text(&mut img, l.saturating_sub(6 * label.len() + 6), y as usize - 3, &label, black);
                } else {
                    let x = tx(v);
                    line(&mut img, x, t as f64, x, (t + ph) as f64, grey);
                    text(&mut img, (x as usize).saturating_sub(3 * label.len()), t + ph + 6, &label, black);
                }
            }
        }
        // frame
        line(&mut img, l as f64, t as f64, (l + pw) as f64, t as f64, black);
        line(&mut img, l as f64, (t + ph) as f64, (l + pw) as f64, (t + ph) as f64, black);
        line(&mut img, l as f64, t as f64, l as f64, (t + ph) as f64, black);
        line(&mut img, (l + pw) as f64, t as f64, (l + pw) as f64, (t + ph) as f64, black);
        let inside = |x: f64, y: f64| x >= l as f64 && x <= (l + pw) as f64 && y >= t as f64 && y <= (t + ph) as f64;
        for s in &self.series {
            let pts: Vec<(f64, f64)> = s
                .points
                .iter()
                .filter(|p| {
                    p.0.is_finite() && p.1.is_finite() && (!self.xlog || p.0 > 0.0) && (!self.ylog || p.1 > 0.0)
                })
                .map(|p| (tx(p.0), ty(p.1)))
                .collect();
            if s.line {
                for w in pts.windows(2) {
                    if inside(w[0].0, w[0].1) && inside(w[1].0, w[1].1) {
                        line(&mut img, w[0].0, w[0].1, w[1].0, w[1].1, s.color);
                    }
                }
            }
            if s.marker {
                for &(x, y) in &pts {
                    if inside(x, y) {
                        for dy in -3i32..=3 {
                            for dx in -3i32..=3 {
                                if dx * dx + dy * dy <= 9 {
                                    img.put((x as i32 + dx) as usize, (y as i32 + dy) as usize, s.color);
                                }
                            }
                        }
                    }
                }
            }
        }
        // legend
        for (i, s) in self.series.iter().enumerate() {
            let y = t + 8 + 12 * i;
            line(&mut img, (l + 10) as f64, y as f64 + 3.0, (l + 30) as f64, y as f64 + 3.0, s.color);
            text(&mut img, l + 36, y, &s.label, s.color);
        }
        text(&mut img, l, 10, &self.title, black);
        text(&mut img, l + pw / 2 - 3 * self.xlabel.len(), height - 20, &self.xlabel, black);
        text(&mut img, 4, t.saturating_sub(16), &self.ylabel, black);
        img
    }

    pub fn write(&self, path: &std::path::Path, width: usize, height: usize) -> std::io::Result<()> {
        self.render(width, height).write_png(path)
    }
}

fn ticks(lo: f64, hi: f64, log: bool) -> Vec<f64> {
    if log {
        let (a, b) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
        return (a..=b).map(|e| 10f64.powi(e)).filter(|v| *v >= lo * 0.999 && *v <= hi * 1.001).collect();
    }
    let span = hi - lo;
    let raw = span / 6.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * mag).find(|s| span / s <= 7.0).unwrap_or(10.0 * mag);
    let mut v = (lo / step).ceil() * step;
    let mut out = Vec::new();
    while v <= hi + 1e-9 * step {
        out.push(if v.abs() < 1e-12 * step { 0.0 } else { v });
        v += step;
    }
    out
}

fn fmt_tick(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e4).contains(&a) {
        let e = a.log10().floor() as i32;
        let m = v / 10f64.powi(e);
        if (m.abs() - 1.0).abs() < 1e-9 { format!("1E{e}") } else { format!("{m:.1}E{e}") }
    } else {
        let s = format!("{v:.3}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    }
}

/// Bresenham-like line with sub-pixel steps.
pub fn line(img: &mut Image, x0: f64, y0: f64, x1: f64, y1: f64, c: [u8; 3]) {
    let n = ((x1 - x0).abs().max((y1 - y0).abs()).ceil() as usize).max(1);
    for i in 0..=n {
        let f = i as f64 / n as f64;
        let (x, y) = (x0 + f * (x1 - x0), y0 + f * (y1 - y0));
        if x >= 0.0 && y >= 0.0 {
            img.put(x as usize, y as usize, c);
        }
    }
}

/// Draw `s` (upper-cased) with the 5×7 font, top-left at `(x, y)`.
pub fn text(img: &mut Image, x: usize, y: usize, s: &str, c: [u8; 3]) {
    for (i, ch) in s.chars().enumerate() {
        let g = glyph(ch.to_ascii_uppercase());
        for (row, bits) in g.iter().enumerate() {
            for col in 0..5 {
                if bits & (0b10000 >> col) != 0 {
                    img.put(x + 6 * i + col, y + row, c);
                }
            }
        }
    }
}

fn glyph(c: char) -> [u8; 7] {
    match c {
        '0' => [14, 17, 19, 21, 25, 17, 14],
        '1' => [4, 12, 4, 4, 4, 4, 14],
        '2' => [14, 17, 1, 2, 4, 8, 31],
        '3' => [31, 2, 4, 2, 1, 17, 14],
        '4' => [2, 6, 10, 18, 31, 2, 2],
        '5' => [31, 16, 30, 1, 1, 17, 14],
        '6' => [6, 8, 16, 30, 17, 17, 14],
        '7' => [31, 1, 2, 4, 8, 8, 8],
        '8' => [14, 17, 17, 14, 17, 17, 14],
        '9' => [14, 17, 17, 15, 1, 2, 12],
        'A' => [14, 17, 17, 31, 17, 17, 17],
        'B' => [30, 17, 17, 30, 17, 17, 30],
        'C' => [14, 17, 16, 16, 16, 17, 14],
        'D' => [28, 18, 17, 17, 17, 18, 28],
        'E' => [31, 16, 16, 30, 16, 16, 31],
        'F' => [31, 16, 16, 30, 16, 16, 16],
        'G' => [14, 17, 16, 23, 17, 17, 15],
        'H' => [17, 17, 17, 31, 17, 17, 17],
        'I' => [14, 4, 4, 4, 4, 4, 14],
        'J' => [7, 2, 2, 2, 2, 18, 12],
        'K' => [17, 18, 20, 24, 20, 18, 17],
        'L' => [16, 16, 16, 16, 16, 16, 31],
        'M' => [17, 27, 21, 21, 17, 17, 17],
        'N' => [17, 17, 25, 21, 19, 17, 17],
        'O' => [14, 17, 17, 17, 17, 17, 14],
        'P' => [30, 17, 17, 30, 16, 16, 16],
        'Q' => [14, 17, 17, 17, 21, 18, 13],
        'R' => [30, 17, 17, 30, 20, 18, 17],
        'S' => [15, 16, 16, 14, 1, 1, 30],
        'T' => [31, 4, 4, 4, 4, 4, 4],
        'U' => [17, 17, 17, 17, 17, 17, 14],
        'V' => [17, 17, 17, 17, 17, 10, 4],
        'W' => [17, 17, 17, 21, 21, 21, 10],
        'X' => [17, 17, 10, 4, 10, 17, 17],
        'Y' => [17, 17, 17, 10, 4, 4, 4],
        'Z' => [31, 1, 2, 4, 8, 16, 31],
        '.' => [0, 0, 0, 0, 0, 12, 12],
        ',' => [0, 0, 0, 0, 12, 4, 8],
        '-' => [0, 0, 0, 31, 0, 0, 0],
        '+' => [0, 4, 4, 31, 4, 4, 0],
        '/' => [1, 1, 2, 4, 8, 16, 16],
        '(' => [2, 4, 8, 8, 8, 4, 2],
        ')' => [8, 4, 2, 2, 2, 4, 8],
        '=' => [0, 0, 31, 0, 31, 0, 0],
        ':' => [0, 12, 12, 0, 12, 12, 0],
        '_' => [0, 0, 0, 0, 0, 0, 31],
        '^' => [4, 10, 17, 0, 0, 0, 0],
        '*' => [0, 4, 21, 14, 21, 4, 0],
        '<' => [2, 4, 8, 16, 8, 4, 2],
        '>' => [8, 4, 2, 1, 2, 4, 8],
        '%' => [24, 25, 2, 4, 8, 19, 3],
        _ => [0; 7],
    }
}
