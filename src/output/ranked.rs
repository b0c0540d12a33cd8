//! A run across ranks (`docs/model.md` §16.5): every rank builds the scene, steps its share of
//! the grains ([`RankCollider`]: the soft-sphere or the time-of-contact step across ranks), and
//! rank 0 writes what a one-process run writes — `scene.toml`, `series.csv`, the frames and VTK
//! files of the grains gathered in id order, `summary.json` (with `"ranks": K` and each rank's
//! timing). The files are the same, bit for bit but for the wall times, on any number of ranks;
//! they differ from a one-process run of the same scene by the order of the sums (soft spheres:
//! round-off) or of the sweeps (time of contact).
//!
//! What runs across ranks today: soft-sphere scenes without friction and time-of-contact scenes
//! under the paper's rules or with resting contacts by contact dynamics, with or without
//! sleeping, dry or under the gas (the implicit pressure step with a block preconditioner, `gas.preconditioner = "block_mic0"` or
//! `"jacobi"`; rank 0's outputs read the gas assembled from every rank's nodes), at a fixed dt,
//! with checkpoints that resume on any number of ranks; anything else is refused before any
//! file is written ([`RunError::NotAcrossRanks`], exit status 2). Every rank agrees on each
//! verdict (an unusable output directory, an interrupt, an unstable step) before acting on it,
//! so no rank is left waiting for the others.

mod grid;
mod resume;
mod timing;
pub use resume::{resume_on_threads, resume_ranked};

use super::interrupt;
use super::run::{
    RunControl, RunError, RunOptions, RunOutcome, RunStatus, Writers, checkpoint_cadence, close_outputs, finished,
    landed_output, open_outputs, save_checkpoint, write_record,
};
use crate::checkpoint::Book;
use crate::collide::Collider;
#[cfg(feature = "soft-sphere")]
use crate::collide::SoftSphereConfig;
use crate::comm::collider::RankCollider;
#[cfg(feature = "soft-sphere")]
use crate::comm::dem::RankDem;
use crate::comm::grains::{RankError, RankKey, block_weights};
use crate::comm::grid::GridSpec;
#[cfg(feature = "time-of-contact")]
use crate::comm::toc::{RankToc, TocRankConfig, unit_planes};
use crate::comm::{Comm, CommError, RankGrid, RankSlabs, RankTeam, agree};
use crate::domain::Domain;
use crate::gas::halo::Locator;
use crate::gas::{Gas, GasConfig, SolverConfig};
use crate::scene::Built;
use crate::scene::spec::{GasSpec, Solver};
use std::time::Instant;

/// Steps between two agreements on an interrupt request.
const INTERRUPT_EVERY: u64 = 64;

/// The collision backend a run across ranks steps its grains with.
#[derive(Clone, Copy, Debug)]
pub enum RankBackend {
    /// Soft spheres without friction ([`RankDem`]).
    #[cfg(feature = "soft-sphere")]
    SoftSphere(SoftSphereConfig),
    /// Time of contact, resting contacts by collisions or by contact dynamics ([`RankToc`]).
    #[cfg(feature = "time-of-contact")]
    TimeOfContact(TocRankConfig),
}

/// The contacts `built` runs with across ranks, or why it cannot run across ranks (the key and
/// what is allowed).
pub fn rank_contacts<const D: usize>(built: &Built<D>) -> Result<RankBackend, RunError> {
    let refuse = |why: String| Err(RunError::NotAcrossRanks(why));
    let sim = &built.sim;
    #[allow(unreachable_patterns)]
    let backend = match &sim.collider {
        #[cfg(feature = "soft-sphere")]
        Collider::SoftSphere(s) => {
            let cfg = *s.config();
            if cfg.friction.is_some() {
                return refuse("collisions.friction: friction is not carried across ranks yet".into());
            }
            RankBackend::SoftSphere(cfg)
        }
        #[cfg(feature = "time-of-contact")]
        Collider::TimeOfContact(t) => {
            let skin = t.verlet().skin;
            RankBackend::TimeOfContact(TocRankConfig {
                restitution: t.restitution,
                skin,
                overlap_limit: t.overlap_limit,
                resting: t.resting().map(|r| r.cfg),
                sleep: t.sleep_config(),
            })
        }
        other => {
            return refuse(format!(
                "collisions.backend = \"{}\": only \"soft_sphere\" and \"time_of_contact\" run across ranks",
                crate::collide::CollisionBackend::name(other)
            ));
        }
    };
    if let (Some(spec), Some(gas)) = (&built.spec.gas, &sim.gas) {
        if let Some(why) = gas_refusal(spec, gas.config(), sim.grains.is_empty()) {
            return refuse(why);
        }
    }
    if sim.clock.is_some() {
        return refuse(
            "collisions.dt = \"adaptive\": a rank run takes a fixed dt (give collisions.dt a number)".into(),
        );
    }
    Ok(backend)
}

/// Why the scene's gas (`spec`, resolved into `cfg`) cannot be stepped on ranks: the pressure
/// step is distributed for the implicit backend with a preconditioner that acts block by block
/// (`Preconditioner::blocked`, `docs/model.md` §16.3), and takes it on any number of ranks, one
/// included, so that the files do not depend on it.
fn gas_refusal(spec: &GasSpec, cfg: &GasConfig, grainless: bool) -> Option<String> {
    if grainless {
        return Some("grains.count = 0: a gas-only scene runs in one process".into());
    }
    if matches!(cfg.solver, SolverConfig::Implicit { preconditioner, .. } if preconditioner.blocked()) {
        return None;
    }
    let blocked = "\"block_mic0\" or \"jacobi\"";
    match (spec.solver, spec.preconditioner) {
        (Solver::Implicit, p) => Some(format!(
            "gas.preconditioner = \"{p}\": across ranks the pressure step needs a preconditioner that acts block by \
             block, {blocked}"
        )),
        (s, _) => Some(format!(
            "gas.solver = \"{s}\": across ranks the pressure step runs \"implicit\" only (with gas.preconditioner = \
             {blocked})"
        )),
    }
}

/// The two runs of the lattice's blocks per rank in a run with the gas (`docs/model.md` §16):
/// the grains' (a rank owns the grains whose halo cells its blocks hold, the blocks shared by
/// their grains) and the gas's (the pressure step's blocks, shared by their nodes). The
/// deposit's node sums go from the first to the second, `∇P/φs` back.
pub(super) struct RankTeams<'c, C: Comm> {
    gas: RankTeam<'c, C>,
    grains: RankTeam<'c, C>,
}

/// The gas stage of a rank run: the gas stepped on this rank's blocks, and at rank 0 the whole
/// copy the outputs read, assembled from every rank's owned nodes at each output.
struct RankGas<'c, C: Comm, const D: usize> {
    gas: Gas<D>,
    /// The gas's blocks.
    team: RankTeam<'c, C>,
    /// The grains' blocks.
    grains: RankTeam<'c, C>,
    whole: Option<Gas<D>>,
    buf: (Vec<f64>, Vec<u8>),
    /// Seconds in the exchange before the deposit, the deposit, and the pressure step.
    times: [f64; 3],
}

impl<C: Comm, const D: usize> RankGas<'_, C, D> {
    /// The coupled step's gas stage before the grains' step (`docs/model.md` §12): the grains
    /// owned by their halo cell, the deposit, the pressure step from `t` and the pressure
    /// accelerations. `Err(message)` if the pressure step failed on some rank.
    fn step(
        &mut self,
        comm: &C,
        dem: &mut RankCollider<D>,
        domain: &Domain<D>,
        (t, dt, froude): (f64, f64, f64),
    ) -> Result<Result<(), String>, RunError> {
        let t0 = Instant::now();
        if let Err(e) = dem.exchange_for_gas(comm, domain, dt) {
            return stopped(e).map(Err);
        }
        let t1 = Instant::now();
        let (team, grains) = (&self.team, &self.grains);
        self.gas.deposit_shared(&dem.local().grains, |blocks, volume, momentum| {
            let (starts, layer) = (blocks.node_starts(), blocks.layer());
            team.redistribute(grains.first(), (0, 1), starts, layer, &mut [(1, volume), (D, momentum)]);
        });
        let t2 = Instant::now();
        let step = self.gas.try_step_on(&self.team, t, dt);
        if step.is_ok() {
            // to the grains' blocks and as far beyond as the ghosts' cells reach
            let layers = (1, dem.drag_layers(self.gas.grid().lattice()));
            self.gas.share_drag(|blocks, drag| {
                grains.redistribute(team.first(), layers, blocks.node_starts(), blocks.layer(), &mut [(D, drag)])
            });
        }
        let t3 = Instant::now();
        for (s, (a, b)) in self.times.iter_mut().zip([(t0, t1), (t1, t2), (t2, t3)]) {
            *s += (b - a).as_secs_f64();
        }
        if agree(comm, step.is_err())? {
            return Ok(Err(match step {
                Err(e) => e.to_string(),
                Ok(_) => "the pressure step failed on another rank".into(),
            }));
        }
        dem.gas_accelerations(&self.gas, froude);
        Ok(Ok(()))
    }

    /// Rank 0's whole gas, assembled now (`None` on the other ranks).
    fn gather(&mut self) -> Result<Option<Gas<D>>, RunError> {
        self.team.gather_gas(&self.gas, self.whole.as_mut(), &mut self.buf)?;
        Ok(self.whole.take())
    }
}

/// The message of a step that stopped the run as unstable, or the failure that ends it.
fn stopped(e: RankError) -> Result<String, RunError> {
    match e {
        RankError::Collision(e) => Ok(e.to_string()),
        RankError::Comm(CommError::Elsewhere { .. }) => Ok("another rank found a non-finite state".into()),
        RankError::Comm(e) => Err(e.into()),
        #[allow(unreachable_patterns)]
        e => Err(RunError::NotAcrossRanks(e.to_string())),
    }
}

/// This rank's share of the grains and, with the gas, of the lattice: dry, slabs of equal
/// grain counts; with the gas, the lattice's blocks shared by their grains and the grains
/// owned by the rank whose blocks hold their halo cell (eq. 13), the ghosts reaching a lattice
/// cell and a skin beyond the faces. The time of contact sweeps over slabs that are the units
/// the ranks own runs of: the blocks with the gas, dry layers of whole lengths at least a
/// contact's reach thick.
///
/// With `grid` (`--rank-grid`, the ranks along each axis), a dry soft-sphere run's boxes are
/// cut along every axis ([`RankGrid::try_balanced`]); the gas and the time-of-contact sweeps
/// take slabs only (a grid cut along the vertical alone).
fn decompose<'c, C: Comm, const D: usize>(
    comm: &'c C,
    sim: &crate::sim::Simulation<D>,
    backend: RankBackend,
    grid: Option<&GridSpec>,
) -> Result<(RankCollider<D>, Option<RankTeams<'c, C>>), RunError> {
    #[cfg(feature = "soft-sphere")]
    let soft = matches!(backend, RankBackend::SoftSphere(_));
    #[cfg(not(feature = "soft-sphere"))]
    let soft = false;
    let boxes = soft && sim.gas.is_none();
    let dims = match grid {
        None => None,
        Some(GridSpec::Dims(g)) => Some(grid::dims::<D>(g, comm.size())?),
        // the least face area where boxes run; slabs (the default) elsewhere
        Some(GridSpec::Auto) if boxes => grid::least_surface_for(sim, comm.size()),
        Some(GridSpec::Auto) => None,
    };
    let across = dims.is_some_and(|d: [usize; D]| d[..D - 1].iter().any(|&n| n > 1));
    if across && !boxes {
        let text = match grid {
            Some(GridSpec::Dims(g)) => g.iter().map(ToString::to_string).collect::<Vec<_>>().join("x"),
            _ => "auto".into(),
        };
        return Err(RunError::NotAcrossRanks(format!(
            "--rank-grid = {text}: boxes cut across the horizontal run the dry soft-sphere step only (the gas and the \
             time-of-contact sweeps run on slabs: cut the vertical alone, 1x…x{k}, or leave --rank-grid out)",
            k = comm.size()
        )));
    }
    #[cfg(feature = "soft-sphere")]
    let not_across = |e: RankError| match e {
        RankError::Comm(e) => RunError::Comm(e),
        e => RunError::NotAcrossRanks(e.to_string()),
    };
    let height = sim.domain.size[D - 1];
    let Some(gas) = &sim.gas else {
        let unit = match backend {
            #[cfg(feature = "soft-sphere")]
            RankBackend::SoftSphere(_) => 1.0,
            // layers at least a contact thick: two touching grains at most one slab apart
            #[cfg(feature = "time-of-contact")]
            RankBackend::TimeOfContact(cfg) => {
                let margin = 1.0 + cfg.resting.map_or(0.0, |r| r.margin);
                (2.0 * sim.grains.max_radius() * margin * (1.0 + 1e-9)).ceil().max(1.0)
            }
        };
        let grid = match dims {
            Some(d) => RankGrid::try_balanced(&sim.grains.pos, &sim.domain.size, unit, d),
            None => {
                let counts = RankSlabs::layer_counts(sim.grains.pos.iter().map(|x| x[D - 1]), height, unit);
                RankSlabs::try_balanced(&counts, unit, comm.size()).map(RankGrid::from)
            }
        };
        // too many ranks for the box is bad input, named by the option that asked for them
        let grid = grid.map_err(|e| match e {
            CommError::TooManyRanks { .. } => RunError::NotAcrossRanks(format!("--ranks = {}: {e}", comm.size())),
            e => e.into(),
        })?;
        return Ok((
            match backend {
                #[cfg(feature = "soft-sphere")]
                RankBackend::SoftSphere(cfg) => RankCollider::SoftSphere(Box::new(
                    RankDem::try_new(comm, &sim.grains, grid, cfg, &sim.domain).map_err(not_across)?,
                )),
                #[cfg(feature = "time-of-contact")]
                RankBackend::TimeOfContact(cfg) => {
                    let slabs = grid.vertical().clone();
                    let planes = unit_planes(height, unit);
                    let mut toc =
                        RankToc::try_new(comm, &sim.grains, slabs, &planes, cfg, &sim.domain, RankKey::Centre, 0.0)
                            .map_err(|e| RunError::NotAcrossRanks(e.to_string()))?;
                    start_asleep(&mut toc, sim);
                    RankCollider::TimeOfContact(Box::new(toc))
                }
            },
            None,
        ));
    };
    let cell = gas.grid().lattice();
    let key = RankKey::Halo(Locator::new(gas.grid(), gas.config().wall_deposit));
    let block_nodes = gas.config().block_nodes;
    let balanced = |weights: &[u64]| {
        RankTeam::try_balanced(comm, weights).map_err(|e| match e {
            CommError::TooFewBlocks { ranks, blocks } => RunError::NotAcrossRanks(format!(
                "gas.block_nodes = {block_nodes}: the lattice has {blocks} blocks, fewer than the {ranks} ranks (each \
                 rank owns at least one block; give a smaller gas.block_nodes)"
            )),
            e => e.into(),
        })
    };
    // the grains' blocks shared by their grains, the gas's by their nodes
    let team = balanced(&block_weights(gas, &sim.grains, &key))?;
    let blocks = gas.slabs();
    let nodes: Vec<u64> = (0..blocks.len()).map(|b| blocks.nodes(b).len() as u64).collect();
    let teams = RankTeams { gas: balanced(&nodes)?, grains: team };
    let slabs = teams.grains.slabs(gas.slabs(), cell, height);
    let collider = match backend {
        #[cfg(feature = "soft-sphere")]
        RankBackend::SoftSphere(cfg) => RankCollider::SoftSphere(Box::new(
            RankDem::try_new_keyed(comm, &sim.grains, slabs, cfg, &sim.domain, key, cell + cfg.skin)
                .map_err(not_across)?,
        )),
        #[cfg(feature = "time-of-contact")]
        RankBackend::TimeOfContact(cfg) => {
            // the sweep slabs are the lattice's blocks, whose faces the rank faces are among
            let blocks = gas.slabs();
            let planes: Vec<f64> = (1..blocks.len()).map(|b| blocks.layers(b).start as f64 * cell).collect();
            let mut toc = RankToc::try_new(comm, &sim.grains, slabs, &planes, cfg, &sim.domain, key, cell + cfg.skin)
                .map_err(|e| {
                RunError::NotAcrossRanks(format!(
                    "gas.block_nodes = {block_nodes}: {e} (the time-of-contact sweeps across ranks run over the \
                         lattice's blocks; give a larger gas.block_nodes)"
                ))
            })?;
            start_asleep(&mut toc, sim);
            RankCollider::TimeOfContact(Box::new(toc))
        }
    };
    Ok((collider, Some(teams)))
}

/// The rank step starts from the contact state the scene's build left: the settler's resting
/// impulses and sleepers.
#[cfg(feature = "time-of-contact")]
fn start_asleep<const D: usize>(toc: &mut RankToc<D>, sim: &crate::sim::Simulation<D>) {
    #[allow(irrefutable_let_patterns)]
    if let Collider::TimeOfContact(t) = &sim.collider {
        if let Some((asleep, slow, since)) = t.sleep_state() {
            toc.start_asleep(&sim.grains, asleep, slow, since);
        }
        if let Some(r) = t.resting() {
            toc.start_resting(&sim.grains, r.held_contacts());
        }
    }
}

/// Run `built` (the same scene on every rank) to its end across the ranks of `comm`, writing
/// the outputs from rank 0 into `opts.out` (checkpoints at `ctl`'s cadence, or the scene's).
/// Every rank returns the outcome; rank 0's `built` holds the final state (the grains gathered
/// in id order, the gas assembled from the ranks' nodes).
pub fn run_ranked<const D: usize>(
    comm: &impl Comm,
    built: &mut Built<D>,
    opts: &RunOptions,
    ctl: &RunControl,
) -> Result<RunOutcome, RunError> {
    let cfg = rank_contacts(built)?;
    let rank = comm.rank();
    let (dem, team) = decompose(comm, &built.sim, cfg, ctl.rank_grid.as_ref())?;
    // rank 0 claims the directory and writes the headers; every rank learns whether it could
    let opened = (rank == 0).then(|| open_outputs(built, opts, ctl));
    if agree(comm, matches!(opened, Some(Err(_))))? {
        return Err(match opened {
            Some(Err(e)) => e,
            _ => CommError::Elsewhere { rank }.into(),
        });
    }
    let files = opened.transpose()?;
    let every = checkpoint_cadence(ctl.checkpoint_every.or(built.spec.output.checkpoint_every), built);
    drive_ranked(comm, built, opts, ctl, (dem, team), files, every)
}

/// The time loop of a run across ranks from wherever `built` stands (a new run, or one
/// restored from a checkpoint) to its end, with rank 0's open output `files` and checkpoints
/// every `every` steps (0: none but an interrupt's and, if there was one, the final one).
pub(super) fn drive_ranked<'c, C: Comm, const D: usize>(
    comm: &'c C,
    built: &mut Built<D>,
    opts: &RunOptions,
    ctl: &RunControl,
    (mut dem, teams): (RankCollider<D>, Option<RankTeams<'c, C>>),
    mut files: Option<(Writers, Book)>,
    every: u64,
) -> Result<RunOutcome, RunError> {
    let rank = comm.rank();
    let _scope = interrupt::RunScope::enter();
    // the scene's own collider never steps here: its state, in the checkpoints, is the unprepared one
    crate::collide::CollisionBackend::invalidate(&mut built.sim.collider);
    let (dt, gravity, froude) = (built.sim.dt, built.sim.gravity, built.sim.froude);
    let domain = built.sim.domain.clone();
    // the gas stepped on this rank's blocks; rank 0's outputs read a whole copy
    let mut gas = match (teams, built.sim.gas.take()) {
        (Some(RankTeams { gas: team, grains }), Some(mut gas)) => {
            // the fields and coefficients of this rank's blocks and of the blocks next to them
            let own = team.owned();
            gas.compute_blocks(own.start.saturating_sub(1)..own.end + 1);
            let whole = match rank {
                0 => Some(Gas::try_new(&domain, gas.config()).map_err(|e| RunError::NotAcrossRanks(e.to_string()))?),
                _ => None,
            };
            Some(RankGas { gas, team, grains, whole, buf: Default::default(), times: [0.0; 3] })
        }
        _ => None,
    };
    let start = Instant::now();
    let wall0 = files.as_ref().map_or(0.0, |f| f.1.wall_before);
    let wall = || wall0 + start.elapsed().as_secs_f64();
    let (mut status, mut message) = (RunStatus::Completed, None);
    let mut output_seconds = 0.0;
    while !finished(built) {
        if built.sim.step.is_multiple_of(INTERRUPT_EVERY) && agree(comm, interrupt::requested())? {
            status = RunStatus::Interrupted;
            break;
        }
        if let Some(g) = gas.as_mut() {
            if let Err(m) = g.step(comm, &mut dem, &domain, (built.sim.time(), dt, froude))? {
                (status, message) = (RunStatus::Unstable, Some(m));
                break;
            }
        }
        match dem.step(comm, &domain, gravity, dt, built.sim.step) {
            Ok(s) => built.sim.count_step(&s, dt),
            Err(e) => {
                (status, message) = (RunStatus::Unstable, Some(stopped(e)?));
                break;
            }
        }
        let t_out = Instant::now();
        if let Some(k) = landed_output(built) {
            let failed = at_rank_0(comm, &dem, gas.as_mut(), built, |built| match files.as_mut() {
                Some((w, book)) => write_record(&opts.out, built, w, book, k).err(),
                None => None,
            })?;
            if agree(comm, failed.is_some())? {
                return Err(failed.unwrap_or(CommError::Elsewhere { rank }.into()));
            }
        }
        if every > 0 && built.sim.step.is_multiple_of(every) && !finished(built) {
            checkpoint(&opts.out, comm, &dem, gas.as_mut(), built, ctl, files.as_mut(), wall(), "periodic")?;
        }
        output_seconds += t_out.elapsed().as_secs_f64();
    }
    if status == RunStatus::Interrupted {
        message = Some(format!(
            "interrupted at t = {:.6} (step {}); continue with `grainflow resume {} --ranks K` (or under mpirun), on \
             any number of ranks",
            built.sim.time(),
            built.sim.step,
            opts.out.display()
        ));
    }
    // as in one process: a completed run leaves a final checkpoint whenever it has one at all
    let had_checkpoint = agree(comm, rank == 0 && opts.out.join(crate::checkpoint::FILE).exists())?;
    if status == RunStatus::Interrupted || (status == RunStatus::Completed && (every > 0 || had_checkpoint)) {
        let reason = if status == RunStatus::Interrupted { "interrupted" } else { "final" };
        checkpoint(&opts.out, comm, &dem, gas.as_mut(), built, ctl, files.as_mut(), wall(), reason)?;
    }
    // the final state on rank 0 (the others keep their built scene as it was, without the gas)
    if let Some(g) = dem.gather(comm)? {
        built.sim.grains = g;
    }
    if let Some(g) = gas.as_mut() {
        built.sim.gas = g.gather()?;
    }
    let mut outcome = RunOutcome {
        status,
        message,
        steps: built.sim.step,
        t_end: built.sim.time(),
        wall_seconds: wall(),
        settling: None,
        ranks: comm.size(),
        rank_timing: timing::rank_timing(comm, &dem, gas.as_ref().map_or([0.0; 3], |g| g.times), output_seconds)?,
    };
    if let Some((w, book)) = files {
        close_outputs(&opts.out, built, w, &book, &mut outcome)?;
    }
    Ok(outcome)
}

/// `f` on `built` holding, at rank 0, the state now: every rank's owned grains in id order
/// and, with the gas, the whole gas, handed back to `gas` afterwards (on the other ranks `f`
/// sees the built scene as it was).
fn at_rank_0<C: Comm, const D: usize, R>(
    comm: &C,
    dem: &RankCollider<D>,
    gas: Option<&mut RankGas<'_, C, D>>,
    built: &mut Built<D>,
    f: impl FnOnce(&mut Built<D>) -> R,
) -> Result<R, RunError> {
    if let Some(g) = dem.gather(comm)? {
        built.sim.grains = g;
    }
    let Some(g) = gas else { return Ok(f(built)) };
    built.sim.gas = g.gather()?;
    let r = f(built);
    g.whole = built.sim.gas.take();
    Ok(r)
}

/// Write `checkpoint.bin` from rank 0: the state gathered there and every grain's contact
/// state keyed by id ([`RankCollider::contact_records`]), so that the run resumes on any number of
/// ranks. Every rank takes part and learns whether it was written.
#[allow(clippy::too_many_arguments)]
fn checkpoint<C: Comm, const D: usize>(
    out: &std::path::Path,
    comm: &C,
    dem: &RankCollider<D>,
    gas: Option<&mut RankGas<'_, C, D>>,
    built: &mut Built<D>,
    ctl: &RunControl,
    files: Option<&mut (Writers, Book)>,
    wall: f64,
    reason: &str,
) -> Result<(), RunError> {
    let records = dem.contact_records(comm)?;
    let ranks = comm.size();
    let failed = at_rank_0(comm, dem, gas, built, |built| match (files, &records) {
        (Some((w, book)), Some(r)) => save_checkpoint(out, built, ctl, book, w, wall, reason, Some((ranks, r))).err(),
        _ => None,
    })?;
    if agree(comm, failed.is_some())? {
        return Err(failed.unwrap_or(CommError::Elsewhere { rank: comm.rank() }.into()));
    }
    Ok(())
}

/// `grainflow run --ranks K`: `built` across `ranks` ranks run as threads of this process
/// ([`LocalComm`](crate::comm::local::LocalComm)), the other ranks building the same resolved
/// scene (from `ctl.base_dir`). Returns rank 0's scene, holding the final state, and its
/// outcome.
pub fn run_on_threads<const D: usize>(
    built: Built<D>,
    opts: &RunOptions,
    ctl: &RunControl,
    ranks: usize,
) -> Result<(Built<D>, RunOutcome), RunError> {
    rank_contacts(&built)?;
    let base = ctl.base_dir.as_path();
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
        let o = opts.for_rank(rank);
        let outcome = run_ranked(&comm, &mut b, &o, ctl)?;
        Ok::<_, RunError>((rank == 0).then_some((b, outcome)))
    });
    match results.remove(0)? {
        Some(r) => Ok(r),
        None => unreachable!("rank 0 returns its scene"),
    }
}
