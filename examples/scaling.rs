//! One and two threads on 2D and 3D × both collision backends × dry and gas (`paper/scaling.md`).
//!
//! For each case: build the scene (as shipped, with the overrides listed), take `warm` steps,
//! keep the state; then, alternating 1 and 2 threads (`rounds` times), restore the state and
//! time `steps` whole steps on a pool of that many threads, stage by stage (deposit = halo +
//! fields + coefficients, pressure = the implicit step, acceleration = eq. 17, collisions =
//! the collision backend's step). The state after the steps is compared byte for byte across
//! every run of a case: the study stops if the threads changed a bit.
//!
//! From the medians over the rounds, each stage's serial fraction follows from Amdahl's law
//! on 2 threads, `T₂ = T₁ (s + (1 − s)/2)` ⇒ `s = 2 T₂/T₁ − 1` (clamped to [0, 1]); the whole
//! step's `s` is the stages' weighted by their 1-thread times, and the projection to `p`
//! cores is `S(p) = 1 / (s + (1 − s)/p)`. On a machine shared with other work the 2-thread
//! times (and so `s`) are pessimistic: say the load with the figures.
//!
//! `cargo run --release --example scaling [steps] [rounds] [case ...]`
//! (default 300 steps, 3 rounds, every case; cases: fb2_toc fb2_soft dry2_toc dry2_soft
//! fb3_toc fb3_soft dry3_toc dry3_soft). Prints a CSV row per run, then the markdown tables.
mod common;
use common::{pool, timed_stages as timed};
use grainflow::collide::CollisionBackend;
use grainflow::scene;

/// A case: name, scene file, overrides.
const CASES: [(&str, &str, &[&str]); 8] = [
    ("fb2_toc", "fluidized_bed_2d", &[]),
    ("fb2_soft", "fluidized_bed_2d", &["collisions.backend=\"soft_sphere\""]),
    ("dry2_toc", "dry_settle_2d", &["collisions.resting=\"collisions\""]),
    ("dry2_soft", "dry_settle_2d", &["collisions.backend=\"soft_sphere\""]),
    ("fb3_toc", "fluidized_bed_3d", &[]),
    ("fb3_soft", "fluidized_bed_3d", &["collisions.backend=\"soft_sphere\""]),
    ("dry3_toc", "dry_settle_3d", &["collisions.resting=\"collisions\""]),
    ("dry3_soft", "dry_settle_3d", &["collisions.backend=\"soft_sphere\""]),
];

const STAGES: [&str; 4] = ["deposit", "pressure", "acceleration", "collisions"];

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let steps: u64 = args.first().and_then(|s| s.parse().ok()).unwrap_or(300);
    let rounds: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(3);
    let wanted: Vec<&str> = args.iter().skip(2).map(|s| s.as_str()).collect();
    println!("case,grains,threads,round,ms_per_step,deposit_ms,pressure_ms,acceleration_ms,collisions_ms");
    let mut results = Vec::new();
    for (case, file, overrides) in CASES {
        if !wanted.is_empty() && !wanted.contains(&case) {
            continue;
        }
        let text = std::fs::read_to_string(format!("{}/scenes/{file}.toml", env!("CARGO_MANIFEST_DIR"))).unwrap();
        let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
        let spec = scene::parse(&text, &overrides).unwrap();
        let r = match spec.dim {
            2 => study::<2>(case, &spec, steps, rounds),
            _ => study::<3>(case, &spec, steps, rounds),
        };
        results.push((case, r));
    }
    println!();
    println!("| case | grains | 1 thread ms/step | 2 threads ms/step | 1 → 2 | serial fraction s | S(16) | S(64) |");
    println!("|---|---|---|---|---|---|---|---|");
    for (case, r) in &results {
        let (t1, t2) = (r.one.iter().sum::<f64>(), r.two.iter().sum::<f64>());
        let s = serial_step(&r.one, &r.two);
        println!(
            "| {case} | {} | {t1:.3} | {t2:.3} | {:.2}× | {s:.2} | {:.1}× | {:.1}× |",
            r.grains,
            t1 / t2,
            amdahl(s, 16.0),
            amdahl(s, 64.0)
        );
    }
    println!();
    println!("| case | stage | 1 thread ms | 2 threads ms | share of the 1-thread step | serial fraction s |");
    println!("|---|---|---|---|---|---|");
    for (case, r) in &results {
        let t1: f64 = r.one.iter().sum();
        for k in 0..4 {
            if r.one[k] < 1e-4 {
                continue;
            }
            println!(
                "| {case} | {} | {:.3} | {:.3} | {:.0} % | {:.2} |",
                STAGES[k],
                r.one[k],
                r.two[k],
                100.0 * r.one[k] / t1,
                serial(r.one[k], r.two[k])
            );
        }
    }
}

/// Median stage times (ms per step) on 1 and 2 threads.
struct Result {
    grains: usize,
    one: [f64; 4],
    two: [f64; 4],
}

fn serial(t1: f64, t2: f64) -> f64 {
    (2.0 * t2 / t1 - 1.0).clamp(0.0, 1.0)
}

/// The step's serial fraction: the stages' own, weighted by their 1-thread times.
fn serial_step(one: &[f64; 4], two: &[f64; 4]) -> f64 {
    let t1: f64 = one.iter().sum();
    (0..4).filter(|&k| one[k] > 0.0).map(|k| serial(one[k], two[k]) * one[k]).sum::<f64>() / t1
}

fn amdahl(s: f64, p: f64) -> f64 {
    1.0 / (s + (1.0 - s) / p)
}

fn study<const D: usize>(case: &str, spec: &scene::SceneSpec, steps: u64, rounds: usize) -> Result {
    let mut b = scene::build::<D>(spec, std::path::Path::new(".")).unwrap();
    let warm = steps.min(200);
    pool(2).install(|| b.sim.advance_steps(warm).unwrap());
    let start = b.sim.snapshot();
    let mut reference: Option<Vec<u8>> = None;
    let mut times: [Vec<[f64; 4]>; 2] = [Vec::new(), Vec::new()];
    for round in 0..rounds {
        for threads in [1, 2] {
            b.sim.restore(&start).unwrap();
            // the same neighbour lists for every run: a restored simulation keeps the lists of
            // its last run, whose rebuild schedule would differ from the first's (a resume
            // builds the scene afresh); the cases carry no contact impulses that this drops
            b.sim.collider.invalidate();
            let t = pool(threads).install(|| timed(&mut b.sim, steps).0);
            let end = b.sim.snapshot();
            match &reference {
                None => reference = Some(end),
                Some(r) => assert!(r == &end, "{case}: {threads} threads changed the state"),
            }
            let ms = t.map(|d| d.as_secs_f64() * 1e3 / steps as f64);
            println!(
                "{case},{},{threads},{round},{:.4},{:.4},{:.4},{:.4},{:.4}",
                b.sim.grains.len(),
                ms.iter().sum::<f64>(),
                ms[0],
                ms[1],
                ms[2],
                ms[3]
            );
            times[threads - 1].push(ms);
        }
    }
    let med =
        |v: &Vec<[f64; 4]>| std::array::from_fn(|k| common::median(&mut v.iter().map(|t| t[k]).collect::<Vec<_>>()));
    Result { grains: b.sim.grains.len(), one: med(&times[0]), two: med(&times[1]) }
}
