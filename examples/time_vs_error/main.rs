//! Run time against error for the whole coupled model (issue 8, part 2).
//!
//! `cargo run --release --example time_vs_error` writes `paper/time_vs_error.csv`,
//! `paper/time_vs_error.png` and `paper/time_vs_error.md`; with `-- --plot-only` it redraws
//! `paper/time_vs_error.png` from `paper/time_vs_error.csv` (no physics).
//!
//! Two reduced scenes with the paper's physics (Pe = 2e-4, Fr = 1, r = 0.8, d ∈ [0.35, 0.5] l):
//! - **sedimentation**: 2000 discs released from a uniform random mixture (area fraction 0.47,
//!   φs = 0.31) in a box 20 l wide, open top, 3 τ. Observables: the pressure field at
//!   t = 1, 2, 3 τ and the settling speed (mean vertical grain velocity averaged over
//!   [1, 3] τ).
//! - **fluidized bed**: 2000 discs settled (once, by time-of-contact, then frozen as the common
//!   initial state of every run) in a 20 l × 28 l box, gas injected across the bottom at twice
//!   the paper's superficial speed (0.4 U0), equal removal at the closed top, 4 τ.
//!   Observables: the pressure field at t = 1, 2, 3, 4 τ, the bed expansion (mean grain height
//!   over [1, 4] τ minus the initial one) and the mean bubble count (φs < 0.2, ≥ 4 nodes).
//!
//! Every (collision, pressure) backend pair — time-of-contact or soft-sphere × explicit,
//! implicit (BE + MIC(0)-PCG) or direct (BE + Cholesky) — runs a ladder of coupled dt
//! (4e-3 … 5e-4 τ; implicit at tolerance 1e-8); the implicit backend also a ladder of
//! tolerances (1e-4 … 1e-10) at dt = 1e-3. The error of each run is measured against a
//! reference of the same collision backend: direct pressure at dt = 1.25e-4. The chaotic floor
//! (how far two runs that differ only by round-off drift apart in the window) is measured by
//! running the reference once more with the implicit backend at tolerance 1e-12.
//! Cost is the CPU time of the stepping loop's thread (build excluded), one thread per run.
//!
//! A third, dry scene prices **sleeping** (`collisions.sleep`, issue 8 part 5): the settled bed
//! above without gas, time-of-contact, 3 τ; observable the mean grain height over [1, 3] τ.
//! Awake runs take the dt ladder, sleeping runs a ladder of sleep speeds at dt = 2.5e-4; the
//! reference is the awake bed at dt = 1.25e-4.
//!
//! The dense-phase scheme of the shipped dense scenes (contact dynamics for resting contacts,
//! with sleeping: `collisions.resting = "contact_dynamics"`, `collisions.sleep = true`) runs as a
//! third collision column of the gas scenes (implicit and direct dt ladders, its own reference),
//! and on the dry bed (dt ladder); its references are compared with the elastic rule's and the
//! soft-sphere backend's, which measures the model difference of the scheme.
//!
//! `-- --adaptive` runs the **adaptive dt** study alone (issue 22, `docs/model.md` §15) and
//! writes `paper/time_vs_error_adaptive.csv`, `.png` and `.md` (`-- --adaptive --plot-only`
//! redraws the figure): the adaptive dt (`collisions.dt = "adaptive"`, safety 1, ½, ¼) against
//! a ladder of fixed dt (4e-3 … 2.5e-4 τ and the scene's recommended one) at equal error, on the
//! three scenes with the schemes the shipped scenes use: the sedimentation above with contact
//! dynamics and sleeping (as `scenes/sedimentation_2d.toml`), the fluidized bed above (elastic
//! rule, as `scenes/fluidized_bed_2d.toml`), and a dry pour (2000 discs filling a 20 l × 40 l
//! box fall and settle, contact dynamics and sleeping as `scenes/dry_settle_2d.toml`, 8 τ;
//! observable the mean grain height over [1, 8] τ, and the final one). Implicit pressure at the
//! default tolerance; references at the fixed dt 1.25e-4 (direct pressure); cost in steps and
//! stepping-thread CPU seconds.
use grainflow::collide::CollisionBackend;
use grainflow::diagnostics::bubbles;
use grainflow::grains::Grains;
use grainflow::output::plot::{self, Plot};
use grainflow::output::table::Table;
use grainflow::scene;
use grainflow::space::Vector;
use std::fmt::Write as _;
use std::path::Path;

mod adaptive;
mod report;

use adaptive::{ADAPTIVE_SECTION, adaptive_figure, adaptive_study};
use report::{figure, markdown_front, markdown_head, markdown_reading, markdown_runs, markdown_sleep, table};

#[derive(Clone, Copy, PartialEq)]
enum Scene {
    Sedimentation,
    FluidizedBed,
}

impl Scene {
    fn name(self) -> &'static str {
        match self {
            Scene::Sedimentation => "sedimentation",
            Scene::FluidizedBed => "fluidized_bed",
        }
    }
    fn t_end(self) -> f64 {
        match self {
            Scene::Sedimentation => 3.0,
            Scene::FluidizedBed => 4.0,
        }
    }
    fn text(self) -> String {
        match self {
            Scene::Sedimentation => "dim = 2\nseed = 21\n[domain]\nsize = [20.0, \"auto\"]\n[grains]\ninit = \"random\"\n\
                 count = 2000\ndiameter = [0.35, 0.5]\nfraction = 0.47\n[collisions]\nrestitution = 0.8\n\
                 [gas]\npeclet = 2e-4\ntop = \"open\"\n[run]\nduration = 1.0\noutput_every = 1.0\n[output]\nframes = false\n"
                .into(),
            Scene::FluidizedBed => "dim = 2\nseed = 22\n[domain]\nsize = [20.0, 28.0]\n[grains]\ninit = \"random\"\n\
                 count = 2000\ndiameter = [0.35, 0.5]\nfraction = 0.6\n[collisions]\nrestitution = 0.8\n\
                 [gas]\npeclet = 2e-4\ntop = \"closed\"\n[[gas.injection]]\nregion = \"bottom\"\nrate = 8.0\n\
                 [[gas.removal]]\nregion = \"top\"\nrate = 8.0\n[run]\nduration = 1.0\noutput_every = 1.0\n\
                 [output]\nframes = false\n"
                .into(),
        }
    }
}

#[derive(Clone, Copy)]
struct Cfg {
    collision: &'static str,
    pressure: &'static str,
    dt: f64,
    tol: f64,
}

struct Obs {
    /// P at the early times (0.2, 0.4 τ: before chaotic divergence) …
    early: Vec<Vec<f64>>,
    /// … and at t = 1, 2, … τ.
    pressure: Vec<Vec<f64>>,
    observable: f64,
    bubbles: f64,
    cpu: f64,
    steps: u64,
    grains: usize,
    /// PCG iterations (implicit) or explicit sub-steps, summed over the run: the machine-noise
    /// free measure of the pressure cost.
    work: u64,
}

/// The settled bed of the fluidized-bed scene: settled once with time-of-contact (the scene's
/// `settled` init, 2 τ), velocities zeroed; every run starts from these grains.
fn settled_bed() -> Grains<2> {
    let text =
        Scene::FluidizedBed.text().replace("init = \"random\"", "init = \"settled\"").replace("fraction = 0.6\n", "");
    let spec = scene::parse(&text, &[]).expect("scene");
    let b = scene::build::<2>(&spec, Path::new(".")).expect("settled bed");
    let mut g = b.sim.grains.clone();
    for v in g.vel.iter_mut() {
        *v = Vector::zeros();
    }
    g
}

fn run(scene: Scene, cfg: Cfg, bed: Option<&Grains<2>>) -> Result<Obs, String> {
    let t_end = scene.t_end();
    let mut set = vec![
        format!("collisions.backend={}", backend(cfg.collision)),
        format!("gas.solver={}", cfg.pressure),
        format!("collisions.dt={:e}", cfg.dt),
        format!("run.duration={t_end}"),
        format!("run.output_every={t_end}"),
    ];
    if cfg.pressure == "implicit" {
        set.push(format!("gas.tolerance={:e}", cfg.tol));
    }
    if cfg.collision == CONTACT_DYNAMICS {
        set.extend(["collisions.resting=contact_dynamics".to_string(), "collisions.sleep=true".to_string()]);
    }
    let mut b = build_from(&scene.text(), &set, bed)?;
    let sim = &mut b.sim;
    let steps = (t_end / cfg.dt).round() as u64;
    let per_tau = (1.0 / cfg.dt).round() as u64;
    let every = (0.05 / cfg.dt).round().max(1.0) as u64;
    let z0 = sim.grains.pos.iter().map(|x| x[1]).sum::<f64>() / sim.grains.len() as f64;
    let (mut pressure, mut acc, mut n_acc, mut bub, mut n_bub) = (Vec::new(), 0.0, 0usize, 0.0, 0usize);
    let mut early = Vec::new();
    let early_steps = [(0.2 / cfg.dt).round() as u64, (0.4 / cfg.dt).round() as u64];
    let mut work = 0u64;
    let start = thread_cpu_seconds();
    for s in 1..=steps {
        sim.advance().map_err(|e| e.to_string())?;
        let st = sim.gas.as_ref().unwrap().last_stats();
        work += if cfg.pressure == "explicit" { st.substeps as u64 } else { st.iterations as u64 };
        if early_steps.contains(&s) {
            early.push(sim.gas.as_ref().unwrap().pressure().to_vec());
        }
        if s % per_tau == 0 {
            pressure.push(sim.gas.as_ref().unwrap().pressure().to_vec());
        }
        if s >= per_tau && s % every == 0 {
            let n = sim.grains.len() as f64;
            acc += match scene {
                Scene::Sedimentation => sim.grains.vel.iter().map(|v| v[1]).sum::<f64>() / n,
                Scene::FluidizedBed => sim.grains.pos.iter().map(|x| x[1]).sum::<f64>() / n - z0,
            };
            n_acc += 1;
            if scene == Scene::FluidizedBed && s % (5 * every) == 0 {
                let gas = sim.gas.as_ref().unwrap();
                bub += bubbles::find(gas.grid(), &gas.fields().solid_fraction_raw, 0.2, 4).len() as f64;
                n_bub += 1;
            }
        }
    }
    let cpu = thread_cpu_seconds() - start;
    Ok(Obs {
        early,
        pressure,
        observable: acc / n_acc as f64,
        bubbles: if n_bub > 0 { bub / n_bub as f64 } else { 0.0 },
        cpu,
        steps,
        grains: sim.grains.len(),
        work,
    })
}

/// The 2D scene `text` with the overrides `set`, built, its grains replaced by `bed` when given
/// (their collision history forgotten, the collider's lists invalidated): the common start of
/// every run of the studies.
fn build_from(text: &str, set: &[String], bed: Option<&Grains<2>>) -> Result<scene::Built<2>, String> {
    let spec = scene::parse(text, set).map_err(|e| e.to_string())?;
    let mut b = scene::build::<2>(&spec, Path::new(".")).map_err(|e| e.to_string())?;
    if let Some(bed) = bed {
        b.sim.grains = bed.clone();
        b.sim.grains.forget_collisions();
        b.sim.collider.invalidate();
    }
    Ok(b)
}

/// CPU time of the calling thread, in seconds (`/proc/thread-self/schedstat`, ns resolution):
/// the runs are single-threaded (no pool is installed), so this is their cost, and unlike the
/// wall time it does not grow when other processes share the cores.
fn thread_cpu_seconds() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse::<f64>().ok()))
        .map(|ns| ns * 1e-9)
        .expect("thread CPU time from /proc/thread-self/schedstat (Linux)")
}

/// A run of the dry settled bed (sleeping ladder): CPU time, mean height over [1, 3] τ,
/// steps, collisions, asleep fraction at the end.
struct BedRun {
    cpu: f64,
    observable: f64,
    steps: u64,
    collisions: u64,
    asleep: f64,
}

const BED_T_END: f64 = 3.0;
const SLEEP_SPEEDS: [f64; 4] = [0.025, 0.05, 0.1, 0.2];
/// The dt ladder of the bed, down to about the dry scene's recommended dt (2.3e-4).
const BED_DTS: [f64; 5] = [4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4];
/// dt of the sleep-speed ladder.
const SLEEP_DT: f64 = 2.5e-4;

/// How a bed run rests: awake, or asleep under the default thresholds (relative to g Δt), or
/// under an absolute sleep speed v.
#[derive(Clone, Copy)]
enum Rest {
    Awake,
    Sleep,
    SleepSpeed(f64),
}

fn run_bed(bed: &Grains<2>, dt: f64, backend: &str, resting: &str, rest: Rest) -> BedRun {
    let text = "dim = 2\nseed = 22\n[domain]\nsize = [20.0, 28.0]\n[grains]\ninit = \"random\"\ncount = 2000\n\
                diameter = [0.35, 0.5]\nfraction = 0.6\n[collisions]\nrestitution = 0.8\n[run]\nduration = 3.0\n\
                output_every = 3.0\n[output]\nframes = false\n";
    let mut set = vec![format!("collisions.dt={dt:e}"), format!("collisions.backend={backend}")];
    if backend == "time_of_contact" {
        set.push(format!("collisions.resting={resting}"));
    }
    match rest {
        Rest::Awake => {}
        Rest::Sleep => set.push("collisions.sleep=true".into()),
        Rest::SleepSpeed(v) => {
            set.push("collisions.sleep=true".into());
            set.push(format!("collisions.sleep_speed={v:e}"));
        }
    }
    let mut b = build_from(text, &set, Some(bed)).expect("bed scene");
    let sim = &mut b.sim;
    let steps = (BED_T_END / dt).round() as u64;
    let (per_tau, every) = ((1.0 / dt).round() as u64, (0.05 / dt).round().max(1.0) as u64);
    let (mut acc, mut n_acc, mut collisions) = (0.0, 0usize, 0u64);
    let start = thread_cpu_seconds();
    for s in 1..=steps {
        collisions += sim.advance().expect("bed step").collisions;
        if s >= per_tau && s % every == 0 {
            acc += sim.grains.pos.iter().map(|x| x[1]).sum::<f64>() / sim.grains.len() as f64;
            n_acc += 1;
        }
    }
    let cpu = thread_cpu_seconds() - start;
    let asleep = match &sim.collider {
        grainflow::collide::Collider::TimeOfContact(t) => t.sleeping() as f64 / sim.grains.len() as f64,
        #[allow(unreachable_patterns)]
        _ => 0.0,
    };
    BedRun { cpu, observable: acc / n_acc as f64, steps, collisions, asleep }
}

fn rel(a: &[f64], b: &[f64]) -> f64 {
    let d: f64 = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt();
    d / b.iter().map(|y| y * y).sum::<f64>().sqrt()
}

/// (early pressure error, late pressure error, observable error)
fn errors(o: &Obs, r: &Obs) -> (f64, f64, f64) {
    let mean = |a: &[Vec<f64>], b: &[Vec<f64>]| a.iter().zip(b).map(|(x, y)| rel(x, y)).sum::<f64>() / b.len() as f64;
    let es = ((o.observable - r.observable) / r.observable).abs();
    (mean(&o.early, &r.early), mean(&o.pressure, &r.pressure), es)
}

struct Row {
    scene: Scene,
    cfg: Cfg,
    ladder: &'static str,
    result: Result<(Obs, [f64; 3]), String>,
}

/// The dense-phase scheme of the shipped dense scenes: time-of-contact with contact dynamics
/// for resting contacts and sleeping (`collisions.resting = "contact_dynamics"`,
/// `collisions.sleep = true`, default sleep thresholds), run as a third "collision" column.
const CONTACT_DYNAMICS: &str = "contact_dynamics";
/// The three collision columns of the gas scenes.
const COLLISIONS: [&str; 3] = ["time_of_contact", CONTACT_DYNAMICS, "soft_sphere"];

/// The `collisions.backend` a collision column runs on.
fn backend(collision: &str) -> &str {
    if collision == CONTACT_DYNAMICS { "time_of_contact" } else { collision }
}

const DTS: [f64; 4] = [4e-3, 2e-3, 1e-3, 5e-4];
const TOLS: [f64; 3] = [1e-4, 1e-6, 1e-10];
const DT_REF: f64 = 1.25e-4;

/// A collision column's reference run (direct pressure at `DT_REF`) and the errors of its floor
/// (the reference rerun at PCG tolerance 1e-12): `[e_P early, e_P, e_obs]`.
type Reference = (Scene, &'static str, Obs, [f64; 3]);

/// A run of the dry settled bed: ladder, dt, sleep speed, result.
type BedRow = (&'static str, f64, Option<f64>, BedRun);

fn main() {
    if std::env::args().any(|a| a == "--adaptive") {
        if std::env::args().any(|a| a == "--plot-only") {
            adaptive_figure(&Table::read(Path::new("paper/time_vs_error_adaptive.csv")).expect("csv"));
        } else {
            adaptive_study();
        }
        return;
    }
    if std::env::args().any(|a| a == "--plot-only") {
        figure(&Table::read(Path::new("paper/time_vs_error.csv")).expect("paper/time_vs_error.csv"));
        return;
    }
    let t0 = std::time::Instant::now();
    let load0 = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    eprintln!("settling the fluidized bed once…");
    let bed = settled_bed();
    let (rows, refs) = coupled_study(&bed);
    let (bed_ref, bed_rows) = bed_study(&bed);
    let load1 = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();

    let csv = table(&rows, &refs, &bed_ref, &bed_rows, bed.len());
    std::fs::create_dir_all("paper").unwrap();
    std::fs::write("paper/time_vs_error.csv", &csv).unwrap();
    figure(&Table::parse(&csv));

    let mut md = String::new();
    markdown_head(&mut md, t0.elapsed().as_secs_f64(), &load0, &load1);
    markdown_runs(&mut md, &rows, &refs);
    markdown_front(&mut md, &rows);
    markdown_reading(&mut md, &rows);
    markdown_sleep(&mut md, &bed_ref, &bed_rows, bed.len());
    md.push_str(ADAPTIVE_SECTION);
    std::fs::write("paper/time_vs_error.md", md).unwrap();
    eprintln!("wrote paper/time_vs_error.{{csv,png,md}} in {:.0} s", t0.elapsed().as_secs_f64());
}

/// The coupled scenes (sedimentation, fluidized bed), per collision column: the reference, its
/// floor, and the dt and tolerance ladders of every pressure backend.
fn coupled_study(bed: &Grains<2>) -> (Vec<Row>, Vec<Reference>) {
    let mut rows: Vec<Row> = Vec::new();
    let mut refs = Vec::new();
    for scene in [Scene::Sedimentation, Scene::FluidizedBed] {
        let bed = if scene == Scene::FluidizedBed { Some(bed) } else { None };
        for collision in COLLISIONS {
            let rcfg = Cfg { collision, pressure: "direct", dt: DT_REF, tol: 0.0 };
            let reference = run(scene, rcfg, bed).expect("reference runs");
            let floor_cfg = Cfg { collision, pressure: "implicit", dt: DT_REF, tol: 1e-12 };
            let floor = run(scene, floor_cfg, bed).expect("floor run");
            let (fe, fp, fs) = errors(&floor, &reference);
            eprintln!(
                "{} {collision}: reference {:.1} s, observable {:.5}, floor e_P0 {fe:.2e} e_P {fp:.2e} e_obs {fs:.2e}",
                scene.name(),
                reference.cpu,
                reference.observable
            );
            let mut cases: Vec<(Cfg, &'static str)> = Vec::new();
            // contact dynamics changes the grains, not the gas: its column takes the two
            // pressure backends on the front (implicit, direct), not the explicit and tolerance ladders
            let pressures: &[&'static str] = if collision == CONTACT_DYNAMICS {
                &["implicit", "direct"]
            } else {
                &["explicit", "implicit", "direct"]
            };
            for &pressure in pressures {
                for &dt in &DTS {
                    cases.push((Cfg { collision, pressure, dt, tol: 1e-8 }, "dt"));
                }
            }
            if collision != CONTACT_DYNAMICS {
                for &tol in &TOLS {
                    cases.push((Cfg { collision, pressure: "implicit", dt: 1e-3, tol }, "tolerance"));
                }
            }
            for (cfg, ladder) in cases {
                let result = run(scene, cfg, bed).map(|o| {
                    let (e0, ep, es) = errors(&o, &reference);
                    (o, [e0, ep, es])
                });
                match &result {
                    Ok((o, [e0, ep, es])) => eprintln!(
                        "  {collision:>15} {:>8} dt {:.1e} tol {:.0e}: {:.2} s, e_P0 {e0:.2e}, e_P {ep:.2e}, e_obs {es:.2e}",
                        cfg.pressure, cfg.dt, cfg.tol, o.cpu
                    ),
                    Err(e) => eprintln!("  {collision} {} dt {:.1e}: refused: {e}", cfg.pressure, cfg.dt),
                }
                rows.push(Row { scene, cfg, ladder, result });
            }
            refs.push((scene, collision, reference, [fe, fp, fs]));
        }
    }
    (rows, refs)
}

/// The dry settled bed, awake (dt ladder) and sleeping (sleep-speed ladder), and the
/// soft-sphere backend on the same bed; against the awake reference at `DT_REF`.
fn bed_study(bed: &Grains<2>) -> (BedRun, Vec<BedRow>) {
    let tc = "time_of_contact";
    let bed_ref = run_bed(bed, DT_REF, tc, "collisions", Rest::Awake);
    let mut bed_rows: Vec<BedRow> = Vec::new();
    for &dt in &BED_DTS {
        bed_rows.push(("dt", dt, None, run_bed(bed, dt, tc, "collisions", Rest::Awake)));
    }
    for &dt in &BED_DTS {
        bed_rows.push(("contact dynamics dt", dt, None, run_bed(bed, dt, tc, "contact_dynamics", Rest::Awake)));
    }
    for &dt in &BED_DTS {
        let r = run_bed(bed, dt, tc, "contact_dynamics", Rest::Sleep);
        bed_rows.push(("contact dynamics sleep dt", dt, None, r));
    }
    for &v in &SLEEP_SPEEDS {
        let r = run_bed(bed, SLEEP_DT, tc, "collisions", Rest::SleepSpeed(v));
        bed_rows.push(("sleep", SLEEP_DT, Some(v), r));
    }
    for &dt in &BED_DTS {
        if dt != SLEEP_DT {
            bed_rows.push(("sleep dt", dt, Some(0.1), run_bed(bed, dt, tc, "collisions", Rest::SleepSpeed(0.1))));
        }
    }
    // the soft-sphere backend on the same bed (its own contact sub-step under the coupled dt)
    for &dt in &[1e-3, SLEEP_DT] {
        bed_rows.push(("soft sphere dt", dt, None, run_bed(bed, dt, "soft_sphere", "collisions", Rest::Awake)));
    }
    for (ladder, dt, v, r) in &bed_rows {
        eprintln!(
            "  settled bed {ladder} dt {dt:.1e} sleep {v:?}: {:.2} s, e_obs {:.2e}, asleep {:.0} %",
            r.cpu,
            ((r.observable - bed_ref.observable) / bed_ref.observable).abs(),
            100.0 * r.asleep
        );
    }
    (bed_ref, bed_rows)
}
