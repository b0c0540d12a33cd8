//! Sedimentation measurements (paper §III A; `docs/model.md` §14).
//!
//! Horizontal averages in rows of height `l`: the solid fraction
//! `φs(z) = c_D Σ_{i in row} V_i / (A l)` (the 2D area fraction mapped by 2/3, as the gas sees
//! it) and the mass-weighted mean vertical velocity `v(z)`. The settling velocity of a record:
//! drop rows slower than half the maximum speed (the settled bed), then of the rest drop rows
//! with density under 2/3 of the maximum (the clear gas above the front), and average the
//! remainder into one `(φs, v)` pair.

use crate::grains::Grains;
use crate::space::fraction_map;

/// Horizontal averages per row of height `dz`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Profile {
    /// Row height.
    pub dz: f64,
    /// Solid fraction φs per row (with the 2D 2/3 map).
    pub solid_fraction: Vec<f64>,
    /// Mean vertical grain velocity per row (mass-weighted; 0 where empty).
    pub velocity: Vec<f64>,
}

/// Rows of height `dz` over `[0, height)`, horizontal area `area`.
pub fn profile<const D: usize>(grains: &Grains<D>, height: f64, area: f64, dz: f64) -> Profile {
    let n = (height / dz).ceil().max(1.0) as usize;
    let mut m = vec![0.0; n];
    let mut mv = vec![0.0; n];
    let z = D - 1;
    for ((x, v), &mass) in grains.pos.iter().zip(&grains.vel).zip(&grains.mass) {
        let k = ((x[z] / dz).floor().max(0.0) as usize).min(n - 1);
        m[k] += mass;
        mv[k] += mass * v[z];
    }
    let c = fraction_map::<D>();
    Profile {
        dz,
        solid_fraction: m.iter().map(|&mk| c * mk / (area * dz)).collect(),
        velocity: m.iter().zip(&mv).map(|(&mk, &p)| if mk > 0.0 { p / mk } else { 0.0 }).collect(),
    }
}

/// The `(φs, v)` pair of one record by the paper's procedure; `None` if no row survives.
pub fn settling_point(p: &Profile) -> Option<(f64, f64)> {
    let vmax = p.velocity.iter().map(|v| v.abs()).fold(0.0, f64::max);
    if vmax == 0.0 {
        return None;
    }
    let moving: Vec<usize> = (0..p.velocity.len()).filter(|&k| p.velocity[k].abs() >= 0.5 * vmax).collect();
    let dmax = moving.iter().map(|&k| p.solid_fraction[k]).fold(0.0, f64::max);
    let kept: Vec<usize> = moving.into_iter().filter(|&k| p.solid_fraction[k] >= 2.0 / 3.0 * dmax).collect();
    if kept.is_empty() {
        return None;
    }
    let n = kept.len() as f64;
    let phi = kept.iter().map(|&k| p.solid_fraction[k]).sum::<f64>() / n;
    let v = kept.iter().map(|&k| p.velocity[k]).sum::<f64>() / n;
    Some((phi, v))
}

/// Height of the upper front: scanning down from the top, the first height where the
/// density reaches half the suspension density `reference` (linear interpolation).
pub fn front_height(p: &Profile, reference: f64) -> Option<f64> {
    crossing(p, 0.5 * reference)
}

/// The 10 %–90 % width of the upper front (in lengths), the front's sharpness.
pub fn front_width(p: &Profile, reference: f64) -> Option<f64> {
    Some(crossing(p, 0.1 * reference)? - crossing(p, 0.9 * reference)?)
}

fn crossing(p: &Profile, level: f64) -> Option<f64> {
    let s = &p.solid_fraction;
    for k in (1..s.len()).rev() {
        if s[k - 1] >= level && s[k] < level {
            // row centres at (k + 1/2) dz
            let t = (s[k - 1] - level) / (s[k - 1] - s[k]);
            return Some((k as f64 - 0.5 + t) * p.dz);
        }
    }
    None
}

/// Combine per-record points into the run's point (mean of φs and of v).
pub fn combine(points: &[(f64, f64)]) -> Option<(f64, f64)> {
    if points.is_empty() {
        return None;
    }
    let n = points.len() as f64;
    Some((points.iter().map(|p| p.0).sum::<f64>() / n, points.iter().map(|p| p.1).sum::<f64>() / n))
}

/// The paper's eq. 20: `u/U0 = −(1 − φs)³ / (φs (1 + φs))`.
pub fn paper_eq20(phi: f64) -> f64 {
    -(1.0 - phi).powi(3) / (phi * (1.0 + phi))
}

/// The speed eq. 8 gives at steady state against a closed bottom: `u/U0 = −(1 − φs)³ / φs`
/// (Darcy flux relative to the grains balances the grains' weight, volume flux zero).
pub fn model_consistent(phi: f64) -> f64 {
    -(1.0 - phi).powi(3) / phi
}
