//! PNG frames of the grains, like the paper's Figs. 3 and 5: anti-aliased discs coloured by tag
//! inside the box's outline, with the time stamped in the corner; optionally over a background
//! of the solid fraction φs or the pressure P (`output.frame_overlay`). In 3D the central slice
//! y = L_y/2, each sphere drawn as its cross-section disc and the field on the central node
//! layer.

use crate::domain::Domain;
use crate::gas::Gas;
use crate::grains::Grains;
use plotters::prelude::*;
use std::io::Write;

/// An RGB image, rows top to bottom.
#[derive(Clone, Debug)]
pub struct Image {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<u8>,
}

/// Colours by tag (tag 0: near-black as in Fig. 3; tag 1: the second layer colour of Fig. 5).
pub const PALETTE: [[u8; 3]; 4] = [[35, 35, 40], [222, 120, 40], [60, 110, 200], [60, 160, 80]];

/// What a frame draws behind the grains.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Overlay {
    /// Nothing: the grains on white.
    None,
    /// The uncut solid fraction φs, white (0) to blue (0.6).
    SolidFraction,
    /// The pressure P, white (0) to red (the frame's largest |P|).
    Pressure,
}

impl Overlay {
    /// The overlay a scene's `output.frame_overlay` names.
    pub fn of(key: crate::scene::FrameOverlay) -> Overlay {
        match key {
            crate::scene::FrameOverlay::None => Overlay::None,
            crate::scene::FrameOverlay::SolidFraction => Overlay::SolidFraction,
            crate::scene::FrameOverlay::Pressure => Overlay::Pressure,
        }
    }
}

/// How a frame is drawn.
#[derive(Clone, Copy, Debug)]
pub struct FrameStyle {
    pub pixels_per_length: f64,
    /// Stamp `t = … τ` in the upper left corner.
    pub time: Option<f64>,
    pub overlay: Overlay,
}

impl FrameStyle {
    /// Discs on white, no time stamp.
    pub fn plain(pixels_per_length: f64) -> Self {
        Self { pixels_per_length, time: None, overlay: Overlay::None }
    }
}

impl Image {
    pub fn new(width: usize, height: usize, background: [u8; 3]) -> Self {
        let mut rgb = Vec::with_capacity(width * height * 3);
        for _ in 0..width * height {
            rgb.extend_from_slice(&background);
        }
        Self { width, height, rgb }
    }

    #[inline]
    pub fn put(&mut self, x: usize, y: usize, c: [u8; 3]) {
        if x < self.width && y < self.height {
            let k = 3 * (y * self.width + x);
            self.rgb[k..k + 3].copy_from_slice(&c);
        }
    }

    /// The colour at `(x, y)` (top-left origin).
    pub fn get(&self, x: usize, y: usize) -> [u8; 3] {
        let k = 3 * (y * self.width + x);
        [self.rgb[k], self.rgb[k + 1], self.rgb[k + 2]]
    }

    /// Blend `c` over the pixel with coverage `a` ∈ [0, 1].
    #[inline]
    pub fn blend(&mut self, x: usize, y: usize, c: [u8; 3], a: f64) {
        if x < self.width && y < self.height && a > 0.0 {
            let k = 3 * (y * self.width + x);
            let a = a.min(1.0);
            for i in 0..3 {
                let v = self.rgb[k + i] as f64 * (1.0 - a) + c[i] as f64 * a;
                self.rgb[k + i] = v.round() as u8;
            }
        }
    }

    /// Fill a disc, anti-aliased (coverage of each pixel from its centre's distance to the
    /// rim); `(cx, cy)` in pixels with y pointing up.
    pub fn disc(&mut self, cx: f64, cy: f64, r: f64, c: [u8; 3]) {
        if r.is_nan() || r <= 0.0 {
            return;
        }
        let h = self.height as f64;
        let x0 = (cx - r - 1.0).floor().max(0.0) as usize;
        let x1 = ((cx + r + 1.0).ceil().max(0.0) as usize).min(self.width);
        let y0 = (cy - r - 1.0).floor().max(0.0) as usize;
        let y1 = ((cy + r + 1.0).ceil().max(0.0) as usize).min(self.height);
        for py in y0..y1 {
            for px in x0..x1 {
                let (dx, dy) = (px as f64 + 0.5 - cx, py as f64 + 0.5 - cy);
                let a = (r + 0.5 - (dx * dx + dy * dy).sqrt()).clamp(0.0, 1.0);
                if a > 0.0 && (py as f64) < h {
                    self.blend(px, self.height - 1 - py, c, a);
                }
            }
        }
    }

    /// Paste `other` with its top-left corner at `(x, y)`.
    pub fn blit(&mut self, other: &Image, x: usize, y: usize) {
        for j in 0..other.height {
            for i in 0..other.width {
                self.put(x + i, y + j, other.get(i, j));
            }
        }
    }

    /// Write `text` with its top-left corner near `(x, y)`, `size` pixels high, on a white
    /// box, in the embedded font.
    pub fn label(&mut self, x: i32, y: i32, text: &str, size: f64) {
        super::plot::register_font();
        let (w, h) = (self.width as u32, self.height as u32);
        let root = BitMapBackend::with_buffer(&mut self.rgb, (w, h)).into_drawing_area();
        let style = TextStyle::from((super::plot::FAMILY, size).into_font()).color(&BLACK);
        let (tw, th) = root.estimate_text_size(text, &style).unwrap_or((0, 0));
        let pad = (size / 4.0).round() as i32;
        let _ = root.draw(&Rectangle::new(
            [(x - pad, y - pad), (x + tw as i32 + pad, y + th as i32 + pad)],
            WHITE.mix(0.85).filled(),
        ));
        // plotters' ab_glyph text sits about a third of its size above the anchor
        let _ = root.draw_text(text, &style, (x, y + (size * 0.3) as i32));
        let _ = root.present();
    }

    /// A rectangle outline `width` pixels wide along the image's edges.
    pub fn outline(&mut self, width: usize, c: [u8; 3]) {
        for y in 0..self.height {
            for x in 0..self.width {
                if x < width || y < width || x + width >= self.width || y + width >= self.height {
                    self.put(x, y, c);
                }
            }
        }
    }

    /// `true` when some pixel differs from the first: the image shows something.
    pub fn is_blank(&self) -> bool {
        self.rgb.chunks(3).all(|p| p == &self.rgb[..3])
    }

    pub fn write_png(&self, path: &std::path::Path) -> std::io::Result<()> {
        let file = std::fs::File::create(path)?;
        let w = std::io::BufWriter::new(file);
        let mut enc = png::Encoder::new(w, self.width as u32, self.height as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header().map_err(std::io::Error::other)?;
        wr.write_image_data(&self.rgb).map_err(std::io::Error::other)?;
        wr.finish().map_err(std::io::Error::other)?;
        Ok(())
    }

    /// Read an 8-bit RGB or RGBA PNG (alpha dropped).
    pub fn read_png(path: &std::path::Path) -> std::io::Result<Image> {
        let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path)?));
        let mut r = dec.read_info().map_err(std::io::Error::other)?;
        let mut buf = vec![0; r.output_buffer_size().unwrap_or(0)];
        let info = r.next_frame(&mut buf).map_err(std::io::Error::other)?;
        let (w, h) = (info.width as usize, info.height as usize);
        let rgb = match (info.color_type, info.bit_depth) {
            (png::ColorType::Rgb, png::BitDepth::Eight) => buf[..w * h * 3].to_vec(),
            (png::ColorType::Rgba, png::BitDepth::Eight) => {
                buf[..w * h * 4].chunks(4).flat_map(|p| [p[0], p[1], p[2]]).collect()
            }
            (c, d) => return Err(std::io::Error::other(format!("{}: {c:?} {d:?} PNG, not 8-bit RGB", path.display()))),
        };
        Ok(Image { width: w, height: h, rgb })
    }

    pub fn encode_png(&self) -> Vec<u8> {
        let mut buf = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut buf, self.width as u32, self.height as u32);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let mut wr = enc.write_header().expect("in-memory PNG");
            wr.write_image_data(&self.rgb).expect("in-memory PNG");
        }
        let _ = buf.flush();
        buf
    }
}

/// Render the grains as plain discs on white. Horizontal axis: x; vertical axis: the last.
pub fn render<const D: usize>(grains: &Grains<D>, domain: &Domain<D>, pixels_per_length: f64) -> Image {
    frame(grains, domain, None, &FrameStyle::plain(pixels_per_length))
}

/// Render a frame: the overlay (with `gas`), the discs, the box outline and the time stamp.
pub fn frame<const D: usize>(
    grains: &Grains<D>,
    domain: &Domain<D>,
    gas: Option<&Gas<D>>,
    style: &FrameStyle,
) -> Image {
    let z = D - 1;
    let s = style.pixels_per_length;
    let w = (domain.size[0] * s).ceil() as usize;
    let h = (domain.size[z] * s).ceil() as usize;
    let mut img = Image::new(w.max(1), h.max(1), [255, 255, 255]);
    if let (Some(gas), o) = (gas, style.overlay)
        && o != Overlay::None
    {
        overlay(&mut img, gas, domain, s, o);
    }
    // The picture plane holds axis 0 and the vertical; every axis in between is a depth axis
    // (y in 3D, none in 2D). Each grain is drawn as its cross-section with the central plane
    // of the depth axes: radius √(r² − Σ (x_k − L_k/2)²), skipped if it does not reach it.
    for ((x, &r), &t) in grains.pos.iter().zip(&grains.radius).zip(&grains.tag) {
        let depth2: f64 = (1..z).map(|k| (x[k] - 0.5 * domain.size[k]).powi(2)).sum();
        if depth2 >= r * r {
            continue;
        }
        let rr = (r * r - depth2).sqrt();
        img.disc(x[0] * s, x[z] * s, rr * s, PALETTE[t as usize % PALETTE.len()]);
    }
    if style.time.is_some() || style.overlay != Overlay::None {
        let line = (img.width.min(img.height) / 300 + 1).min(3);
        img.outline(line, [0, 0, 0]);
    }
    if let Some(t) = style.time {
        let size = (img.width as f64 / 22.0).clamp(11.0, 28.0);
        let what = match (style.overlay, gas.is_some()) {
            (Overlay::SolidFraction, true) => "   φs 0 → 0.6",
            (Overlay::Pressure, true) => "   P 0 → max",
            _ => "",
        };
        let pad = (size / 2.0) as i32;
        img.label(pad, pad, &format!("t = {t:.2} τ{what}"), size);
    }
    img
}

/// Paint the node field behind the grains, bilinear between nodes (in 3D on the node layer
/// nearest y = L_y/2).
fn overlay<const D: usize>(img: &mut Image, gas: &Gas<D>, domain: &Domain<D>, s: f64, o: Overlay) {
    let grid = gas.grid();
    let (n, l, z) = (grid.nodes(), grid.lattice(), D - 1);
    let values = match o {
        Overlay::SolidFraction => &gas.fields().solid_fraction_raw,
        _ => gas.pressure(),
    };
    let scale = match o {
        Overlay::SolidFraction => 0.6,
        _ => values.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300),
    };
    let (lo, hi) = match o {
        Overlay::SolidFraction => ([255.0, 255.0, 255.0], [120.0, 160.0, 230.0]),
        _ => ([255.0, 255.0, 255.0], [235.0, 110.0, 90.0]),
    };
    let mut base = [0usize; D];
    for k in 1..z {
        base[k] = ((0.5 * domain.size[k] / l).round() as usize).min(n[k] - 1);
    }
    let at = |i: usize, j: usize| {
        let mut c = base;
        c[0] = i.min(n[0] - 1);
        c[z] = j.min(n[z] - 1);
        values[grid.index(c)]
    };
    for py in 0..img.height {
        let zz = ((img.height - 1 - py) as f64 + 0.5) / s / l;
        let (j, fz) = (zz.floor() as usize, zz - zz.floor());
        for px in 0..img.width {
            let xx = (px as f64 + 0.5) / s / l;
            let (i, fx) = (xx.floor() as usize, xx - xx.floor());
            let v = (1.0 - fz) * ((1.0 - fx) * at(i, j) + fx * at(i + 1, j))
                + fz * ((1.0 - fx) * at(i, j + 1) + fx * at(i + 1, j + 1));
            let f = (v.abs() / scale).clamp(0.0, 1.0);
            let c = [0, 1, 2].map(|k| (lo[k] + f * (hi[k] - lo[k])).round() as u8);
            img.put(px, py, c);
        }
    }
}
