//! A run across ranks (`docs/model.md` §16.5): every rank builds the scene, steps its share of
//! the grains ([`RankDem`]: the soft-sphere step across ranks), and rank 0 writes what a
//! one-process run writes — `scene.toml`, `series.csv`, the frames and VTK files of the grains
//! gathered in id order, `summary.json` (with `"ranks": K`). The files are the same, bit for bit
//! but for the wall times, on any number of ranks; they differ from a one-process run of the
//! same scene by the round-off of the summation order (`comm::dem`).
//!
//! What runs across ranks today: dry soft-sphere scenes without friction, at a fixed dt, with
//! no checkpoints; anything else is refused before any file is written
//! ([`RunError::NotAcrossRanks`], exit status 2). Every rank agrees on each verdict (an
//! unusable output directory, an interrupt, an unstable step) before acting on it, so no rank is
//! left waiting for the others.

use super::interrupt;
use super::run::{
    RunControl, RunError, RunOptions, RunOutcome, RunStatus, finished, landed_output, open_outputs, write_record,
};
use crate::collide::{Collider, SoftSphereConfig};
use crate::comm::dem::{RankDem, RankDemError};
use crate::comm::{Comm, CommError, RankSlabs};
use crate::scene::Built;
use std::time::Instant;

/// Steps between two agreements on an interrupt request.
const INTERRUPT_EVERY: u64 = 64;

/// The contacts `built` runs with across ranks, or why it cannot run across ranks (the key and
/// what is allowed).
pub fn rank_contacts<const D: usize>(built: &Built<D>) -> Result<SoftSphereConfig, RunError> {
    let refuse = |why: String| Err(RunError::NotAcrossRanks(why));
    let sim = &built.sim;
    #[allow(unreachable_patterns)]
    let cfg = match &sim.collider {
        Collider::SoftSphere(s) => *s.config(),
        other => {
            return refuse(format!(
                "collisions.backend = \"{}\": only \"soft_sphere\" runs across ranks yet",
                crate::collide::CollisionBackend::name(other)
            ));
        }
    };
    if cfg.friction.is_some() {
        return refuse("collisions.friction: friction is not carried across ranks yet".into());
    }
    if sim.gas.is_some() {
        return refuse("[gas]: the gas step runs on ranks (comm::team) but is not coupled to a rank run yet".into());
    }
    if sim.clock.is_some() {
        return refuse(
            "collisions.dt = \"adaptive\": a rank run takes a fixed dt (give collisions.dt a number)".into(),
        );
    }
    if built.spec.output.checkpoint_every.is_some() {
        return refuse("output.checkpoint_every: a rank run writes no checkpoints yet".into());
    }
    Ok(cfg)
}

/// Run `built` (the same scene on every rank) to its end across the ranks of `comm`, writing
/// the outputs from rank 0 into `opts.out`. Every rank returns the outcome.
pub fn run_ranked<const D: usize>(
    comm: &impl Comm,
    built: &mut Built<D>,
    opts: &RunOptions,
) -> Result<RunOutcome, RunError> {
    let cfg = rank_contacts(built)?;
    let rank = comm.rank();
    // rank 0 claims the directory and writes the headers; every rank learns whether it could
    let mut opened = (rank == 0).then(|| open_outputs(built, opts, &RunControl::default()));
    if agree(comm, matches!(opened, Some(Err(_))))? {
        return Err(match opened {
            Some(Err(e)) => e,
            _ => CommError::Elsewhere { rank }.into(),
        });
    }
    let _scope = interrupt::RunScope::enter();
    let (dt, gravity) = (built.sim.dt, built.sim.gravity);
    let domain = built.sim.domain.clone();
    let height = domain.size[D - 1];
    let counts = RankSlabs::layer_counts(built.sim.grains.pos.iter().map(|x| x[D - 1]), height, 1.0);
    let slabs = RankSlabs::try_balanced(&counts, 1.0, comm.size())?;
    let mut dem = RankDem::try_new(comm, &built.sim.grains, slabs, cfg, &domain).map_err(|e| match e {
        RankDemError::Comm(e) => RunError::Comm(e),
        e => RunError::NotAcrossRanks(e.to_string()),
    })?;
    let start = Instant::now();
    let (mut status, mut message) = (RunStatus::Completed, None);
    while !finished(built) {
        if built.sim.step.is_multiple_of(INTERRUPT_EVERY) && agree(comm, interrupt::requested())? {
            status = RunStatus::Interrupted;
            message = Some(format!(
                "interrupted at t = {:.6} (step {}); a rank run writes no checkpoint: run it again",
                built.sim.time(),
                built.sim.step
            ));
            break;
        }
        match dem.step(comm, &domain, gravity, dt, built.sim.step) {
            Ok(s) => built.sim.count_step(&s, dt),
            Err(RankDemError::Collision(e)) => {
                (status, message) = (RunStatus::Unstable, Some(e.to_string()));
                break;
            }
            Err(RankDemError::Comm(CommError::Elsewhere { .. })) => {
                (status, message) = (RunStatus::Unstable, Some("another rank found a non-finite state".into()));
                break;
            }
            Err(RankDemError::Comm(e)) => return Err(e.into()),
            Err(e) => return Err(RunError::NotAcrossRanks(e.to_string())),
        }
        if let Some(k) = landed_output(built) {
            let gathered = dem.gather(comm)?;
            let mut failed = None;
            if let (Some(g), Some(Ok((w, book)))) = (gathered, opened.as_mut()) {
                built.sim.grains = g;
                failed = write_record(&opts.out, built, w, book, k).err();
            }
            if agree(comm, failed.is_some())? {
                return Err(failed.unwrap_or(CommError::Elsewhere { rank }.into()));
            }
        }
    }
    // the final state on rank 0 (the others keep their built scene as it was)
    if let Some(g) = dem.gather(comm)? {
        built.sim.grains = g;
    }
    let outcome = RunOutcome {
        status,
        message,
        steps: built.sim.step,
        t_end: built.sim.time(),
        wall_seconds: start.elapsed().as_secs_f64(),
        settling: None,
        ranks: comm.size(),
    };
    if let Some(Ok((mut w, _book))) = opened {
        w.flush()?;
        super::records::write_summary(&opts.out, built, &outcome, None)?;
    }
    Ok(outcome)
}

/// Whether `flag` is set on some rank (every rank learns it).
fn agree(comm: &impl Comm, flag: bool) -> Result<bool, CommError> {
    Ok(comm.max(if flag { 1.0 } else { 0.0 })? > 0.0)
}

/// `grainflow run --ranks K`: `built` across `ranks` ranks run as threads of this process
/// ([`LocalComm`](crate::comm::local::LocalComm)), the other ranks building the same resolved
/// scene (from `base`). Returns rank 0's scene, holding the final state, and its outcome.
pub fn run_on_threads<const D: usize>(
    built: Built<D>,
    base: &std::path::Path,
    opts: &RunOptions,
    ranks: usize,
) -> Result<(Built<D>, RunOutcome), RunError> {
    rank_contacts(&built)?;
    let spec = built.spec.clone();
    let first = std::sync::Mutex::new(Some(built));
    let mut results = crate::comm::local::LocalComm::run(ranks, |comm| {
        let rank = comm.rank();
        let taken = if rank == 0 { first.lock().ok().and_then(|mut b| b.take()) } else { None };
        let mut b = match taken {
            Some(b) => b,
            // the resolved scene of rank 0, which built: the same state on every rank
            None => crate::scene::build::<D>(&spec, base).map_err(|e| RunError::NotAcrossRanks(e.to_string()))?,
        };
        let o = if rank == 0 { opts.clone() } else { RunOptions { progress: None, ..opts.clone() } };
        let outcome = run_ranked(&comm, &mut b, &o)?;
        Ok::<_, RunError>((rank == 0).then_some((b, outcome)))
    });
    match results.remove(0)? {
        Some(r) => Ok(r),
        None => unreachable!("rank 0 returns its scene"),
    }
}
