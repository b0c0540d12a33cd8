//! PNG frames of the grains: 2D discs coloured by tag (the look of the paper's Figs. 3 and 5);
//! in 3D the central slice y = L_y/2, each sphere drawn as its cross-section disc.

use crate::domain::Domain;
use crate::grains::Grains;
use std::io::Write;

/// An RGB image.
#[derive(Clone, Debug)]
pub struct Image {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<u8>,
}

/// Colours by tag (tag 0: near-black as in Fig. 3; tag 1: the second layer colour of Fig. 5).
pub const PALETTE: [[u8; 3]; 4] = [[35, 35, 40], [222, 120, 40], [60, 110, 200], [60, 160, 80]];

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

    /// Fill a disc; `(cx, cy)` in pixels with y pointing up.
    pub fn disc(&mut self, cx: f64, cy: f64, r: f64, c: [u8; 3]) {
        let h = self.height as f64;
        let (x0, x1) = ((cx - r).floor().max(0.0) as usize, (cx + r).ceil().max(0.0) as usize);
        let (y0, y1) = ((cy - r).floor().max(0.0) as usize, (cy + r).ceil().max(0.0) as usize);
        for py in y0..=y1.min(self.height.saturating_sub(1) + 1) {
            for px in x0..=x1 {
                let dx = px as f64 + 0.5 - cx;
                let dy = py as f64 + 0.5 - cy;
                if dx * dx + dy * dy <= r * r && (py as f64) < h {
                    self.put(px, self.height - 1 - py, c);
                }
            }
        }
    }

    /// Paste `other` with its top-left corner at `(x, y)`.
    pub fn blit(&mut self, other: &Image, x: usize, y: usize) {
        for j in 0..other.height {
            for i in 0..other.width {
                let k = 3 * (j * other.width + i);
                self.put(x + i, y + j, [other.rgb[k], other.rgb[k + 1], other.rgb[k + 2]]);
            }
        }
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

/// Render the grains. Horizontal axis: x; vertical axis: the last (z).
pub fn render<const D: usize>(grains: &Grains<D>, domain: &Domain<D>, pixels_per_length: f64) -> Image {
    let z = D - 1;
    let s = pixels_per_length;
    let w = (domain.size[0] * s).ceil() as usize;
    let h = (domain.size[z] * s).ceil() as usize;
    let mut img = Image::new(w.max(1), h.max(1), [255, 255, 255]);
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
    img
}
