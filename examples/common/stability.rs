//! The stability stress harness, shared by `tests/stability.rs` (fast cases) and
//! `examples/stability_suite.rs` (the full sweep writing `paper/stability.md`).
//!
//! A case is a scene (TOML text plus `--set` overrides) run for a number of steps. After every
//! step the harness checks the invariants itself, independently of the simulation's own checks:
//! every grain finite and inside the box, the largest overlap under [`OVERLAP_BOUND`], the gas
//! pressure finite and the gas ledger closed to [`BALANCE_BOUND`] (relative). A case ends
//!
//! - `Ok`: all steps (or the wall-time budget) run with the invariants held;
//! - `Refused`: the scene or the simulation stopped with a typed error (its message is kept;
//!   it must name the limit and a safe value);
//! - `FailedSilently`: an invariant broke and the simulation did not report an error within
//!   [`GRACE_STEPS`] steps, or a step hung past the hang limit.
#![allow(dead_code)]

use std::sync::mpsc;
use std::time::{Duration, Instant};

use grainflow::scene::{self, SceneSpec};
use grainflow::sim::Simulation;

/// Largest admissible overlap, fraction of the smaller diameter (the time-of-contact refusal
/// limit; the soft-sphere backend refuses at 0.1 already).
pub const OVERLAP_BOUND: f64 = 0.25;
/// Largest admissible relative residual of the gas ledger.
pub const BALANCE_BOUND: f64 = 1e-10;
/// Steps the simulation gets to report a broken invariant itself (its NaN/box scan runs every
/// 64 steps) before the harness calls the case silent.
pub const GRACE_STEPS: u64 = 64;

#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    Ok,
    Refused(String),
    FailedSilently(String),
}

impl Outcome {
    pub fn label(&self) -> &'static str {
        match self {
            Outcome::Ok => "ok",
            Outcome::Refused(_) => "refused",
            Outcome::FailedSilently(_) => "FAILED SILENTLY",
        }
    }
    pub fn message(&self) -> &str {
        match self {
            Outcome::Ok => "",
            Outcome::Refused(m) | Outcome::FailedSilently(m) => m,
        }
    }
}

#[derive(Clone, Debug)]
pub struct Report {
    pub outcome: Outcome,
    pub grains: usize,
    pub steps: u64,
    pub max_overlap: f64,
    /// Gas ledger relative residual (`None`: dry scene).
    pub balance: Option<f64>,
    pub dt: f64,
    pub recommended_dt: f64,
    /// Explicit pressure stability limit of the last step (gas scenes).
    pub pressure_limit: Option<f64>,
    pub wall_seconds: f64,
}

impl Report {
    fn refused(msg: String, t0: Instant) -> Self {
        Report {
            outcome: Outcome::Refused(msg),
            grains: 0,
            steps: 0,
            max_overlap: 0.0,
            balance: None,
            dt: f64::NAN,
            recommended_dt: f64::NAN,
            pressure_limit: None,
            wall_seconds: t0.elapsed().as_secs_f64(),
        }
    }
}

/// How long a case runs.
#[derive(Clone, Copy, Debug)]
pub struct Limits {
    /// Steps to run.
    pub steps: u64,
    /// Stop (as `Ok`) after this much wall time between steps.
    pub budget: Duration,
    /// A case still running after this is reported as a hang.
    pub hang: Duration,
}

impl Limits {
    pub fn new(steps: u64, budget_s: f64) -> Self {
        Limits {
            steps,
            budget: Duration::from_secs_f64(budget_s),
            hang: Duration::from_secs_f64(budget_s * 4.0 + 120.0),
        }
    }
}

/// Run one case in a worker thread (so that a hang is reported, not waited for).
pub fn run_case(text: &str, overrides: &[String], limits: Limits) -> Report {
    let (text, overrides) = (text.to_string(), overrides.to_vec());
    let (tx, rx) = mpsc::channel();
    let hang = limits.hang;
    std::thread::spawn(move || {
        let _ = tx.send(run_inline(&text, &overrides, limits));
    });
    let what = match rx.recv_timeout(hang) {
        Ok(r) => return r,
        Err(mpsc::RecvTimeoutError::Disconnected) => "panicked (no typed error)".to_string(),
        Err(mpsc::RecvTimeoutError::Timeout) => format!("hang: no result after {:.0} s", hang.as_secs_f64()),
    };
    let mut r = Report::refused(String::new(), Instant::now());
    r.outcome = Outcome::FailedSilently(what);
    r
}

/// Run one case on this thread.
pub fn run_inline(text: &str, overrides: &[String], limits: Limits) -> Report {
    let t0 = Instant::now();
    let spec = match scene::parse(text, overrides) {
        Ok(s) => s,
        Err(e) => return Report::refused(format!("scene: {e}"), t0),
    };
    match spec.dim {
        2 => run_dim::<2>(&spec, limits, t0),
        3 => run_dim::<3>(&spec, limits, t0),
        d => Report::refused(format!("dim {d}"), t0),
    }
}

fn run_dim<const D: usize>(spec: &SceneSpec, limits: Limits, t0: Instant) -> Report {
    let built = match scene::build::<D>(spec, std::path::Path::new(env!("CARGO_MANIFEST_DIR"))) {
        Ok(b) => b,
        Err(e) => return Report::refused(format!("scene: {e}"), t0),
    };
    let mut sim = built.sim;
    let mut rep = Report {
        outcome: Outcome::Ok,
        grains: sim.grains.len(),
        steps: 0,
        max_overlap: 0.0,
        balance: sim.gas.as_ref().map(|_| 0.0),
        dt: built.derived.dt,
        recommended_dt: built.derived.recommended_dt,
        pressure_limit: None,
        wall_seconds: 0.0,
    };
    // first broken invariant seen by the harness: (step, what)
    let mut broken: Option<(u64, String)> = None;
    for _ in 0..limits.steps {
        match sim.advance() {
            Ok(s) => {
                rep.steps += 1;
                rep.max_overlap = rep.max_overlap.max(s.max_overlap);
            }
            Err(e) => {
                rep.outcome = Outcome::Refused(e.to_string());
                break;
            }
        }
        if let Some(g) = sim.gas.as_ref() {
            let b = g.balance().relative_residual();
            rep.balance = Some(rep.balance.unwrap_or(0.0).max(if b.is_finite() { b } else { f64::INFINITY }));
            let st = g.last_stats();
            rep.pressure_limit = Some(st.stability_limit);
        }
        if broken.is_none() {
            if let Some(what) = invariant_broken(&sim, &rep) {
                broken = Some((rep.steps, what));
            }
        }
        if let Some((at, what)) = &broken {
            if rep.steps >= at + GRACE_STEPS || rep.steps == limits.steps {
                rep.outcome = Outcome::FailedSilently(format!("step {at}: {what}"));
                break;
            }
        }
        if t0.elapsed() > limits.budget {
            break;
        }
    }
    if let (Outcome::Ok, Some((at, what))) = (&rep.outcome, &broken) {
        rep.outcome = Outcome::FailedSilently(format!("step {at}: {what}"));
    }
    if rep.outcome == Outcome::Ok && sim.grains.len() <= 3000 {
        // independent overlap check (brute force) on the final state
        let ov = brute_max_overlap(&sim);
        if ov > OVERLAP_BOUND {
            rep.outcome = Outcome::FailedSilently(format!("final state overlap {ov:.3} > {OVERLAP_BOUND}"));
        }
    }
    rep.wall_seconds = t0.elapsed().as_secs_f64();
    rep
}

fn invariant_broken<const D: usize>(sim: &Simulation<D>, rep: &Report) -> Option<String> {
    if let Some((i, f)) = sim.grains.first_non_finite() {
        return Some(format!("grain {i} has a non-finite {f}"));
    }
    for (i, x) in sim.grains.pos.iter().enumerate() {
        if !sim.domain.contains(x, 0.0) {
            return Some(format!("grain {i} outside the box at {:?}", x.as_slice()));
        }
    }
    if rep.max_overlap.is_nan() || rep.max_overlap > OVERLAP_BOUND {
        return Some(format!("overlap {:.3} > {OVERLAP_BOUND}", rep.max_overlap));
    }
    if let Some(g) = sim.gas.as_ref() {
        if let Some(k) = g.pressure().iter().position(|p| !p.is_finite()) {
            return Some(format!("pressure at node {k} is non-finite"));
        }
        let b = rep.balance.unwrap_or(0.0);
        if b.is_nan() || b > BALANCE_BOUND {
            return Some(format!("gas balance residual {b:.2e} > {BALANCE_BOUND:.0e}"));
        }
    }
    None
}

fn brute_max_overlap<const D: usize>(sim: &Simulation<D>) -> f64 {
    let (pos, rad) = (&sim.grains.pos, &sim.grains.radius);
    let mut m = 0.0f64;
    for i in 0..pos.len() {
        for j in i + 1..pos.len() {
            let s = rad[i] + rad[j];
            let d = sim.domain.delta(&pos[i], &pos[j]).norm();
            if d < s {
                m = m.max((s - d) / (2.0 * rad[i].min(rad[j])));
            }
        }
    }
    m
}

// ---------------------------------------------------------------------------------------------
// Scenes

/// Paper's injection: 240 l² over 20 τ across a 60 l bottom = 0.2 l/τ superficial.
pub const PAPER_SUPERFICIAL: f64 = 0.2;

/// A small random bed: `n` grains at `fraction` in a box of horizontal side `width`, auto
/// height; gas optional (`None` = dry).
pub fn bed(dim: usize, n: usize, width: f64, fraction: f64, backend: &str, gas: Option<&str>) -> String {
    let size = if dim == 2 { format!("[{width:.1}, \"auto\"]") } else { format!("[{width:.1}, {width:.1}, \"auto\"]") };
    let mut s = format!(
        "name = \"stab\"\ndim = {dim}\nseed = 7\n[domain]\nsize = {size}\n\
         [grains]\ninit = \"random\"\ncount = {n}\ndiameter = [0.35, 0.5]\nfraction = {fraction}\nspeed = 0.1\n\
         [collisions]\nbackend = \"{backend}\"\nrestitution = 0.8\n\
         [physics]\nfroude = 1.0\n[run]\nduration = 1000.0\noutput_every = 1.0\n[output]\nframes = false\n"
    );
    if let Some(solver) = gas {
        s += &format!(
            "[gas]\npeclet = 2e-4\nphi_min = 0.25\nsolver = \"{solver}\"\ntolerance = 1e-10\ntop = \"open\"\n"
        );
    }
    s
}

/// A fluidized bed: like [`bed`] with a closed top, injection across the bottom at `mult` × the
/// paper's superficial speed and an equal removal at the top.
pub fn fluidized(dim: usize, n: usize, width: f64, backend: &str, solver: &str, mult: f64) -> String {
    let size = if dim == 2 { format!("[{width:.1}, \"auto\"]") } else { format!("[{width:.1}, {width:.1}, \"auto\"]") };
    let area = width.powi(dim as i32 - 1);
    let rate = PAPER_SUPERFICIAL * mult * area;
    format!(
        "name = \"stab_fb\"\ndim = {dim}\nseed = 7\n[domain]\nsize = {size}\n\
         [grains]\ninit = \"random\"\ncount = {n}\ndiameter = [0.35, 0.5]\nfraction = 0.35\n\
         [collisions]\nbackend = \"{backend}\"\nrestitution = 0.8\n\
         [physics]\nfroude = 1.0\n\
         [gas]\npeclet = 2e-4\nphi_min = 0.25\nsolver = \"{solver}\"\ntolerance = 1e-10\ntop = \"closed\"\n\
         [[gas.injection]]\nregion = \"bottom\"\nrate = {rate}\n\
         [[gas.removal]]\nregion = \"top\"\nrate = {rate}\n\
         [run]\nduration = 1000.0\noutput_every = 1.0\n[output]\nframes = false\n"
    )
}

/// A gas-only box (no `[grains]`): injection at the bottom, open top.
pub fn gas_only(dim: usize, width: f64, height: f64, solver: &str, peclet: f64) -> String {
    let size =
        if dim == 2 { format!("[{width:.1}, {height:.1}]") } else { format!("[{width:.1}, {width:.1}, {height:.1}]") };
    let rate = PAPER_SUPERFICIAL * width.powi(dim as i32 - 1);
    format!(
        "name = \"stab_gas\"\ndim = {dim}\n[domain]\nsize = {size}\n\
         [gas]\npeclet = {peclet}\nsolver = \"{solver}\"\ntolerance = 1e-10\ntop = \"open\"\n\
         [[gas.injection]]\nregion = \"bottom\"\nrate = {rate}\n\
         [run]\nduration = 1000.0\noutput_every = 1.0\n[output]\nframes = false\n"
    )
}

/// `key=value` overrides from pairs.
pub fn sets(pairs: &[(&str, String)]) -> Vec<String> {
    pairs.iter().map(|(k, v)| format!("{k}={v}")).collect()
}

/// A square/cubic lattice of `n` grains (spacing 0.55, diameters in [0.35, 0.5], thermalised at
/// 0.1) in a box of horizontal side `width`, an integer height with headroom; builds fast at
/// any `n` (the random packer needs minutes at 10⁶ grains).
pub fn lattice_bed(dim: usize, n: usize, width: f64, backend: &str, gas: Option<&str>) -> String {
    let s = 0.55;
    let per_layer = ((width / s).floor() as usize).pow(dim as u32 - 1);
    let layers = n.div_ceil(per_layer);
    let height = (layers as f64 * s * 1.2).ceil() + 1.0;
    let size =
        if dim == 2 { format!("[{width:.1}, {height:.1}]") } else { format!("[{width:.1}, {width:.1}, {height:.1}]") };
    let mut t = format!(
        "name = \"stab_lat\"\ndim = {dim}\nseed = 7\n[domain]\nsize = {size}\n\
         [grains]\ninit = \"lattice\"\ncount = {n}\ndiameter = [0.35, 0.5]\nspacing = {s}\nspeed = 0.1\n\
         [collisions]\nbackend = \"{backend}\"\nrestitution = 0.8\n\
         [physics]\nfroude = 1.0\n[run]\nduration = 1000.0\noutput_every = 1.0\n[output]\nframes = false\n"
    );
    if let Some(solver) = gas {
        t += &format!(
            "[gas]\npeclet = 2e-4\nphi_min = 0.25\nsolver = \"{solver}\"\ntolerance = 1e-10\ntop = \"open\"\n"
        );
    }
    t
}
