//! Where a long sedimentation run spends its work: the 2D sedimentation scene is run to
//! `--warm` τ once with the elastic rule alone (state cached in `--state FILE`), then continued
//! for `--steps` steps with each collision variant — the elastic rule alone (`awake`), with
//! sleeping (`sleep`), resting contacts by contact dynamics (`contact_dynamics`; its impulses
//! start cold at the cached state, so the first steps rebuild the bed's load), and contact
//! dynamics with sleeping (`contact_dynamics_sleep`), all from the elastic rule's state; and the
//! scene as shipped (contact dynamics with sleeping) continued from its own 30 τ state (cached
//! in `FILE.scene`). Reported per
//! variant and per height band: collisions and resting-solve contact updates per grain-step,
//! median speed, the asleep fraction, and the wall time per grain-step.
//!
//! `cargo run --release --example dense_bed -- [--warm 30] [--steps 300] [--state /tmp/sed30.bin]`

mod common;
use grainflow::collide::Collider;
use grainflow::scene;
use std::time::Instant;

/// Tallies of one height band.
#[derive(Default)]
struct Band {
    collisions: u64,
    grains: usize,
    asleep: usize,
    speed: Vec<f64>,
    gas: Vec<f64>,
    updates: u64,
}

fn build(text: &str, sets: &[String]) -> scene::Built<2> {
    let spec = scene::parse(text, sets).unwrap();
    scene::build::<2>(&spec, std::path::Path::new(".")).unwrap()
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (mut warm, mut steps, mut state_path) = (30.0, 300u64, "/tmp/sed30.bin".to_string());
    let mut i = 0;
    while i < args.len() {
        match args[i].as_str() {
            "--warm" => warm = args[i + 1].parse().unwrap(),
            "--steps" => steps = args[i + 1].parse().unwrap(),
            "--state" => state_path = args[i + 1].clone(),
            a => panic!("unknown argument {a}"),
        }
        i += 2;
    }
    // the scene sets contact dynamics and sleeping; the warm-up and the first two variants use
    // the elastic rule
    let elastic = vec!["collisions.resting=collisions".to_string(), "collisions.sleep=false".to_string()];
    let text = std::fs::read_to_string(format!("{}/scenes/sedimentation_2d.toml", env!("CARGO_MANIFEST_DIR"))).unwrap();
    // a warm state per setting, cached: the elastic rule's, and the scene's own (contact
    // dynamics with sleeping, run so from the start)
    let warmed = |sets: &[String], path: &str| match std::fs::read(path) {
        Ok(s) => s,
        Err(_) => {
            let mut b = build(&text, sets);
            let t0 = Instant::now();
            b.sim.advance_steps((warm / b.sim.dt).round() as u64).unwrap();
            eprintln!("warm-up to {warm} τ ({sets:?}): {:.1} s", t0.elapsed().as_secs_f64());
            let e = b.sim.snapshot();
            std::fs::write(path, &e).unwrap();
            e
        }
    };
    let state = warmed(&elastic, &state_path);
    let scene_sets = vec!["collisions.resting=contact_dynamics".to_string(), "collisions.sleep=true".to_string()];
    let scene_state = warmed(&scene_sets, &format!("{state_path}.scene"));
    let variants: Vec<(&str, Vec<String>)> = vec![
        ("awake", elastic.clone()),
        ("sleep", vec!["collisions.resting=collisions".into(), "collisions.sleep=true".into()]),
        ("contact_dynamics", vec!["collisions.resting=contact_dynamics".into(), "collisions.sleep=false".into()]),
        ("contact_dynamics_sleep", vec!["collisions.resting=contact_dynamics".into(), "collisions.sleep=true".into()]),
        ("scene (contact dynamics with sleeping from the start)", scene_sets.clone()),
    ];
    for (name, sets) in variants {
        let own = sets == scene_sets && name.starts_with("scene");
        let mut b = build(&text, if own { &scene_sets } else { &elastic });
        b.sim.restore(if own { &scene_state } else { &state }).unwrap();
        if !own {
            b.sim.collider = build(&text, &sets).sim.collider;
        }
        let n = b.sim.grains.len();
        let resting = matches!(&b.sim.collider, Collider::TimeOfContact(t) if t.resting().is_some());
        if own {
            if let Collider::TimeOfContact(t) = &mut b.sim.collider {
                t.resting_mut().unwrap().tally_per_grain(n);
            }
        } else if resting {
            // 400 untallied steps rebuild the bed's load from the cold impulses
            b.sim.advance_steps(400).unwrap();
            if let Collider::TimeOfContact(t) = &mut b.sim.collider {
                t.resting_mut().unwrap().tally_per_grain(n);
            }
        }
        let bands = 10usize;
        let height = b.sim.domain.size[1];
        let mut c0 = vec![0u64; n];
        for (k, &id) in b.sim.grains.id.iter().enumerate() {
            c0[id as usize] = b.sim.grains.collisions[k];
        }
        let t0 = Instant::now();
        let mut colls = 0u64;
        let mut updates = 0u64;
        for _ in 0..steps {
            colls += b.sim.advance().unwrap().collisions;
            if let Collider::TimeOfContact(t) = &b.sim.collider {
                updates += t.resting().map_or(0, |r| r.stats.updates);
            }
        }
        let wall = t0.elapsed().as_secs_f64();
        println!(
            "{name}: {:.2} collisions and {:.2} contact updates per grain-step, {:.1} ns per grain-step, {} asleep",
            colls as f64 / (n as f64 * steps as f64),
            updates as f64 / (n as f64 * steps as f64),
            wall * 1e9 / (n as f64 * steps as f64),
            match &b.sim.collider {
                Collider::TimeOfContact(t) => t.sleeping(),
                _ => 0,
            }
        );
        let g = &b.sim.grains;
        let mut per: Vec<Band> = (0..bands).map(|_| Band::default()).collect();
        for k in 0..n {
            let p = &mut per[((g.pos[k][1] / height * bands as f64) as usize).min(bands - 1)];
            p.collisions += g.collisions[k] - c0[g.id[k] as usize];
            p.grains += 1;
            p.speed.push(g.vel[k].norm());
            p.gas.push(g.accel[k].norm() / b.sim.gravity);
            if let Collider::TimeOfContact(t) = &b.sim.collider {
                p.asleep += t.is_asleep(k) as usize;
                if let Some(u) = t.resting().and_then(|r| r.grain_updates.as_ref()) {
                    p.updates += u[k];
                }
            }
        }
        for (bi, p) in per.iter_mut().enumerate() {
            if p.grains == 0 {
                continue;
            }
            println!(
                "  band {:5.1}-{:5.1} l: {:5} grains, {:6.2} collisions + {:6.2} contact updates per grain-step, \
                 median speed {:.4}, median |a_gas|/g {:.3}, asleep {:.0} %",
                bi as f64 * height / bands as f64,
                (bi + 1) as f64 * height / bands as f64,
                p.grains,
                p.collisions as f64 / (p.grains as f64 * steps as f64),
                p.updates as f64 / (p.grains as f64 * steps as f64),
                common::median(&mut p.speed),
                common::median(&mut p.gas),
                100.0 * p.asleep as f64 / p.grains as f64
            );
        }
    }
}
