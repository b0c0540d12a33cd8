//! The time-of-contact step across ranks (`docs/model.md` §16.6): each rank owns the grains
//! whose key height is in its slab and holds ghosts of its neighbours' grains within a
//! contact's reach (and a skin) of its faces; the free flight (M18) runs on the owned grains,
//! the impacts (M19) on the contacts of the rank's sweep slabs, phase by phase in the colour
//! order of every rank's slabs ([`RankSweeps`]). The same seed gives the same bits on any
//! number of ranks.
//!
//! A step: the flight; one vote (did some grain move half a skin since the last build, or
//! leave its rank's slab?) and then either a build (migration, ghosts, the Verlet pairs in
//! canonical order) or a refresh of the ghosts (position, velocity, last collision, count);
//! the contacts, their count and largest overlap summed and maximised over the ranks; the
//! sweeps, an exchange with each neighbour and a sum over the ranks after each phase; the
//! step's tallies gathered slab by slab and summed in slab order.
//!
//! Nothing of the contacts is carried from one step to the next but the grains' own fields
//! (the last collision of the elastic rule among them): a build at any step gives the same
//! contacts in the same order, so a checkpoint needs the grains alone.

use super::exchange::{self, Exchange, Local};
use super::grains::{DemTimes, DemTraffic, RankError, RankKey};
use super::{Comm, CommError, RankGrid, RankSlabs, agree, get_f64s, put_f64s};
use crate::collide::time_of_contact::ranked::{ContactRecordError, Faces, KEYED_LEN, RankSweeps, SLEEP_LEN};
use crate::collide::time_of_contact::{flight, fly_first};
use crate::collide::{CollisionError, RestingConfig, SleepConfig, StepStats};
use crate::domain::Domain;
use crate::grains::Grains;
use link::Link;
use std::time::Instant;

mod ghosts;
mod link;

/// What the time-of-contact backend runs with across ranks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TocRankConfig {
    /// Coefficient of normal restitution `r ∈ [0, 1]`.
    pub restitution: f64,
    /// The Verlet skin (a length).
    pub skin: f64,
    /// Overlap (fraction of the smaller diameter) above which a step is refused.
    pub overlap_limit: f64,
    /// Resting contacts by contact dynamics (`None`: by collisions, the paper's rules alone).
    pub resting: Option<RestingConfig>,
    /// Sleeping grains (`None`: every grain awake), its rest speed absolute.
    pub sleep: Option<SleepConfig>,
}

/// Why the time-of-contact backend cannot run on these slabs.
#[derive(Debug, thiserror::Error)]
pub enum TocRankError {
    /// A sweep slab thinner than a contact's reach: two touching grains could be two slabs
    /// apart.
    #[error(
        "a sweep slab (a unit the ranks own runs of) is {thickness} thick, less than a contact's reach {reach} in key heights"
    )]
    SlabThinnerThanContact {
        /// The thinnest slab.
        thickness: f64,
        /// Two touching grains' key heights lie within this of each other.
        reach: f64,
    },
    /// A rank face that is no plane of the sweep slabs.
    #[error("the rank face at height {face} is no plane of the sweep slabs")]
    FaceOffPlanes {
        /// The face's height.
        face: f64,
    },
    /// A periodic vertical axis on more than one rank.
    #[error("a periodic vertical axis does not run across ranks")]
    PeriodicVertical,
}

/// The interior planes of units of thickness `unit` over a box of height `height`: the cell
/// layers [`RankSlabs::try_balanced`] places its planes on.
pub fn unit_planes(height: f64, unit: f64) -> Vec<f64> {
    let layers = (height / unit).round().max(1.0) as usize;
    (1..layers).map(|j| j as f64 * unit).collect()
}

/// The largest distance between the key heights of two grains whose centres are within `d`
/// (radii in `[r_min, r_max]`, a box of height `height`): `d` itself for the centres; through
/// the halo map of eq. 13, `f(z, s) = (z − s) L/(L − 2s)` with the shifted radius `s ≤ r`,
/// `d L/(L − 2 r_max) + (r_max − r_min) L (L + 2 r_max)/(L − 2 r_max)²` (the map's stretch,
/// and its derivative in `s` for a centre within a radius of the walls).
pub fn key_reach<const D: usize>(key: &RankKey<D>, d: f64, (r_min, r_max): (f64, f64), height: f64) -> f64 {
    match key {
        RankKey::Centre => d,
        RankKey::Halo(_) => {
            let l = height;
            let squeeze = l - 2.0 * r_max;
            d * l / squeeze + (r_max - r_min) * l * (l + 2.0 * r_max) / (squeeze * squeeze)
        }
    }
}

/// The ghosts' reach in key heights for centres within `d`: `(d + 2 r_max)(1 + 4 r_max/L)`
/// through the halo map (the soft spheres' bound, above [`key_reach`]'s).
fn ghost_reach<const D: usize>(key: &RankKey<D>, d: f64, r_max: f64, height: f64) -> f64 {
    match key {
        RankKey::Centre => d,
        RankKey::Halo(_) => (d + 2.0 * r_max) * (1.0 + 4.0 * r_max / height),
    }
}

/// One rank's share of a time-of-contact run.
#[derive(Clone, Debug)]
pub struct RankToc<const D: usize> {
    local: Local<D>,
    /// The ranks' slabs, as the grid the exchanges take (the sweeps run on slabs only).
    grid: RankGrid<D>,
    sweeps: RankSweeps<D>,
    x: Exchange<D>,
    /// Message buffers: down, up, from below, from above.
    bufs: [Vec<u8>; 4],
    /// The collectives' buffers: this rank's part, every rank's, their ends.
    stats: (Vec<u8>, Vec<u8>, Vec<usize>),
    traffic: DemTraffic,
    times: DemTimes,
    key: RankKey<D>,
    /// The ghosts' reach from each face, in key heights.
    range: f64,
    overlap_limit: f64,
    /// Collisions per contact a step may make ([`crate::collide::TimeOfContact`]'s rule).
    cap_per_contact: u64,
    built: bool,
    /// The ghosts' accelerations are their owners' ([`Self::gas_accelerations`], until the
    /// next step): the flight moves the ghosts too, and a step with neither a build nor a
    /// migration refreshes none.
    ghosts_fly: bool,
    /// This rank's number.
    rank: usize,
    /// No grain has moved since the last vote found every owned key in this rank's slab: the
    /// paper's rules change velocities alone (only the resting solve's pushes move grains).
    keys_in_slab: bool,
}

impl<const D: usize> RankToc<D> {
    /// Rank `comm.rank()`'s share of `all` (the whole initial state, the same on every rank)
    /// under `slabs`, whose faces are among the sweep slabs' interior `planes`; grains owned by
    /// `key`, the ghosts reaching at least `min_range` (in key heights) from each face.
    #[allow(clippy::too_many_arguments)]
    pub fn try_new(
        comm: &impl Comm,
        all: &Grains<D>,
        slabs: RankSlabs,
        planes: &[f64],
        cfg: TocRankConfig,
        domain: &Domain<D>,
        key: RankKey<D>,
        min_range: f64,
    ) -> Result<Self, TocRankError> {
        if comm.size() > 1 && domain.periodic[D - 1] {
            return Err(TocRankError::PeriodicVertical);
        }
        let height = domain.size[D - 1];
        // a block of the lid's node layer alone puts a plane at the lid: no grain is above it
        let planes: Vec<f64> = planes.iter().copied().filter(|&p| p > 0.0 && p < height).collect();
        let planes = &planes[..];
        let r_max = all.max_radius();
        let r_min = all.radius.iter().copied().fold(f64::INFINITY, f64::min).min(r_max);
        // a contact of the resting solver stays one up to its margin
        let margin = 1.0 + cfg.resting.map_or(0.0, |r| r.margin);
        let touch = 2.0 * r_max * margin;
        let contact = key_reach(&key, touch * (1.0 + 1e-9), (r_min, r_max), height) * (1.0 + 1e-9);
        // the outer slabs reach the floor and the lid
        let mut thinnest = f64::INFINITY;
        for w in planes.windows(2) {
            thinnest = thinnest.min(w[1] - w[0]);
        }
        if let (Some(&first), Some(&last)) = (planes.first(), planes.last()) {
            thinnest = thinnest.min(first).min(height - last);
        }
        if thinnest < contact {
            return Err(TocRankError::SlabThinnerThanContact { thickness: thinnest, reach: contact });
        }
        let rank = comm.rank();
        let (lo, hi) = slabs.bounds(rank);
        let slab_of = |z: f64| planes.partition_point(|&p| p <= z) as u32;
        for face in [lo, hi] {
            if face > 0.0 && face < height && !planes.contains(&face) {
                return Err(TocRankError::FaceOffPlanes { face });
            }
        }
        let first = if rank == 0 { 0 } else { slab_of(lo) };
        let end = if rank + 1 == comm.size() { planes.len() as u32 + 1 } else { slab_of(hi) };
        let sweeps = RankSweeps::new(cfg.restitution, cfg.skin, planes, first..end, cfg.resting, cfg.sleep);
        let range = ghost_reach(&key, touch.max(2.0 * r_max + cfg.skin), r_max, height).max(min_range);
        let grid = RankGrid::from(slabs);
        let local = Local::scatter(all, &grid, rank, &|g: &Grains<D>, i: usize| key.point(g, i));
        Ok(Self {
            local,
            grid,
            sweeps,
            x: Exchange::default(),
            bufs: Default::default(),
            stats: Default::default(),
            traffic: DemTraffic::default(),
            times: DemTimes::default(),
            key,
            range,
            overlap_limit: cfg.overlap_limit,
            cap_per_contact: crate::collide::time_of_contact::collision_cap_per_contact(all, domain),
            built: false,
            ghosts_fly: false,
            rank,
            keys_in_slab: false,
        })
    }

    /// With contact dynamics: start from the one-process solver's held contacts of `all`
    /// (slots of `all`, impulses), as the settler leaves them.
    pub fn start_resting(&mut self, all: &Grains<D>, held: impl Iterator<Item = (u32, u32, f64)>) {
        self.sweeps.start_resting(&all.id, held);
    }

    /// With sleeping: start from the one-process sleep state of `all` (the initial state this
    /// share was made from; its flags `asleep` and slow steps `slow` in its storage order,
    /// `since_support` steps since the support pass), as the settler leaves it.
    pub fn start_asleep(&mut self, all: &Grains<D>, asleep: &[u8], slow: &[u32], since_support: u32) {
        if asleep.len() == all.len() && slow.len() == all.len() {
            for (k, &g) in all.id.iter().enumerate() {
                self.sweeps.resume_sleep(g, asleep[k], slow[k], since_support);
            }
        }
    }

    /// The contact state every rank holds between two steps, keyed by ids, gathered at rank 0
    /// in rank order (`None` elsewhere): with the grains, all a checkpoint needs to continue on
    /// any number of ranks. Each rank's part: its resting contacts ([`KEYED_LEN`] bytes each,
    /// its own of the last step and those handed to it), then the steps since the support pass
    /// and its own grains' sleep states ([`SLEEP_LEN`] bytes each), each list after its count;
    /// nothing under the paper's rules alone (every contact is rebuilt from the grains).
    pub fn contact_records(&self, comm: &impl Comm) -> Result<Option<Vec<u8>>, CommError> {
        let mut mine = Vec::new();
        if self.sweeps.resting().is_some() || self.sweeps.asleep().is_some() {
            let mut rest = Vec::new();
            self.sweeps.resting_records(&self.local.grains, &mut rest);
            let mut sleep = Vec::new();
            let since = self.sweeps.sleep_records(&self.local.grains, self.local.owned, &mut sleep);
            mine.extend_from_slice(&((rest.len() / KEYED_LEN) as u32).to_le_bytes());
            mine.extend_from_slice(&rest);
            mine.extend_from_slice(&((sleep.len() / SLEEP_LEN) as u32).to_le_bytes());
            mine.extend_from_slice(&since.to_le_bytes());
            mine.extend_from_slice(&sleep);
        }
        Ok(comm.gather(&mine)?.map(|parts| parts.concat()))
    }

    /// Continue from a checkpoint: `records` are [`Self::contact_records`] of a scene of
    /// `grains` grains; the first step holds the resting impulses among this rank's pairs and
    /// the sleep states of its grains.
    pub fn resume_from(&mut self, records: &[u8], grains: usize) -> Result<(), ContactRecordError> {
        let mut at = 0;
        let short = |len: usize| ContactRecordError::Length { len };
        let count = |at: usize| -> Result<usize, ContactRecordError> {
            let b = records.get(at..at + 4).ok_or(short(records.len()))?;
            Ok(u32::from_le_bytes(b.try_into().expect("4 bytes")) as usize)
        };
        while at < records.len() {
            let rest = count(at)? * KEYED_LEN;
            let part = records.get(at + 4..at + 4 + rest).ok_or(short(records.len()))?;
            self.sweeps.resume_resting(part, grains)?;
            at += 4 + rest;
            let sleepers = count(at)? * SLEEP_LEN;
            let since = count(at + 4)? as u32;
            let part = records.get(at + 8..at + 8 + sleepers).ok_or(short(records.len()))?;
            for rec in part.chunks_exact(SLEEP_LEN) {
                let w = |k: usize| u32::from_le_bytes(rec[4 * k..4 * k + 4].try_into().expect("4 bytes"));
                let (g, asleep, slow) = (w(0), w(1), w(2));
                if g as usize >= grains || asleep > 1 {
                    return Err(ContactRecordError::Sleep { id: g, asleep, grains });
                }
                self.sweeps.resume_sleep(g, asleep as u8, slow, since);
            }
            at += 8 + sleepers;
        }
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
        let (handed, pushes) = self.sweeps.resting_traffic();
        let owned = self.local.owned;
        let sleeping = self.sweeps.asleep().map_or(0, |a| a[..owned.min(a.len())].iter().filter(|&&x| x != 0).count());
        DemTraffic { handed, pushes, sleeping: sleeping as u64, ..self.traffic }
    }

    /// Where the time of the steps so far went.
    pub fn times(&self) -> DemTimes {
        self.times
    }

    /// Every rank's owned grains at rank 0, in ascending id (`None` elsewhere).
    pub fn gather(&self, comm: &impl Comm) -> Result<Option<Grains<D>>, CommError> {
        exchange::gather(comm, &self.local)
    }

    /// Every local grain's acceleration from the gas (eq. 17) after its step, the ghosts'
    /// too. The drag must be current on this rank's blocks and [`Self::drag_layers`] node
    /// layers beyond them. A ghost whose lattice cell lies within those layers then has its
    /// owner's acceleration, bit for bit, and the next step flies the ghosts with their
    /// owners: when every rank's ghosts are within them and no grain needs a build or a
    /// migration, that step refreshes no ghost (the refresh before the deposit carried the
    /// last step's end, the flight the rest, the same on both sides).
    pub fn gas_accelerations(&mut self, gas: &crate::gas::Gas<D>, froude: f64) {
        gas.grain_acceleration_deposited(&mut self.local.grains, froude);
        // the nodes of a cell whose lower layer is floor(key / cell) held: its key within
        // [lo − layers cell, hi + (layers − 1) cell)
        let cell = gas.grid().lattice();
        let reach = self.drag_layers(cell) as f64 * cell;
        let (lo, hi) = self.grid.vertical().bounds(self.rank);
        let (from, to) = (lo - reach, hi + reach - cell);
        let g = &self.local.grains;
        self.ghosts_fly = (self.local.owned..g.len()).all(|i| (from..to).contains(&self.key.height(g, i)));
    }

    /// The node layers beyond this rank's blocks (of node spacing `cell`) that the drag is
    /// handed to for [`Self::gas_accelerations`]: the ghosts' key heights lie within their
    /// range of a face when they are sent and move by less than half a skin (times the halo
    /// map's stretch, eq. 13, far below 4) before the next build; a cell reaches one node
    /// layer past its lower one. (A ghost beyond them costs its rank's step a refresh.)
    pub fn drag_layers(&self, cell: f64) -> usize {
        ((self.range + 2.0 * self.sweeps.skin()) / cell).floor() as usize + 2
    }

    /// Before a gas step's deposit: every grain owned by the rank whose slab holds its key (a
    /// migration and a build if some grain left its slab, decided by every rank together,
    /// unless no grain moved since the last vote), the ghosts' state that of their owners.
    pub fn exchange_for_gas(&mut self, comm: &impl Comm, domain: &Domain<D>) -> Result<(), RankError> {
        if !self.built {
            return self.build(comm, domain);
        }
        if !self.keys_in_slab {
            let left = self.left_slab(comm.rank());
            if agree(comm, left)? {
                return self.relink(comm);
            }
        }
        Ok(self.refresh(comm)?)
    }

    /// Some owned grain's key is outside this rank's slab.
    fn left_slab(&self, rank: usize) -> bool {
        let g = &self.local.grains;
        (0..self.local.owned).any(|i| self.grid.vertical().owner(self.key.height(g, i)) != rank)
    }

    /// One step `dt` (step number `step`): the flight, the vote and a build or a refresh, the
    /// contacts and the sweeps (see the module docs). The statistics are agreed by every rank.
    pub fn step(
        &mut self,
        comm: &impl Comm,
        domain: &Domain<D>,
        gravity: f64,
        dt: f64,
        step: u64,
    ) -> Result<StepStats, RankError> {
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
    ) -> Result<StepStats, RankError> {
        if !self.built {
            self.build(comm, domain)?;
        }
        let owned = self.local.owned;
        // the ghosts too when their accelerations are their owners'
        let flown = if std::mem::take(&mut self.ghosts_fly) { self.local.grains.len() } else { owned };
        let t = Instant::now();
        match self.sweeps.asleep() {
            // sleepers do not move: only the awake grains fly
            Some(asleep) => {
                let (fly, g) = (flight(domain, gravity, dt), &mut self.local.grains);
                for i in (0..flown).filter(|&i| asleep[i] == 0) {
                    fly(&mut g.pos[i], &mut g.vel[i], &g.accel[i]);
                }
            }
            None => fly_first(&mut self.local.grains, flown, domain, gravity, dt),
        }
        // 2: some grain moved half a skin (a build); 1: some grain left its slab (a migration);
        // ½: some ghost did not fly as its owner (a refresh)
        let need = if self.sweeps.moved_far(&self.local.grains, owned, domain) {
            2.0
        } else if self.left_slab(comm.rank()) {
            1.0
        } else if flown == owned && self.local.grains.len() > owned {
            0.5
        } else {
            0.0
        };
        self.times.compute += t.elapsed().as_secs_f64();
        match comm.max(need)? {
            x if x >= 2.0 => self.build(comm, domain)?,
            x if x >= 1.0 => self.relink(comm)?,
            x if x > 0.0 => self.refresh(comm)?,
            // every rank's ghosts flew as their owners did
            _ => {}
        }
        self.keys_in_slab = self.sweeps.resting().is_none();
        let t = Instant::now();
        self.sweeps.hold_resting(&self.local.grains);
        self.sweeps.mark_flight(self.local.owned);
        let key = self.key;
        let owned = self.local.owned;
        let (contacts, overlap) = self.sweeps.find(&self.local.grains, owned, domain, |g, i| key.height(g, i));
        self.times.compute += t.elapsed().as_secs_f64();
        // the contacts counted and the overlap maximised over the ranks
        let mut v = [0.0; 2];
        let (contacts, max_overlap) = {
            let (mine, all, ends) = &mut self.stats;
            mine.clear();
            put_f64s(&[contacts as f64, overlap], mine);
            comm.all_gather_equal(mine, all, ends)?;
            let (mut c, mut o) = (0u64, 0.0f64);
            for (from, p) in super::parts(all, ends).enumerate() {
                if !get_f64s(p, &mut v) {
                    return Err(CommError::Malformed { from, what: "contact statistics" }.into());
                }
                c += v[0] as u64;
                o = o.max(v[1]);
            }
            (c, o)
        };
        if max_overlap > self.overlap_limit {
            let limit = self.overlap_limit;
            let safe_dt = dt * 0.5 * limit / max_overlap;
            return Err(CollisionError::OverlapTooLarge { step, overlap: max_overlap, limit, safe_dt }.into());
        }
        // (with sleeping the step goes on: the sleepers' weight and the slow counters)
        if contacts == 0 && self.sweeps.asleep().is_none() {
            self.sweeps.no_contacts();
            return Ok(StepStats { collisions: 0, max_overlap, iterations: 0, floor_impulse: 0.0 });
        }
        let cap = self.cap_per_contact * contacts + 10_000;
        let t = Instant::now();
        let mut link = Link { comm, bufs: &mut self.stats, bytes: 0, phases: 0, waited: 0.0 };
        let swept = self.sweeps.sweep(&mut self.local.grains, domain, gravity, dt, step, cap, &mut link)?;
        let (bytes, phases, waited) = (link.bytes, link.phases, link.waited);
        self.times.compute += t.elapsed().as_secs_f64() - waited;
        self.traffic.phase_bytes += bytes;
        self.traffic.phases += phases;
        // the slabs' tallies, in slab order over the ranks (rank order), and a finiteness probe
        let (mine, all, ends) = &mut self.stats;
        mine.clear();
        let probe: f64 = self.local.grains.vel[..owned].iter().map(|v| v.sum()).sum();
        let bad = if probe.is_finite() { 0.0 } else { 1.0 };
        put_f64s(&[bad], mine);
        for t in self.sweeps.tallies() {
            put_f64s(&t, mine);
        }
        comm.all_gather_into(mine, all, ends)?;
        // the impacts' and the resting solve's floor impulses each summed in slab order, their
        // sweeps each the most any slab ran (as in one process)
        let (mut collisions, mut floor, mut sweeps, mut any_bad) = (0u64, 0.0f64, 0u64, false);
        let (mut rest_floor, mut rest_sweeps, mut sleep_floor) = (0.0f64, 0u64, 0.0f64);
        for (from, p) in super::parts(all, ends).enumerate() {
            let malformed = || CommError::Malformed { from, what: "sweep tallies" };
            let mut b = [0.0];
            if p.len() < 8 || !get_f64s(&p[..8], &mut b) || !(p.len() - 8).is_multiple_of(48) {
                return Err(malformed().into());
            }
            any_bad |= b[0] != 0.0;
            for t in p[8..].chunks_exact(48) {
                let mut w = [0.0; 6];
                get_f64s(t, &mut w);
                collisions += w[0] as u64;
                floor += w[1];
                sweeps = sweeps.max(w[2] as u64);
                rest_floor += w[3];
                rest_sweeps = rest_sweeps.max(w[4] as u64);
                sleep_floor += w[5];
            }
        }
        if self.sweeps.resting().is_some() {
            floor += rest_floor;
            sweeps += rest_sweeps;
        }
        if self.sweeps.asleep().is_some() {
            floor += sleep_floor;
        }
        if any_bad {
            let g = &self.local.grains;
            return Err(match (bad != 0.0).then(|| g.first_non_finite()).flatten() {
                Some((grain, field)) => CollisionError::NonFinite { step, grain, field }.into(),
                None => CommError::Elsewhere { rank: comm.rank() }.into(),
            });
        }
        debug_assert_eq!(collisions, swept.collisions);
        if swept.exceeded {
            return Err(CollisionError::SweepsDidNotConverge {
                step,
                sweeps,
                collisions,
                limit: cap,
                safe_dt: dt * 0.5,
            }
            .into());
        }
        Ok(StepStats { collisions, max_overlap, iterations: sweeps, floor_impulse: floor })
    }

    /// Migrate the grains that left the slab, exchange the ghosts and build the Verlet pairs.
    fn build(&mut self, comm: &impl Comm, domain: &Domain<D>) -> Result<(), RankError> {
        self.exchange(comm, Some(domain))
    }

    /// Migrate the grains that left the slab and exchange the ghosts; the last build's pairs
    /// found again among them ([`RankSweeps::relink`]).
    fn relink(&mut self, comm: &impl Comm) -> Result<(), RankError> {
        self.exchange(comm, None)
    }

    /// A migration and a ghost exchange, then a build of the pairs (with the `domain`) or
    /// their relink.
    fn exchange(&mut self, comm: &impl Comm, build: Option<&Domain<D>>) -> Result<(), RankError> {
        self.sweeps.carry_state(&self.local.grains);
        let key = self.key;
        let key = |g: &Grains<D>, i: usize| key.point(g, i);
        let moved = exchange::migrate(comm, &self.grid, &mut self.local, &key, &mut self.x, |_, _, _| {})?;
        let ghosts = exchange::ghosts(comm, &self.grid, &mut self.local, self.range, &key, &mut self.x)?;
        let t = Instant::now();
        let owned = self.local.owned;
        let [below, above] = self.x.ghost_counts();
        let first_above = owned + below;
        let (to_below, to_above) = self.x.ghost_sends();
        let faces = Faces { to_below, above: first_above..first_above + above, to_above };
        match build {
            Some(domain) => self.sweeps.build(&self.local.grains, owned, domain, faces),
            None => self.sweeps.relink(&self.local.grains, owned, faces),
        }
        self.times.compute += t.elapsed().as_secs_f64();
        self.built = true;
        self.sleep_ghosts(comm)?;
        let t = &mut self.traffic;
        t.builds += u64::from(build.is_some());
        t.relinks += u64::from(build.is_none());
        t.migrants += (moved.grains[0] + moved.grains[1]) as u64;
        t.ghosts_sent = ghosts.grains;
        t.build_bytes += (moved.bytes[0] + moved.bytes[1] + ghosts.bytes[0] + ghosts.bytes[1]) as u64;
        Ok(())
    }
}
