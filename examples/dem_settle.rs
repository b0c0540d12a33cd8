//! Dry 2D settle with the soft-sphere backend: 18 000 discs (diameters uniform in
//! [0.35, 0.5]) on a square lattice of spacing 0.5 in a 60 × 90 walled box collapse under
//! gravity 1 into a dense bed. Prints ns per grain-step.
//!
//! `cargo run --release --example dem_settle -- [steps=40000] [threads=1]`

use grainflow::collide::{CollisionBackend, SoftSphere, SoftSphereConfig};
use grainflow::domain::Domain;
use grainflow::rng::Rng;
use grainflow::scene::init::{diameters, lattice};
use grainflow::space::Vector;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let steps: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(40_000);
    let threads: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    #[cfg(feature = "parallel")]
    {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| run(steps, threads));
    }
    #[cfg(not(feature = "parallel"))]
    run(steps, threads);
}

fn run(steps: u64, threads: usize) {
    let domain = Domain::<2>::new(Vector::<2>::new(60.0, 90.0), [false, false]);
    let diam = diameters(&mut Rng::new(1), 18_000, 0.35, 0.5);
    let mut grains = lattice(&domain, &diam, 0.5, 75.0);
    let cfg = SoftSphereConfig {
        stiffness: 2e4,
        restitution: 0.8,
        // dt = 2.5e-4 is 19.5 sub-steps of the lightest pair's contact time: one sub-step.
        substeps_per_contact: 19.0,
        ..Default::default()
    };
    let mut b = SoftSphere::<2>::try_new(cfg).unwrap();
    let dt = 2.5e-4;
    println!(
        "{} grains, dt = {dt:e}, recommended sub-step {:.3e} ({} per step), {threads} thread(s)",
        grains.len(),
        b.recommended_substep(&grains),
        b.substeps(&grains, dt)
    );
    let t0 = Instant::now();
    let cpu0 = cpu_seconds();
    let mut last = t0;
    let mut contacts = 0;
    let mut max_ov = 0.0f64;
    for step in 0..steps {
        let st = b.step(&mut grains, &domain, 1.0, dt, step).expect("step failed");
        contacts = st.collisions;
        max_ov = max_ov.max(st.max_overlap);
        if (step + 1) % 5000 == 0 {
            let now = Instant::now();
            let ns = now.duration_since(last).as_secs_f64() * 1e9 / (5000.0 * grains.len() as f64);
            last = now;
            println!(
                "step {:>6}: {:.2} ns/grain-step, contacts {contacts}, KE {:.4e}, rebuilds {:?}",
                step + 1,
                ns,
                grains.kinetic_energy(),
                b.rebuilds()
            );
        }
    }
    let el = t0.elapsed().as_secs_f64();
    let ns = el * 1e9 / (steps as f64 * grains.len() as f64);
    let (pairs, blocks, span) = b.list_stats();
    println!("total {el:.2} s: {ns:.2} ns per grain-step over {steps} steps");
    if let (Some(a), Some(b)) = (cpu0, cpu_seconds()) {
        // On a shared machine the wall clock also counts the time other jobs held the core.
        let cpu = b - a;
        println!(
            "process CPU time {cpu:.2} s (user + system, all threads): {:.2} ns per grain-step",
            cpu * 1e9 / (steps as f64 * grains.len() as f64)
        );
    }
    println!(
        "contacts {contacts}, max overlap {max_ov:.4} of a diameter, pairs {pairs}, blocks {blocks}, span {span}, rebuilds/reorders {:?}",
        b.rebuilds()
    );
    let checksum: f64 = grains.pos.iter().map(|x| x[0] * 1.3 + x[1]).sum();
    println!("checksum {checksum:.12e}");
}

/// User + system CPU time of this process (all threads) from `/proc/self/stat` (Linux; fields
/// 14 and 15, in clock ticks of 1/100 s), or `None` elsewhere.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // The command name (field 2) may contain spaces; the fields after it start past ')'.
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let (utime, stime): (f64, f64) = (f.get(11)?.parse().ok()?, f.get(12)?.parse().ok()?);
    Some((utime + stime) / 100.0)
}
