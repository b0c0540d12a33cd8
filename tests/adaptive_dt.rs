//! The adaptive time step (`collisions.dt = "adaptive"`, `docs/model.md` §15), through the
//! `grainflow` binary:
//!
//! - a dry pour settles to the bed the fixed recommended dt gives (mean height within the
//!   difference between the fixed dt and half of it, plus the bed's own granularity) in fewer
//!   steps, with overlaps under the 1 % of a diameter the recommended dt is designed to keep;
//! - the outputs land on their exact times, `series.csv` holds the controller dt and the steps
//!   of each interval, and the dt moves within its floor and ceiling by at most its factor;
//! - bad adaptive keys are refused with exit status 2 naming the key;
//! - the gas bound (M26) reads φs at most at random close packing: on a packing made by
//!   grainflow's settler and hung from the lid (a small cell of the shipped Rayleigh–Taylor
//!   scene), whose deposit overshoots close packing at the lid, the bound stays above the fixed
//!   recommended dt and the run takes fewer steps than the fixed dt.
//!
//! Thread counts and resume: `tests/threads.rs`, `tests/checkpoint.rs`.
mod common;
use common::{build, grainflow, tempdir};
use grainflow::output::table::Table;

const POUR: &str = r#"name = "pour"
dim = 2
seed = 5
[domain]
size = [12.0, 20.0]
[grains]
init = "random"
count = 600
diameter = [0.35, 0.5]
[collisions]
resting = "contact_dynamics"
sleep = true
restitution = 0.8
[run]
duration = 6.0
output_every = 1.0
[output]
frames = false
"#;

fn run(tag: &str, sets: &[&str]) -> (Table, serde_json::Value) {
    let dir = tempdir(&format!("adaptive_{tag}"));
    let sc = dir.join("scene.toml");
    std::fs::write(&sc, POUR).unwrap();
    let out = dir.join("out");
    let mut args = vec!["run", sc.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"];
    for s in sets {
        args.extend(["--set", s]);
    }
    let (code, _, err) = grainflow(&args);
    assert_eq!(code, 0, "{err}");
    let series = Table::parse(&std::fs::read_to_string(out.join("series.csv")).unwrap());
    let summary = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    (series, summary)
}

fn tempdir_path(tag: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("adaptive_{tag}"))
}

fn last(t: &Table, col: &str) -> f64 {
    *t.column(col).unwrap().last().unwrap()
}

#[test]
fn a_dry_pour_settles_as_under_the_fixed_dt_in_fewer_steps() {
    let (fixed, fs) = run("fixed", &[]);
    let dt = fs["dt"].as_f64().unwrap();
    let half = format!("collisions.dt={:e}", 0.5 * dt);
    let (halved, _) = run("half", &[&half]);
    let (adaptive, a) = run("adaptive", &["collisions.dt=\"adaptive\""]);
    assert_eq!(a["dt_mode"], "adaptive");
    // the potential energy of the settled bed: its mean height, in mean diameters (600 discs
    // of diameters uniform in [0.35, 0.5]: mean area π/4 · E[d²], mean diameter 0.425)
    let mass = 600.0 * std::f64::consts::FRAC_PI_4 * (0.35f64.powi(2) + 0.35 * 0.5 + 0.5f64.powi(2)) / 3.0;
    let height = |t: &Table| last(t, "potential_energy") / mass / 0.425;
    let (hf, hh, ha) = (height(&fixed), height(&halved), height(&adaptive));
    // a pour is chaotic: any change of the step gives another packing of the same statistics;
    // over seeds 5–8 adaptive − fixed was +0.023, −0.036, −0.003, +0.019 d, the packings of
    // different seeds differ by 0.1 d (measured with this test's scene)
    assert!((ha - hf).abs() < 0.05, "settled mean height (diameters): adaptive {ha}, fixed {hf}, fixed at dt/2 {hh}");
    assert!((hh - hf).abs() < 0.05, "settled mean height (diameters): fixed {hf}, fixed at dt/2 {hh}");
    let (sa, sf) = (a["steps"].as_u64().unwrap(), fs["steps"].as_u64().unwrap());
    assert!(2 * sa < sf, "adaptive {sa} steps against the fixed dt's {sf}");
    let worst = adaptive.column("max_overlap").unwrap().iter().copied().fold(0.0, f64::max);
    assert!(worst < 0.01, "largest overlap {worst} of a diameter (the recommended dt's design keeps it under 1 %)");
    // the bed carries its weight: at 6 τ the pour still moves (KE/PE ~3e-3), and the last
    // interval's floor load varies with any change of the sweep order or the step (0.976–1.027
    // measured over 1, 8 and 16 sweep slabs under fixed and adaptive dt)
    let load = last(&adaptive, "floor_load");
    assert!((load - 1.0).abs() < 0.05, "floor load {load} of the weight");
}

#[test]
fn outputs_land_on_their_times_and_the_dt_keeps_its_rules() {
    let (t, summary) =
        run("rules", &["collisions.dt=\"adaptive\"", "run.output_every=0.25", "collisions.dt_factor=1.5"]);
    let times = t.column("t").unwrap();
    for (k, &x) in times.iter().enumerate() {
        // the series writes 10 significant digits: the exact time k/4 prints exactly
        assert_eq!(format!("{x:.9e}"), format!("{:.9e}", k as f64 * 0.25), "output {k}");
    }
    let steps: f64 = t.column("steps").unwrap().iter().sum();
    assert_eq!(steps as u64, summary["steps"].as_u64().unwrap(), "the steps column sums to the run's steps");
    let dts = t.column("dt").unwrap();
    // the floor and ceiling as the resolved scene gives them (defaults: the recommended dt
    // / 100 and × 10)
    let resolved: toml::Table =
        toml::from_str(&std::fs::read_to_string(tempdir_path("rules").join("out/scene.toml")).unwrap()).unwrap();
    let c = resolved["collisions"].as_table().unwrap();
    let (lo, hi) = (c["dt_min"].as_float().unwrap(), c["dt_max"].as_float().unwrap());
    let rec = dts[0];
    assert!((hi / rec - 10.0).abs() < 0.01 && (lo / rec - 0.01).abs() < 1e-4, "[{lo}, {hi}] against {rec}");
    for &d in &dts[1..] {
        assert!(d <= hi * (1.0 + 1e-9) && d >= lo * (1.0 - 1e-9), "{d} outside [{lo}, {hi}]");
    }
    assert!(dts.iter().skip(1).any(|&d| d > 2.0 * rec), "the settled bed runs at a larger dt: {dts:?}");
}

#[test]
fn bad_adaptive_keys_are_refused_naming_the_key() {
    let dir = tempdir("adaptive_bad");
    let sc = dir.join("scene.toml");
    std::fs::write(&sc, POUR).unwrap();
    for (set, needle) in [
        ("collisions.dt=\"adaptve\"", "\"adaptive\""),
        ("collisions.dt_max=1e-3", "collisions.dt_max"),
        ("collisions.dt_factor=3.0", "collisions.dt_factor"),
    ] {
        let mut args = vec!["check", sc.to_str().unwrap(), "--set", set];
        if set.starts_with("collisions.dt_factor") {
            args.extend(["--set", "collisions.dt=\"adaptive\""]);
        }
        let (code, _, err) = grainflow(&args);
        assert_eq!(code, 2, "{set}: {err}");
        assert!(err.contains(needle), "{set}: {err}");
    }
}

/// A small cell of `scenes/rayleigh_taylor_2d.toml` (the same grains, collisions, gas and units;
/// 16 l × 20 l, the packing ≈ 8 l thick; the cell of `tests/rayleigh_taylor.rs`), adaptive dt.
fn rt_cell() -> String {
    let text = common::rt_cell("rt_cell", 2, "[16.0, 20.0]", 670, 2.0);
    let adaptive = text.replacen("sleep = true\n", "sleep = true\ndt = \"adaptive\"\n", 1);
    assert_ne!(adaptive, text, "the cell's [collisions] table moved");
    adaptive
}

#[test]
fn the_gas_bound_reads_a_settled_packing_at_most_at_close_packing() {
    use grainflow::gas::fields::carman_kozeny;
    use grainflow::space::random_close_packing;
    use grainflow::timestep::{GAS_RELAXATION_FRACTION, Limit};
    let mut built = build::<2>(&rt_cell());
    let fixed = built.derived.dt;
    let sim = &mut built.sim;
    sim.advance().unwrap(); // the first step deposits the packing on the lattice
    let d_min = sim.clock.as_ref().unwrap().cfg.d_min;
    let gas = sim.gas.as_ref().unwrap();
    let rcp = random_close_packing::<2>();
    let densest = gas.fields().solid_fraction.iter().copied().fold(0.0, f64::max);
    let above = gas.fields().solid_fraction.iter().filter(|&&p| p > rcp).count();
    let bed = built.derived.bed.as_ref().map(|b| b.phi_s_mean);
    eprintln!("bed mean φs {bed:?}, densest node {densest}, {above} nodes above close packing {rcp}");
    // the state this pins: the deposit of the settler's packing overshoots close packing
    // (at the lid, where the packing hangs against the wall nodes)
    assert!(densest > rcp, "densest node φs = {densest}, close packing {rcp}: nothing to pin");
    // (M26) read at the densest node would be 0.01 Fr (κ/κ0)(φs) φs; read at close packing:
    let at_densest = GAS_RELAXATION_FRACTION * sim.froude * carman_kozeny(densest) * densest;
    let at_rcp = GAS_RELAXATION_FRACTION * sim.froude * carman_kozeny(rcp) * rcp;
    let b = sim.dt_bound(d_min);
    // every other node is at most as dense as close packing: the gas bound is the one at it
    assert!(b.dt <= at_rcp * (1.0 + 1e-12), "{b:?} above the gas bound at close packing {at_rcp:e}");
    assert!(b.limit != Limit::Gas || (b.dt - at_rcp).abs() <= 1e-12 * at_rcp, "{b:?}: gas bound {at_rcp:e}");
    assert!(
        b.dt >= fixed,
        "bound {b:?} below the fixed recommended dt {fixed:e} (φs = {densest} would give {at_densest:e})"
    );
    // and the run: fewer steps than the fixed dt's, overlaps under 1 % of a diameter
    let dir = tempdir("adaptive_rt_cell");
    let sc = dir.join("scene.toml");
    std::fs::write(&sc, rt_cell()).unwrap();
    let mut steps = Vec::new();
    for (tag, dt) in [("adaptive", "\"adaptive\"".to_string()), ("fixed", format!("{fixed:e}"))] {
        let out = dir.join(tag);
        let set = format!("collisions.dt={dt}");
        let (code, _, err) =
            grainflow(&["run", sc.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet", "--set", &set]);
        assert_eq!(code, 0, "{tag}: {err}");
        let series = Table::parse(&std::fs::read_to_string(out.join("series.csv")).unwrap());
        let worst = series.column("max_overlap").unwrap().iter().copied().fold(0.0, f64::max);
        assert!(worst < 0.01, "{tag}: largest overlap {worst} of a diameter");
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
        steps.push(summary["steps"].as_u64().unwrap());
    }
    assert!(steps[0] < steps[1], "adaptive {} steps against the fixed dt's {}", steps[0], steps[1]);
}

/// The adaptive run starts from the packing the fixed run starts from: the settling runs at the
/// settler's own fixed step, its sleeping's rest speed relative to that step under both, and
/// the adaptive dt's absolute rest speed (the fixed run's `10 g Δt`) takes over at t = 0.
/// (Before: the adaptive scene's collider settled with the absolute rest speed, and the
/// Rayleigh–Taylor packings differed from the fixed run's by 1e-6 of their potential energy.)
#[test]
fn the_adaptive_run_starts_from_the_fixed_runs_settled_packing() {
    let fixed = build::<2>(&common::rt_cell("rt_cell", 2, "[16.0, 20.0]", 670, 2.0));
    let adaptive = build::<2>(&rt_cell());
    assert!(adaptive.sim.clock.is_some() && fixed.sim.clock.is_none());
    let (f, a) = (&fixed.sim.grains, &adaptive.sim.grains);
    assert_eq!(f.id, a.id, "the same storage order");
    let bits = |g: &grainflow::grains::Grains<2>| -> Vec<u64> {
        g.pos.iter().chain(&g.vel).flat_map(|x| x.iter().map(|c| c.to_bits())).collect()
    };
    let differ = bits(f).iter().zip(&bits(a)).filter(|(x, y)| x != y).count();
    assert_eq!(differ, 0, "{differ} coordinates of the settled packing differ between the fixed and the adaptive run");
    // the packing hangs from the lid: it settled (the mirrored bed lies in the cell's upper half)
    let z = f.pos.iter().map(|x| x[1]).sum::<f64>() / f.len() as f64;
    assert!(z > 10.0, "mean height {z}");
}

/// A bed at rest on the floor under the paper's rule alone (no resting solver), made by
/// grainflow's settler (200 grains, 8 l × 8 l, settled to convergence): the shape of the 0.8 U0
/// fluidized bed's layer pressed against the lid by the gas, where the adaptive run's largest
/// overlap crept from 0.5 % to 1.76 % of a diameter over 71–80 τ (`paper/adaptive_scenes.md`).
const REST_BED: &str = r#"name = "rest_bed"
dim = 2
seed = 3
[domain]
size = [8.0, 8.0]
[grains]
init = "settled"
count = 200
diameter = [0.35, 0.5]
settle = "converged"
[collisions]
restitution = 0.8
dt = "adaptive"
[run]
duration = 20.0
output_every = 0.5
[output]
frames = false
"#;

/// A held load does not sink into its wall under the adaptive dt: under the paper's rule the
/// collisions that carry a bed's weight turn inelastic whenever a grain passes a step without
/// one, and each dissipates at the overlapped positions, so the bed sinks into the floor by
/// O(g Δt²) per step, at a rate proportional to Δt (on this bed, before (M29): the largest
/// overlap 0.60 % at 11.5 τ, 1.8 % at 19.5 τ under the adaptive dt at its ceiling, the same
/// under a fixed dt of that ceiling; 0.15 % at 19.5 τ under the fixed recommended dt). With the
/// overlap relief (M29) the largest overlap stays under the closing δ = 0.5 % of d_min per step
/// of (M25), the relief acts, and a fixed dt does not get it (its bits are the paper's rule's).
#[test]
fn a_bed_at_rest_does_not_sink_into_the_floor_under_the_adaptive_dt() {
    use grainflow::collide::Collider;
    use grainflow::timestep::{MOTION_FRACTION, RELIEF_FRACTION};
    let mut built = build::<2>(REST_BED);
    let sim = &mut built.sim;
    let d_min = sim.clock.as_ref().unwrap().cfg.d_min;
    let Collider::TimeOfContact(toc) = &sim.collider else { panic!("a time-of-contact scene") };
    assert_eq!(toc.overlap_relief(), Some(RELIEF_FRACTION * MOTION_FRACTION * d_min));
    let (mut worst, mut late) = (0.0f64, 0.0f64);
    while sim.time() < 20.0 {
        let s = sim.advance().unwrap();
        worst = worst.max(s.max_overlap);
        if sim.time() > 15.0 {
            late = late.max(s.max_overlap);
        }
    }
    let Collider::TimeOfContact(toc) = &sim.collider else { unreachable!() };
    eprintln!("{} steps, largest overlap {worst}, in 15–20 τ {late}, {} contacts relieved", sim.step, toc.relieved());
    assert!(toc.relieved() > 0, "the relief never acted: nothing held this bed's overlaps");
    assert!(worst <= MOTION_FRACTION, "largest overlap {worst} of a diameter, above δ/d_min = {MOTION_FRACTION}");
    assert!(late <= MOTION_FRACTION, "largest overlap in 15–20 τ {late}: the bed sinks into the floor");
    // the fixed dt keeps the paper's rule alone
    let fixed = build::<2>(&REST_BED.replace("dt = \"adaptive\"", "dt = 4e-4"));
    let Collider::TimeOfContact(toc) = &fixed.sim.collider else { unreachable!() };
    assert_eq!(toc.overlap_relief(), None);
}
