//! One coupled step of the paper's fluidized bed (scenes/fluidized_bed_2d.toml: 18 104 grains,
//! 61 × 85 nodes, bottom injection) and of its sedimentation (scenes/sedimentation_2d.toml:
//! 18 104 grains at φs ≈ 0.31, 61 × 93 nodes), split into its stages so that each one's share is
//! visible (issue #4): deposit (halo + node fields + pressure coefficients, eqs. 1, 13–16),
//! pressure step (eq. 8, the scene's implicit PCG), pressure acceleration on every grain
//! (eq. 17), and the grain step with collisions. `full` is `Simulation::advance`.
//!
//! Each scene runs 2 τ first, so gas is flowing and the collision bookkeeping is in its steady
//! state. Report: ns per grain-step = time per iteration / 18 104.

use criterion::{Criterion, criterion_group, criterion_main};
use grainflow::collide::CollisionBackend;
use grainflow::scene;
use std::hint::black_box;
use std::time::{Duration, Instant};

fn bed(name: &str) -> scene::Built<2> {
    let path = format!("{}/scenes/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(path).unwrap();
    let spec = scene::parse(&text, &[]).unwrap();
    let mut b = scene::build::<2>(&spec, std::path::Path::new(".")).unwrap();
    let steps = (2.0 / b.sim.dt).round() as u64;
    b.sim.advance_steps(steps).unwrap();
    b
}

/// The stages of `Simulation::advance`, in order.
#[derive(Clone, Copy, PartialEq)]
enum Stage {
    Deposit,
    Pressure,
    Acceleration,
    Collisions,
}

/// Run whole coupled steps, timing only `stage` (so each stage is measured in its real context:
/// the pressure solve starts from the previous step's field, the collisions from fresh forces).
fn timed_steps(sim: &mut grainflow::sim::Simulation<2>, stage: Stage, iters: u64) -> Duration {
    let mut spent = Duration::ZERO;
    for _ in 0..iters {
        let (t, dt, gravity, froude, step) = (sim.time(), sim.dt, sim.gravity, sim.froude, sim.step);
        let gas = sim.gas.as_mut().unwrap();
        let start = Instant::now();
        gas.deposit(&sim.grains);
        if stage == Stage::Deposit {
            spent += start.elapsed();
        }
        let start = Instant::now();
        black_box(gas.try_step(t, dt).unwrap());
        if stage == Stage::Pressure {
            spent += start.elapsed();
        }
        let start = Instant::now();
        gas.grain_acceleration_deposited(&mut sim.grains, froude);
        if stage == Stage::Acceleration {
            spent += start.elapsed();
        }
        let start = Instant::now();
        black_box(sim.collider.step(&mut sim.grains, &sim.domain, gravity, dt, step).unwrap());
        if stage == Stage::Collisions {
            spent += start.elapsed();
        }
        sim.step += 1;
    }
    spent
}

fn bench(c: &mut Criterion) {
    for name in ["fluidized_bed_2d", "sedimentation_2d"] {
        bench_scene(c, name);
    }
}

fn bench_scene(c: &mut Criterion, name: &str) {
    let mut b = bed(name);
    let sim = &mut b.sim;
    let mut g = c.benchmark_group(format!("coupled_step_{name}"));
    g.sample_size(20);
    g.bench_function("full", |bch| bch.iter(|| sim.advance().unwrap()));
    for (name, stage) in [
        ("deposit", Stage::Deposit),
        ("pressure", Stage::Pressure),
        ("acceleration", Stage::Acceleration),
        ("collisions", Stage::Collisions),
    ] {
        g.bench_function(name, |bch| bch.iter_custom(|iters| timed_steps(sim, stage, iters)));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
