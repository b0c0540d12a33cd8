//! The gas ledger closes to round-off.
//!
//! 1. Closed box, frozen grains (a random packing with random velocities: `∇·u ≠ 0` node by node
//!    but its sum vanishes), injection during part of the run: `∫φP = Σ ΔV φ P` changes by
//!    exactly the injected volume, relative 1e-12, for each backend. Round-off: a few hundred
//!    steps of sums over ~10³ nodes of terms of the size of the injection per step, i.e.
//!    ~1e-16 · √(steps · nodes) ≈ 1e-14 relative; 1e-12 leaves margin. The implicit backends meet
//!    it at any solver tolerance thanks to the conservation shift (here 1e-6 on purpose).
//! 2. Open top, injection and removal, grains moving and re-deposited every step (φ, κ, u change
//!    every step): `stored + removed + left - injected - displaced` ≤ 1e-10 of the largest entry.

use grainflow::domain::Domain;
use grainflow::gas::pressure::Preconditioner;
use grainflow::gas::{Gas, GasConfig, NodeRegion, SolverConfig, Source, TopBoundary};
use grainflow::grains::Grains;
use grainflow::rng::Rng;
use grainflow::scene::init::{diameters, random_mixture, thermalize};
use grainflow::space::Vector;

fn solvers() -> Vec<SolverConfig> {
    let mut v = vec![
        SolverConfig::Explicit { max_substeps: 100_000 },
        SolverConfig::Implicit {
            theta: 1.0,
            tolerance: 1e-6,
            max_iterations: 500,
            preconditioner: Preconditioner::Mic0,
        },
        SolverConfig::Implicit {
            theta: 0.5,
            tolerance: 1e-6,
            max_iterations: 500,
            preconditioner: Preconditioner::Ic0,
        },
    ];
    if cfg!(feature = "direct") {
        v.push(SolverConfig::Direct { theta: 1.0 });
    }
    v
}

fn packing<const D: usize>(domain: &Domain<D>, count: usize, seed: u64) -> Grains<D> {
    let mut rng = Rng::new(seed);
    let d = diameters(&mut rng, count, 0.35, 0.5);
    let mut g = random_mixture(&mut rng, domain, &d, domain.size[D - 1]).unwrap();
    thermalize(&mut g, &mut rng, 1.0, domain);
    g
}

fn closed_box<const D: usize>(size: Vector<D>, count: usize) {
    let domain = Domain::new(size, [false; D]);
    let grains = packing(&domain, count, 3);
    let mut hi = vec![3; D];
    hi[D - 1] = 2;
    let injection = vec![
        Source { region: NodeRegion::BottomRow, rate: 2.0, t_start: 0.0, t_end: 0.0305 },
        Source { region: NodeRegion::Box { lo: vec![1; D], hi }, rate: 0.7, t_start: 0.01, t_end: 1.0 },
    ];
    for solver in solvers() {
        let cfg = GasConfig { top: TopBoundary::Closed, solver, injection: injection.clone(), ..Default::default() };
        let mut gas = Gas::<D>::try_new(&domain, &cfg).unwrap();
        gas.deposit(&grains);
        let before = gas.stored_gas();
        let dt = 1e-3;
        for n in 0..60 {
            gas.try_step(n as f64 * dt, dt).unwrap();
        }
        let b = gas.balance();
        let expected = 2.0 * 0.0305 + 0.7 * 0.05;
        assert!((b.injected - expected).abs() < 1e-15 * 60.0, "{solver:?}: injected {} vs {expected}", b.injected);
        let change = gas.stored_gas() - before;
        let rel = (change - b.injected).abs() / b.injected;
        eprintln!(
            "{D}D closed {solver:?}: Δ∫φP = {change:.15e}, injected {:.15e}, rel {rel:.2e}, ledger {:.2e}",
            b.injected,
            b.relative_residual()
        );
        assert!(rel <= 1e-12, "{D}D {solver:?}: ∫φP changed by {change}, injected {}", b.injected);
        assert!(b.relative_residual() <= 1e-12);
        assert_eq!(b.left, 0.0);
    }
}

#[test]
fn closed_box_2d() {
    closed_box::<2>(Vector::<2>::new(12.0, 16.0), 1000);
}

#[test]
fn closed_box_3d() {
    closed_box::<3>(Vector::<3>::new(6.0, 6.0, 8.0), 2500);
}

/// Move grains ballistically with specular walls (no collisions needed for the ledger).
fn drift<const D: usize>(grains: &mut Grains<D>, domain: &Domain<D>, dt: f64) {
    for i in 0..grains.len() {
        let r = grains.radius[i];
        grains.pos[i] += grains.vel[i] * dt;
        for d in 0..D {
            let (lo, hi) = (r, domain.size[d] - r);
            if grains.pos[i][d] < lo {
                grains.pos[i][d] = 2.0 * lo - grains.pos[i][d];
                grains.vel[i][d] = grains.vel[i][d].abs();
            } else if grains.pos[i][d] > hi {
                grains.pos[i][d] = 2.0 * hi - grains.pos[i][d];
                grains.vel[i][d] = -grains.vel[i][d].abs();
            }
        }
    }
}

fn coupled<const D: usize>(size: Vector<D>, count: usize) {
    let domain = Domain::new(size, [false; D]);
    for solver in solvers() {
        let mut grains = packing(&domain, count, 9);
        let cfg = GasConfig {
            solver,
            injection: vec![Source::constant(NodeRegion::BottomRow, 3.0)],
            removal: vec![Source {
                region: NodeRegion::Rows { from: 2, to: 3 },
                rate: 0.5,
                t_start: 0.02,
                t_end: 0.04,
            }],
            ..Default::default()
        };
        let mut gas = Gas::<D>::try_new(&domain, &cfg).unwrap();
        let dt = 1e-3;
        for n in 0..60 {
            gas.deposit(&grains);
            gas.try_step(n as f64 * dt, dt).unwrap();
            gas.grain_acceleration(&mut grains, 1.0);
            drift(&mut grains, &domain, dt);
        }
        let b = gas.balance();
        eprintln!("{D}D coupled {solver:?}: {b:?}, relative residual {:.2e}", b.relative_residual());
        assert!(b.left > 0.0 && b.removed > 0.0 && b.displaced != 0.0);
        assert!(b.relative_residual() <= 1e-10, "{D}D {solver:?}: {b:?}");
    }
}

#[test]
fn coupled_moving_grains_2d() {
    coupled::<2>(Vector::<2>::new(12.0, 16.0), 1000);
}

#[test]
fn coupled_moving_grains_3d() {
    coupled::<3>(Vector::<3>::new(6.0, 6.0, 8.0), 2500);
}
