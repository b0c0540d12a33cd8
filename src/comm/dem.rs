//! The soft-sphere step across ranks (`docs/model.md` §16.4): each rank owns the grains whose
//! centres are in its slab, holds ghosts of its neighbours' grains within a row's reach of the
//! faces, and computes the contact forces on its owned grains only, each pair evaluated from
//! both sides ([`TwoSided`]). The same seed gives the same bits on any number of ranks.
//!
//! As in LAMMPS, the grains migrate and the ghosts are rebuilt only when the rows are (some
//! grain moved half a skin since the last build, decided by every rank together); between
//! builds a grain may stand up to half a skin outside its slab, and each sub-step only
//! refreshes the ghosts' positions, velocities and predicted velocities. A grain that migrates
//! takes its contact state along (its row, its walls, its predicted velocity).

use super::exchange::{self, Exchange, Local};
pub use super::grains::{DemTimes, DemTraffic, RankError as RankDemError, RankKey, block_weights};
use super::{Comm, CommError, RankSlabs, get_f64s, put_f64s};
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
    slabs: RankSlabs,
    contacts: TwoSided<D>,
    x: Exchange<D>,
    /// Message buffers: down, up, from below, from above.
    bufs: [Vec<u8>; 4],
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
    /// under `slabs`, with the soft-sphere contacts `cfg`. Friction, and a periodic vertical
    /// axis on more than one rank, are refused.
    pub fn try_new(
        comm: &impl Comm,
        all: &Grains<D>,
        slabs: RankSlabs,
        cfg: SoftSphereConfig,
        domain: &Domain<D>,
    ) -> Result<Self, RankDemError> {
        Self::try_new_keyed(comm, all, slabs, cfg, domain, RankKey::Centre, 0.0)
    }

    /// [`Self::try_new`] with the grains owned by `key`, the ghosts reaching at least
    /// `min_range` (in key heights) from each face: with the gas, the halo point's height and
    /// the deposit's reach of one lattice cell plus a skin (a grain moves less than half a skin
    /// between two builds).
    pub fn try_new_keyed(
        comm: &impl Comm,
        all: &Grains<D>,
        slabs: RankSlabs,
        cfg: SoftSphereConfig,
        domain: &Domain<D>,
        key: RankKey<D>,
        min_range: f64,
    ) -> Result<Self, RankDemError> {
        if comm.size() > 1 && domain.periodic[D - 1] {
            return Err(SoftSphereConfigError::NotAcrossRanks { what: "a periodic vertical axis" }.into());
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
        let local = Local::scatter(all, &slabs, comm.rank(), &|g: &Grains<D>, i: usize| key.height(g, i));
        Ok(Self {
            local,
            slabs,
            contacts,
            x: Exchange::default(),
            bufs: Default::default(),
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

    /// Before a gas step's deposit: every grain owned by the rank whose slab holds its key
    /// (a migration and a build if some grain left its slab, decided by every rank together),
    /// and the ghosts' positions and velocities those of their owners now. The first call sets
    /// up the rows for steps of `dt`.
    pub fn exchange_for_gas(&mut self, comm: &impl Comm, domain: &Domain<D>, dt: f64) -> Result<(), RankDemError> {
        if !self.contacts.is_built() {
            return self.start(comm, domain, dt);
        }
        let rank = comm.rank();
        let g = &self.local.grains;
        let left = (0..self.local.owned).any(|i| self.slabs.owner(self.key.height(g, i)) != rank);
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
    /// summed, the overlap the largest, the floor's impulse summed in rank order (only the
    /// lowest slab touches the floor).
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
        let (mut contacts, mut max_overlap, mut floor) = (0u64, 0.0f64, 0.0f64);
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
            floor -= out.floor_force * h;
            contacts = out.contacts;
            max_overlap = max_overlap.max(out.max_overlap);
            m = moved;
            self.times.compute += t.elapsed().as_secs_f64();
        }
        // the step's verdicts and statistics, in rank order on every rank
        let (mine, all, ends) = &mut self.stats;
        mine.clear();
        let bad = if m.probe.is_finite() { 0.0 } else { 1.0 };
        put_f64s(&[contacts as f64, max_overlap, floor, bad], mine);
        comm.all_gather_equal(mine, all, ends)?;
        let (mut all_contacts, mut all_overlap, mut all_floor, mut any_bad) = (0u64, 0.0f64, 0.0f64, false);
        let mut v = [0.0; 4];
        for (from, p) in super::parts(all, ends).enumerate() {
            if !get_f64s(p, &mut v) {
                return Err(CommError::Malformed { from, what: "step statistics" }.into());
            }
            all_contacts += v[0] as u64;
            all_overlap = all_overlap.max(v[1]);
            all_floor += v[2];
            any_bad |= v[3] != 0.0;
        }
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

    /// Migrate the grains that left the slab with their contact state, exchange the ghosts
    /// and build the rows.
    fn build(&mut self, comm: &impl Comm, domain: &Domain<D>) -> Result<(), RankDemError> {
        let rank = comm.rank();
        let [down, up, from_below, from_above] = &mut self.bufs;
        down.clear();
        up.clear();
        let g = &self.local.grains;
        let key = self.key;
        let key = |g: &Grains<D>, i: usize| key.height(g, i);
        for i in 0..self.local.owned {
            let to = self.slabs.owner(key(g, i));
            if to + 1 == rank {
                self.contacts.pack(g, i, down);
            } else if to == rank + 1 {
                self.contacts.pack(g, i, up);
            }
        }
        self.contacts.hold(g);
        let moved = exchange::migrate(comm, &self.slabs, &mut self.local, &key, &mut self.x)?;
        comm.shift(down, up, from_below, from_above)?;
        for (bytes, from) in [(&*from_below, rank.wrapping_sub(1)), (&*from_above, rank + 1)] {
            if !self.contacts.arrive(bytes) {
                return Err(CommError::Malformed { from, what: "a contact state" }.into());
            }
        }
        // after a resume: every grain's state from the checkpoint, found by id
        if let Some(records) = self.resumed.take() {
            if !self.contacts.arrive(&records) {
                return Err(CommError::Malformed { from: rank, what: "a checkpoint's contact states" }.into());
            }
        }
        let ghosts = exchange::ghosts(comm, &self.slabs, &mut self.local, self.range, &key, &mut self.x)?;
        let t = Instant::now();
        self.contacts.build(&self.local.grains, self.local.owned, domain);
        self.times.compute += t.elapsed().as_secs_f64();
        let t = &mut self.traffic;
        t.builds += 1;
        t.migrants += (moved.grains[0] + moved.grains[1]) as u64;
        t.ghosts_sent = ghosts.grains;
        t.build_bytes +=
            (moved.bytes[0] + moved.bytes[1] + down.len() + up.len() + ghosts.bytes[0] + ghosts.bytes[1]) as u64;
        Ok(())
    }

    /// Send the owned grains' positions, velocities and predicted velocities to the ranks that
    /// hold them as ghosts, and take the neighbours' into this rank's ghosts.
    fn refresh(&mut self, comm: &impl Comm) -> Result<(), CommError> {
        let rank = comm.rank();
        let [down, up, from_below, from_above] = &mut self.bufs;
        let (to_below, to_above) = self.x.ghost_sends();
        let g = &mut self.local.grains;
        let vpred = self.contacts.vpred_mut();
        for (list, out) in [(to_below, &mut *down), (to_above, &mut *up)] {
            out.clear();
            for &i in list {
                let i = i as usize;
                for v in [&g.pos[i], &g.vel[i], &vpred[i]] {
                    put_f64s(v.as_slice(), out);
                }
            }
        }
        comm.shift(down, up, from_below, from_above)?;
        self.traffic.refresh_bytes += (down.len() + up.len()) as u64;
        let [below, above] = self.x.ghost_counts();
        let owned = self.local.owned;
        let per = REFRESH * D * 8;
        let mut vals = [Vector::<D>::zeros(); REFRESH];
        for (bytes, first, count, from) in
            [(&*from_below, owned, below, rank.wrapping_sub(1)), (&*from_above, owned + below, above, rank + 1)]
        {
            if bytes.len() != count * per {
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
        Ok(())
    }
}
