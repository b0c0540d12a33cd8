//! Temporal order of the θ-scheme: backward Euler (θ = 1) first order, Crank–Nicolson (θ = ½)
//! second order.
//!
//! Manufactured forcing on the unit box (walls, open top): `P(x, t) = sin²(t) ψ(x)` with the
//! ψ and the varying φs, κ of `gas_mms_space.rs`, so
//! `q = φ ∂P/∂t - Pe⁻¹ ∇·(κ ∇P) = φ sin(2t) ψ - sin²(t) Pe⁻¹ ∇·(κ∇ψ)`, with `P(0) = 0` and
//! `q(0) = 0` (compatible start: no initial layer for Crank–Nicolson's undamped stiff modes).
//! The θ-weighted source `θ q(t + Δt) + (1 - θ) q(t)` is passed per step, as the façade requires
//! for the order. Errors are measured by self-convergence on a fixed lattice,
//! `e(Δt) = ‖P_Δt(T) - P_{Δt/2}(T)‖`, which removes the spatial error exactly (every run has the
//! same spatial operator) and isolates the time discretisation; the solver tolerance (1e-13) is far
//! below the smallest difference. Assertions: BE ratios within [1.8, 2.2] (order 1 ± 0.14),
//! CN ratios ≥ 3.6 (order ≥ 1.85). The observed orders are printed.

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

/// ψ and `∇·(κ ∇ψ)`.
fn psi<const D: usize>(x: &Vector<D>) -> (f64, f64) {
    let mut f = [0.0; D];
    let mut df = [0.0; D];
    let mut k2 = 0.0;
    for d in 0..D {
        let k = if d == D - 1 { 0.5 * PI } else { PI };
        f[d] = (k * x[d]).cos();
        df[d] = -k * (k * x[d]).sin();
        k2 += k * k;
    }
    let p: f64 = f.iter().product();
    let mut g = Vector::<D>::zeros();
    for d in 0..D {
        g[d] = df[d] * (0..D).filter(|&e| e != d).map(|e| f[e]).product::<f64>();
    }
    let (ps, gps) = phi_s(x);
    let a = 1.0 - ps;
    let kappa = a * a * a / (ps * ps);
    let dkappa = -3.0 * a * a / (ps * ps) - 2.0 * a * a * a / (ps * ps * ps);
    (p, kappa * (-k2 * p) + dkappa * gps.dot(&g))
}

fn run<const D: usize>(theta: f64, steps: usize, horizon: f64) -> Vec<f64> {
    let domain = Domain::new(Vector::<D>::from_fn(|_, _| 1.0), [false; D]);
    let cfg = GasConfig {
        peclet: PE,
        lattice: 1.0 / 8.0,
        solver: SolverConfig::Implicit {
            theta,
            tolerance: 1e-13,
            max_iterations: 5000,
            preconditioner: Preconditioner::Mic0,
        },
        ..Default::default()
    };
    let mut gas = Gas::<D>::try_new(&domain, &cfg).unwrap();
    gas.set_solid_fraction(|x| phi_s(x).0);
    let grid = gas.grid().clone();
    let phi: Vec<f64> = gas.fields().porosity.clone();
    let parts: Vec<(f64, f64)> = (0..grid.len()).map(|k| psi(&grid.position(k))).collect();
    let q_at = |t: f64, k: usize| phi[k] * (2.0 * t).sin() * parts[k].0 - t.sin().powi(2) * parts[k].1 / PE;
    let dt = horizon / steps as f64;
    let mut q = vec![0.0; grid.len()];
    for n in 0..steps {
        let t = n as f64 * dt;
        for (k, qk) in q.iter_mut().enumerate() {
            *qk = theta * q_at(t + dt, k) + (1.0 - theta) * q_at(t, k);
        }
        gas.try_step_with_source(t, dt, &q).unwrap();
    }
    gas.pressure().to_vec()
}

fn norm(a: &[f64], b: &[f64]) -> f64 {
    (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a.len() as f64).sqrt()
}

fn ratios<const D: usize>(theta: f64, coarsest: usize) -> Vec<f64> {
    let levels: Vec<Vec<f64>> = (0..5).map(|i| run::<D>(theta, coarsest << i, 1.0)).collect();
    let diffs: Vec<f64> = levels.windows(2).map(|w| norm(&w[0], &w[1])).collect();
    let ratios: Vec<f64> = diffs.windows(2).map(|w| w[0] / w[1]).collect();
    eprintln!(
        "{D}D θ = {theta}: self-convergence differences {:?}, observed orders {:?}",
        diffs.iter().map(|e| format!("{e:.3e}")).collect::<Vec<_>>(),
        ratios.iter().map(|r| format!("{:.3}", r.log2())).collect::<Vec<_>>()
    );
    ratios
}

#[test]
fn backward_euler_first_order_2d() {
    for r in ratios::<2>(1.0, 64) {
        assert!((1.8..=2.2).contains(&r), "BE ratio {r}");
    }
}

#[test]
fn crank_nicolson_second_order_2d() {
    for r in ratios::<2>(0.5, 8) {
        assert!(r >= 3.6, "CN ratio {r}");
    }
}

#[test]
fn backward_euler_first_order_3d() {
    for r in ratios::<3>(1.0, 64) {
        assert!((1.8..=2.2).contains(&r), "BE ratio {r}");
    }
}

#[test]
fn crank_nicolson_second_order_3d() {
    for r in ratios::<3>(0.5, 8) {
        assert!(r >= 3.6, "CN ratio {r}");
    }
}
