//! `grainflow resume DIR --ranks K` (or under `mpirun -n K`): a run across ranks continued
//! from its checkpoint, on any number of ranks (`docs/model.md` §16.5). Every rank rebuilds
//! the scene and restores the state the checkpoint gathered (the grains in id order, the whole
//! gas with its warm start, every grain's contact state keyed by id), takes its share of it as
//! a new run would, and builds its rows from the contact states; rank 0 checks and reopens the
//! output files as a one-process resume does. The continuation writes the files of the
//! uninterrupted run, bit for bit.

use super::{agree, decompose, drive_ranked, rank_contacts};
use crate::checkpoint::{CheckpointError, Loaded};
use crate::comm::grid::GridSpec;
use crate::comm::{Comm, CommError};
use crate::output::resume::{Reopened, ResumeError, Resumed, rebuild, reopen};
use crate::output::run::checkpoint_cadence;
use crate::output::{RunControl, RunOptions};
use crate::scene::Built;

/// Continue the run of `loaded` (a checkpoint of a run across ranks, read by every rank) in
/// `opts.out` across the ranks of `comm`, cut by `grid` as a new run would be (`None`: slabs;
/// any grid, whatever the checkpointed run was cut into); `checkpoint_every` changes the
/// cadence. Every rank returns the outcome; rank 0's scene holds the final state.
pub fn resume_ranked<const D: usize>(
    comm: &impl Comm,
    opts: &RunOptions,
    loaded: &Loaded,
    checkpoint_every: Option<f64>,
    grid: Option<&GridSpec>,
) -> Result<(Built<D>, Resumed), ResumeError> {
    let rank = comm.rank();
    let elsewhere = || ResumeError::Run(CommError::Elsewhere { rank }.into());
    if loaded.header.ranks == 0 {
        return Err(CheckpointError::Mismatch(format!(
            "{} is the checkpoint of a one-process run: resume it in one process (`grainflow resume {}`, without \
             --ranks or mpirun)",
            loaded.path.display(),
            opts.out.display()
        ))
        .into());
    }
    // every rank rebuilds the scene and restores the state; the verdict is agreed
    let rebuilt = rebuild::<D>(&opts.out, loaded);
    if agree(comm, rebuilt.is_err()).map_err(|e| ResumeError::Run(e.into()))? {
        return Err(rebuilt.err().unwrap_or_else(elsewhere));
    }
    let (mut built, mut restored, base) = rebuilt?;
    let records = restored.records.take().unwrap_or_default();
    let cfg = rank_contacts(&built)?;
    let (mut dem, team) = decompose(comm, &built.sim, cfg, grid)?;
    let grains = built.sim.grains.len();
    dem.resume_from(records, grains).map_err(|e| match e {
        #[cfg(feature = "time-of-contact")]
        crate::comm::grains::RankError::Contacts(source) => {
            CheckpointError::Contacts { path: loaded.path.display().to_string(), source }.into()
        }
        crate::comm::grains::RankError::Comm(e) => ResumeError::Run(e.into()),
        #[allow(unreachable_patterns)]
        other => ResumeError::Run(crate::output::run::RunError::NotAcrossRanks(other.to_string())),
    })?;
    let every = match checkpoint_every {
        Some(t) => checkpoint_cadence(Some(t), &built),
        None => restored.book.checkpoint_every_steps,
    };
    // rank 0 checks the files against the checkpoint and reopens them
    let reopened = (rank == 0).then(|| reopen(opts, &built, restored, loaded, checkpoint_every));
    if agree(comm, matches!(reopened, Some(Err(_)))).map_err(|e| ResumeError::Run(e.into()))? {
        return Err(match reopened {
            Some(Err(e)) => e,
            _ => elsewhere(),
        });
    }
    let complete = matches!(reopened, Some(Ok(Reopened::AlreadyComplete { .. })));
    if agree(comm, complete).map_err(|e| ResumeError::Run(e.into()))? {
        let h = &loaded.header;
        return Ok((built, Resumed::AlreadyComplete { t_end: h.time, steps: h.step }));
    }
    let files = match reopened {
        Some(Ok(Reopened::Ready(files))) => Some(*files),
        _ => None,
    };
    let ctl = RunControl { checkpoint_every: None, base_dir: base, rank_grid: grid.cloned() };
    let outcome = drive_ranked(comm, &mut built, opts, &ctl, (dem, team), files, every)?;
    Ok((built, Resumed::Ran(outcome)))
}

/// `grainflow resume DIR --ranks K [--rank-grid G]`: [`resume_ranked`] on `ranks` ranks run as
/// threads of this process. Returns rank 0's scene and how the resume ended.
pub fn resume_on_threads<const D: usize>(
    opts: &RunOptions,
    loaded: &Loaded,
    checkpoint_every: Option<f64>,
    grid: Option<&GridSpec>,
    ranks: usize,
) -> Result<(Built<D>, Resumed), ResumeError> {
    let mut results = crate::comm::local::LocalComm::run(ranks, |comm| {
        let rank = comm.rank();
        let o = opts.for_rank(rank);
        let r = resume_ranked::<D>(&comm, &o, loaded, checkpoint_every, grid)?;
        Ok::<_, ResumeError>((rank == 0).then_some(r))
    });
    match results.remove(0)? {
        Some(r) => Ok(r),
        None => unreachable!("rank 0 returns its scene"),
    }
}
