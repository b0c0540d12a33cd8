//! The soft-sphere step across ranks (`docs/model.md` §16.4): each rank owns the grains whose
//! centres are in its box (a slab, or a box of a [`RankGrid`] cut along several axes), holds
//! ghosts of the other ranks' grains within a row's reach of its faces, and computes the contact
//! forces on its owned grains only, each pair evaluated from both sides ([`TwoSided`]). The
//! same seed gives the same bits on any number of ranks and any grid.
//!
//! As in LAMMPS, the grains migrate and the ghosts are rebuilt only when the rows are (some
//! grain moved half a skin since the last build, decided by every rank together); between
//! builds a grain may stand up to half a skin outside its box, and each sub-step only
//! refreshes the ghosts' positions, velocities and predicted velocities. A grain that migrates
//! takes its contact state along (its row, its walls, its predicted velocity).

use super::exact::ExactSum;
use super::exchange::{self, Exchange, Local};
pub use super::grains::{DemTimes, DemTraffic, RankError as RankDemError, RankKey, block_weights};
use super::{Comm, CommError, RankGrid, get_f64s, put_f64s};
use crate::collide::soft_sphere::two_sided::{Then, TwoSided};
use crate::collide::soft_sphere::{SoftSphereConfig, SoftSphereConfigError};
use crate::collide::{CollisionError, StepStats};
use crate::domain::Domain;
use crate::grains::Grains;
use crate::space::Vector;
use std::time::Instant;

/// One rank's share of a soft-sphere run.
#[derive(Clone, Debug)]
pub struct RankDem<const D: usize> {
    local: Local<D>,
    grid: RankGrid<D>,
    contacts: TwoSided<D>,
    x: Exchange<D>,
    /// Message buffers: down, up, from below, from above.
    bufs: [Vec<u8>; 4],
    /// The step's floor impulse over every rank, merged exactly from each rank's exact sum:
    /// the floor's grains are split among the lowest boxes by where their edges fall.
    floor: ExactSum,
    /// The step's statistics: this rank's, and every rank's gathered with their ends.
    stats: (Vec<u8>, Vec<u8>, Vec<usize>),
    traffic: DemTraffic,
    times: DemTimes,
    key: RankKey<D>,
    /// The ghosts' reach from each face, in key heights.
    range: f64,
    /// Every grain's contact state from a checkpoint ([`Self::resume_from`]), for the first
    /// build in place of the initial force pass.
    resumed: Option<Vec<u8>>,
}

/// Numbers per ghost in a refresh: position, velocity, predicted velocity.
const REFRESH: usize = 3;

impl<const D: usize> RankDem<D> {
    /// Rank `comm.rank()`'s share of `all` (the whole initial state, the same on every rank)
    /// in the boxes of `grid` (slabs, or a [`RankGrid`]), with the soft-sphere contacts `cfg`.
    /// Friction, and a periodic axis cut by the ranks, are refused.
    pub fn try_new(
        comm: &impl Comm,
        all: &Grains<D>,
        grid: impl Into<RankGrid<D>>,
        cfg: SoftSphereConfig,
        domain: &Domain<D>,
    ) -> Result<Self, RankDemError> {
        Self::try_new_keyed(comm, all, grid, cfg, domain, RankKey::Centre, 0.0)
    }

    /// [`Self::try_new`] with the grains owned by `key`, the ghosts reaching at least
    /// `min_range` (in key heights) from each face: with the gas, the halo point's height and
    /// the deposit's reach of one lattice cell plus a skin (a grain moves less than half a skin
    /// between two builds).
    pub fn try_new_keyed(
        comm: &impl Comm,
        all: &Grains<D>,
        grid: impl Into<RankGrid<D>>,
        cfg: SoftSphereConfig,
        domain: &Domain<D>,
        key: RankKey<D>,
        min_range: f64,
    ) -> Result<Self, RankDemError> {
        let grid = grid.into();
        if comm.size() > 1 && domain.periodic[D - 1] && grid.dims()[D - 1] > 1 {
            return Err(SoftSphereConfigError::NotAcrossRanks { what: "a periodic vertical axis" }.into());
        }
        if (0..D).any(|a| domain.periodic[a] && grid.dims()[a] > 1) {
            return Err(SoftSphereConfigError::NotAcrossRanks { what: "a periodic axis cut by the rank grid" }.into());
        }
        if matches!(key, RankKey::Halo(_)) && !grid.is_slabs() {
            // the gas's blocks and exchanges are runs of node layers along the vertical
            return Err(
                SoftSphereConfigError::NotAcrossRanks { what: "the gas on boxes cut across the horizontal" }.into()
            );
        }
        let min_mass = all.mass.iter().copied().fold(f64::INFINITY, f64::min);
        let r_max = all.max_radius();
        let contacts = TwoSided::try_new(cfg, min_mass, r_max)?;
        // two grains whose centres are within a row's reach have halo heights within it, their
        // radii's difference and the map's stretch L/(L − 2r) ≤ 1 + 4r/L of each other
        let height = domain.size[D - 1];
        let reach = match key {
            RankKey::Centre => contacts.range(),
            RankKey::Halo(_) => (contacts.range() + 2.0 * r_max) * (1.0 + 4.0 * r_max / height),
        };
        let local = Local::scatter(all, &grid, comm.rank(), &|g: &Grains<D>, i: usize| key.point(g, i));
        Ok(Self {
            local,
            grid,
            contacts,
            x: Exchange::default(),
            bufs: Default::default(),
            floor: ExactSum::new(),
            stats: Default::default(),
            traffic: DemTraffic::default(),
            times: DemTimes::default(),
            key,
            range: reach.max(min_range),
            resumed: None,
        })
    }

    /// Every owned grain's contact state (its predicted velocity, its last contact force, its
    /// wall state and its row, keyed by ids: [`TwoSided::pack`]) gathered at rank 0, in rank
    /// order (`None` elsewhere): between two steps, with the grains, all a checkpoint needs to
    /// continue on any number of ranks.
    pub fn contact_records(&self, comm: &impl Comm) -> Result<Option<Vec<u8>>, CommError> {
        let mut mine = Vec::new();
        if self.contacts.is_built() {
            for i in 0..self.local.owned {
                self.contacts.pack(&self.local.grains, i, &mut mine);
            }
        }
        Ok(comm.gather(&mine)?.map(|parts| parts.concat()))
    }

    /// Continue from a checkpoint: `records` are [`Self::contact_records`] of the state this
    /// share was made from (every grain's, the same on every rank). The first step builds the
    /// rows from them instead of starting from rest.
    pub fn resume_from(&mut self, records: Vec<u8>) {
        self.resumed = Some(records);
    }

    /// The owned grains' accelerations from the gas (eq. 17) after its step on this rank's
    /// blocks, read through the cells of the deposit that step followed.
    pub fn gas_accelerations(&mut self, gas: &crate::gas::Gas<D>, froude: f64) {
        gas.grain_acceleration_deposited(&mut self.local.grains, froude);
    }

    /// Before a gas step's deposit: every grain owned by the rank whose box holds its key
    /// (a migration and a build if some grain left its box, decided by every rank together),
    /// and the ghosts' positions and velocities those of their owners now. The first call sets
    /// up the rows for steps of `dt`.
    pub fn exchange_for_gas(&mut self, comm: &impl Comm, domain: &Domain<D>, dt: f64) -> Result<(), RankDemError> {
        if !self.contacts.is_built() {
            return self.start(comm, domain, dt);
        }
        let rank = comm.rank();
        let g = &self.local.grains;
        let left = (0..self.local.owned).any(|i| self.grid.owner(&self.key.point(g, i)) != rank);
        if super::agree(comm, left)? {
            self.build(comm, domain)?;
        }
        Ok(self.refresh(comm)?)
    }

    /// The rows at the initial state and its contact forces, for the first half-kick; after
    /// [`Self::resume_from`], the rows with the checkpoint's contact state and forces.
    fn start(&mut self, comm: &impl Comm, domain: &Domain<D>, dt: f64) -> Result<(), RankDemError> {
        let (_, h) = self.contacts.substeps(dt);
        self.contacts.set_substep(&self.local.grains, h);
        if self.resumed.is_some() {
            // the build takes the owned grains' states from the records
            self.build(comm, domain)?;
            return Ok(self.refresh(comm)?);
        }
        self.contacts.predict_at_rest(&self.local.grains);
        self.build(comm, domain)?;
        self.refresh(comm)?;
        self.contacts.forces(&mut self.local.grains, self.local.owned, domain, 0.0, None);
        Ok(())
    }

    /// The ranks' boxes (slabs, or a grid cut along several axes).
    pub fn grid(&self) -> &RankGrid<D> {
        &self.grid
    }

    /// This rank's grains: the owned ones first (ascending id), then the ghosts.
    pub fn local(&self) -> &Local<D> {
        &self.local
    }

    /// The exchanges so far.
    pub fn traffic(&self) -> DemTraffic {
        self.traffic
    }

    /// Where the time of the steps so far went.
    pub fn times(&self) -> DemTimes {
        self.times
    }

    /// Every rank's owned grains at rank 0, in ascending id (`None` elsewhere).
    pub fn gather(&self, comm: &impl Comm) -> Result<Option<Grains<D>>, CommError> {
        exchange::gather(comm, &self.local)
    }

    /// One step `dt` (step number `step`): the first half-kick and drift, then the sub-steps of
    /// [`TwoSided::substeps`], each a ghost refresh (and, when due, a migration and build) and
    /// a force pass on the owned grains with the rest of the motion fused in ([`Then`];
    /// `docs/model.md` §11, §16). The statistics are agreed by every rank: contacts
    /// summed, the overlap the largest, the floor's impulse summed exactly over the floor's
    /// contacts of every rank ([`ExactSum`]: the same bits whichever boxes hold them).
    pub fn step(
        &mut self,
        comm: &impl Comm,
        domain: &Domain<D>,
        gravity: f64,
        dt: f64,
        step: u64,
    ) -> Result<StepStats, RankDemError> {
        let t0 = Instant::now();
        let result = self.step_timed(comm, domain, gravity, dt, step);
        self.times.steps += t0.elapsed().as_secs_f64();
        result
    }

    fn step_timed(
        &mut self,
        comm: &impl Comm,
        domain: &Domain<D>,
        gravity: f64,
        dt: f64,
        step: u64,
    ) -> Result<StepStats, RankDemError> {
        let (n_sub, h) = self.contacts.substeps(dt);
        if !self.contacts.is_built() {
            self.start(comm, domain, dt)?;
        }
        self.contacts.set_substep(&self.local.grains, h);
        let owned = self.local.owned;
        let t = Instant::now();
        let mut m = self.contacts.motion(&mut self.local.grains, owned, domain, gravity, 0.5 * h, h);
        self.times.compute += t.elapsed().as_secs_f64();
        self.contacts.floor_impulse().clear();
        let (mut contacts, mut max_overlap) = (0u64, 0.0f64);
        for s in 0..n_sub {
            // every rank learns whether some grain moved half a skin
            if super::agree(comm, m.far)? {
                self.build(comm, domain)?;
            }
            self.refresh(comm)?;
            let owned = self.local.owned;
            let t = Instant::now();
            // the closing kick, and before another sub-step its first kick and drift, fused
            // into the force pass
            let (kick, drift) = if s + 1 == n_sub { (0.5 * h, 0.0) } else { (h, h) };
            let then = Then { kick, drift, gravity };
            let (out, moved) = self.contacts.forces(&mut self.local.grains, owned, domain, h, Some(then));
            contacts = out.contacts;
            max_overlap = max_overlap.max(out.max_overlap);
            m = moved;
            self.times.compute += t.elapsed().as_secs_f64();
        }
        // the step's verdicts and statistics, in rank order on every rank; the floor's impulse
        // exactly, whichever ranks hold the floor's grains
        let (mine, all, ends) = &mut self.stats;
        mine.clear();
        let bad = if m.probe.is_finite() { 0.0 } else { 1.0 };
        put_f64s(&[contacts as f64, max_overlap, bad], mine);
        self.contacts.floor_impulse().put(mine);
        comm.all_gather_into(mine, all, ends)?;
        let (mut all_contacts, mut all_overlap, mut any_bad) = (0u64, 0.0f64, false);
        self.floor.clear();
        let mut v = [0.0; 3];
        for (from, p) in super::parts(all, ends).enumerate() {
            let whole = p.len() > 24 && get_f64s(&p[..24], &mut v);
            if !(whole && self.floor.merge_bytes(&p[24..]) == Some(p.len() - 24)) {
                return Err(CommError::Malformed { from, what: "step statistics" }.into());
            }
            all_contacts += v[0] as u64;
            all_overlap = all_overlap.max(v[1]);
            any_bad |= v[2] != 0.0;
        }
        let all_floor = self.floor.value();
        if any_bad {
            let g = &self.local.grains;
            return Err(match (bad != 0.0).then(|| g.first_non_finite()).flatten() {
                Some((grain, field)) => CollisionError::NonFinite { step, grain, field }.into(),
                None => CommError::Elsewhere { rank: comm.rank() }.into(),
            });
        }
        if all_overlap > self.contacts.overlap_limit() {
            return Err(self.contacts.overlap_error(step, all_overlap).into());
        }
        Ok(StepStats {
            collisions: all_contacts,
            max_overlap: all_overlap,
            iterations: n_sub,
            floor_impulse: all_floor,
        })
    }

    /// Migrate the grains that left the box with their contact state, exchange the ghosts and
    /// build the rows.
    fn build(&mut self, comm: &impl Comm, domain: &Domain<D>) -> Result<(), RankDemError> {
        let rank = comm.rank();
        let key = self.key;
        let key = |g: &Grains<D>, i: usize| key.point(g, i);
        self.contacts.hold(&self.local.grains);
        let contacts = &self.contacts;
        let pack = |g: &Grains<D>, i: usize, out: &mut Vec<u8>| contacts.pack(g, i, out);
        let moved = exchange::migrate(comm, &self.grid, &mut self.local, &key, &mut self.x, pack)?;
        if !self.contacts.arrive(self.x.arrived()) {
            return Err(CommError::Malformed { from: rank, what: "a contact state" }.into());
        }
        // after a resume: every grain's state from the checkpoint, found by id
        if let Some(records) = self.resumed.take() {
            if !self.contacts.arrive(&records) {
                return Err(CommError::Malformed { from: rank, what: "a checkpoint's contact states" }.into());
            }
        }
        let ghosts = exchange::ghosts(comm, &self.grid, &mut self.local, self.range, &key, &mut self.x)?;
        let t = Instant::now();
        self.contacts.build(&self.local.grains, self.local.owned, domain);
        self.times.compute += t.elapsed().as_secs_f64();
        let t = &mut self.traffic;
        t.builds += 1;
        t.migrants += (moved.grains[0] + moved.grains[1]) as u64;
        t.ghosts_sent = ghosts.grains;
        t.build_bytes += (moved.bytes[0] + moved.bytes[1] + ghosts.bytes[0] + ghosts.bytes[1]) as u64;
        Ok(())
    }

    /// Send the grains' positions, velocities and predicted velocities to the ranks that hold
    /// them as ghosts, and take theirs into this rank's ghosts: along each cut axis in the order
    /// of the ghost exchange, so that a ghost passed on along a later axis is sent refreshed.
    fn refresh(&mut self, comm: &impl Comm) -> Result<(), CommError> {
        let rank = comm.rank();
        let [down, up, from_below, from_above] = &mut self.bufs;
        let g = &mut self.local.grains;
        let vpred = self.contacts.vpred_mut();
        let per = REFRESH * D * 8;
        let mut vals = [Vector::<D>::zeros(); REFRESH];
        for (axis, stage) in self.x.ghost_stages().iter().enumerate() {
            if self.grid.dims()[axis] == 1 {
                continue;
            }
            let line = self.grid.line(axis, rank);
            for (list, out) in [(&stage.sent[0], &mut *down), (&stage.sent[1], &mut *up)] {
                out.clear();
                for &i in list {
                    let i = i as usize;
                    for v in [&g.pos[i], &g.vel[i], &vpred[i]] {
                        put_f64s(v.as_slice(), out);
                    }
                }
            }
            comm.shift_along(line, down, up, from_below, from_above)?;
            self.traffic.refresh_bytes += (down.len() + up.len()) as u64;
            let (below, above) = line.neighbours(rank);
            let [n_below, n_above] = stage.got;
            for (bytes, first, count, from) in
                [(&*from_below, stage.first, n_below, below), (&*from_above, stage.first + n_below, n_above, above)]
            {
                if bytes.len() != count * per {
                    let from = from.unwrap_or(rank);
                    return Err(CommError::Malformed { from, what: "a ghost refresh of the wrong length" });
                }
                for (k, rec) in bytes.chunks_exact(per).enumerate() {
                    for (v, b) in vals.iter_mut().zip(rec.chunks_exact(D * 8)) {
                        get_f64s(b, v.as_mut_slice());
                    }
                    let s = first + k;
                    (g.pos[s], g.vel[s], vpred[s]) = (vals[0], vals[1], vals[2]);
                }
            }
        }
        Ok(())
    }
}
