//! Initial states: a dense uniform random mixture, a lattice, a poured and settled bed with
//! colour layers, or grains read from CSV.
//!
//! The random mixture is made by *growing radii*: grains are dropped uniformly at random with
//! their radii shrunk so that the fraction is small, then the radii are inflated in stages, each
//! followed by an overlap relaxation (Gauss–Seidel projection of every overlapping pair apart,
//! walls as hard constraints), until the target fraction is reached with every overlap below
//! `1e-10` of a diameter. Random sequential insertion jams near 0.55 (2D); growth reaches the
//! 0.75 area fraction (2D) and 0.55 volume fraction (3D) the sedimentation scenes need.

use crate::domain::Domain;
use crate::grains::Grains;
use crate::neighbors::VerletList;
use crate::rng::Rng;
use crate::space::{Vector, grain_measure};

/// Final overlap tolerance of the packing, as a fraction of the smaller diameter.
pub const PACKING_OVERLAP: f64 = 1e-10;

/// Relative radius margin of the last packing stage (see [`random_mixture`]).
const FINAL_MARGIN: f64 = 2e-3;

/// Over-relaxation `ω` of the overlap-removal sweep: each overlapping pair moves apart by
/// `ω δ/2` per grain (a nonlinear SOR; `ω = 1` removes the overlap exactly). Measured on the
/// fluidized bed's packing (18 104 discs at 0.75): sweeps to the final state 10 600 at `ω = 1`
/// with the old geometric tail to 1e-10, 5 000 with the final margin, 2 500 / 1 425 / 706 at
/// `ω = 1.3 / 1.6 / 1.8`.
const OVER_RELAXATION: f64 = 1.8;

/// An initial state that cannot be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InitError {
    /// The radius-growth packing did not remove the overlaps at this fraction.
    #[error(
        "grains.fraction = {fraction}: the packing relaxation did not converge (max overlap {overlap:.2e} of a diameter after {iters} sweeps); use a fraction ≤ {allowed}"
    )]
    PackingFailed {
        /// The fraction asked for.
        fraction: f64,
        /// The largest overlap left, in diameters.
        overlap: f64,
        /// Relaxation sweeps done.
        iters: usize,
        /// A fraction that packs.
        allowed: f64,
    },
}

/// Draw `count` diameters uniform in `[dmin, dmax]`.
pub fn diameters(rng: &mut Rng, count: usize, dmin: f64, dmax: f64) -> Vec<f64> {
    (0..count).map(|_| rng.range(dmin, dmax)).collect()
}

/// Uniform random mixture of grains with diameters `diam`, filling `[0, L_0) × … × [0, height)`
/// at the fraction `Σ V_i / (region measure)` implied by the inputs. Velocities zero.
pub fn random_mixture<const D: usize>(
    rng: &mut Rng,
    domain: &Domain<D>,
    diam: &[f64],
    height: f64,
) -> Result<Grains<D>, InitError> {
    let mut hi = domain.size;
    hi[D - 1] = height;
    let region: f64 = hi.iter().product();
    let total: f64 = diam.iter().map(|d| grain_measure::<D>(0.5 * d)).sum();
    let fraction = total / region;
    let mut pos: Vec<Vector<D>> = diam
        .iter()
        .map(|d| {
            Vector::<D>::from_fn(|k, _| {
                if domain.periodic[k] { rng.range(0.0, hi[k]) } else { rng.range(0.5 * d, hi[k] - 0.5 * d) }
            })
        })
        .collect();
    let radius_full: Vec<f64> = diam.iter().map(|d| 0.5 * d).collect();
    let mut radius = vec![0.0; diam.len()];
    // Fraction ladder: start at ≤ 0.2, grow by ≤ 0.02 of fraction per stage.
    let start = fraction.min(0.2);
    let stages = ((fraction - start) / 0.02).ceil().max(0.0) as usize + 1;
    let mut verlet = VerletList::<D>::new(0.3 * diam.iter().copied().fold(0.0, f64::max));
    for s in 0..stages {
        let f = if stages == 1 { fraction } else { start + (fraction - start) * s as f64 / (stages - 1) as f64 };
        let scale = (f / fraction).powf(1.0 / D as f64).min(1.0);
        for (r, rf) in radius.iter_mut().zip(&radius_full) {
            *r = rf * scale;
        }
        let failed = |(ov, iters)| InitError::PackingFailed {
            fraction,
            overlap: ov,
            iters,
            allowed: crate::space::max_random_fraction::<D>(),
        };
        if s + 1 < stages {
            relax(&mut pos, &radius, domain, &hi, &mut verlet, 1e-3, 20_000).map_err(failed)?;
        } else {
            // Final stage: relax grains inflated by FINAL_MARGIN to an overlap below half that
            // margin, which leaves every true pair separated (a geometric tail to 1e-10 would
            // take thousands of sweeps), then verify the true radii to PACKING_OVERLAP.
            let inflated: Vec<f64> = radius.iter().map(|r| r * (1.0 + FINAL_MARGIN)).collect();
            relax(&mut pos, &inflated, domain, &hi, &mut verlet, 0.5 * FINAL_MARGIN, 20_000).map_err(failed)?;
            relax(&mut pos, &radius, domain, &hi, &mut verlet, PACKING_OVERLAP, 20_000).map_err(failed)?;
        }
    }
    let mut g = Grains::with_capacity(diam.len());
    for (x, r) in pos.into_iter().zip(radius_full) {
        g.push(x, Vector::zeros(), r, 0);
    }
    Ok(g)
}

/// Push overlapping pairs apart until every overlap is below `tol` (fraction of the smaller
/// diameter). `hi` bounds the region along walled axes (periodic axes wrap on the domain).
fn relax<const D: usize>(
    pos: &mut [Vector<D>],
    radius: &[f64],
    domain: &Domain<D>,
    hi: &Vector<D>,
    verlet: &mut VerletList<D>,
    tol: f64,
    max_iters: usize,
) -> Result<(), (f64, usize)> {
    let rmax = radius.iter().copied().fold(0.0, f64::max);
    verlet.invalidate();
    let mut worst = f64::INFINITY;
    for it in 0..max_iters {
        verlet.update(domain, pos, radius, rmax);
        worst = 0.0f64;
        for &[i, j] in verlet.pairs() {
            let (i, j) = (i as usize, j as usize);
            let d = domain.delta(&pos[i], &pos[j]);
            let s = radius[i] + radius[j];
            let d2 = d.norm_squared();
            if d2 < s * s {
                let dist = d2.sqrt().max(1e-300);
                let ov = s - dist;
                worst = worst.max(ov / (2.0 * radius[i].min(radius[j])));
                // overshoot a little so the final state is strictly separated
                let push = d * ((0.5 * OVER_RELAXATION * ov + 0.25 * PACKING_OVERLAP * s) / dist);
                pos[i] -= push;
                pos[j] += push;
            }
        }
        for (x, &r) in pos.iter_mut().zip(radius) {
            for k in 0..D {
                if domain.periodic[k] {
                    continue;
                }
                let lo = r * (1.0 + PACKING_OVERLAP);
                let up = hi[k] - r * (1.0 + PACKING_OVERLAP);
                if x[k] < lo {
                    x[k] = lo;
                } else if x[k] > up {
                    x[k] = up;
                }
            }
            domain.wrap(x);
        }
        if worst < tol {
            return Ok(());
        }
        let _ = it;
    }
    Err((worst, max_iters))
}

/// Grains on a square (cubic) lattice of the given spacing, filling `[0, L) × … × [0, height)`
/// from the bottom, up to `count` grains, diameters from `diam`.
pub fn lattice<const D: usize>(domain: &Domain<D>, diam: &[f64], spacing: f64, height: f64) -> Grains<D> {
    let mut n = [0usize; D];
    for k in 0..D {
        let len = if k == D - 1 { height } else { domain.size[k] };
        n[k] = (len / spacing).floor().max(1.0) as usize;
    }
    let mut g = Grains::with_capacity(diam.len());
    let mut idx = [0usize; D];
    'outer: for &d in diam {
        let x = Vector::<D>::from_fn(|k, _| (idx[k] as f64 + 0.5) * spacing);
        g.push(x, Vector::zeros(), 0.5 * d, 0);
        for k in 0..D {
            idx[k] += 1;
            if idx[k] < n[k] {
                continue 'outer;
            }
            idx[k] = 0;
        }
        break;
    }
    g
}

/// Colour grains in `layers` horizontal layers of equal thickness between the lowest and the
/// highest grain, alternating tags 0 and 1 (the two-colour layers of the paper's Fig. 5).
pub fn colour_layers<const D: usize>(grains: &mut Grains<D>, layers: usize) {
    if grains.is_empty() || layers == 0 {
        return;
    }
    let z = D - 1;
    let (lo, hi) = grains.pos.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x[z]), b.max(x[z])));
    let h = ((hi - lo) / layers as f64).max(1e-12);
    for (t, x) in grains.tag.iter_mut().zip(&grains.pos) {
        let k = (((x[z] - lo) / h).floor() as usize).min(layers - 1);
        *t = (k % 2) as u32;
    }
}

/// Assign random velocities with each component normal of standard deviation `speed`, then
/// remove the mean momentum along periodic axes (so a periodic gas has zero total momentum).
pub fn thermalize<const D: usize>(grains: &mut Grains<D>, rng: &mut Rng, speed: f64, domain: &Domain<D>) {
    if speed == 0.0 {
        return;
    }
    for v in grains.vel.iter_mut() {
        *v = Vector::<D>::from_fn(|_, _| speed * rng.normal());
    }
    let m: f64 = grains.total_measure();
    let p = grains.momentum() / m;
    for v in grains.vel.iter_mut() {
        for k in 0..D {
            if domain.periodic.iter().all(|&b| b) || domain.periodic[k] {
                v[k] -= p[k];
            }
        }
    }
}
