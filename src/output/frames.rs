//! PNG frames of the grains, like the paper's Figs. 3 and 5: anti-aliased discs coloured by tag
//! inside the box's outline, with the time stamped in the corner; optionally over a background
//! of the solid fraction φs or the pressure P (`output.frame_overlay`). In 3D the central slice
//! y = L_y/2, each sphere drawn as its cross-section disc and the field on the central node
//! layer.

pub use super::image::Image;
use crate::domain::Domain;
use crate::gas::Gas;
use crate::grains::Grains;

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
    /// Pixels per lattice unit.
    pub pixels_per_length: f64,
    /// Stamp `t = … τ` in the upper left corner.
    pub time: Option<f64>,
    /// The node field drawn behind the discs.
    pub overlay: Overlay,
}

impl FrameStyle {
    /// Discs on white, no time stamp.
    pub fn plain(pixels_per_length: f64) -> Self {
        Self { pixels_per_length, time: None, overlay: Overlay::None }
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
