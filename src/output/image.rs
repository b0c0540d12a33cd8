//! An RGB image (the frames' and the figures' canvas): discs, blending, text in the embedded
//! font, PNG read and write.

use plotters::prelude::*;
use std::io::Write;
use std::sync::Once;

/// The font of every figure and frame: DejaVu Sans 2.37 (`assets/fonts/LICENSE`).
pub const FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// The family name [`FONT`] is registered under.
pub const FAMILY: &str = "sans-serif";

/// Register [`FONT`] with plotters (once per process; every drawing function here calls it).
pub fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        if plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_err() {
            panic!("the embedded font is a valid TrueType file");
        }
    });
}

/// An RGB image, rows top to bottom.
#[derive(Clone, Debug)]
pub struct Image {
    /// Pixels per row.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// `3 · width · height` bytes, R G B per pixel.
    pub rgb: Vec<u8>,
}

impl Image {
    /// A `width × height` image filled with `background`.
    pub fn new(width: usize, height: usize, background: [u8; 3]) -> Self {
        let mut rgb = Vec::with_capacity(width * height * 3);
        for _ in 0..width * height {
            rgb.extend_from_slice(&background);
        }
        Self { width, height, rgb }
    }

    /// Set pixel `(x, y)` to `c` (outside the image: nothing).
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
        register_font();
        let (w, h) = (self.width as u32, self.height as u32);
        let root = BitMapBackend::with_buffer(&mut self.rgb, (w, h)).into_drawing_area();
        let style = TextStyle::from((FAMILY, size).into_font()).color(&BLACK);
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

    /// Write the image as a PNG file.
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

    /// The image's PNG bytes.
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
