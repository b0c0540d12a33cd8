//! Spatial order of the pressure discretisation (eq. 8) by a manufactured steady solution with
//! spatially varying permeability.
//!
//! On the unit box, walls everywhere except the open top (`P = 0`):
//!   P(x) = Π_{d<D-1} cos(π x_d) · cos(π z / 2)   (zero normal derivative on the walls, zero on top),
//!   φs(x) = 0.4 + 0.1 sin(x_0 + 2z + 0.3) (+ 0.05 sin(3 x_1) in 3D), inside (φmin, 1): no cutoff kink,
//!   κ = (1 - φs)³ / φs² (eq. 1), so κ varies by a factor ~3 over the box,
//!   q = -Pe⁻¹ ∇·(κ ∇P) = -Pe⁻¹ (κ ΔP + κ'(φs) ∇φs·∇P).
//! The steady state is reached by one backward-Euler step of length 1e12 (the storage term
//! `φ P / Δt` is then ~1e-12 of the others) solved by PCG to 1e-13, so the remaining error is the
//! spatial discretisation error. The lattice constant is halved three times.
//! Assertion: the error ratio per halving is ≥ 3.6 in the ΔV-weighted L2 and max norms
//! (order ≥ 1.85; second order gives 4).

use grainflow::domain::Domain;
use grainflow::gas::pressure::Preconditioner;
use grainflow::gas::{Gas, GasConfig, SolverConfig};
use grainflow::space::Vector;
use std::f64::consts::PI;

const PE: f64 = 1.0;

fn phi_s<const D: usize>(x: &Vector<D>) -> (f64, Vector<D>) {
    let z = x[D - 1];
    let arg = x[0] + 2.0 * z + 0.3;
    let mut v = 0.4 + 0.1 * arg.sin();
    let mut g = Vector::<D>::zeros();
    g[0] += 0.1 * arg.cos();
    g[D - 1] += 0.2 * arg.cos();
    if D == 3 {
        v += 0.05 * (3.0 * x[1]).sin();
        g[1] += 0.15 * (3.0 * x[1]).cos();
    }
    (v, g)
}

fn kappa(p: f64) -> (f64, f64) {
    let f = 1.0 - p;
    (f * f * f / (p * p), -3.0 * f * f / (p * p) - 2.0 * f * f * f / (p * p * p))
}

/// Exact P, ∇P and ΔP.
fn exact<const D: usize>(x: &Vector<D>) -> (f64, Vector<D>, f64) {
    let mut factors = [0.0; D];
    let mut derivs = [0.0; D];
    let mut wave = [0.0; D];
    for d in 0..D {
        let k = if d == D - 1 { 0.5 * PI } else { PI };
        factors[d] = (k * x[d]).cos();
        derivs[d] = -k * (k * x[d]).sin();
        wave[d] = k * k;
    }
    let p: f64 = factors.iter().product();
    let mut g = Vector::<D>::zeros();
    for d in 0..D {
        g[d] = derivs[d] * (0..D).filter(|&e| e != d).map(|e| factors[e]).product::<f64>();
    }
    let lap = -wave.iter().sum::<f64>() * p;
    (p, g, lap)
}

fn source<const D: usize>(x: &Vector<D>) -> f64 {
    let (ps, gps) = phi_s(x);
    let (k, dk) = kappa(ps);
    let (_, gp, lap) = exact(x);
    -(k * lap + dk * gps.dot(&gp)) / PE
}

fn errors<const D: usize>(lattice: f64) -> (f64, f64) {
    let domain = Domain::new(Vector::<D>::from_fn(|_, _| 1.0), [false; D]);
    let cfg = GasConfig {
        peclet: PE,
        lattice,
        solver: SolverConfig::Implicit {
            theta: 1.0,
            tolerance: 1e-13,
            max_iterations: 5000,
            preconditioner: Preconditioner::Mic0,
        },
        ..Default::default()
    };
    let mut gas = Gas::<D>::try_new(&domain, &cfg).unwrap();
    gas.set_solid_fraction(|x| phi_s(x).0);
    let grid = gas.grid().clone();
    let q: Vec<f64> = (0..grid.len()).map(|k| source(&grid.position(k))).collect();
    gas.try_step_with_source(0.0, 1e12, &q).unwrap();
    let (mut l2, mut vol, mut max) = (0.0, 0.0, 0.0f64);
    for k in 0..grid.len() {
        let e = gas.pressure()[k] - exact(&grid.position(k)).0;
        l2 += grid.control_volume(k) * e * e;
        vol += grid.control_volume(k);
        max = max.max(e.abs());
    }
    ((l2 / vol).sqrt(), max)
}

fn order_study<const D: usize>(lattices: &[f64]) {
    let errs: Vec<(f64, f64)> = lattices.iter().map(|&l| errors::<D>(l)).collect();
    for (i, w) in errs.windows(2).enumerate() {
        let (r2, rm) = (w[0].0 / w[1].0, w[0].1 / w[1].1);
        eprintln!(
            "{D}D l = {} → {}: L2 {:.3e} → {:.3e} (ratio {r2:.3}, order {:.3}); max {:.3e} → {:.3e} (ratio {rm:.3}, order {:.3})",
            lattices[i],
            lattices[i + 1],
            w[0].0,
            w[1].0,
            r2.log2(),
            w[0].1,
            w[1].1,
            rm.log2()
        );
        assert!(r2 >= 3.6, "{D}D L2 error ratio {r2}");
        assert!(rm >= 3.6, "{D}D max error ratio {rm}");
    }
}

#[test]
fn spatial_order_2d() {
    order_study::<2>(&[1.0 / 8.0, 1.0 / 16.0, 1.0 / 32.0, 1.0 / 64.0]);
}

#[test]
fn spatial_order_3d() {
    order_study::<3>(&[1.0 / 4.0, 1.0 / 8.0, 1.0 / 16.0, 1.0 / 32.0]);
}
