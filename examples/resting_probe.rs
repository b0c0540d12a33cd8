//! Scratch probe: a small dry settle with the resting solver, per-interval work.
use grainflow::collide::Collider;
use grainflow::scene;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let text = std::fs::read_to_string(&args[0]).unwrap();
    let sets: Vec<String> = args[1..].to_vec();
    let spec = scene::parse(&text, &sets).unwrap();
    let mut b = scene::build::<2>(&spec, std::path::Path::new(".")).unwrap();
    let env = |k: &str, d: f64| std::env::var(k).ok().and_then(|v| v.parse().ok()).unwrap_or(d);
    let cfg = grainflow::collide::RestingConfig {
        impact_factor: env("IMPACT", 4.0),
        tolerance: env("TOL", 3.0),
        max_sweeps: env("SWEEPS", 40.0) as u32,
        slop: env("SLOP", 2e-3),
        correction: env("BETA", 0.2),
        margin: env("MARGIN", 0.02),
    };
    if std::env::var("LEGACY").is_err() && std::env::var("KEEP").is_err() {
        b.sim.collider = Collider::TimeOfContact(grainflow::collide::TimeOfContact::new(0.8, 0.3).with_resting(cfg));
    }
    if let Ok(f) = std::env::var("STATE_IN") {
        let bytes = std::fs::read(f).unwrap();
        b.sim.load_state(&mut grainflow::persist::Decoder::new(&bytes)).unwrap();
    }
    let sim = &mut b.sim;
    let n = sim.grains.len() as f64;
    let per = (std::env::var("EVERY").ok().and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.5) / sim.dt).round() as u64;
    let weight = sim.grains.total_measure() * sim.gravity;
    println!("dt {:.3e} n {}", sim.dt, n);
    let every = per as f64 * sim.dt;
    for k in 0..(spec.run.duration / every).round() as u64 {
        let t0 = Instant::now();
        let (mut coll, mut it, mut upd, mut floor, mut maxsw, mut fresh, mut corr) =
            (0u64, 0u64, 0u64, 0.0, 0u64, 0u64, 0u64);
        for _ in 0..per {
            let s = sim.advance().unwrap();
            coll += s.collisions;
            it += s.iterations;
            floor += s.floor_impulse;
            if let Collider::TimeOfContact(t) = &sim.collider {
                if let Some(r) = t.resting() {
                    upd += r.stats.updates;
                    fresh += r.stats.new_contacts;
                    corr += r.stats.corrected;
                    maxsw = maxsw.max(r.stats.sweeps);
                }
            }
        }
        let w = t0.elapsed().as_secs_f64();
        let ke = sim.grains.kinetic_energy();
        let pe = sim.grains.potential_energy(sim.gravity);
        println!(
            "E {:.9e} t {:5.1} ns/gs {:7.1} coll/gs {:7.3} sweeps/step {:6.2} max {:3} upd/gs {:6.2} KE/PE {:.2e} floor/W {:.4} new/gs {:.4} corr/gs {:.4}",
            ke + pe,
            (k + 1) as f64 * every,
            w * 1e9 / (n * per as f64),
            coll as f64 / (n * per as f64),
            it as f64 / per as f64,
            maxsw,
            upd as f64 / (n * per as f64),
            ke / pe,
            floor / (per as f64 * sim.dt) / weight,
            fresh as f64 / (n * per as f64),
            corr as f64 / (n * per as f64)
        );
    }
    {
        let g = &sim.grains;
        let mut idx: Vec<usize> = (0..g.len()).collect();
        idx.sort_by(|&a, &b| (g.mass[b] * g.vel[b].norm_squared()).total_cmp(&(g.mass[a] * g.vel[a].norm_squared())));
        let ke = g.kinetic_energy();
        let mut acc = 0.0;
        for (r, &i) in idx.iter().enumerate().take(12) {
            acc += 0.5 * g.mass[i] * g.vel[i].norm_squared();
            println!(
                "#{r} grain {i}: z {:.3} x {:.3} v {:?} share so far {:.3}",
                g.pos[i][1],
                g.pos[i][0],
                g.vel[i].as_slice(),
                acc / ke
            );
        }
    }
    if let Ok(f) = std::env::var("STATE_OUT") {
        let mut e = grainflow::persist::Encoder::new();
        sim.save_state(&mut e);
        std::fs::write(f, &e.buf).unwrap();
    }
}
