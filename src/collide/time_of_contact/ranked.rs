//! The time-of-contact impacts of one rank's slabs, swept in the colour order across ranks
//! (`docs/model.md` §16.6): the same bits on any number of ranks.
//!
//! The sweep slabs ([`super::colour`]) are the **units the ranks own runs of** — the lattice's
//! blocks with the gas, layers of whole lattice cells without — fixed by the scene, not by
//! the rank count, and every rank face is one of their planes. A grain's slab is read off its
//! key height (its halo point's with the gas), a contact belongs to the lower of its grains'
//! slabs (a wall contact to its grain's), and two touching grains are at most one slab apart.
//! So each rank holds exactly the contacts of its own slabs:
//! - the slab below its lowest never changes a grain the rank does not own, and the rank's
//!   top slab changes, besides its own grains, only ghosts from the rank above;
//! - a phase (the slabs of one colour) is followed by one exchange with each neighbour: the
//!   top slab sends the ghosts from above it changed (velocity, last collision, count) to
//!   their owner, the bottom slab the owned grains it changed that the rank below holds as
//!   ghosts; each record is the changed grain's place in the ghost lists;
//! - the receiver writes them and queues, in the order received, every contact of its own
//!   that touches them — exactly the queue the sender's slab would have built for the
//!   receiver's slab in one process — into that neighbour slab's queue, where its next phase
//!   takes them up;
//! - the end of the sweeps is agreed by every rank after each phase: the contacts queued and
//!   left on worklists, and the collisions for the cap, summed over the ranks (integers).
//!
//! Within a slab the contacts are in a canonical order — pairs by (lower id, higher id) of
//! the Verlet pairs, oriented from the lower id, then the owned grains' walls in ascending id —
//! so the sweeps visit the same contacts in the same order whichever rank holds them, and the
//! grains' slots never enter. The results are therefore the same on any number of ranks,
//! but not those of the one-process backend, whose slabs follow the grains' histogram and
//! whose contacts are in search order (as for the soft spheres, `comm::dem`).
//!
//! Resting contacts by contact dynamics (`ranked/rest.rs`) and sleeping (`ranked/sleep.rs`) run across ranks
//! too; the overlap relief (which needs the adaptive dt) does not.

mod face;
mod rest;
mod sleep;

use super::colour::{Kernel, Sweep, SweepSlabs, Totals};
use super::impact::{Impacts, Motion};
use super::resting::{Pgs, RestingConfig};
use super::sleep::SleepConfig;
use super::{Contact, floor, wall};
use crate::domain::Domain;
use crate::grains::Grains;
use crate::neighbors::VerletList;
use crate::space::Vector;
use face::Face;
use rest::{RankResting, WarmStart};
use sleep::RankSleep;
use std::ops::Range;

pub use rest::{ContactRecordError, KEYED_LEN};
pub use sleep::SLEEP_LEN;

/// What carries a phase's changes to the neighbour ranks and sums what every rank must agree
/// on (the rank side: `comm::toc`).
pub trait PhaseLink {
    /// Why an exchange failed.
    type Error;
    /// Send `down` to the rank below and `up` to the rank above; receive what they sent.
    fn shift(
        &mut self,
        down: &[u8],
        up: &[u8],
        from_below: &mut Vec<u8>,
        from_above: &mut Vec<u8>,
    ) -> Result<(), Self::Error>;
    /// Every rank's `local`, summed (integers: exact in any order).
    fn sum(&mut self, local: [u64; 2]) -> Result<[u64; 2], Self::Error>;
    /// A record from the rank below (`above = false`) or above was malformed.
    fn malformed(&self, above: bool) -> Self::Error;
}

/// Where this rank's grains meet its neighbours' at the last ghost exchange.
#[derive(Clone, Debug)]
pub struct Faces<'a> {
    /// The owned slots sent down as ghosts, in the order sent (the rank below's ghosts from
    /// above, in that order).
    pub to_below: &'a [u32],
    /// The slots of the ghosts from the rank above.
    pub above: Range<usize>,
    /// The owned slots sent up as ghosts.
    pub to_above: &'a [u32],
}

/// Bits of [`RankSweeps::watch`].
const DOWN: u8 = 1;
const UP: u8 = 2;

/// How a rank's sweeps of one step ended.
#[derive(Clone, Copy, Debug, Default)]
pub struct Swept {
    /// The collision cap was crossed (every rank stopped at the same phase).
    pub exceeded: bool,
    /// Collisions over every rank.
    pub collisions: u64,
}

/// One rank's share of the time-of-contact impacts (see the module docs).
#[derive(Clone, Debug)]
pub struct RankSweeps<const D: usize> {
    /// Coefficient of normal restitution.
    pub restitution: f64,
    verlet: VerletList<D>,
    /// The Verlet pairs in canonical order, each from the grain of lower id: as slots, and as
    /// the ids of the last build (for [`Self::relink`]; ascending), with each pair's place in
    /// the build's list.
    pairs: Vec<[u32; 2]>,
    pair_ids: Vec<[u32; 2]>,
    pair_src: Vec<u32>,
    /// Each grain's position at the last build, by id (NaN: not here then).
    at_build: Vec<Vector<D>>,
    /// Scratch: the slot of each id, each slot's place in id order and the slots in it, the
    /// canonical order's buckets and their fill.
    slot_of: Vec<u32>,
    place: Vec<u32>,
    order: Vec<u32>,
    bucket: Vec<u32>,
    fill: Vec<u32>,
    contacts: Vec<Contact<D>>,
    unsorted: Vec<Contact<D>>,
    adj_start: Vec<u32>,
    adj: Vec<u32>,
    cursor: Vec<u32>,
    slabs: SweepSlabs,
    /// This rank's slabs.
    mine: Range<u32>,
    /// Every grain's key height and slab this step.
    key: Vec<f64>,
    slab: Vec<u32>,
    /// Per slot, [`DOWN`] if the rank below holds it as a ghost, [`UP`] for a ghost from above.
    watch: Vec<u8>,
    /// Per owned slot, its place in [`Faces::to_below`] (`u32::MAX`: not sent).
    down_index: Vec<u32>,
    to_below: Vec<u32>,
    above: Range<usize>,
    /// Per owned slot, whether the rank above holds it as a ghost.
    up_sent: Vec<bool>,
    /// Message buffers: down, up, from below, from above.
    bufs: [Vec<u8>; 4],
    /// Resting contacts by contact dynamics (off: the paper's rules alone).
    rest: Option<RankResting>,
    /// Sleeping grains (off: every grain awake).
    sleep: Option<RankSleep>,
    /// Per grain: its state changed in this phase (the resting solve, a wake).
    dirty: Vec<u8>,
    /// This rank's slabs' tallies of the impacts: collisions, the floor's impulse, sweeps.
    impact_tally: Vec<(u64, f64, u64)>,
}

impl<const D: usize> RankSweeps<D> {
    /// The sweeps over the slabs between the interior `planes` (ascending: the units the ranks
    /// own), of which this rank holds `mine`; a Verlet skin `skin`; resting contacts by contact
    /// dynamics if `resting`, sleeping grains if `sleeping`.
    pub fn new(
        restitution: f64,
        skin: f64,
        planes: &[f64],
        mine: Range<u32>,
        resting: Option<RestingConfig>,
        sleeping: Option<SleepConfig>,
    ) -> Self {
        let mut slabs = SweepSlabs::new(planes.len() + 1);
        slabs.set_planes(planes);
        Self {
            restitution,
            verlet: VerletList::new(skin),
            pairs: Vec::new(),
            pair_ids: Vec::new(),
            pair_src: Vec::new(),
            at_build: Vec::new(),
            slot_of: Vec::new(),
            place: Vec::new(),
            order: Vec::new(),
            bucket: Vec::new(),
            fill: Vec::new(),
            contacts: Vec::new(),
            unsorted: Vec::new(),
            adj_start: Vec::new(),
            adj: Vec::new(),
            cursor: Vec::new(),
            slabs,
            mine,
            key: Vec::new(),
            slab: Vec::new(),
            watch: Vec::new(),
            down_index: Vec::new(),
            to_below: Vec::new(),
            above: 0..0,
            up_sent: Vec::new(),
            bufs: Default::default(),
            rest: resting.map(RankResting::new),
            sleep: sleeping.map(RankSleep::new),
            dirty: Vec::new(),
            impact_tally: Vec::new(),
        }
    }

    /// The resting solver's settings, if resting contacts run by contact dynamics.
    pub fn resting(&self) -> Option<&RestingConfig> {
        self.rest.as_ref().map(|r| &r.rest.cfg)
    }

    /// Each grain's sleep flag (owned, then ghosts), if grains may sleep.
    pub fn asleep(&self) -> Option<&[u8]> {
        self.sleep.as_ref().map(|s| &s.asleep[..])
    }

    /// Each grain's sleep flag and slow steps, to be written (the ghosts' from their owners).
    pub fn sleep_state_mut(&mut self) -> Option<(&mut [u8], &mut [u32])> {
        self.sleep.as_mut().map(|s| (&mut s.asleep[..], &mut s.slow[..]))
    }

    /// Before an exchange: the resting impulses and the sleep states carried by ids.
    pub fn carry_state(&mut self, grains: &Grains<D>) {
        self.carry_resting(grains);
        if let Some(s) = self.sleep.as_mut() {
            s.carry(&grains.id);
        }
    }

    /// After the build, relink or refresh of a step, before [`Self::find`]: with sleeping,
    /// which owned grains sat out the flight (asleep now: nothing wakes between the two).
    pub fn mark_flight(&mut self, owned: usize) {
        if let Some(s) = self.sleep.as_mut() {
            s.mark_flight(owned);
        }
    }

    /// After a ghost exchange (`faces`), when some grain moved half a skin: the Verlet pairs of
    /// the `grains` (owned and ghosts, a pair of two ghosts included: one of them may migrate
    /// here before the next such build) in canonical order, each grain's position at the build,
    /// and which of them the neighbours hold.
    pub fn build(&mut self, grains: &Grains<D>, owned: usize, domain: &Domain<D>, faces: Faces<'_>) {
        self.verlet.invalidate();
        self.verlet.update(domain, &grains.pos, &grains.radius, grains.max_radius());
        self.canonical_pairs(grains);
        let id = &grains.id;
        let top = id.iter().copied().max().map_or(0, |m| m as usize + 1);
        if self.at_build.len() < top {
            self.at_build.resize(top, Vector::<D>::repeat(f64::NAN));
        }
        for (x, &g) in grains.pos.iter().zip(id) {
            self.at_build[g as usize] = *x;
        }
        self.pair_ids.clear();
        self.pair_ids.extend(self.pairs.iter().map(|&[i, j]| [id[i as usize], id[j as usize]]));
        self.pair_src.clear();
        self.pair_src.extend(0..self.pairs.len() as u32);
        if self.rest.is_some() || self.sleep.is_some() {
            self.index_ids(grains);
        }
        self.faces(grains.len(), owned, faces);
    }

    /// After a migration and a ghost exchange (`faces`) with no grain half a skin from its
    /// position at the last [`Self::build`]: that build's pairs, found by id among the `grains`
    /// now here, in the same (canonical) order; the pairs of a grain no longer here dropped.
    /// A pair that can touch before the next build has both grains within a contact's reach and
    /// a skin of this rank's slabs, so both are here (`docs/model.md` §16).
    pub fn relink(&mut self, grains: &Grains<D>, owned: usize, faces: Faces<'_>) {
        self.index_ids(grains);
        let slot_of = &self.slot_of;
        self.pairs.clear();
        self.pair_src.clear();
        for (k, &[a, b]) in self.pair_ids.iter().enumerate() {
            let (i, j) = (slot_of[a as usize], slot_of[b as usize]);
            if i != u32::MAX && j != u32::MAX {
                self.pairs.push([i, j]);
                self.pair_src.push(k as u32);
            }
        }
        self.faces(grains.len(), owned, faces);
    }

    /// Each id's slot among the `grains` ([`Self::slot_of`]; `u32::MAX`: not here).
    fn index_ids(&mut self, grains: &Grains<D>) {
        let id = &grains.id;
        let top = id.iter().copied().max().map_or(0, |m| m as usize + 1).max(self.at_build.len());
        self.slot_of.clear();
        self.slot_of.resize(top, u32::MAX);
        for (s, &g) in id.iter().enumerate() {
            self.slot_of[g as usize] = s as u32;
        }
    }

    /// The Verlet list's pairs of `grains` into [`Self::pairs`], each from its grain of lower
    /// id, in ascending (lower id, higher id): the pairs bucketed by their lower grain's place
    /// in id order (a counting sort), each bucket sorted by the higher id.
    fn canonical_pairs(&mut self, grains: &Grains<D>) {
        let id = &grains.id;
        let n = id.len();
        // each slot's place in id order
        self.order.clear();
        self.order.extend(0..n as u32);
        self.order.sort_unstable_by_key(|&s| id[s as usize]);
        self.place.clear();
        self.place.resize(n, 0);
        for (k, &s) in self.order.iter().enumerate() {
            self.place[s as usize] = k as u32;
        }
        let place = &self.place;
        let oriented = |&[i, j]: &[u32; 2]| if id[i as usize] < id[j as usize] { [i, j] } else { [j, i] };
        self.bucket.clear();
        self.bucket.resize(n + 1, 0);
        for p in self.verlet.pairs() {
            self.bucket[place[oriented(p)[0] as usize] as usize + 1] += 1;
        }
        for k in 0..n {
            self.bucket[k + 1] += self.bucket[k];
        }
        let total = self.bucket[n] as usize;
        self.pairs.clear();
        self.pairs.resize(total, [0, 0]);
        self.fill.clear();
        self.fill.extend_from_slice(&self.bucket[..n]);
        for p in self.verlet.pairs() {
            let p = oriented(p);
            let k = place[p[0] as usize] as usize;
            self.pairs[self.fill[k] as usize] = p;
            self.fill[k] += 1;
        }
        for k in 0..n {
            let row = &mut self.pairs[self.bucket[k] as usize..self.bucket[k + 1] as usize];
            row.sort_unstable_by_key(|p| id[p[1] as usize]);
        }
    }

    /// Which grains the neighbours hold ([`Faces`]).
    fn faces(&mut self, n: usize, owned: usize, faces: Faces<'_>) {
        self.watch.clear();
        self.watch.resize(n, 0);
        self.down_index.clear();
        self.down_index.resize(owned, u32::MAX);
        for (k, &s) in faces.to_below.iter().enumerate() {
            self.watch[s as usize] |= DOWN;
            self.down_index[s as usize] = k as u32;
        }
        for s in faces.above.clone() {
            self.watch[s] |= UP;
        }
        self.to_below.clear();
        self.to_below.extend_from_slice(faces.to_below);
        self.above = faces.above;
        self.up_sent.clear();
        self.up_sent.resize(owned, false);
        for &s in faces.to_above {
            self.up_sent[s as usize] = true;
        }
        if let Some(s) = self.sleep.as_mut() {
            s.restore(n, &self.slot_of);
        }
    }

    /// The Verlet skin.
    pub fn skin(&self) -> f64 {
        self.verlet.skin
    }

    /// Some owned grain moved more than half the skin since the last [`Self::build`] (or was
    /// not here then).
    pub fn moved_far(&self, grains: &Grains<D>, owned: usize, domain: &Domain<D>) -> bool {
        let half = 0.25 * self.verlet.skin * self.verlet.skin;
        (0..owned).any(|i| {
            let x0 = self.at_build.get(grains.id[i] as usize);
            // NaN (not here at the build) compares false: moved
            !x0.is_some_and(|x0| domain.delta(x0, &grains.pos[i]).norm_squared() <= half)
        })
    }

    /// This step's contacts of this rank's slabs, ordered by slab and indexed, from the grains'
    /// key heights `key(i)`. Returns the contacts and the largest overlap (a fraction of the
    /// smaller diameter).
    pub fn find(
        &mut self,
        grains: &Grains<D>,
        owned: usize,
        domain: &Domain<D>,
        key: impl Fn(&Grains<D>, usize) -> f64,
    ) -> (u64, f64) {
        let n = grains.len();
        self.key.clear();
        self.key.extend((0..n).map(|i| key(grains, i)));
        self.slab.clear();
        self.slab.extend(self.key.iter().map(|&z| self.slabs.slab_at(z)));
        self.contacts.clear();
        let (pos, rad) = (&grains.pos, &grains.radius);
        let (slab, mine) = (&self.slab, &self.mine);
        // with the resting solver, a contact of the last step stays one while its gap is below
        // the margin (as in one process)
        let rest = self.rest.as_ref().map(|r| &r.rest);
        let margin = 1.0 + rest.map_or(0.0, |r| r.cfg.margin);
        // with sleeping, a pair of sleepers is no contact and a sleeper touches no wall
        let asleep = self.sleep.as_ref().map(|s| &s.asleep[..]);
        let sleeps = |i: usize| asleep.is_some_and(|a| a[i] != 0);
        let mut max_ov = 0.0f64;
        for (&[i, j], &p) in self.pairs.iter().zip(&self.pair_src) {
            let (iu, ju) = (i as usize, j as usize);
            if sleeps(iu) && sleeps(ju) {
                continue;
            }
            let d = domain.delta(&pos[iu], &pos[ju]);
            let s = rad[iu] + rad[ju];
            let d2 = d.norm_squared();
            let reach = s * margin;
            if d2 >= reach * reach || (d2 >= s * s && !rest.is_some_and(|r| r.held_pair(p))) {
                continue;
            }
            let owner = slab[iu].min(slab[ju]);
            if !mine.contains(&owner) {
                continue;
            }
            let dist = d2.sqrt();
            max_ov = max_ov.max((s - dist) / (2.0 * rad[iu].min(rad[ju])));
            let n = if dist > 0.0 { d / dist } else { Vector::<D>::from_fn(|k, _| if k == D - 1 { 1.0 } else { 0.0 }) };
            self.contacts.push(Contact { i, j, n, p, overlap: s - dist });
        }
        for i in (0..owned).filter(|&i| !sleeps(i)) {
            let (x, r) = (&pos[i], rad[i]);
            for k in 0..D {
                if domain.periodic[k] {
                    continue;
                }
                for side in 0..2 {
                    let overlap = if side == 0 { r - x[k] } else { x[k] + r - domain.size[k] };
                    let near = if side == 0 { x[k] < r * margin } else { x[k] > domain.size[k] - r * margin };
                    if overlap > 0.0 || (near && rest.is_some_and(|rs| rs.held_wall::<D>(i, 2 * k + side))) {
                        max_ov = max_ov.max(overlap / (2.0 * r));
                        let mut n = Vector::<D>::zeros();
                        n[k] = if side == 0 { -1.0 } else { 1.0 };
                        self.contacts.push(Contact { i: i as u32, j: wall(k, side), n, p: 0, overlap });
                    }
                }
            }
        }
        self.slabs.order_by_slab(&self.slab, &mut self.contacts, &mut self.unsorted, |c| [c.i, c.j]);
        let contacts = &self.contacts;
        crate::neighbors::incidence(
            n,
            contacts.len(),
            |k| [contacts[k].i, contacts[k].j],
            &mut self.adj_start,
            &mut self.adj,
            &mut self.cursor,
        );
        self.slabs.reset(n, self.contacts.len());
        (self.contacts.len() as u64, max_ov)
    }

    /// The contacts of step `step` over this rank's slabs in the colour order of every rank's,
    /// through `link` after each phase: with the resting solver its warm start, then the
    /// impacts (the paper's rules, (M19); with the resting solver those faster than its impact
    /// speed), the resting solve and the position correction (`ranked/rest.rs`). The impacts stop with every rank
    /// once more than `cap` collisions were made over all.
    #[allow(clippy::too_many_arguments)]
    pub fn sweep<L: PhaseLink>(
        &mut self,
        grains: &mut Grains<D>,
        domain: &Domain<D>,
        gravity: f64,
        dt: f64,
        step: u64,
        cap: u64,
        link: &mut L,
    ) -> Result<Swept, L::Error> {
        let n = grains.len();
        if self.rest.is_some() || self.sleep.is_some() {
            // the changes the write-only records carry (none under the paper's rules alone)
            self.dirty.clear();
            self.dirty.resize(n, 0);
        }
        if let Some(r) = self.rest.as_mut() {
            // the warm start is the sweeps' (below), so that its order is the slabs'; a sleeper
            // is immovable
            let asleep = self.sleep.as_ref().map(|s| &s.asleep[..]);
            let immovable = |i: usize| asleep.is_some_and(|a| a[i] != 0);
            r.rest.begin(&self.contacts, grains, gravity, dt, immovable, false);
        }
        let motion = Motion {
            vel: grains.vel.as_mut_ptr(),
            last: grains.last_collision.as_mut_ptr(),
            count: grains.collisions.as_mut_ptr(),
            mass: grains.mass.as_ptr(),
        };
        let mine = (self.mine.start as usize, self.mine.end as usize);
        let flags = self.sleep.as_mut().map(|s| s.flags());
        let dirty_ptr = self.dirty.as_mut_ptr();
        let sleepers = self.sleep.as_mut().map(|s| s.sleepers(dirty_ptr));
        let face = Face { to_below: &self.to_below, above: self.above.clone(), down_index: &self.down_index, flags };
        let sweep = |cap: u64, budget: u64| Sweep {
            n,
            adj_start: &self.adj_start,
            adj: &self.adj,
            per_phase: 1,
            budget,
            cap,
            watch: Some(&self.watch),
        };
        let mut ctx = Phases { slabs: &mut self.slabs, face, mine, motion, bufs: &mut self.bufs };
        let dirty = (self.rest.is_some() || self.sleep.is_some()).then_some(dirty_ptr);
        if let Some(r) = self.rest.as_ref() {
            let warm = WarmStart {
                contacts: &self.contacts,
                lam: &r.rest.lam,
                inv_i: &r.rest.inv_i,
                inv_j: &r.rest.inv_j,
                vel: motion.vel,
                dirty: dirty.expect("with the resting solver"),
            };
            ctx.run(&warm, &sweep(u64::MAX, u64::MAX), link, dirty)?;
        }
        let impacts = Impacts {
            contacts: &self.contacts,
            motion,
            restitution: self.restitution,
            step,
            impact_speed: self.rest.as_ref().map(|r| &r.rest.impact_speed[..]),
            sleep: sleepers,
            floor: floor::<D>(),
        };
        let swept = ctx.run(&impacts, &sweep(cap, u64::MAX), link, dirty)?;
        self.impact_tally.clear();
        for b in mine.0..mine.1 {
            let w = ctx.slabs.slab(b);
            self.impact_tally.push((w.tally.collisions, w.tally.floor_impulse, w.sweeps));
        }
        if swept.exceeded {
            return Ok(swept);
        }
        if let Some(r) = self.rest.as_mut() {
            let pgs = Pgs {
                contacts: &self.contacts,
                vel: motion.vel,
                lam: r.rest.lam.as_mut_ptr(),
                meff: &r.rest.meff,
                inv_i: &r.rest.inv_i,
                inv_j: &r.rest.inv_j,
                bias: &r.rest.bias,
                tol: r.rest.cfg.tolerance * gravity * dt,
                grain_updates: None,
                dirty,
            };
            let budget = u64::from(r.rest.cfg.max_sweeps);
            ctx.run(&pgs, &sweep(u64::MAX, budget), link, dirty)?;
            r.sweeps.clear();
            r.sweeps.extend((mine.0..mine.1).map(|b| ctx.slabs.slab(b).sweeps));
            self.settle(grains, domain, link)?;
        }
        self.end_sleep(grains, domain, gravity, dt, link)?;
        Ok(swept)
    }

    /// This rank's slabs' tallies of the last [`Self::sweep`], in slab order: collisions, the
    /// floor's impulse and sweeps of the impacts, then the floor's impulse through the resting
    /// contacts and the resting solve's sweeps (zeros without the resting solver), and the
    /// sleepers' floor impulse (zero without sleeping).
    pub fn tallies(&self) -> impl Iterator<Item = [f64; 6]> + '_ {
        self.impact_tally.iter().enumerate().map(|(k, &(c, f, s))| {
            let (rf, rs) = self.rest.as_ref().map_or((0.0, 0), |r| (r.floor[k], r.sweeps[k]));
            let sf = self.sleep.as_ref().map_or(0.0, |s| s.floor[k]);
            [c as f64, f, s as f64, rf, rs as f64, sf]
        })
    }

    /// No contact on any rank this step: the resting solver holds none for the next.
    pub fn no_contacts(&mut self) {
        if let Some(r) = self.rest.as_mut() {
            r.none_held(self.mine.len());
        }
    }
}

/// What the phases of one run of a kernel over this rank's slabs share.
struct Phases<'a, const D: usize> {
    slabs: &'a mut SweepSlabs,
    face: Face<'a>,
    /// This rank's slabs.
    mine: (usize, usize),
    motion: Motion<D>,
    bufs: &'a mut [Vec<u8>; 4],
}

impl<const D: usize> Phases<'_, D> {
    /// Run `kernel` over this rank's slabs in the colour order of every rank's, an exchange
    /// with the neighbours after each phase ([`Face::exchange`], `dirty` its marks) and the work
    /// left and the collisions summed over the ranks: both colours once, then while any rank
    /// has work, or until more than `sweep.cap` collisions were made over all.
    fn run<K: Kernel, L: PhaseLink>(
        &mut self,
        kernel: &K,
        sweep: &Sweep<'_>,
        link: &mut L,
        dirty: Option<*mut u8>,
    ) -> Result<Swept, L::Error> {
        let (lo, hi) = self.mine;
        self.slabs.begin(kernel);
        let (mut colour, mut phases) = (0, 0);
        loop {
            let mut queued = self.slabs.phase(kernel, colour, sweep) as u64;
            queued += self.face.exchange(self.slabs, (lo, hi), colour, &self.motion, sweep, self.bufs, link, dirty)?;
            phases += 1;
            let mine_total = (lo..hi).fold(Totals::default(), |t, b| t.add(&self.slabs.slab(b).tally));
            let [pending, collisions] = link.sum([queued + self.slabs.pending() as u64, mine_total.collisions])?;
            if collisions > sweep.cap {
                return Ok(Swept { exceeded: true, collisions });
            }
            // both colours run once (the odd slabs' own work); then while anything is left
            if phases >= 2 && pending == 0 {
                return Ok(Swept { exceeded: false, collisions });
            }
            colour = 1 - colour;
        }
    }
}
