//! The three pressure backends agree on the same problem.
//!
//! 1. One θ-step (θ = 1 and ½) from the same non-trivial state: PCG (MIC(0), block MIC(0) over
//!    slabs of 100 nodes, IC(0), Jacobi) against
//!    the sparse Cholesky reference. The PCG stops at `‖r‖ ≤ tol ‖b‖`; the error is then bounded
//!    by `cond(M) tol ‖x‖` in the worst case, and `M = C/Δt + θA` here has a condition number
//!    ~10³, so the assertion is `‖P_pcg - P_direct‖ / ‖P_direct‖ ≤ 1e3 · tol` for tol = 1e-6 and
//!    1e-10 (the observed differences are printed; they scale with tol).
//! 2. The steady state under constant injection with an open top, reached by the explicit
//!    backend integrating in time and by one huge backward-Euler step of the implicit and direct
//!    backends: the same discrete solution of `A P = S`, to 1e-9 relative (explicit run to
//!    `e^{-25}` of its slowest mode; PCG at 1e-13).

use grainflow::domain::Domain;
use grainflow::gas::pressure::Preconditioner;
use grainflow::gas::{Gas, GasConfig, NodeRegion, SolverConfig, Source};
use grainflow::rng::Rng;
use grainflow::space::Vector;

fn bed<const D: usize>(x: &Vector<D>, rng: &mut Rng, height: f64) -> f64 {
    let base = if x[D - 1] < height { 0.5 } else { 0.1 };
    base + 0.05 * (2.0 * rng.uniform() - 1.0)
}

fn config(solver: SolverConfig, peclet: f64) -> GasConfig {
    // small blocks: several slabs even on these lattices, so the block preconditioner is tested
    let injection = vec![Source::constant(NodeRegion::BottomRow, 5.0)];
    GasConfig { peclet, solver, injection, block_nodes: 100, ..Default::default() }
}

fn gas_with<const D: usize>(domain: &Domain<D>, solver: SolverConfig, peclet: f64) -> Gas<D> {
    let mut gas = Gas::<D>::try_new(domain, &config(solver, peclet)).unwrap();
    let mut rng = Rng::new(42);
    let h = 0.5 * domain.size[D - 1];
    gas.set_solid_fraction(|x| bed(x, &mut rng, h));
    gas.set_pressure(|x| 1e-3 * (1.0 + (x[0] + 0.5 * x[D - 1]).sin()));
    gas
}

fn rel(a: &[f64], b: &[f64]) -> f64 {
    let d: f64 = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt();
    d / b.iter().map(|y| y * y).sum::<f64>().sqrt()
}

fn one_step<const D: usize>(size: Vector<D>) {
    let domain = Domain::new(size, [false; D]);
    for theta in [1.0, 0.5] {
        let mut direct = gas_with(&domain, SolverConfig::Direct { theta }, 2e-4);
        direct.try_step(0.0, 1e-3).unwrap();
        for tol in [1e-6, 1e-10] {
            for pre in [Preconditioner::Mic0, Preconditioner::BlockMic0, Preconditioner::Ic0, Preconditioner::Jacobi] {
                let solver =
                    SolverConfig::Implicit { theta, tolerance: tol, max_iterations: 5000, preconditioner: pre };
                let mut pcg = gas_with(&domain, solver, 2e-4);
                let stats = pcg.try_step(0.0, 1e-3).unwrap();
                let e = rel(pcg.pressure(), direct.pressure());
                eprintln!(
                    "{D}D θ = {theta} tol {tol:.0e} {pre:?}: {} iterations, ‖ΔP‖/‖P‖ = {e:.2e}",
                    stats.iterations
                );
                assert!(e <= 1e3 * tol, "{D}D θ = {theta} tol {tol} {pre:?}: difference {e}");
            }
        }
    }
}

#[cfg(feature = "direct")]
#[test]
fn implicit_matches_direct_step_2d() {
    one_step::<2>(Vector::<2>::new(20.0, 28.0));
}

#[cfg(feature = "direct")]
#[test]
fn implicit_matches_direct_step_3d() {
    one_step::<3>(Vector::<3>::new(8.0, 8.0, 12.0));
}

fn steady<const D: usize>(size: Vector<D>) {
    let domain = Domain::new(size, [false; D]);
    let pe = 1.0;
    let reference_solver = if cfg!(feature = "direct") {
        SolverConfig::Direct { theta: 1.0 }
    } else {
        SolverConfig::Implicit {
            theta: 1.0,
            tolerance: 1e-13,
            max_iterations: 5000,
            preconditioner: Preconditioner::Mic0,
        }
    };
    let mut reference = gas_with(&domain, reference_solver, pe);
    reference.try_step(0.0, 1e14).unwrap();
    let mut implicit = gas_with(
        &domain,
        SolverConfig::Implicit {
            theta: 1.0,
            tolerance: 1e-13,
            max_iterations: 5000,
            preconditioner: Preconditioner::Mic0,
        },
        pe,
    );
    implicit.try_step(0.0, 1e14).unwrap();
    let mut explicit = gas_with(&domain, SolverConfig::Explicit { max_substeps: 1_000_000 }, pe);
    // Slowest decay rate ≈ λ_min(C⁻¹A) ≥ κ_min π² / (4 L_z² φ_max Pe); run 25 e-folds.
    let kappa_min = (0.45f64).powi(3) / (0.55 * 0.55);
    let rate = kappa_min * std::f64::consts::PI.powi(2) / (4.0 * size[D - 1].powi(2) * pe);
    let horizon = 25.0 / rate;
    let steps = 200;
    for n in 0..steps {
        explicit.try_step(n as f64 * horizon / steps as f64, horizon / steps as f64).unwrap();
    }
    let ei = rel(implicit.pressure(), reference.pressure());
    let ee = rel(explicit.pressure(), reference.pressure());
    eprintln!(
        "{D}D steady state: implicit {ei:.2e}, explicit {ee:.2e} (explicit ran {horizon:.1} τ in {} sub-steps per step)",
        explicit.last_stats().substeps
    );
    assert!(ei <= 1e-9 && ee <= 1e-9, "{D}D steady: implicit {ei}, explicit {ee}");
}

#[test]
fn steady_state_agrees_2d() {
    steady::<2>(Vector::<2>::new(8.0, 12.0));
}

#[test]
fn steady_state_agrees_3d() {
    steady::<3>(Vector::<3>::new(4.0, 4.0, 6.0));
}
