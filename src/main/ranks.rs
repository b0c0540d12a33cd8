//! `grainflow run` across ranks (`docs/model.md` §16.5): `--ranks K` splits the run over K
//! ranks run as threads of this process; started by `mpirun -n K` (a build with the `mpi`
//! feature), it is split over the MPI processes. Either way rank 0 writes the run's files.

use super::{Failure, input};
#[cfg(any(feature = "soft-sphere", feature = "time-of-contact"))]
use super::{report, resumed, run_failure, warn};
use grainflow::output::checkpoint::Loaded;
use grainflow::output::{self, RunControl, RunOptions};
use grainflow::scene::{self, SceneSpec};
use std::path::Path;

/// How a run is launched.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Launch {
    /// One process, the shared-memory step (no `--ranks`, no `mpirun`).
    OneProcess,
    /// K ranks as threads of this process (`--ranks K`).
    Threads(usize),
    /// One rank per MPI process (`mpirun -n K`).
    Mpi,
}

/// The worker threads of one process started by `mpirun`: the cores shared by the processes on
/// this node (Open MPI's `OMPI_COMM_WORLD_LOCAL_SIZE`, else every process counted local), at
/// least one; `None` outside mpirun (one per core).
pub(crate) fn threads_per_process() -> Option<usize> {
    let world = mpi_world()?;
    let local = std::env::var("OMPI_COMM_WORLD_LOCAL_SIZE").ok().and_then(|v| v.parse().ok()).unwrap_or(world);
    let cores = std::thread::available_parallelism().map_or(1, usize::from);
    Some((cores / local.max(1)).max(1))
}

/// The number of processes `mpirun` started, if it started this one (Open MPI, or a PMI
/// launcher).
fn mpi_world() -> Option<usize> {
    ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE"].iter().find_map(|k| std::env::var(k).ok()?.parse().ok())
}

/// Whether this process speaks for the run before the ranks are set up: outside `mpirun`, or
/// its first process (Open MPI's `OMPI_COMM_WORLD_RANK`, or a PMI launcher's `PMI_RANK`).
pub(crate) fn speaks_for_the_run() -> bool {
    ["OMPI_COMM_WORLD_RANK", "PMI_RANK"]
        .iter()
        .find_map(|k| std::env::var(k).ok()?.parse::<usize>().ok())
        .is_none_or(|r| r == 0)
}

/// The launch `--ranks` and the environment ask for.
pub fn launch(ranks: Option<usize>) -> Result<Launch, Failure> {
    if ranks == Some(0) {
        return Err(Failure::Input("--ranks = 0: must be at least 1".into()));
    }
    match mpi_world() {
        Some(k) if cfg!(feature = "mpi") => match ranks {
            Some(r) if r != k => Err(Failure::Input(format!(
                "--ranks = {r}, but mpirun started {k} processes: under mpirun the ranks are its processes (leave --ranks out)"
            ))),
            _ => Ok(Launch::Mpi),
        },
        Some(k) if k > 1 => Err(Failure::Input(format!(
            "started by mpirun as one of {k} processes, but this grainflow was built without the `mpi` feature: each \
             process would run the whole scene into the same directory (build it with `cargo build --release --features \
             mpi`, or run one process with --ranks {k})"
        ))),
        _ => Ok(ranks.map_or(Launch::OneProcess, Launch::Threads)),
    }
}

/// A run's checkpoint cadence (`None`: the scene's, or on a resume the run's) and its grid of
/// ranks (`None`: slabs).
pub type CadenceAndGrid = (Option<f64>, Option<grainflow::comm::grid::GridSpec>);

/// What a `--rank-grid` text asks for (`AxB`, `AxBxC` or `auto`), or the message naming the
/// value and what is allowed.
pub fn rank_grid(text: &str) -> Result<grainflow::comm::grid::GridSpec, Failure> {
    grainflow::comm::grid::GridSpec::parse(text).ok_or_else(|| {
        Failure::Input(format!(
            "--rank-grid = {text}: give the ranks along each axis as AxB (2D) or AxBxC (3D), each a whole number of \
             at least 1, or auto"
        ))
    })
}

/// Run `spec` across the ranks of `launch` (checkpoints every `checkpoint_every`, or at the
/// scene's cadence).
pub fn run(
    spec: SceneSpec,
    base: &Path,
    opts: RunOptions,
    (checkpoint_every, rank_grid): CadenceAndGrid,
    launch: Launch,
) -> Result<(), Failure> {
    scene::validate(&spec).map_err(input)?;
    output::state::precheck(&spec, base).map_err(input)?;
    let ctl = RunControl { checkpoint_every, base_dir: base.to_path_buf(), rank_grid };
    match spec.dim {
        2 => run_dim::<2>(spec, opts, ctl, launch),
        _ => run_dim::<3>(spec, opts, ctl, launch),
    }
}

/// Continue the run across ranks of the checkpoint `loaded` across the ranks of `launch`.
pub fn resume(opts: RunOptions, loaded: &Loaded, how: CadenceAndGrid, launch: Launch) -> Result<(), Failure> {
    match loaded.header.dim {
        2 => resume_dim::<2>(opts, loaded, how, launch),
        3 => resume_dim::<3>(opts, loaded, how, launch),
        d => Err(Failure::Input(format!("the checkpoint has dimension {d}"))),
    }
}

#[cfg(not(any(feature = "soft-sphere", feature = "time-of-contact")))]
fn run_dim<const D: usize>(_: SceneSpec, _: RunOptions, _: RunControl, _: Launch) -> Result<(), Failure> {
    Err(Failure::Input(
        "--ranks: a run across ranks needs the soft-sphere backend, not compiled into this grainflow".into(),
    ))
}

#[cfg(not(any(feature = "soft-sphere", feature = "time-of-contact")))]
fn resume_dim<const D: usize>(_: RunOptions, _: &Loaded, _: CadenceAndGrid, _: Launch) -> Result<(), Failure> {
    Err(Failure::Input(
        "--ranks: a run across ranks needs the soft-sphere backend, not compiled into this grainflow".into(),
    ))
}

#[cfg(any(feature = "soft-sphere", feature = "time-of-contact"))]
fn run_dim<const D: usize>(spec: SceneSpec, opts: RunOptions, ctl: RunControl, launch: Launch) -> Result<(), Failure> {
    match launch {
        Launch::Threads(k) => {
            if opts.progress.is_some() {
                eprintln!("grainflow: building the scene `{}` ({k} ranks as threads)", spec.name);
            }
            let built = scene::build::<D>(&spec, &ctl.base_dir).map_err(input)?;
            warn(&built.derived.warnings);
            let (built, outcome) = output::ranked::run_on_threads(built, &opts, &ctl, k).map_err(run_failure)?;
            report(&opts, &built.sim, &outcome)
        }
        Launch::Mpi => run_mpi::<D>(spec, opts, ctl),
        Launch::OneProcess => unreachable!("a one-process run does not come here"),
    }
}

#[cfg(any(feature = "soft-sphere", feature = "time-of-contact"))]
fn resume_dim<const D: usize>(
    opts: RunOptions,
    loaded: &Loaded,
    (every, grid): CadenceAndGrid,
    launch: Launch,
) -> Result<(), Failure> {
    let grid = grid.as_ref();
    match launch {
        Launch::Threads(k) => {
            resumed::<D>(&opts, output::ranked::resume_on_threads::<D>(&opts, loaded, every, grid, k))
        }
        Launch::Mpi => resume_mpi::<D>(opts, loaded, every, grid),
        Launch::OneProcess => unreachable!("a one-process resume does not come here"),
    }
}

#[cfg(all(feature = "mpi", any(feature = "soft-sphere", feature = "time-of-contact")))]
fn run_mpi<const D: usize>(spec: SceneSpec, opts: RunOptions, ctl: RunControl) -> Result<(), Failure> {
    use grainflow::comm::Comm;
    let universe = mpi::initialize().ok_or_else(|| Failure::Io("MPI could not be initialised".into()))?;
    let comm = grainflow::comm::mpi::MpiComm::new(&universe);
    let rank = comm.rank();
    let mut built = scene::build::<D>(&spec, &ctl.base_dir).map_err(input)?;
    if rank == 0 {
        warn(&built.derived.warnings);
    }
    let o = opts.for_rank(rank);
    let outcome = output::ranked::run_ranked(&comm, &mut built, &o, &ctl).map_err(run_failure)?;
    // rank 0 speaks for the run (mpirun's exit status is the worst of the ranks')
    if rank == 0 { report(&opts, &built.sim, &outcome) } else { Ok(()) }
}

#[cfg(all(feature = "mpi", any(feature = "soft-sphere", feature = "time-of-contact")))]
fn resume_mpi<const D: usize>(
    opts: RunOptions,
    loaded: &Loaded,
    checkpoint_every: Option<f64>,
    grid: Option<&grainflow::comm::grid::GridSpec>,
) -> Result<(), Failure> {
    use grainflow::comm::Comm;
    let universe = mpi::initialize().ok_or_else(|| Failure::Io("MPI could not be initialised".into()))?;
    let comm = grainflow::comm::mpi::MpiComm::new(&universe);
    let rank = comm.rank();
    let o = opts.for_rank(rank);
    let result = output::ranked::resume_ranked::<D>(&comm, &o, loaded, checkpoint_every, grid);
    // rank 0 speaks for the run
    match (rank, result) {
        (0, result) => resumed::<D>(&opts, result),
        (_, Ok(_)) => Ok(()),
        (_, Err(output::resume::ResumeError::Run(e))) => Err(run_failure(e)),
        (_, Err(e)) => Err(Failure::Input(e.to_string())),
    }
}

#[cfg(all(not(feature = "mpi"), any(feature = "soft-sphere", feature = "time-of-contact")))]
fn run_mpi<const D: usize>(_: SceneSpec, _: RunOptions, _: RunControl) -> Result<(), Failure> {
    unreachable!("launch() asks for MPI only in a build with the mpi feature")
}

#[cfg(all(not(feature = "mpi"), any(feature = "soft-sphere", feature = "time-of-contact")))]
fn resume_mpi<const D: usize>(
    _: RunOptions,
    _: &Loaded,
    _: Option<f64>,
    _: Option<&grainflow::comm::grid::GridSpec>,
) -> Result<(), Failure> {
    unreachable!("launch() asks for MPI only in a build with the mpi feature")
}
