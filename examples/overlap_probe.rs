//! Diagnostic (issue 22, `paper/adaptive_scenes.md`): continue a 2D time-of-contact run from
//! its checkpoint (its sources carried on to `T_END`) and print, per output interval (0.25 τ),
//! the pair or wall contact with the largest overlap after a step; with one grain id, that
//! grain's wall overlap at the lid, velocity, gas acceleration and collisions at every step;
//! with two, the pair's. `GF_FIXED_DT=X` continues under the fixed dt `X` instead of the run's
//! adaptive one (the output times then counted here).
//!
//! `cargo run --release --example overlap_probe -- RUN_DIR T_END [ID [ID]]`
use grainflow::collide::Collider;
use grainflow::output::checkpoint;
use grainflow::output::resume::restore;
use std::path::Path;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let dir = Path::new(&args[1]);
    let t_end: f64 = args[2].parse().unwrap();
    let track: Option<(u32, u32)> = (args.len() > 4).then(|| (args[3].parse().unwrap(), args[4].parse().unwrap()));
    // one grain against the top wall: its history per step
    let grain: Option<u32> = (args.len() == 4).then(|| args[3].parse().unwrap());
    // the resolved scene ends its sources at its own duration: carry them on to `t_end`
    let text = std::fs::read_to_string(dir.join("scene.toml"))
        .unwrap()
        .replace(&format!("end = {:?}", loaded_end(dir)), &format!("end = {t_end:?}"));
    let spec = grainflow::scene::parse(&text, &[format!("run.duration={t_end}")]).unwrap();
    let loaded = checkpoint::read(dir).unwrap();
    let base = std::path::PathBuf::from(&loaded.header.base_dir);
    let mut built = grainflow::scene::build_for_restart::<2>(&spec, &base).unwrap();
    restore(&mut built, &loaded).unwrap();
    let sim = &mut built.sim;
    let d_min = sim.clock.as_ref().unwrap().cfg.d_min;
    // GF_FIXED_DT=X: continue under a fixed dt X instead (the clock dropped; time counted here)
    let fixed: Option<f64> = std::env::var("GF_FIXED_DT").ok().map(|s| s.parse().unwrap());
    let t0 = sim.time();
    let step0 = sim.step;
    if let Some(h) = fixed {
        sim.clock = None;
        sim.dt = h;
    }
    let now = |sim: &grainflow::sim::Simulation<2>| match fixed {
        Some(h) => t0 + (sim.step - step0) as f64 * h,
        None => sim.time(),
    };
    eprintln!("restored at t = {} step {}", sim.time(), sim.step);
    let mut worst = (0.0f64, 0u32, 0u32);
    let mut prev_count: Vec<u64> = Vec::new();
    while now(sim) < t_end - 1e-9 {
        let b = sim.dt_bound(d_min);
        let before = sim.grains.clone();
        let s = sim.advance().unwrap();
        if s.max_overlap > 0.005 {
            // the pair (or wall) that crossed δ: the flight from the state before the step
            let (g0, g1, dom, h) = (&before, &sim.grains, &sim.domain, sim.dt);
            let fly = |i: usize| {
                let mut acc = g1.accel[i];
                acc[1] -= sim.gravity;
                g0.pos[i] + g0.vel[i] * h + acc * (0.5 * h * h)
            };
            let Collider::TimeOfContact(toc) = &sim.collider else { panic!() };
            for &[i, j] in toc.verlet().pairs() {
                let (i, j) = (i as usize, j as usize);
                // slots are unchanged unless the step reordered the grains
                if g0.id[i] != g1.id[i] || g0.id[j] != g1.id[j] {
                    continue;
                }
                let (xi, xj) = (fly(i), fly(j));
                let dm = 2.0 * g0.radius[i].min(g0.radius[j]);
                let ov = (g0.radius[i] + g0.radius[j] - dom.delta(&xi, &xj).norm()) / dm;
                if ov > 0.005 {
                    let d0 = dom.delta(&g0.pos[i], &g0.pos[j]);
                    let gap0 = d0.norm() - g0.radius[i] - g0.radius[j];
                    let n = d0 / d0.norm();
                    let u = -(g0.vel[j] - g0.vel[i]).dot(&n);
                    println!(
                        "X t {:.4} step {} h {:.4e} bound {:.4e} {:?} ov {:.4} % gap0/d {:+.5} u {:+.4e} u*h/d {:.5} ids {} {}",
                        sim.time(),
                        sim.step,
                        h,
                        b.dt,
                        b.limit,
                        100.0 * ov,
                        gap0 / dm,
                        u,
                        u * h / dm,
                        g0.id[i],
                        g0.id[j]
                    );
                }
            }
        }
        let g = &sim.grains;
        let n = g.len();
        let mut slot = vec![0usize; n];
        for (i, &id) in g.id.iter().enumerate() {
            slot[id as usize] = i;
        }
        let Collider::TimeOfContact(toc) = &sim.collider else { panic!() };
        let dom = &sim.domain;
        // the largest overlap now over the Verlet pairs and the walls (ids; walls as u32::MAX - k)
        let mut best = (0.0f64, 0u32, 0u32);
        for &[i, j] in toc.verlet().pairs() {
            let (i, j) = (i as usize, j as usize);
            let d = dom.delta(&g.pos[i], &g.pos[j]).norm();
            let ov = (g.radius[i] + g.radius[j] - d) / (2.0 * g.radius[i].min(g.radius[j]));
            if ov > best.0 {
                best = (ov, g.id[i].min(g.id[j]), g.id[i].max(g.id[j]));
            }
        }
        for i in 0..n {
            for k in 0..2 {
                let lo = (g.radius[i] - g.pos[i][k]) / (2.0 * g.radius[i]);
                let hi = (g.pos[i][k] + g.radius[i] - dom.size[k]) / (2.0 * g.radius[i]);
                if lo > best.0 {
                    best = (lo, g.id[i], u32::MAX - 2 * k as u32);
                }
                if hi > best.0 {
                    best = (hi, g.id[i], u32::MAX - 2 * k as u32 - 1);
                }
            }
        }
        if best.0 > worst.0 {
            worst = best;
        }
        let counts: Vec<u64> = (0..n).map(|id| g.collisions[slot[id]]).collect();
        if let Some((a, bb)) = track {
            let (i, j) = (slot[a as usize], slot[bb as usize]);
            let dv = dom.delta(&g.pos[i], &g.pos[j]);
            let dist = dv.norm();
            let nrm = dv / dist;
            let ov = (g.radius[i] + g.radius[j] - dist) / (2.0 * g.radius[i].min(g.radius[j]));
            let un = (g.vel[j] - g.vel[i]).dot(&nrm);
            let an = (g.accel[j] - g.accel[i]).dot(&nrm);
            let ci = if prev_count.is_empty() { 0 } else { counts[a as usize] - prev_count[a as usize] };
            let cj = if prev_count.is_empty() { 0 } else { counts[bb as usize] - prev_count[bb as usize] };
            println!(
                "T {:.6} {} dt {:.4e} bound {:.4e} {:?} ov {:.5} un {:+.4e} an {:+.4e} coll {} {} pos_i {:.4} {:.4} v_i {:+.4} {:+.4} a_i {:+.3} {:+.3} pos_j {:.4} {:.4} v_j {:+.4} {:+.4} a_j {:+.3} {:+.3}",
                now(sim),
                sim.step,
                sim.dt,
                b.dt,
                b.limit,
                100.0 * ov,
                un,
                an,
                ci,
                cj,
                g.pos[i][0],
                g.pos[i][1],
                g.vel[i][0],
                g.vel[i][1],
                g.accel[i][0],
                g.accel[i][1],
                g.pos[j][0],
                g.pos[j][1],
                g.vel[j][0],
                g.vel[j][1],
                g.accel[j][0],
                g.accel[j][1],
            );
        }
        if let Some(a) = grain {
            let i = slot[a as usize];
            let top = g.pos[i][1] + g.radius[i] - dom.size[1];
            let c = if prev_count.is_empty() { 0 } else { counts[a as usize] - prev_count[a as usize] };
            println!(
                "G {:.6} {} dt {:.6e} bound {:.4e} {:?} top_ov {:+.6e} x {:.6} vx {:+.5e} vy {:+.5e} ax {:+.4} ay {:+.4} coll {}",
                now(sim),
                sim.step,
                sim.dt,
                b.dt,
                b.limit,
                top,
                g.pos[i][0],
                g.vel[i][0],
                g.vel[i][1],
                g.accel[i][0],
                g.accel[i][1],
                c
            );
        }
        prev_count = counts;
        let landed = match fixed {
            Some(h) => (sim.step - step0).is_multiple_of((0.25 / h).round() as u64),
            None => sim.clock.as_ref().unwrap().on_output(),
        };
        if landed {
            let (ov, a, bb) = worst;
            let desc = |id: u32| {
                let i = slot[id as usize];
                format!(
                    "id {id} r {:.4} pos ({:.4}, {:.4}) v ({:+.4}, {:+.4}) a ({:+.3}, {:+.3})",
                    g.radius[i], g.pos[i][0], g.pos[i][1], g.vel[i][0], g.vel[i][1], g.accel[i][0], g.accel[i][1]
                )
            };
            let other = if bb > u32::MAX - 4 { format!("wall {}", u32::MAX - bb) } else { desc(bb) };
            println!(
                "OUT t {:.3} step {} dt {:.4e} tally max {:.4} % worst-now {:.4} % : {} | {} | max-step-stat {:.4}",
                now(sim),
                sim.step,
                sim.dt,
                100.0 * sim.tally.max_overlap,
                100.0 * ov,
                desc(a),
                other,
                100.0 * s.max_overlap
            );
            worst = (0.0, 0, 0);
            sim.take_tally();
        }
    }
}

/// The run's duration (the resolved sources end there).
fn loaded_end(dir: &Path) -> f64 {
    let text = std::fs::read_to_string(dir.join("scene.toml")).unwrap();
    let spec = grainflow::scene::parse(&text, &[]).unwrap();
    spec.run.duration
}
