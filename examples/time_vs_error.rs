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

/// `paper/time_vs_error.csv`: every run, the references and floors, the dry bed's runs
/// (`grains`: the bed's grain count).
fn table(rows: &[Row], refs: &[Reference], bed_ref: &BedRun, bed_rows: &[BedRow], grains: usize) -> String {
    let mut csv = String::from(
        "scene,collision,pressure,ladder,dt,tolerance,status,cpu_seconds,steps,ns_per_grain_step,rel_error_pressure_early,rel_error_pressure,rel_error_observable,observable,observable_reference,bubbles_mean,pcg_iterations_or_explicit_substeps\n",
    );
    for r in rows {
        let reference = &refs.iter().find(|x| x.0 == r.scene && x.1 == r.cfg.collision).unwrap().2;
        let tol = if r.cfg.pressure == "implicit" { format!("{:e}", r.cfg.tol) } else { String::new() };
        match &r.result {
            Ok((o, [e0, ep, es])) => {
                let _ = writeln!(
                    csv,
                    "{},{},{},{},{:e},{tol},ok,{:.4},{},{:.1},{e0:.4e},{ep:.4e},{es:.4e},{:.6},{:.6},{:.3},{}",
                    r.scene.name(),
                    r.cfg.collision,
                    r.cfg.pressure,
                    r.ladder,
                    r.cfg.dt,
                    o.cpu,
                    o.steps,
                    1e9 * o.cpu / (o.steps as f64 * o.grains as f64),
                    o.observable,
                    reference.observable,
                    o.bubbles,
                    o.work
                );
            }
            Err(e) => {
                let _ = writeln!(
                    csv,
                    "{},{},{},{},{:e},{tol},refused: {},,,,,,,,{:.6},,",
                    r.scene.name(),
                    r.cfg.collision,
                    r.cfg.pressure,
                    r.ladder,
                    r.cfg.dt,
                    e.replace(',', ";"),
                    reference.observable
                );
            }
        }
    }
    for (scene, collision, reference, [fe, fp, fs]) in refs {
        let _ = writeln!(
            csv,
            "{},{collision},direct,reference,{DT_REF:e},,ok,{:.4},{},{:.1},0,0,0,{:.6},{:.6},{:.3},0",
            scene.name(),
            reference.cpu,
            reference.steps,
            1e9 * reference.cpu / (reference.steps as f64 * reference.grains as f64),
            reference.observable,
            reference.observable,
            reference.bubbles
        );
        let _ = writeln!(
            csv,
            "{},{collision},implicit,floor,{DT_REF:e},1e-12,ok,,,,{fe:.4e},{fp:.4e},{fs:.4e},,{:.6},,",
            scene.name(),
            reference.observable
        );
    }
    let bed_err = |r: &BedRun| ((r.observable - bed_ref.observable) / bed_ref.observable).abs();
    for (ladder, dt, v, r) in bed_rows {
        let ladder = match v {
            Some(v) => format!("{ladder} {v}"),
            None => ladder.to_string(),
        };
        let _ = writeln!(
            csv,
            "settled_bed_dry,{},none,{ladder},{dt:e},,ok,{:.4},{},{:.1},,,{:.4e},{:.6},{:.6},,{}",
            if ladder.starts_with("soft sphere") { "soft_sphere" } else { "time_of_contact" },
            r.cpu,
            r.steps,
            1e9 * r.cpu / (r.steps as f64 * grains as f64),
            bed_err(r),
            r.observable,
            bed_ref.observable,
            r.collisions
        );
    }
    csv
}

/// The summary's title, how it was generated (`wall` seconds, the load averages at start and
/// end) and the scenes.
fn markdown_head(md: &mut String, wall: f64, load0: &str, load1: &str) {
    let _ = writeln!(md, "# Run time against error, whole coupled model\n");
    let _ = writeln!(
        md,
        "Generated by `cargo run --release --example time_vs_error` in {:.0} s (load average {} at start, {} at the end; 2 shared cores, one thread per run; times are the CPU time of the stepping loop's thread, which the load changes far less than the wall time — cache and memory-bandwidth sharing still add some). Data: `time_vs_error.csv`; figure: `time_vs_error.png` (CPU time of the stepping loop against error, log-log; top row sedimentation, middle row fluidized bed, bottom row the dry settled bed awake and sleeping; left the pressure field at 0.2 and 0.4 τ, middle at 1, 2, … τ, right the scene's scalar observable).\n",
        wall,
        load0.split_whitespace().take(3).collect::<Vec<_>>().join(" "),
        load1.split_whitespace().take(3).collect::<Vec<_>>().join(" ")
    );
    let _ = writeln!(md, "![time vs error](time_vs_error.png)\n");
    let _ = writeln!(
        md,
        "Scenes (reduced from `scenes/sedimentation_2d.toml` and `scenes/fluidized_bed_2d.toml`, same physics): sedimentation, 2000 discs, 20 l wide, area fraction 0.47, open top, 3 τ; fluidized bed, 2000 discs settled in 20 l × 28 l, 0.4 U0 injected at the bottom (2× the paper's), equal removal at the closed top, 4 τ (the bed lifts and expands; voids are rare this early, see the bubbles column). Error: relative L2 of the pressure field averaged over t = 0.2 and 0.4 τ (e_P early, before perturbations have grown) and over t = 1 τ, 2 τ, … (e_P), and the relative error of the settling speed (mean vertical velocity over [1, 3] τ) or of the bed expansion (mean grain height over [1, 4] τ minus the initial), each against the reference of the same collision backend (direct pressure, dt = {DT_REF:e}). The floor is the reference against itself rerun with implicit pressure at tolerance 1e-12: the distance two runs that differ by round-off reach in the window (chaotic amplification); errors near the floor are not resolved.\n"
    );
}

/// The references, their floors and differences, and the table of every run.
fn markdown_runs(md: &mut String, rows: &[Row], refs: &[Reference]) {
    let _ = writeln!(
        md,
        "| scene | collision | reference CPU s | reference observable | floor e_P(0.2, 0.4 τ) | floor e_P(1, 2, … τ) | floor e_obs |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|");
    for (scene, collision, reference, [fe, fp, fs]) in refs {
        let _ = writeln!(
            md,
            "| {} | {collision} | {:.1} | {:.5} | {fe:.2e} | {fp:.2e} | {fs:.2e} |",
            scene.name(),
            reference.cpu,
            reference.observable
        );
    }
    // the three references against one another: the model difference of the dense-phase scheme
    let _ = writeln!(
        md,
        "\nThe references of the three collision columns against one another (direct pressure, dt = {DT_REF:e}; `contact_dynamics` is time-of-contact with `collisions.resting = \"contact_dynamics\"` and `collisions.sleep = true`, the scheme of the shipped dense scenes): relative difference of the observable, and the relative L2 distance of the pressure fields as above.\n\n| scene | pair | observable difference | e_P(0.2, 0.4 τ) | e_P(1, 2, … τ) |\n|---|---|---|---|---|"
    );
    for scene in [Scene::Sedimentation, Scene::FluidizedBed] {
        let get = |c: &str| refs.iter().find(|x| x.0 == scene && x.1 == c).map(|x| &x.2);
        for (a, b) in [
            (CONTACT_DYNAMICS, "time_of_contact"),
            (CONTACT_DYNAMICS, "soft_sphere"),
            ("soft_sphere", "time_of_contact"),
        ] {
            if let (Some(ra), Some(rb)) = (get(a), get(b)) {
                let (e0, ep, _) = errors(ra, rb);
                let d = (ra.observable - rb.observable) / rb.observable;
                let _ = writeln!(md, "| {} | {a} − {b} | {d:+.2e} | {e0:.2e} | {ep:.2e} |", scene.name());
            }
        }
    }
    let _ = writeln!(
        md,
        "\n| scene | collision | pressure | dt | tol | CPU s | ns/grain-step | e_P(0.2, 0.4 τ) | e_P(1, 2, … τ) | e_obs | bubbles | PCG iterations / explicit sub-steps |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    for r in rows {
        let tol = if r.cfg.pressure == "implicit" { format!("{:.0e}", r.cfg.tol) } else { "–".into() };
        match &r.result {
            Ok((o, [e0, ep, es])) => {
                let _ = writeln!(
                    md,
                    "| {} | {} | {} | {:.1e} | {tol} | {:.2} | {:.0} | {e0:.2e} | {ep:.2e} | {es:.2e} | {} | {} |",
                    r.scene.name(),
                    r.cfg.collision,
                    r.cfg.pressure,
                    r.cfg.dt,
                    o.cpu,
                    1e9 * o.cpu / (o.steps as f64 * o.grains as f64),
                    if r.scene == Scene::FluidizedBed { format!("{:.2}", o.bubbles) } else { "–".into() },
                    if r.cfg.pressure == "direct" { "–".to_string() } else { o.work.to_string() }
                );
            }
            Err(e) => {
                let _ = writeln!(
                    md,
                    "| {} | {} | {} | {:.1e} | {tol} | refused: {e} | | | | | | |",
                    r.scene.name(),
                    r.cfg.collision,
                    r.cfg.pressure,
                    r.cfg.dt
                );
            }
        }
    }
}

/// The front: the cheapest run reaching each early-pressure error threshold.
fn markdown_front(md: &mut String, rows: &[Row]) {
    let _ = writeln!(md, "\n## The front\n");
    let _ = writeln!(
        md,
        "Cheapest run (CPU time in this sweep) reaching an early-pressure error e_P(0.2, 0.4 τ) at or below a threshold, per scene and collision backend:\n"
    );
    let _ = writeln!(
        md,
        "| scene | collision | threshold | cheapest: pressure, dt, tol | CPU s | next pressure backend at the same threshold | CPU s |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|");
    for scene in [Scene::Sedimentation, Scene::FluidizedBed] {
        for collision in COLLISIONS {
            for thr in [3e-2, 1e-2, 3e-3, 1e-3] {
                let ok: Vec<(&Row, f64)> = rows
                    .iter()
                    .filter(|r| r.scene == scene && r.cfg.collision == collision)
                    .filter_map(|r| r.result.as_ref().ok().filter(|(_, e)| e[0] <= thr).map(|(o, _)| (r, o.cpu)))
                    .collect();
                let best = ok.iter().min_by(|a, b| a.1.partial_cmp(&b.1).unwrap());
                let Some(&(br, bw)) = best else {
                    let _ = writeln!(md, "| {} | {collision} | {thr:.0e} | none | | | |", scene.name());
                    continue;
                };
                let other = ok
                    .iter()
                    .filter(|(r, _)| r.cfg.pressure != br.cfg.pressure)
                    .min_by(|a, b| a.1.partial_cmp(&b.1).unwrap());
                let desc = |r: &Row| {
                    if r.cfg.pressure == "implicit" {
                        format!("{}, {:.0e}, {:.0e}", r.cfg.pressure, r.cfg.dt, r.cfg.tol)
                    } else {
                        format!("{}, {:.0e}", r.cfg.pressure, r.cfg.dt)
                    }
                };
                let (od, ow) = other.map(|(r, w)| (desc(r), format!("{w:.2}"))).unwrap_or(("–".into(), String::new()));
                let _ = writeln!(
                    md,
                    "| {} | {collision} | {thr:.0e} | {} | {bw:.2} | {od} | {ow} |",
                    scene.name(),
                    desc(br)
                );
            }
        }
    }
}

/// The reading of the sweep, with the ratios it quotes computed from the rows.
fn markdown_reading(md: &mut String, rows: &[Row]) {
    let find = |scene: Scene, collision: &str, pressure: &str, dt: f64, tol: f64| {
        rows.iter()
            .find(|r| {
                r.scene == scene
                    && r.cfg.collision == collision
                    && r.cfg.pressure == pressure
                    && r.cfg.dt == dt
                    && (pressure != "implicit" || r.cfg.tol == tol)
            })
            .and_then(|r| r.result.as_ref().ok())
    };
    let range = |v: &[f64]| {
        (v.iter().copied().fold(f64::INFINITY, f64::min), v.iter().copied().fold(f64::NEG_INFINITY, f64::max))
    };
    let (mut expl, mut soft, mut iters) = (Vec::new(), Vec::new(), Vec::new());
    for scene in [Scene::Sedimentation, Scene::FluidizedBed] {
        for collision in ["time_of_contact", "soft_sphere"] {
            for &dt in &DTS {
                if let (Some(a), Some(b)) =
                    (find(scene, collision, "explicit", dt, 0.0), find(scene, collision, "implicit", dt, 1e-8))
                {
                    expl.push(a.0.cpu / b.0.cpu);
                }
            }
            let w8 = find(scene, collision, "implicit", 1e-3, 1e-8).map(|x| x.0.work as f64).unwrap_or(f64::NAN);
            for &tol in &[1e-4, 1e-6] {
                if let Some(a) = find(scene, collision, "implicit", 1e-3, tol) {
                    iters.push(a.0.work as f64 / w8);
                }
            }
        }
        for pressure in ["explicit", "implicit", "direct"] {
            for &dt in &DTS {
                if let (Some(a), Some(b)) =
                    (find(scene, "soft_sphere", pressure, dt, 1e-8), find(scene, "time_of_contact", pressure, dt, 1e-8))
                {
                    soft.push(a.0.cpu / b.0.cpu);
                }
            }
        }
    }
    let (elo, ehi) = range(&expl);
    let (slo, shi) = range(&soft);
    let (ilo, ihi) = range(&iters);
    let _ = writeln!(
        md,
        "\nReading it (this sweep; CPU times still carry some of the shared machine's noise — cache and memory bandwidth are shared — so single comparisons within ~20 % are not resolved; the PCG iteration and explicit sub-step counts in the table are noise-free):\n\n\
- **Early pressure error (deterministic regime) is first order in dt for every backend pair in the sedimentation scene**: 1.23e-2, 5.9e-3, 2.8e-3, 1.2e-3 (implicit and direct are identical to the printed digits) for dt = 4, 2, 1, 0.5 × 1e-3, as `convergence.md` measured on smooth cases. In the fluidized bed the early errors are larger (time-of-contact 6.3e-2 … 1.3e-2: the injection switched on at t = 0 drives a stiff transient through the dense bed) and fall at order 0.5–1.2. The explicit backend has about half the error at the same dt (it integrates the gas at its stability sub-step, so only the coupling splitting remains) but costs {elo:.1}–{ehi:.1}× the implicit CPU time at the same dt. Down to 3e-3 the implicit and direct backends are the front; an error of 1e-3 is reached within this ladder only by explicit at dt = 5e-4 (implicit would need dt ≈ 2.5e-4, about twice its dt = 5e-4 cost, i.e. comparable): that short-window accuracy is the one regime in which explicit is competitive.\n\
- **Tolerance**: at dt = 1e-3 the implicit tolerances 1e-4 … 1e-10 give the same errors to two or three digits (the dt error dominates; the gas ledger is exact at any tolerance by the conservation shift, `pressure.md`). Tolerances 1e-4 and 1e-6 take {ilo:.2}–{ihi:.2}× the PCG iterations of 1e-8; the cpu-time saving that implies (the pressure solve is a part of the step) is below this machine's noise.\n\
- **Direct vs implicit**: equal errors; on these small lattices (21 × 31, 21 × 29 nodes) the direct re-factorisation is as cheap as PCG. At the paper's 61 × 85 and in 3D the bench in `pressure.md` measures PCG 8× (2D) and 130× (3D) cheaper per step with coefficients changing every step, so the implicit backend is the one that scales.\n\
- **Late pressure (t ≥ 1 τ) and the scalar observables saturate at the chaotic floor** for the soft-sphere runs and the time-of-contact sedimentation (floor e_P 4e-3 – 7e-3): beyond the first τ two runs that differ only by round-off decorrelate at the grain scale, so errors below that floor cannot be resolved by a single run, and every dt ≤ 2e-3 is \"converged\" to that level. The settling speed itself is robust: its errors are 1e-4 – 4e-3 (≤ 0.4 %), and the two collision backends' references agree to 0.1 % (sedimentation) and 0.2 % (bed expansion).\n\
- **Time-of-contact in the dense bed is not chaotic over 4 τ here (floor 1e-13) but its error does not decrease monotonically with dt** (bed expansion 6.8e-4, 2.9e-3, 2.4e-3, 1.1e-3): the time-of-contact rule (elastic if a grain collided in this or the previous step) depends on dt itself, so in an enduring-contact bed the dissipation, and with it the model, changes with dt. The errors stay ≤ 0.3 % of the expansion.\n\
- **Soft-sphere costs {slo:.1}–{shi:.1}× time-of-contact per run** at the same coupled dt and pressure backend (its DEM sub-step is set by the contact time, ≈ 2.4e-4 τ for the lightest pair) with the same errors; it is not on the front for these frictionless scenes.\n"
    );
}

/// Sleeping: the dry settled bed's table and its comparisons (`grains`: the bed's grain count).
fn markdown_sleep(md: &mut String, bed_ref: &BedRun, bed_rows: &[BedRow], grains: usize) {
    let bed_err = |r: &BedRun| ((r.observable - bed_ref.observable) / bed_ref.observable).abs();
    let _ = writeln!(
        md,
        "\n## Sleeping: the dry settled bed\n\n\
The settled bed of the fluidized-bed scene without gas (2000 discs, 20 l × 28 l, time-of-contact, r = 0.8, 3 τ). \
Observable: the mean grain height over [1, 3] τ; reference: awake at dt = {DT_REF:e} (mean height {:.5} l). \
Awake runs take a dt ladder down to the dry scene's recommended dt (2.3e-4); sleeping runs (`collisions.sleep = true`, \
`collisions.sleep_speed` = v, wake speed 5 v) a ladder of v at dt = {SLEEP_DT:e} and v = 0.1 over the dt ladder. Bottom panel of the figure.\n\n\
| run | dt | CPU s | ns/grain-step | collisions per grain-step | asleep at 3 τ | e_obs (mean height) |\n|---|---|---|---|---|---|---|",
        bed_ref.observable
    );
    for (ladder, dt, v, r) in bed_rows {
        let name = match (v, *ladder) {
            (Some(v), _) => format!("sleep, v = {v}"),
            (None, "contact dynamics sleep dt") => "contact dynamics + sleep (default thresholds)".into(),
            (None, "soft sphere dt") => "soft sphere (awake)".into(),
            (None, _) => format!("awake ({ladder} ladder)"),
        };
        let _ = writeln!(
            md,
            "| {name} | {dt:.1e} | {:.2} | {:.1} | {:.3} | {:.0} % | {:.2e} |",
            r.cpu,
            1e9 * r.cpu / (r.steps as f64 * grains as f64),
            r.collisions as f64 / (r.steps as f64 * grains as f64),
            100.0 * r.asleep,
            bed_err(r)
        );
    }
    let _ = writeln!(md);
    for r in bed_rows.iter().filter(|r| r.0 == "contact dynamics dt") {
        if let Some(awake) = bed_rows.iter().find(|a| a.0 == "dt" && a.1 == r.1) {
            let _ = writeln!(
                md,
                "- contact dynamics (`collisions.resting = \"contact_dynamics\"`) at dt = {:.1e}: {:.2}× the elastic rule's CPU time at the same dt, mean-height error {:.2e} against the elastic rule's reference (elastic rule at the same dt: {:.2e}; the two schemes carry the bed differently, so this error includes the model difference)",
                r.1,
                r.3.cpu / awake.3.cpu,
                bed_err(&r.3),
                bed_err(&awake.3)
            );
        }
    }
    let soft = bed_rows.iter().find(|r| r.0 == "soft sphere dt" && r.1 == SLEEP_DT).map(|r| r.3.observable);
    for r in bed_rows.iter().filter(|r| r.0 == "contact dynamics sleep dt") {
        if let (Some(awake), Some(soft)) = (bed_rows.iter().find(|a| a.0 == "dt" && a.1 == r.1), soft) {
            let _ = writeln!(
                md,
                "- contact dynamics with sleeping (the dense scenes' default) at dt = {:.1e}: {:.2}× the elastic rule's CPU time at the same dt, {:.0} % asleep at 3 τ, mean height {:+.2e} relative to the elastic rule's reference and {:+.2e} relative to the soft-sphere bed (dt = {SLEEP_DT:e})",
                r.1,
                r.3.cpu / awake.3.cpu,
                100.0 * r.3.asleep,
                (r.3.observable - bed_ref.observable) / bed_ref.observable,
                (r.3.observable - soft) / soft
            );
        }
    }
    if let Some(soft) = soft {
        let _ = writeln!(
            md,
            "- the soft-sphere bed's mean height is {:+.2e} relative to the elastic rule's reference",
            (soft - bed_ref.observable) / bed_ref.observable
        );
    }
    for r in bed_rows.iter().filter(|r| r.0 == "sleep" || r.0 == "sleep dt") {
        if let Some(awake) = bed_rows.iter().find(|a| a.0 == "dt" && a.1 == r.1) {
            let _ = writeln!(
                md,
                "- sleep speed {} at dt = {:.1e}: {:.2}× the awake CPU time at the same dt, {:.0} % asleep at 3 τ, mean-height error {:.2e} (awake at the same dt: {:.2e})",
                r.2.unwrap_or(0.0),
                r.1,
                r.3.cpu / awake.3.cpu,
                100.0 * r.3.asleep,
                bed_err(&r.3),
                bed_err(&awake.3)
            );
        }
    }
}

/// `paper/time_vs_error.png` from the table `paper/time_vs_error.csv` holds: 3 × 3 panels,
/// CPU time against error, log-log.
fn figure(t: &Table) {
    let col = |name: &str| t.column(name).unwrap();
    let txt = |name: &str| t.text(name).unwrap();
    let (scene, collision, pressure, ladder, status) =
        (txt("scene"), txt("collision"), txt("pressure"), txt("ladder"), txt("status"));
    let (dt, tol, cpu) = (col("dt"), col("tolerance"), col("cpu_seconds"));
    let errors = [col("rel_error_pressure_early"), col("rel_error_pressure"), col("rel_error_observable")];
    let rows = 0..t.rows.len();
    let short = |c: &str| match c {
        "time_of_contact" => "TC",
        CONTACT_DYNAMICS => "TC+CD+sleep",
        _ => "soft",
    };
    let panel = |name: &str, which: usize, title: &str| {
        let mut p = Plot::new(title, "CPU time (s)", if which < 2 { "pressure error" } else { "observable error" });
        p.xlog = true;
        p.ylog = true;
        for c in COLLISIONS {
            for (pr, lad) in [("explicit", "dt"), ("implicit", "dt"), ("direct", "dt"), ("implicit", "tolerance")] {
                if c == CONTACT_DYNAMICS && lad == "tolerance" {
                    continue; // no tolerance ladder in this column (only its dt = 1e-3 point)
                }
                let mut pts: Vec<(f64, f64)> = rows
                    .clone()
                    .filter(|&i| {
                        scene[i] == name
                            && collision[i] == c
                            && pressure[i] == pr
                            && status[i] == "ok"
                            && (ladder[i] == lad || (lad == "tolerance" && dt[i] == 1e-3 && tol[i] == 1e-8))
                    })
                    .map(|i| (cpu[i], errors[which][i]))
                    .collect();
                if pts.is_empty() {
                    continue;
                }
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                let label = if lad == "tolerance" {
                    format!("{} + implicit, tol", short(c))
                } else {
                    format!("{} + {pr}", short(c))
                };
                p.add(&label, pts, true, true);
            }
        }
        p.render(560, 560).unwrap()
    };
    let mut panels = vec![
        panel("sedimentation", 0, "Sedimentation: P at t = 0.2, 0.4 τ"),
        panel("sedimentation", 1, "Sedimentation: P at t = 1, 2, 3 τ"),
        panel("sedimentation", 2, "Sedimentation: settling speed"),
        panel("fluidized_bed", 0, "Fluidized bed: P at t = 0.2, 0.4 τ"),
        panel("fluidized_bed", 1, "Fluidized bed: P at t = 1 … 4 τ"),
        panel("fluidized_bed", 2, "Fluidized bed: bed expansion"),
    ];
    // the dry settled bed: each series in its ladder's order (dt falling, or sleep speed rising)
    let mut p = Plot::new("Settled bed (dry, TC): mean height", "CPU time (s)", "observable error");
    p.xlog = true;
    p.ylog = true;
    type Keep = fn(&str) -> bool;
    let series: [(&str, Keep); 6] = [
        ("elastic rule, dt ladder", |l| l == "dt"),
        ("contact dynamics + sleep, dt ladder", |l| l.starts_with("contact dynamics sleep dt")),
        ("soft sphere, dt 10⁻³ and 2.5·10⁻⁴", |l| l.starts_with("soft sphere dt")),
        ("sleep v = 0.025 … 0.2, dt = 2.5·10⁻⁴", |l| l.starts_with("sleep ") && !l.starts_with("sleep dt")),
        ("sleep v = 0.1, dt ladder", |l| l.starts_with("sleep dt") || l == "sleep 0.1"),
        ("contact dynamics, dt ladder", |l| l.starts_with("contact dynamics dt")),
    ];
    for (label, keep) in series {
        let mut rs: Vec<usize> =
            rows.clone().filter(|&i| scene[i] == "settled_bed_dry" && status[i] == "ok" && keep(ladder[i])).collect();
        let speed = |i: usize| ladder[i].rsplit(' ').next().and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
        rs.sort_by(|&a, &b| dt[b].total_cmp(&dt[a]).then(speed(a).total_cmp(&speed(b))));
        p.add(label, rs.iter().map(|&i| (cpu[i], errors[2][i].max(1e-9))).collect(), true, true);
    }
    panels.push(p.render(560, 560).unwrap());
    plot::grid(&panels, 3, 10).write_png(Path::new("paper/time_vs_error.png")).unwrap();
}

// ------------------------------------------------------------------ adaptive dt (issue 22)

/// The scenes of the adaptive study.
#[derive(Clone, Copy, PartialEq)]
enum AScene {
    Sedimentation,
    FluidizedBed,
    DryPour,
}

impl AScene {
    fn name(self) -> &'static str {
        match self {
            AScene::Sedimentation => "sedimentation",
            AScene::FluidizedBed => "fluidized_bed",
            AScene::DryPour => "dry_pour",
        }
    }
    fn t_end(self) -> f64 {
        match self {
            AScene::DryPour => 8.0,
            s => Scene::t_end(if s == AScene::Sedimentation { Scene::Sedimentation } else { Scene::FluidizedBed }),
        }
    }
    fn text(self) -> String {
        match self {
            AScene::Sedimentation => Scene::Sedimentation.text(),
            AScene::FluidizedBed => Scene::FluidizedBed.text(),
            AScene::DryPour => "dim = 2\nseed = 23\n[domain]\nsize = [20.0, 40.0]\n[grains]\ninit = \"random\"\n\
                 count = 2000\ndiameter = [0.35, 0.5]\n[collisions]\nrestitution = 0.8\n[run]\nduration = 1.0\n\
                 output_every = 1.0\n[output]\nframes = false\n"
                .into(),
        }
    }
    /// The collision scheme of the shipped scene it stands for.
    fn sets(self) -> Vec<String> {
        match self {
            AScene::FluidizedBed => vec![],
            _ => vec!["collisions.resting=contact_dynamics".into(), "collisions.sleep=true".into()],
        }
    }
}

/// One run of the adaptive study: observables, cost.
struct ARun {
    early: Vec<Vec<f64>>,
    pressure: Vec<Vec<f64>>,
    observable: f64,
    /// The dry pour's final mean height; the fluidized bed's mean bubble count.
    second: f64,
    max_overlap: f64,
    steps: u64,
    cpu: f64,
}

/// `dt`: a fixed step, or `None` for the adaptive one at `safety`.
fn run_adaptive_case(
    scene: AScene,
    dt: Option<f64>,
    safety: f64,
    pressure: &str,
    bed: Option<&Grains<2>>,
) -> Result<ARun, String> {
    let t_end = scene.t_end();
    // samples every 0.05 τ: the output interval, which the adaptive dt lands on exactly
    let sample = 0.05;
    let mut set = scene.sets();
    set.extend([format!("run.duration={t_end}"), format!("run.output_every={sample}")]);
    match dt {
        Some(dt) => set.push(format!("collisions.dt={dt:e}")),
        None => set.extend(["collisions.dt=\"adaptive\"".to_string(), format!("collisions.dt_safety={safety}")]),
    }
    if scene != AScene::DryPour {
        set.push(format!("gas.solver={pressure}"));
    }
    let mut b = build_from(&scene.text(), &set, bed)?;
    let sim = &mut b.sim;
    let n = sim.grains.len() as f64;
    let z0 = sim.grains.pos.iter().map(|x| x[1]).sum::<f64>() / n;
    let (mut early, mut pressure_at, mut acc, mut n_acc, mut bub, mut n_bub) =
        (Vec::new(), Vec::new(), 0.0, 0usize, 0.0, 0usize);
    let mut max_overlap = 0.0f64;
    let start = thread_cpu_seconds();
    let mut k = 0u64; // samples taken
    while k < (t_end / sample).round() as u64 {
        let s = sim.advance().map_err(|e| e.to_string())?;
        max_overlap = max_overlap.max(s.max_overlap);
        let t = sim.time();
        if (t / sample - (k + 1) as f64).abs() > 1e-6 {
            continue;
        }
        k += 1;
        let tk = k as f64 * sample;
        let near = |x: f64| (tk - x).abs() < 1e-9;
        if let Some(gas) = sim.gas.as_ref() {
            if near(0.2) || near(0.4) {
                early.push(gas.pressure().to_vec());
            }
            if (tk - tk.round()).abs() < 1e-9 {
                pressure_at.push(gas.pressure().to_vec());
            }
        }
        if tk > 1.0 - 1e-9 {
            acc += match scene {
                AScene::Sedimentation => sim.grains.vel.iter().map(|v| v[1]).sum::<f64>() / n,
                AScene::FluidizedBed => sim.grains.pos.iter().map(|x| x[1]).sum::<f64>() / n - z0,
                AScene::DryPour => sim.grains.pos.iter().map(|x| x[1]).sum::<f64>() / n,
            };
            n_acc += 1;
            if scene == AScene::FluidizedBed && k.is_multiple_of(5) {
                let gas = sim.gas.as_ref().unwrap();
                bub += bubbles::find(gas.grid(), &gas.fields().solid_fraction_raw, 0.2, 4).len() as f64;
                n_bub += 1;
            }
        }
    }
    let cpu = thread_cpu_seconds() - start;
    let second = match scene {
        AScene::DryPour => sim.grains.pos.iter().map(|x| x[1]).sum::<f64>() / n,
        AScene::FluidizedBed => bub / n_bub.max(1) as f64,
        AScene::Sedimentation => 0.0,
    };
    Ok(ARun { early, pressure: pressure_at, observable: acc / n_acc as f64, second, max_overlap, steps: sim.step, cpu })
}

/// (early pressure error, late pressure error, observable error, second observable error)
fn adaptive_errors(o: &ARun, r: &ARun) -> [f64; 4] {
    let mean = |a: &[Vec<f64>], b: &[Vec<f64>]| {
        if b.is_empty() { f64::NAN } else { a.iter().zip(b).map(|(x, y)| rel(x, y)).sum::<f64>() / b.len() as f64 }
    };
    let second = if r.second != 0.0 { ((o.second - r.second) / r.second).abs() } else { (o.second - r.second).abs() };
    [
        mean(&o.early, &r.early),
        mean(&o.pressure, &r.pressure),
        ((o.observable - r.observable) / r.observable).abs(),
        second,
    ]
}

/// The pointer from the whole-model front to the adaptive dt study.
const ADAPTIVE_SECTION: &str = "\n## Adaptive dt (issue 22)\n\n\
    `collisions.dt = \"adaptive\"` (`docs/model.md` §15) against fixed dt at equal error on the \
    sedimentation, the fluidized bed and a dry pour: `paper/time_vs_error_adaptive.md` (table, \
    summary), `time_vs_error_adaptive.png`, `time_vs_error_adaptive.csv`; regenerated by \
    `cargo run --release --example time_vs_error -- --adaptive`.\n";

/// What the adaptive study measured (written with the data of 2026-12-21; rerunning the study
/// regenerates the tables above it, this reading is to be checked against them).
const ADAPTIVE_READING: &str = "\nReading (measured 2026-12-21 on the loaded machine, issue 22 session 10, (M25) counting the gaps): at these sizes and windows the observable errors sit at the scenes' noise floor — they do not fall steadily with dt (sedimentation: 1.5e-4 at dt = 4e-3, 2.5e-5 at 5e-4, 5.7e-4 at 2.5e-4; chaos, and sleeping in the contact-dynamics scenes) — and the adaptive dt's errors lie at that floor: within the range the fixed ladder 2.5e-4 … 1e-3 spans on the dry pour, at its top on the fluidized bed (1.85e-5 against 8.5e-6 … 1.8e-5, below the fixed recommended dt's 1.1e-4) and 12 % above its top on the sedimentation (8.8e-4 against 7.8e-4; the fixed recommended dt's 8.2e-4); the fluidized bed's bubble count is 0 in every run (4 τ at 0.4 U0 is too early for voids). What the adaptive dt buys is the recommended dt's overlap design at fewer steps: its largest overlap stays at 0.12–0.53 % of a diameter (the fixed recommended dt's 0.07–0.50 %), where on the dry pour the fixed dt 5e-4, at 16 000 steps against the adaptive 13 435, already overlaps 1.2 % and 1e-3 … 4e-3 overlap 2.6–10.7 %. The steps fall 1.7–1.8× on the gas scenes (the gas bound (M26) of the dense bed and the approach speeds of the suspension) and 3.05× on the dry pour (2.35× before (M25) counted the gaps); the CPU time less (1.25–1.96×): the bound costs a pass over the Verlet pairs every step.\n";

const ADAPTIVE_DTS: [f64; 5] = [4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4];
const SAFETIES: [f64; 3] = [1.0, 0.5, 0.25];

fn adaptive_study() {
    let t0 = std::time::Instant::now();
    let load0 = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    eprintln!("settling the fluidized bed once…");
    let bed = settled_bed();
    let mut csv = String::from(
        "scene,case,dt,safety,status,cpu_seconds,steps,max_overlap,rel_error_pressure_early,rel_error_pressure,rel_error_observable,rel_error_second,observable,observable_reference,second,second_reference\n",
    );
    for scene in [AScene::Sedimentation, AScene::FluidizedBed, AScene::DryPour] {
        let bed = (scene == AScene::FluidizedBed).then_some(&bed);
        let reference = run_adaptive_case(scene, Some(DT_REF), 1.0, "direct", bed).expect("reference");
        eprintln!("{}: reference {:.1} s, observable {:.5}", scene.name(), reference.cpu, reference.observable);
        // the scene's recommended dt: what a fixed run of it takes by default
        let rec = {
            let mut set = scene.sets();
            set.push(format!("run.output_every={}", 0.05));
            let spec = scene::parse(&scene.text(), &set).unwrap();
            scene::build::<2>(&spec, Path::new(".")).unwrap().derived.dt
        };
        let mut cases: Vec<(&str, Option<f64>, f64)> =
            ADAPTIVE_DTS.iter().map(|&dt| ("fixed", Some(dt), 1.0)).collect();
        cases.push(("fixed recommended", Some(rec), 1.0));
        cases.extend(SAFETIES.iter().map(|&s| ("adaptive", None, s)));
        for (case, dt, safety) in cases {
            let r = run_adaptive_case(scene, dt, safety, "implicit", bed);
            match r {
                Ok(o) => {
                    let e = adaptive_errors(&o, &reference);
                    eprintln!(
                        "  {case:>17} dt {} safety {safety}: {:.2} s, {} steps, e_P0 {:.2e} e_P {:.2e} e_obs {:.2e} e_2 {:.2e}, overlap {:.2e}",
                        dt.map_or("-".into(), |d| format!("{d:.2e}")),
                        o.cpu,
                        o.steps,
                        e[0],
                        e[1],
                        e[2],
                        e[3],
                        o.max_overlap
                    );
                    let _ = writeln!(
                        csv,
                        "{},{case},{},{safety},ok,{:.4},{},{:.4e},{:.4e},{:.4e},{:.4e},{:.4e},{:.6},{:.6},{:.6},{:.6}",
                        scene.name(),
                        dt.map_or(String::new(), |d| format!("{d:e}")),
                        o.cpu,
                        o.steps,
                        o.max_overlap,
                        e[0],
                        e[1],
                        e[2],
                        e[3],
                        o.observable,
                        reference.observable,
                        o.second,
                        reference.second
                    );
                }
                Err(err) => {
                    eprintln!("  {case} dt {dt:?}: refused: {err}");
                    let _ = writeln!(
                        csv,
                        "{},{case},{},{safety},\"{}\",,,,,,,,,,,",
                        scene.name(),
                        dt.map_or(String::new(), |d| format!("{d:e}")),
                        err.replace('"', "'").replace(',', ";")
                    );
                }
            }
        }
    }
    let load1 = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    std::fs::write("paper/time_vs_error_adaptive.csv", &csv).unwrap();
    let table = Table::parse(&csv);
    adaptive_figure(&table);
    adaptive_markdown(&table, t0.elapsed().as_secs_f64(), &load0, &load1);
}

fn adaptive_markdown(t: &Table, wall: f64, load0: &str, load1: &str) {
    let txt = |c: &str| t.text(c).unwrap();
    let (scene, case, dt, safety, status) = (txt("scene"), txt("case"), txt("dt"), txt("safety"), txt("status"));
    let col = |c: &str| t.column(c).unwrap();
    let (cpu, steps, ov) = (col("cpu_seconds"), col("steps"), col("max_overlap"));
    let (e0, ep, eo, e2) = (
        col("rel_error_pressure_early"),
        col("rel_error_pressure"),
        col("rel_error_observable"),
        col("rel_error_second"),
    );
    let load = |l: &str| l.split_whitespace().take(3).collect::<Vec<_>>().join(" ");
    let mut md = format!(
        "# Adaptive dt against fixed dt at equal error\n\n\
         Generated by `cargo run --release --example time_vs_error -- --adaptive` in {wall:.0} s (load average {} at \
         start, {} at the end; 2 shared cores, one thread per run; CPU time of the stepping loop's thread). Data: \
         `time_vs_error_adaptive.csv`; figure: `time_vs_error_adaptive.png` (observable error against steps and \
         against CPU time). The rule: `docs/model.md` §15.\n\n\
         Scenes (2000 discs each, the schemes of the shipped scenes): sedimentation (contact dynamics + sleeping, \
         3 τ; observable the settling speed over [1, 3] τ), fluidized bed (elastic rule, 0.4 U0, 4 τ; the bed \
         expansion over [1, 4] τ; second observable the mean bubble count), dry pour (contact dynamics + sleeping, \
         8 τ; the mean grain height over [1, 8] τ; second the final mean height). Errors against the fixed dt \
         1.25e-4 with direct pressure; every other run implicit pressure at the default tolerance 1e-6.\n\n\
         | scene | case | dt | safety | steps | CPU s | max overlap | e_P(0.2, 0.4 τ) | e_P(1, 2, … τ) | e_obs | e_second |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
        load(load0),
        load(load1)
    );
    let f = |v: f64| if v.is_nan() { "–".to_string() } else { format!("{v:.2e}") };
    for i in 0..t.rows.len() {
        if status[i] != "ok" {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | refused: {} | | | | | | |",
                scene[i], case[i], dt[i], safety[i], status[i]
            );
            continue;
        }
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {:.2} | {} | {} | {} | {} | {} |",
            scene[i],
            case[i],
            if dt[i].is_empty() { "adaptive" } else { dt[i] },
            if case[i] == "adaptive" { safety[i] } else { "" },
            steps[i],
            cpu[i],
            f(ov[i]),
            f(e0[i]),
            f(ep[i]),
            f(eo[i]),
            f(e2[i])
        );
    }
    // the summary: the adaptive dt at safety 1 against the fixed recommended dt
    md.push_str(
        "\nSummary: the adaptive dt (safety 1) against the scene's fixed recommended dt — steps and CPU time \
         of the fixed run over the adaptive one, and both observable errors beside the range the fixed ladder \
         2.5e-4 … 1e-3 spans (its own error at the recommended dt's size).\n\n\
         | scene | steps fixed / adaptive | CPU fixed / adaptive | e_obs adaptive | e_obs fixed recommended | e_obs fixed 2.5e-4 … 1e-3 |\n\
         |---|---|---|---|---|---|\n",
    );
    for name in ["sedimentation", "fluidized_bed", "dry_pour"] {
        let row = |c: &str, s: &str| {
            (0..t.rows.len()).find(|&i| scene[i] == name && case[i] == c && (s.is_empty() || safety[i] == s))
        };
        let (Some(ia), Some(ifx)) = (row("adaptive", "1"), row("fixed recommended", "")) else { continue };
        let ladder: Vec<f64> = (0..t.rows.len())
            .filter(|&i| scene[i] == name && case[i] == "fixed" && ["1e-3", "5e-4", "2.5e-4"].contains(&dt[i]))
            .map(|i| eo[i])
            .collect();
        let (lo, hi) = ladder.iter().fold((f64::INFINITY, 0.0f64), |(l, h), &e| (l.min(e), h.max(e)));
        let _ = writeln!(
            md,
            "| {name} | {:.2} | {:.2} | {} | {} | {} … {} |",
            steps[ifx] / steps[ia],
            cpu[ifx] / cpu[ia],
            f(eo[ia]),
            f(eo[ifx]),
            f(lo),
            f(hi)
        );
    }
    md.push_str(ADAPTIVE_READING);
    std::fs::write("paper/time_vs_error_adaptive.md", md).unwrap();
}

fn adaptive_figure(t: &Table) {
    let txt = |c: &str| t.text(c).unwrap();
    let (scene, case, status) = (txt("scene"), txt("case"), txt("status"));
    let col = |c: &str| t.column(c).unwrap();
    let (cpu, steps, eo) = (col("cpu_seconds"), col("steps"), col("rel_error_observable"));
    let mut panels = Vec::new();
    for (name, title) in [
        ("sedimentation", "Sedimentation: settling speed"),
        ("fluidized_bed", "Fluidized bed: bed expansion"),
        ("dry_pour", "Dry pour: mean height"),
    ] {
        for (x, xl) in [(&steps, "steps"), (&cpu, "CPU time (s)")] {
            let mut p = Plot::new(title, xl, "observable error");
            p.xlog = true;
            p.ylog = true;
            for (label, keep) in [("fixed dt", "fixed"), ("adaptive dt, safety 1 … ¼", "adaptive")] {
                let mut pts: Vec<(f64, f64)> = (0..t.rows.len())
                    .filter(|&i| scene[i] == name && status[i] == "ok" && case[i].starts_with(keep))
                    .map(|i| (x[i], eo[i].max(1e-7)))
                    .collect();
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                p.add(label, pts, true, true);
            }
            panels.push(p.render(480, 420).unwrap());
        }
    }
    plot::grid(&panels, 2, 10).write_png(Path::new("paper/time_vs_error_adaptive.png")).unwrap();
}
