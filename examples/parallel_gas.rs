//! Threads and preconditioners on the paper's scenes (`paper/parallel.md`).
//!
//! For each scene and PCG preconditioner: build, run 1 τ, keep the state; then, alternating
//! 1 and 2 threads (`rounds` times), restore the state and run `steps` whole coupled steps on
//! a pool of that many threads, timing each stage inside the steps (deposit = halo + fields +
//! coefficients, pressure = the implicit step, acceleration = eq. 17, collisions). The state
//! after the steps is compared byte for byte across all runs of a preconditioner: the run
//! stops if the threads changed a bit.
//!
//! `cargo run --release --example parallel_gas [steps] [rounds] [scene ...]`
//! (default: 500 steps, 2 rounds, fluidized_bed_2d sedimentation_2d fluidized_bed_3d);
//! `SET=key=value` adds one scene override (e.g. `SET=gas.block_nodes=1300`).
mod common;

use common::{pool, timed_stages as timed};
use grainflow::scene;
use std::time::Duration;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let steps: u64 = args.first().and_then(|s| s.parse().ok()).unwrap_or(500);
    let rounds: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(2);
    let mut scenes: Vec<&str> = args.iter().skip(2).map(|s| s.as_str()).collect();
    if scenes.is_empty() {
        scenes = vec!["fluidized_bed_2d", "sedimentation_2d", "fluidized_bed_3d"];
    }
    println!(
        "scene,preconditioner,threads,round,ms_per_step,deposit_ms,pressure_ms,acceleration_ms,collisions_ms,\
         iterations_per_step,ns_per_grain_step"
    );
    for name in scenes {
        let text = std::fs::read_to_string(format!("{}/scenes/{name}.toml", env!("CARGO_MANIFEST_DIR"))).unwrap();
        let dim = scene::parse(&text, &[]).unwrap().dim;
        for pre in ["mic0", "block_mic0"] {
            match dim {
                2 => study::<2>(name, &text, pre, steps, rounds),
                _ => study::<3>(name, &text, pre, steps, rounds),
            }
        }
    }
}

fn study<const D: usize>(name: &str, text: &str, pre: &str, steps: u64, rounds: usize) {
    let mut overrides = vec![format!("gas.preconditioner=\"{pre}\"")];
    overrides.extend(std::env::var("SET").ok().map(|s| s.to_string()));
    let spec = scene::parse(text, &overrides).unwrap();
    let mut b = scene::build::<D>(&spec, std::path::Path::new(".")).unwrap();
    let warm = (1.0 / b.sim.dt).round() as u64;
    pool(2).install(|| b.sim.advance_steps(warm).unwrap());
    let start = b.sim.snapshot();
    let mut reference: Option<Vec<u8>> = None;
    for round in 0..rounds {
        for threads in [1, 2] {
            b.sim.restore(&start).unwrap();
            let (t, iterations) = pool(threads).install(|| timed(&mut b.sim, steps));
            let end = b.sim.snapshot();
            match &reference {
                None => reference = Some(end),
                Some(r) => assert!(r == &end, "{name} {pre}: {threads} threads changed the state"),
            }
            let ms = |d: Duration| d.as_secs_f64() * 1e3 / steps as f64;
            let total: Duration = t.iter().sum();
            println!(
                "{name},{pre},{threads},{round},{:.3},{:.3},{:.3},{:.3},{:.3},{:.2},{:.1}",
                ms(total),
                ms(t[0]),
                ms(t[1]),
                ms(t[2]),
                ms(t[3]),
                iterations as f64 / steps as f64,
                total.as_secs_f64() * 1e9 / (steps as f64 * b.sim.grains.len() as f64)
            );
        }
    }
}
