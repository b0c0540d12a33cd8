//! "Skip what a scene doesn't need", measured (issue 8, point 5); writes `paper/skip.md`.
//!
//! - A dry scene (no `[gas]`) builds no grid (`sim.gas.is_none()`) and `Simulation::advance`
//!   costs the same as calling the collision backend's `step` directly on the same state.
//! - A gas-only scene (no `[grains]`) holds no grains and runs the pressure alone: no deposit,
//!   no collider; `advance` costs the same as `Gas::try_step`.
//!
//! Two identical simulations (same scene, same seed) are stepped in alternating blocks, one
//! through `advance`, one through the bare stage, so that the load of the shared machine hits
//! both alike; the table gives the best block of each (load only adds time).
//!
//! ```sh
//! cargo run --release --example skip_unneeded
//! ```

mod common;

use common::stability as harness;

use grainflow::collide::CollisionBackend;
use grainflow::scene::{self, Built};
use std::fmt::Write as _;
use std::time::Instant;

fn build<const D: usize>(text: &str) -> Built<D> {
    let spec = scene::parse(text, &[]).expect("scene parses");
    scene::build::<D>(&spec, std::path::Path::new(env!("CARGO_MANIFEST_DIR"))).expect("scene builds")
}

/// Best (the minimum) of the blocks: the load of the shared machine only ever adds time.
fn best(v: Vec<f64>) -> f64 {
    v.into_iter().fold(f64::INFINITY, f64::min)
}

struct Pair {
    what: String,
    units: usize,
    unit: &'static str,
    via_advance: f64,
    bare: f64,
    bare_name: &'static str,
}

/// Dry scene: `advance` vs the collider's `step`; returns ns per grain-step for both.
fn dry<const D: usize>(text: &str, blocks: usize, steps: u64) -> Pair {
    let mut a = build::<D>(text).sim;
    let mut b = build::<D>(text).sim;
    assert!(a.gas.is_none() && b.gas.is_none(), "a dry scene allocates no grid");
    let n = a.grains.len();
    let (mut ta, mut tb) = (Vec::new(), Vec::new());
    for blk in 0..blocks + 1 {
        let t = Instant::now();
        for _ in 0..steps {
            a.advance().expect("dry step");
        }
        let da = t.elapsed().as_secs_f64();
        let t = Instant::now();
        for _ in 0..steps {
            let s = b.step;
            b.collider.step(&mut b.grains, &b.domain, b.gravity, b.dt, s).expect("collider step");
            b.step += 1;
        }
        let db = t.elapsed().as_secs_f64();
        if blk > 0 {
            // block 0 warms up (first Verlet builds, reordering)
            ta.push(da);
            tb.push(db);
        }
    }
    assert_eq!(a.grains.pos, b.grains.pos, "both paths compute the same trajectory");
    let per = |t: f64| t * 1e9 / (steps as f64 * n as f64);
    Pair {
        what: format!("dry {D}D settling bed ({})", a.collider.name()),
        units: n,
        unit: "grain",
        via_advance: per(best(ta)),
        bare: per(best(tb)),
        bare_name: "collider.step",
    }
}

/// Gas-only scene: `advance` vs `Gas::try_step`; ns per node-step.
fn gas_only<const D: usize>(text: &str, blocks: usize, steps: u64) -> (Pair, f64) {
    let mut a = build::<D>(text).sim;
    let mut b = build::<D>(text).sim;
    assert!(a.grains.is_empty(), "a gas-only scene holds no grains");
    let nodes = a.gas.as_ref().expect("gas").grid().len();
    let (mut ta, mut tb, mut tc) = (Vec::new(), Vec::new(), Vec::new());
    let mut c = build::<D>(text).sim;
    for blk in 0..blocks + 1 {
        let t = Instant::now();
        for _ in 0..steps {
            a.advance().expect("gas step");
        }
        let da = t.elapsed().as_secs_f64();
        let t = Instant::now();
        for _ in 0..steps {
            let time = b.time();
            b.gas.as_mut().unwrap().try_step(time, b.dt).expect("pressure step");
            b.step += 1;
        }
        let db = t.elapsed().as_secs_f64();
        // what `advance` did before gas-only scenes skipped the deposit: deposit (of no
        // grains) every step, which also forced the implicit backend to refactor
        let t = Instant::now();
        for _ in 0..steps {
            let time = c.time();
            let g = c.gas.as_mut().unwrap();
            g.deposit(&c.grains);
            g.try_step(time, c.dt).expect("pressure step");
            c.step += 1;
        }
        let dc = t.elapsed().as_secs_f64();
        if blk > 0 {
            ta.push(da);
            tb.push(db);
            tc.push(dc);
        }
    }
    assert_eq!(a.gas.as_ref().unwrap().pressure(), b.gas.as_ref().unwrap().pressure());
    let bal = a.gas.as_ref().unwrap().balance().relative_residual();
    assert!(bal <= 1e-10, "gas ledger {bal}");
    let per = |t: f64| t * 1e9 / (steps as f64 * nodes as f64);
    let name = a.gas.as_ref().unwrap().last_stats().backend;
    (
        Pair {
            what: format!("gas-only {D}D box ({name})"),
            units: nodes,
            unit: "node",
            via_advance: per(best(ta)),
            bare: per(best(tb)),
            bare_name: "gas.try_step",
        },
        per(best(tc)),
    )
}

/// The coupled scene for reference: ns per grain-step of `advance`.
fn coupled<const D: usize>(text: &str, steps: u64) -> (usize, f64) {
    let mut s = build::<D>(text).sim;
    s.advance_steps(20).unwrap();
    let t = Instant::now();
    s.advance_steps(steps).unwrap();
    (s.grains.len(), t.elapsed().as_secs_f64() * 1e9 / (steps as f64 * s.grains.len() as f64))
}

/// Sleeping (time-of-contact, `collisions.sleep`): the same settled bed awake and asleep after
/// `warm` τ, then `steps` steps each: collisions, ns per grain-step, sleeping fraction, and the
/// error it costs (mean grain height against the awake bed).
fn sleeping<const D: usize>(size: &str, n: usize, warm: f64, steps: u64) -> String {
    let text = |sleep: bool| {
        format!(
            "dim = {D}\nseed = 4\n[domain]\nsize = {size}\n[grains]\ninit = \"settled\"\ncount = {n}\n\
             diameter = [0.35, 0.5]\n[collisions]\nrestitution = 0.8\nsleep = {sleep}\n[run]\nduration = 1.0\n\
             output_every = 1.0\n[output]\nframes = false\n"
        )
    };
    // both beds warmed up, then alternating blocks of `steps / BLOCKS` steps: the best block
    // of each is its cost (the machine is shared), the collisions are counted over all blocks
    const BLOCKS: u64 = 8;
    let mut sims: Vec<_> = [false, true]
        .iter()
        .map(|&sleep| {
            let mut s = build::<D>(&text(sleep)).sim;
            s.advance_steps((warm / s.dt).round() as u64).unwrap();
            s
        })
        .collect();
    let mut best = [f64::INFINITY; 2];
    let mut collisions = [0u64; 2];
    for _ in 0..BLOCKS {
        for (k, s) in sims.iter_mut().enumerate() {
            let t = Instant::now();
            for _ in 0..steps / BLOCKS {
                collisions[k] += s.advance().unwrap().collisions;
            }
            best[k] = best[k].min(t.elapsed().as_secs_f64());
        }
    }
    let mut out = Vec::new();
    for (k, s) in sims.iter().enumerate() {
        let ns = best[k] * 1e9 / ((steps / BLOCKS) as f64 * n as f64);
        let asleep = match &s.collider {
            grainflow::collide::Collider::TimeOfContact(t) => t.sleeping(),
            #[allow(unreachable_patterns)]
            _ => 0,
        };
        let h = s.grains.pos.iter().map(|x| x[D - 1]).sum::<f64>() / n as f64;
        out.push((
            collisions[k] as f64 / ((steps / BLOCKS * BLOCKS) as f64 * n as f64),
            ns,
            asleep as f64 / n as f64,
            h,
        ));
    }
    let (a, z) = (out[0], out[1]);
    format!(
        "| {D}D settled bed, {n} grains, after {warm} τ | {:.2} / {:.2} | {:.1} / {:.1} (asleep {:.2}× awake) | {:.0} % | {:+.2} % ({:+.3} l) |\n",
        a.0,
        z.0,
        a.1,
        z.1,
        z.1 / a.1,
        100.0 * z.2,
        100.0 * (z.3 / a.3 - 1.0),
        z.3 - a.3
    )
}

fn main() {
    let blocks = 15;
    let mut rows = Vec::new();
    let mut before = Vec::new();
    for backend in ["time_of_contact", "soft_sphere"] {
        rows.push(dry::<2>(&harness::bed(2, 20_000, 72.0, 0.5, backend, None), blocks, 40));
        rows.push(dry::<3>(&harness::bed(3, 20_000, 12.0, 0.5, backend, None), blocks, 20));
    }
    for solver in ["implicit", "direct", "explicit"] {
        let (p, c) = gas_only::<2>(&harness::gas_only(2, 128.0, 128.0, solver, 2e-4), blocks, 20);
        rows.push(p);
        before.push(c);
        let (p, c) = gas_only::<3>(&harness::gas_only(3, 24.0, 24.0, solver, 2e-4), blocks, 20);
        rows.push(p);
        before.push(c);
    }
    let (n_c, ns_c) = coupled::<2>(&harness::bed(2, 20_000, 72.0, 0.5, "time_of_contact", Some("implicit")), 100);

    let mut md = String::new();
    md += "# Skip what a scene doesn't need\n\n";
    md += "Generated by `cargo run --release --example skip_unneeded` on the shared 2-core machine \
           (timings are the best of 15 alternating blocks; the lead's runs shared the cores, so \
           absolute figures are noisy, ratios less so).\n\n";
    md += "- A **dry scene** (no `[gas]`) builds no grid: `sim.gas.is_none()` (asserted). \
           `Simulation::advance` then runs the collision backend's `step` and a NaN/box scan every \
           64 steps, nothing else; the table compares it with calling `collider.step` directly on an \
           identical simulation (same scene, same seed; the trajectories are asserted bit-identical).\n";
    md += "- A **gas-only scene** (no `[grains]`) holds no grains (asserted) and `advance` runs the \
           pressure step alone: since this branch it neither deposits (empty) grains nor calls the \
           collider. Before, the deposit of nothing recomputed the coefficients every step, which \
           bumped the system version and made the implicit and direct backends re-assemble and \
           re-factor every step; the last column measures that old path.\n\n";
    md += "| scene | size | via `advance` (ns per unit-step) | bare stage (ns per unit-step) | overhead | old gas-only path |\n|---|---|---|---|---|---|\n";
    let mut bi = before.iter();
    for r in &rows {
        let old = if r.unit == "node" { format!("{:.1}", bi.next().unwrap()) } else { "–".into() };
        let _ = writeln!(
            md,
            "| {} | {} {}s | {:.1} | {:.1} (`{}`) | {:+.1} % | {} |",
            r.what,
            r.units,
            r.unit,
            r.via_advance,
            r.bare,
            r.bare_name,
            100.0 * (r.via_advance / r.bare - 1.0),
            old
        );
    }
    let _ = writeln!(
        md,
        "\nFor reference, the same 2D bed with the gas (implicit backend, Pe = 2e-4): {n_c} grains, \
         {ns_c:.1} ns per grain-step through `advance` (deposit + pressure + drag + collisions).\n"
    );
    md += "Requirement: the dry scene within 5 % of the bare collision backend.\n\n";
    md += "## Sleeping grains (time-of-contact, `collisions.sleep = true`)\n\n\
           Under the elastic rule a resting bed of n layers carries its weight by O(n) collisions per grain and \
           step. With `collisions.sleep`, slow grains (|v| < 0.1 for 20 steps) resting on the floor or on \
           sleepers freeze; they wake when struck faster than 0.5, when the gas pushes them with more than \
           0.5 g, or when their support wakes (support pass every 8 steps; `src/collide/time_of_contact/sleep.rs`). The same settled bed \
           awake and asleep, 800 steps each after the warm-up in 8 alternating blocks (cost: the best block); the error is the mean grain height against \
           the awake bed (the sleeping bed freezes before it has finished compacting):\n\n\
           | bed | collisions per grain-step awake / asleep | ns per grain-step awake / asleep | asleep | mean height error |\n\
           |---|---|---|---|---|\n";
    md += &sleeping::<2>("[20.0, 30.0]", 2000, 1.0, 800);
    md += &sleeping::<2>("[60.0, 30.0]", 6000, 2.0, 800);
    md += &sleeping::<3>("[5.0, 5.0, 12.0]", 2500, 1.0, 800);
    md += "\nA sleeper is skipped by free flight, the wall search and the contact search (an awake list and a \
           candidate-pair list without sleeper–sleeper pairs, kept incrementally as grains wake); what it still \
           costs is a flag test per step and its share of the support pass every 8 steps.\n\n\
           Where it does not help (measured, `examples/dense_bed.rs`): the 50 τ sedimentation of \
           `scenes/sedimentation_2d.toml`. Its bed boils under the elastic rule (67–81 collisions per grain-step in \
           the bottom 9 l at 30 τ, median speed 0.01–0.02), so the cascade of sleepers from the floor stalls after \
           the first row (about 1 % of the bed asleep after 600 steps). Sleeping is therefore off by default.\n";
    print!("{md}");
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("paper/skip.md");
    std::fs::write(&path, md).expect("write paper/skip.md");
}
