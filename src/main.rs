//! `grainflow`: run and check scenes. Dispatches on the scene's dimension once, here.

use clap::{Parser, Subcommand};
use grainflow::output::{self, RunOptions};
use grainflow::scene::{self, SceneError, SceneSpec};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The built-in scenes (all of `scenes/`), listed and written out by `grainflow scenes`.
const SCENES: [(&str, &str); 8] = [
    ("dry_settle_2d", include_str!("../scenes/dry_settle_2d.toml")),
    ("dry_settle_3d", include_str!("../scenes/dry_settle_3d.toml")),
    ("fluidized_bed_2d", include_str!("../scenes/fluidized_bed_2d.toml")),
    ("fluidized_bed_3d", include_str!("../scenes/fluidized_bed_3d.toml")),
    ("rayleigh_taylor_2d", include_str!("../scenes/rayleigh_taylor_2d.toml")),
    ("rayleigh_taylor_3d", include_str!("../scenes/rayleigh_taylor_3d.toml")),
    ("sedimentation_2d", include_str!("../scenes/sedimentation_2d.toml")),
    ("sedimentation_3d", include_str!("../scenes/sedimentation_3d.toml")),
];

/// The built-in default scene, run by `grainflow` with no arguments.
const DEFAULT_SCENE: &str = SCENES[2].1;

#[derive(Parser)]
#[command(name = "grainflow", version, about = "Grains and gas flow (McNamara, Flekkøy & Måløy, PRE 61, 4054, 2000)")]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Worker threads (default: one per core); results are bit-identical for any number.
    #[arg(long, global = true, value_name = "N")]
    threads: Option<usize>,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene, writing its outputs into DIR.
    Run {
        scene: PathBuf,
        /// Output directory (default: out/<the scene's name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override a scene key, e.g. --set collisions.restitution=0.5 (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Overwrite an earlier run in DIR.
        #[arg(long)]
        force: bool,
        /// No progress output.
        #[arg(long)]
        quiet: bool,
        /// Write DIR/checkpoint.bin every T of simulated time (τ); `grainflow resume DIR`
        /// continues from it. Ctrl-C always writes one. Overrides output.checkpoint_every.
        #[arg(long, value_name = "T")]
        checkpoint_every: Option<f64>,
        /// Start from the state in RUN/checkpoint.bin (another run's; the scene must be its
        /// scene but for run.duration), writing a new run into --out.
        #[arg(long, value_name = "RUN")]
        from: Option<PathBuf>,
        /// Split the run over K ranks run as threads of this process (the soft-sphere step
        /// across ranks; the same files for any K). Started by `mpirun -n K` (a build with the
        /// `mpi` feature), the run is split over the MPI processes instead.
        #[arg(long, value_name = "K")]
        ranks: Option<usize>,
        /// With --ranks or under mpirun: the ranks along each axis, AxB (2D) or AxBxC (3D),
        /// their product the ranks, each axis cut at equal grain counts (the dry soft-sphere
        /// step; the same files as slabs), or auto: the grid whose boxes have the least face
        /// area around the grains. Default: slabs, 1x…x1xK.
        #[arg(long, value_name = "AxB[xC]")]
        rank_grid: Option<String>,
    },
    /// Continue an interrupted or killed run from DIR/checkpoint.bin, to the end of the scene
    /// in DIR/scene.toml (which may differ from the checkpoint's only in run.duration).
    Resume {
        dir: PathBuf,
        #[arg(long)]
        quiet: bool,
        /// Change the checkpoint cadence (default: the one the run was started with).
        #[arg(long, value_name = "T")]
        checkpoint_every: Option<f64>,
        /// Continue a run across ranks on K ranks run as threads of this process (any K: the
        /// checkpoint is of the whole state); under mpirun the ranks are its processes.
        #[arg(long, value_name = "K")]
        ranks: Option<usize>,
        /// With --ranks or under mpirun: the grid of ranks to continue on (as for `run`; any
        /// grid, whatever the run was cut into). Default: slabs.
        #[arg(long, value_name = "AxB[xC]")]
        rank_grid: Option<String>,
    },
    /// Print what a run directory holds: scene, progress, status, checkpoint, outputs.
    Info { dir: PathBuf },
    /// List the built-in scenes; with --write DIR, write them out as DIR/<name>.toml.
    Scenes {
        #[arg(long, value_name = "DIR")]
        write: Option<PathBuf>,
        /// Overwrite scene files already in DIR.
        #[arg(long)]
        force: bool,
    },
    /// Validate a scene and print it resolved, with derived numbers.
    Check {
        scene: PathBuf,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
}

#[path = "main/ranks.rs"]
mod ranks;

enum Failure {
    Input(String),
    Io(String),
    Unstable(String),
    Interrupted(String),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // the crash-safety tests kill the program in the middle of a checkpoint write
    if let Some(n) = std::env::var("GRAINFLOW_TEST_STALL_CHECKPOINT").ok().and_then(|v| v.parse().ok()) {
        output::checkpoint::stall_write(n);
    }
    // under mpirun each process gets its share of the cores unless --threads says otherwise
    // (the ranks of one node would otherwise each start a worker per core)
    let threads = cli.threads.or_else(ranks::threads_per_process);
    if let Err(m) = grainflow::decomp::exec::init_threads(threads) {
        eprintln!("error: {m}");
        return ExitCode::from(2);
    }
    let res = match cli.command {
        None => {
            let spec = scene::parse(DEFAULT_SCENE, &[]).expect("the built-in scene is valid");
            let out = free_dir(&PathBuf::from("out").join(&spec.name));
            let count = spec.grains.as_ref().and_then(|g| g.count).unwrap_or(0);
            eprintln!(
                "grainflow: running the built-in scene `{}` (the paper's Fig. 5 fluidized bed, {count} grains, {} τ; \
                 `grainflow scenes` lists the others, `grainflow --help` the commands) into {}",
                spec.name,
                spec.run.duration,
                out.display()
            );
            output::interrupt::install();
            let opts = RunOptions { out, force: false, progress: Some(std::io::stderr().is_terminal()) };
            run(spec, Path::new("."), opts, None)
        }
        Some(Command::Run { scene: path, out, set, force, quiet, checkpoint_every, from, ranks, rank_grid }) => {
            load(&path, &set).and_then(|spec| {
                positive_time(checkpoint_every)?;
                let grid = rank_grid.as_deref().map(ranks::rank_grid).transpose()?;
                output::interrupt::install();
                let progress = if quiet { None } else { Some(std::io::stderr().is_terminal()) };
                let out = out.unwrap_or_else(|| PathBuf::from("out").join(&spec.name));
                let opts = RunOptions { out, force, progress };
                let launch = ranks::launch(ranks)?;
                one_process_grid(rank_grid.as_deref(), launch)?;
                match (from, launch) {
                    (Some(dir), launch) => {
                        start_from(spec, base_dir(&path), opts, (checkpoint_every, grid), &dir, launch)
                    }
                    (None, ranks::Launch::OneProcess) => run(spec, base_dir(&path), opts, checkpoint_every),
                    (None, launch) => ranks::run(spec, base_dir(&path), opts, (checkpoint_every, grid), launch),
                }
            })
        }
        Some(Command::Scenes { write, force }) => scenes(write.as_deref(), force),
        Some(Command::Resume { dir, quiet, checkpoint_every, ranks, rank_grid }) => positive_time(checkpoint_every)
            .and_then(|()| {
                let grid = rank_grid.as_deref().map(ranks::rank_grid).transpose()?;
                let launch = ranks::launch(ranks)?;
                one_process_grid(rank_grid.as_deref(), launch)?;
                output::interrupt::install();
                let progress = if quiet { None } else { Some(std::io::stderr().is_terminal()) };
                resume(RunOptions { out: dir, force: true, progress }, (checkpoint_every, grid), launch)
            }),
        Some(Command::Info { dir }) => match output::info::describe(&dir) {
            Ok(text) => stdout(&text),
            Err(e) => Err(Failure::Input(e.to_string())),
        },
        Some(Command::Check { scene: path, set }) => load(&path, &set).and_then(|spec| {
            let given = std::fs::read_to_string(&path).ok().and_then(|t| t.parse::<toml::Table>().ok());
            let mut keys = given.map(|t| flat_keys(&toml::Value::Table(t), "")).unwrap_or_default();
            keys.extend(set.iter().filter_map(|a| a.split_once('=').map(|(k, _)| k.trim().to_string())));
            check(spec, base_dir(&path), &keys)
        }),
    };
    match res {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Input(m)) => {
            eprintln!("error: {m}");
            ExitCode::from(2)
        }
        Err(Failure::Io(m)) => {
            eprintln!("error: {m}");
            ExitCode::from(1)
        }
        Err(Failure::Unstable(m)) => {
            eprintln!("error: the simulation stopped: {m}");
            ExitCode::from(3)
        }
        Err(Failure::Interrupted(m)) => {
            eprintln!("{m}");
            ExitCode::from(130)
        }
    }
}

/// `dir`, or the first of `dir-2`, `dir-3`, … that holds no run: the bare `grainflow` never
/// overwrites an earlier run (it says where it writes).
fn free_dir(dir: &Path) -> PathBuf {
    let taken = |d: &Path| output::guard::RUN_FILES.iter().any(|f| d.join(f).symlink_metadata().is_ok());
    if !taken(dir) {
        return dir.to_path_buf();
    }
    let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let d = (2..).map(|k| dir.with_file_name(format!("{name}-{k}"))).find(|d| !taken(d)).expect("some free name");
    eprintln!("grainflow: {} holds an earlier run; it is left alone", dir.display());
    d
}

/// `grainflow scenes`: list the built-in scenes, or write them into `dir`.
fn scenes(dir: Option<&Path>, force: bool) -> Result<(), Failure> {
    let Some(dir) = dir else {
        let mut o = String::from("built-in scenes (grainflow scenes --write DIR writes them out):\n");
        for (name, text) in SCENES {
            let about: Vec<&str> =
                text.lines().take_while(|l| l.starts_with('#')).map(|l| l.trim_start_matches('#').trim()).collect();
            let about = about.join(" ");
            let short = about.split([':', '(']).next().unwrap_or("").trim().replace("The 3D counterpart of ", "as ");
            let spec = scene::parse(text, &[]).expect("the built-in scenes are valid");
            let count = spec.grains.as_ref().and_then(|g| g.count).unwrap_or(0);
            let gas = if spec.gas.is_some() { "gas" } else { "dry" };
            let what = format!("{}D, {count} grains, {gas}, {} τ", spec.dim, spec.run.duration);
            let short: String = short.chars().take(80 - 21 - what.chars().count() - 3).collect();
            o.push_str(&format!("  {name:<18} {what} — {short}\n"));
        }
        return stdout(&o);
    };
    let existing: Vec<String> = SCENES
        .iter()
        .map(|(n, _)| dir.join(format!("{n}.toml")))
        .filter(|p| p.exists())
        .map(|p| p.display().to_string())
        .collect();
    if !existing.is_empty() && !force {
        return Err(Failure::Input(format!(
            "{} already exist; pass --force to overwrite them (nothing was written)",
            existing.join(", ")
        )));
    }
    std::fs::create_dir_all(dir).map_err(|e| Failure::Io(format!("cannot create {}: {e}", dir.display())))?;
    for (name, text) in SCENES {
        let p = dir.join(format!("{name}.toml"));
        std::fs::write(&p, text).map_err(|e| Failure::Io(format!("cannot write {}: {e}", p.display())))?;
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}

/// Print to stdout; a reader that went away (`grainflow check … | head`) is no error.
fn stdout(text: &str) -> Result<(), Failure> {
    use std::io::Write;
    match std::io::stdout().lock().write_all(text.as_bytes()).and_then(|()| std::io::stdout().flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(Failure::Io(format!("cannot write to stdout: {e}")))
        }
        _ => Ok(()),
    }
}

fn run_failure(e: output::run::RunError) -> Failure {
    if e.is_input() { Failure::Input(e.to_string()) } else { Failure::Io(e.to_string()) }
}

fn warn(warnings: &[scene::SceneWarning]) {
    for w in warnings {
        eprintln!("warning: {w}");
    }
}

fn base_dir(p: &Path) -> &Path {
    p.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."))
}

fn input(e: SceneError) -> Failure {
    Failure::Input(e.to_string())
}

fn load(path: &Path, set: &[String]) -> Result<SceneSpec, Failure> {
    scene::load(&path.display().to_string(), set).map_err(input)
}

fn positive_time(t: Option<f64>) -> Result<(), Failure> {
    match t {
        Some(v) if !(v.is_finite() && v > 0.0) => {
            Err(Failure::Input(format!("--checkpoint-every = {v}: must be a finite, positive time (τ)")))
        }
        _ => Ok(()),
    }
}

/// `--rank-grid` is refused for a run in one process: it cuts the ranks of a run across them.
fn one_process_grid(rank_grid: Option<&str>, launch: ranks::Launch) -> Result<(), Failure> {
    match rank_grid {
        Some(text) if launch == ranks::Launch::OneProcess => Err(Failure::Input(format!(
            "--rank-grid = {text}: a grid of ranks is for a run across ranks (give --ranks K, or run under mpirun)"
        ))),
        _ => Ok(()),
    }
}

fn resume(
    opts: RunOptions,
    (checkpoint_every, grid): ranks::CadenceAndGrid,
    launch: ranks::Launch,
) -> Result<(), Failure> {
    let loaded = output::checkpoint::read(&opts.out).map_err(|e| Failure::Input(e.to_string()))?;
    if launch != ranks::Launch::OneProcess {
        return ranks::resume(opts, &loaded, (checkpoint_every, grid), launch);
    }
    match loaded.header.dim {
        2 => resumed::<2>(&opts, output::resume::resume::<2>(&opts, &loaded, checkpoint_every)),
        3 => resumed::<3>(&opts, output::resume::resume::<3>(&opts, &loaded, checkpoint_every)),
        d => Err(Failure::Input(format!("the checkpoint has dimension {d}"))),
    }
}

/// How a resume ended, told as `grainflow` tells it (the exit status of [`Failure`]).
fn resumed<const D: usize>(
    opts: &RunOptions,
    result: Result<(grainflow::scene::Built<D>, output::resume::Resumed), output::resume::ResumeError>,
) -> Result<(), Failure> {
    use output::resume::{ResumeError, Resumed};
    let (built, resumed) = result.map_err(|e| match e {
        ResumeError::Run(e) => run_failure(e),
        e => Failure::Input(e.to_string()),
    })?;
    match resumed {
        Resumed::Ran(outcome) => report(opts, &built.sim, &outcome),
        Resumed::AlreadyComplete { t_end, steps } => {
            eprintln!(
                "nothing to do: the run in {} is complete (t = {t_end:.6}, {steps} steps); raise run.duration in its \
                 scene.toml to extend it",
                opts.out.display()
            );
            Ok(())
        }
    }
}

fn report<const D: usize>(
    opts: &RunOptions,
    sim: &grainflow::sim::Simulation<D>,
    outcome: &output::RunOutcome,
) -> Result<(), Failure> {
    if opts.progress.is_some() {
        eprintln!(
            "{}: {} grains, {} steps to t = {:.4} in {:.2} s ({:.1} ns per grain-step); outputs in {}",
            outcome.status,
            sim.grains.len(),
            outcome.steps,
            outcome.t_end,
            outcome.wall_seconds,
            outcome.wall_seconds * 1e9 / (outcome.steps.max(1) as f64 * sim.grains.len().max(1) as f64),
            opts.out.display()
        );
    }
    match (&outcome.message, outcome.status) {
        (Some(m), output::RunStatus::Interrupted) => Err(Failure::Interrupted(m.clone())),
        (Some(m), output::RunStatus::Unstable) => Err(Failure::Unstable(m.clone())),
        _ => Ok(()),
    }
}

/// `run --from DIR`: the scene from the state in DIR/checkpoint.bin (across the ranks of
/// `launch`: a scene that differs from the checkpoint's only, a new run from its grains).
fn start_from(
    spec: SceneSpec,
    base: &Path,
    opts: RunOptions,
    (checkpoint_every, grid): ranks::CadenceAndGrid,
    from: &Path,
    launch: ranks::Launch,
) -> Result<(), Failure> {
    let loaded =
        output::checkpoint::read(from).map_err(|e| Failure::Input(format!("--from {}: {e}", from.display())))?;
    if loaded.header.dim != spec.dim {
        return Err(Failure::Input(format!(
            "--from {}: the checkpoint is {}D, the scene dim = {}",
            from.display(),
            loaded.header.dim,
            spec.dim
        )));
    }
    let changed = output::start::changed_keys(&loaded.header.scene, &spec, base).map_err(Failure::Input)?;
    if !changed.is_empty() {
        // other parameters: a new run from the state's grains (init = "state")
        let mut spec = spec;
        let keep = spec.grains.take();
        let state = std::fs::canonicalize(from).unwrap_or_else(|_| from.to_path_buf());
        spec.grains = Some(scene::GrainsSpec {
            init: scene::InitKind::State,
            state: Some(state.display().to_string()),
            state_gas: keep.as_ref().and_then(|g| g.state_gas),
            layers: keep.as_ref().and_then(|g| g.layers),
            count: None,
            diameter: None,
            fraction: None,
            fill_height: None,
            spacing: None,
            settle_time: None,
            settle_against: None,
            settle: None,
            csv: None,
            speed: None,
        });
        let gas = spec.grains.as_ref().and_then(|g| g.state_gas) == Some(true);
        // once, not once per process under mpirun
        if ranks::speaks_for_the_run() {
            eprintln!(
                "grainflow: the scene differs from the checkpoint's in {}: a new run from t = 0 starting from the \
             grains{} of {} (t = {})",
                changed.join(", "),
                if gas { " and the pressure" } else { "" },
                loaded.path.display(),
                loaded.header.time
            );
        }
        return match launch {
            ranks::Launch::OneProcess => run(spec, base, opts, checkpoint_every),
            launch => ranks::run(spec, base, opts, (checkpoint_every, grid), launch),
        };
    }
    if launch != ranks::Launch::OneProcess {
        return Err(Failure::Input(format!(
            "--from {}: the scene is the checkpoint's, so the run would continue its state, which runs in one \
             process; across ranks, resume a run across ranks (`grainflow resume DIR --ranks K`) or change a scene \
             key to start a new run from its grains",
            from.display()
        )));
    }
    scene::validate(&spec).map_err(input)?;
    output::run::prepare_dir(&opts.out, opts.force).map_err(run_failure)?;
    match spec.dim {
        2 => start_dim::<2>(spec, base, opts, checkpoint_every, &loaded),
        _ => start_dim::<3>(spec, base, opts, checkpoint_every, &loaded),
    }
}

fn start_dim<const D: usize>(
    spec: SceneSpec,
    base: &Path,
    opts: RunOptions,
    checkpoint_every: Option<f64>,
    loaded: &output::checkpoint::Loaded,
) -> Result<(), Failure> {
    let mut built = scene::build::<D>(&spec, base).map_err(input)?;
    warn(&built.derived.warnings);
    let ctl = output::RunControl { checkpoint_every, base_dir: base.to_path_buf(), rank_grid: None };
    let o = RunOptions { force: true, ..opts.clone() };
    let outcome = output::start::from_checkpoint(&mut built, loaded, &o, &ctl).map_err(|e| match e {
        output::resume::ResumeError::Run(e) => run_failure(e),
        e => Failure::Input(e.to_string()),
    })?;
    report(&opts, &built.sim, &outcome)
}

fn run(spec: SceneSpec, base: &Path, opts: RunOptions, checkpoint_every: Option<f64>) -> Result<(), Failure> {
    // Refuse bad input and an occupied or unusable output directory before any work.
    scene::validate(&spec).map_err(input)?;
    output::state::precheck(&spec, base).map_err(input)?;
    output::run::prepare_dir(&opts.out, opts.force).map_err(run_failure)?;
    match spec.dim {
        2 => run_dim::<2>(spec, base, opts, checkpoint_every),
        3 => run_dim::<3>(spec, base, opts, checkpoint_every),
        d => Err(Failure::Input(SceneError::invalid("dim", d, "must be 2 or 3").to_string())),
    }
}

fn run_dim<const D: usize>(
    spec: SceneSpec,
    base: &Path,
    opts: RunOptions,
    checkpoint_every: Option<f64>,
) -> Result<(), Failure> {
    if opts.progress.is_some() {
        eprintln!("grainflow: building the scene `{}`", spec.name);
    }
    let mut built = scene::build::<D>(&spec, base).map_err(input)?;
    warn(&built.derived.warnings);
    let ctl = output::RunControl { checkpoint_every, base_dir: base.to_path_buf(), rank_grid: None };
    let outcome =
        output::run_controlled(&mut built, &RunOptions { force: true, ..opts.clone() }, &ctl).map_err(run_failure)?;
    report(&opts, &built.sim, &outcome)
}

/// Every `dotted.key = value` under `v` (array entries by index).
fn flat(v: &toml::Value, prefix: &str, out: &mut Vec<(String, String)>) {
    let key = |k: &str| if prefix.is_empty() { k.to_string() } else { format!("{prefix}.{k}") };
    match v {
        toml::Value::Table(t) => t.iter().for_each(|(k, v)| flat(v, &key(k), out)),
        toml::Value::Array(a) if a.iter().all(|e| e.is_table()) && !a.is_empty() => {
            a.iter().enumerate().for_each(|(i, v)| flat(v, &key(&i.to_string()), out))
        }
        v => out.push((prefix.to_string(), v.to_string())),
    }
}

fn flat_keys(v: &toml::Value, prefix: &str) -> Vec<String> {
    let mut out = Vec::new();
    flat(v, prefix, &mut out);
    out.into_iter().map(|(k, _)| k).collect()
}

/// A number rounded to 4 significant digits for reading (`dt = 1.290e-4`); the resolved scene
/// above keeps every digit (it re-runs bit for bit).
fn round4(v: &str) -> String {
    match v.parse::<f64>() {
        Ok(x) if v.contains('.') || v.contains('e') => {
            let short = format!("{x:.4e}");
            if short.parse::<f64>() == Ok(x) || v.len() <= 8 { v.to_string() } else { format!("{short} (rounded)") }
        }
        _ => v.to_string(),
    }
}

fn check(spec: SceneSpec, base: &Path, given: &[String]) -> Result<(), Failure> {
    match spec.dim {
        2 => check_dim::<2>(spec, base, given),
        3 => check_dim::<3>(spec, base, given),
        d => Err(Failure::Input(SceneError::invalid("dim", d, "must be 2 or 3").to_string())),
    }
}

fn check_dim<const D: usize>(spec: SceneSpec, base: &Path, given: &[String]) -> Result<(), Failure> {
    use std::fmt::Write as _;
    let built = scene::build::<D>(&spec, base).map_err(input)?;
    warn(&built.derived.warnings);
    let mut o = String::new();
    let toml = toml::to_string_pretty(&built.spec).map_err(|e| Failure::Io(e.to_string()))?;
    let _ = writeln!(o, "# resolved scene\n{toml}");
    let resolved: toml::Value = toml::Value::try_from(&built.spec).map_err(|e| Failure::Io(e.to_string()))?;
    let mut all = Vec::new();
    flat(&resolved, "", &mut all);
    let _ = writeln!(o, "# defaults and derived values applied (keys the scene file does not set)");
    for (k, v) in all.iter().filter(|(k, _)| !given.iter().any(|g| g == k || k.starts_with(&format!("{g}.")))) {
        let _ = writeln!(o, "{k:<32} = {}", round4(v));
    }
    let _ = writeln!(o);
    let d = &built.derived;
    let _ = writeln!(o, "# derived");
    let _ = writeln!(o, "grains               = {}", built.sim.grains.len());
    if let Some(f) = d.grain_fraction {
        let _ = writeln!(o, "fill fraction        = {f:.4}");
    }
    if let Some(b) = &d.bed {
        let _ = writeln!(
            o,
            "settled bed          = {:.4} τ of settling, height {:.2}, mean φs {:.4}",
            b.settle_time, b.height, b.phi_s_mean
        );
        let rows: Vec<String> = b.phi_s_profile.iter().map(|p| format!("{p:.3}")).collect();
        let _ = writeln!(o, "bed φs by {} l layer  = {}", b.dz, rows.join(" "));
    }
    let _ = writeln!(o, "gravity (1/Fr)       = {}", d.gravity);
    let _ = writeln!(o, "characteristic speed = {:.4}", d.characteristic_speed);
    let _ = writeln!(o, "Froude number Fr     = {}", built.sim.froude);
    if let Some(g) = &built.spec.gas {
        let _ = writeln!(o, "Peclet number Pe     = {:e}", scene::gas::peclet(&built.spec, g).map_err(input)?);
    }
    if let Some(u) = &built.spec.units {
        let s = scene::units::scales(u).map_err(input)?;
        let _ = writeln!(o, "kappa0 = a^2/45      = {:.4e} m^2", s.kappa0);
        let _ = writeln!(o, "U0 = kappa0 rho g/mu = {:.4e} m/s", s.u0);
        let _ = writeln!(o, "tau = l/U0           = {:.4e} s", s.tau);
        let _ = writeln!(o, "dt (physical)        = {:.4e} s", d.dt * s.tau);
    }
    let _ = writeln!(o, "recommended dt       = {:.4e}", d.recommended_dt);
    match &d.adaptive {
        Some(a) => {
            let _ = writeln!(
                o,
                "dt (used)            = adaptive in [{:.4e}, {:.4e}] (safety {}, every {} steps, factor {}; docs/model.md §15)",
                a.dt_min, a.dt_max, a.safety, a.every, a.factor
            );
            let _ = writeln!(
                o,
                "steps                = from the state (at most {:.4e})",
                d.outputs as f64 * built.spec.run.output_every / a.dt_min
            );
        }
        None => {
            let _ = writeln!(o, "dt (used)            = {:.4e}", d.dt);
            let _ = writeln!(o, "steps                = {}", d.steps);
            let _ = writeln!(o, "steps per output     = {}", d.steps_per_output);
        }
    }
    let _ = write!(o, "{}", d.memory);
    stdout(&o)
}
