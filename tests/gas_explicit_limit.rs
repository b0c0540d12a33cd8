//! The explicit backend never goes silently unstable: asked for a step past its stability limit
//! `h_max = min_k φ_k ΔV_k / Σ_f T_f` it sub-steps with `⌈Δt / h_max⌉` sub-steps (and the result
//! obeys the discrete maximum principle, which an unstable forward Euler step would violate),
//! or, if that exceeds `max_substeps`, refuses with `GasError::ExplicitSubstepCap` and leaves the
//! pressure untouched.

use grainflow::domain::Domain;
use grainflow::gas::{Gas, GasConfig, GasError, SolverConfig, TopBoundary};
use grainflow::rng::Rng;
use grainflow::space::Vector;

fn gas<const D: usize>(size: Vector<D>, cap: usize) -> Gas<D> {
    let domain = Domain::new(size, [false; D]);
    let cfg = GasConfig {
        top: TopBoundary::Closed,
        solver: SolverConfig::Explicit { max_substeps: cap },
        ..Default::default()
    };
    let mut gas = Gas::<D>::try_new(&domain, &cfg).unwrap();
    let mut rng = Rng::new(1);
    gas.set_solid_fraction(|x| if x[D - 1] < 3.0 { 0.5 + 0.05 * rng.uniform() } else { 0.1 });
    // Rough initial data: the grid-scale checkerboard is the mode forward Euler amplifies first.
    let mut rng = Rng::new(2);
    gas.set_pressure(|_| rng.range(-1.0, 1.0));
    gas
}

fn sub_steps<const D: usize>(size: Vector<D>) {
    let mut g = gas(size, 1_000_000);
    let limit = g.system().explicit_limit();
    // Paper values (Pe = 2e-4): the limit is a few 1e-6 τ.
    assert!(limit > 1e-7 && limit < 1e-4, "limit {limit}");
    let dt = 37.3 * limit;
    let (lo, hi) = g.pressure().iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &p| (a.min(p), b.max(p)));
    let s = g.try_step(0.0, dt).unwrap();
    assert_eq!(s.substeps, 38);
    assert!(s.substep <= s.stability_limit && (s.substep * 38.0 - dt).abs() < 1e-15 * dt);
    // Maximum principle: without sources every sub-step is a convex combination.
    for &p in g.pressure() {
        assert!(p >= lo - 1e-12 && p <= hi + 1e-12, "{p} outside [{lo}, {hi}]");
    }
    // A step at the limit takes one sub-step.
    let s = g.try_step(dt, 0.999 * limit).unwrap();
    assert_eq!(s.substeps, 1);
    eprintln!("{D}D: limit {limit:.3e} τ; Δt = 1e-3 τ needs {} sub-steps", (1e-3 / limit).ceil());
}

#[test]
fn sub_steps_past_the_limit_2d() {
    sub_steps::<2>(Vector::<2>::new(10.0, 8.0));
}

#[test]
fn sub_steps_past_the_limit_3d() {
    sub_steps::<3>(Vector::<3>::new(5.0, 5.0, 6.0));
}

fn refuses<const D: usize>(size: Vector<D>) {
    let mut g = gas(size, 50);
    let limit = g.system().explicit_limit();
    let before = g.pressure().to_vec();
    let dt = 1e-3;
    match g.try_step(0.0, dt) {
        Err(GasError::ExplicitSubstepCap { dt: d, limit: l, needed, cap }) => {
            assert_eq!(d, dt);
            assert_eq!(l, limit);
            assert_eq!(needed, (dt / limit).ceil() as usize);
            assert_eq!(cap, 50);
            let msg = GasError::ExplicitSubstepCap { dt: d, limit: l, needed, cap }.to_string();
            assert!(msg.contains("max_substeps") && msg.contains("implicit"), "{msg}");
        }
        other => panic!("expected a refusal, got {other:?}"),
    }
    assert_eq!(g.pressure(), &before[..], "a refused step must not touch P");
    assert_eq!(g.balance().steps, 0);
}

#[test]
fn refuses_past_the_cap_2d() {
    refuses::<2>(Vector::<2>::new(10.0, 8.0));
}

#[test]
fn refuses_past_the_cap_3d() {
    refuses::<3>(Vector::<3>::new(5.0, 5.0, 6.0));
}
