//! Resting contacts by contact dynamics across ranks (`docs/model.md` §16.7): the resting
//! solver of [`super::super::resting`] on one rank's slabs, the same bits on any number of
//! ranks.
//!
//! - **Impulses by id.** A rank holds the impulses of its own slabs' contacts, indexed by the
//!   build's canonical pairs (walls by slot), and carries them by the grains' ids across every
//!   migration and build ([`RankResting::carry`], [`RankResting::hold`]).
//! - **Handed over.** A contact belongs to the lower of its grains' slabs, so a grain that
//!   crosses a slab plane can move it to the neighbour rank. After each step a rank sends the
//!   contacts of its edge slab whose grains the neighbour holds, by ids with their impulses;
//!   the neighbour holds them at its next step. So every rank finds, for every contact it owns,
//!   the impulse one process would have kept (and keeps a contact within the margin as one
//!   process does).
//! - **Warm start in the sweeps.** The warm start (step 1) runs as a kernel of one visit per
//!   load-bearing contact through the coloured phases ([`WarmStart`]), so that each grain's
//!   impulses add up in the slabs' order, whichever rank holds them.
//! - **The resting solve** runs through the same phases. A velocity it changed by less than
//!   its tolerance queues nothing, but a neighbour that holds the grain must still learn of it:
//!   such grains go as write-only records ([`super::face`]).
//! - **Position correction** (step 4): the contacts of a rank's top slab push ghosts from
//!   above; those pushes go to the owner, which applies them before its own (one process
//!   corrects contact by contact, the lower slab first).

use super::super::colour::{Kernel, Tally};
use super::super::resting::{ABSENT, Held, Resting, RestingConfig};
use super::super::{Contact, WALL_BASE};
use super::{DOWN, PhaseLink, RankSweeps, UP};
use crate::domain::Domain;
use crate::grains::Grains;
use crate::space::Vector;

/// Bytes of a contact keyed by ids: the two ids (the second a wall code for a wall), the impulse.
pub const KEYED_LEN: usize = 16;

/// A contact's impulse keyed by its grains' ids (`a < b`), or grain `a`'s at wall code `b`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Keyed {
    a: u32,
    b: u32,
    lambda: f64,
}

impl Keyed {
    fn put(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.a.to_le_bytes());
        out.extend_from_slice(&self.b.to_le_bytes());
        out.extend_from_slice(&self.lambda.to_le_bytes());
    }

    /// One record of [`KEYED_LEN`] bytes.
    fn get(rec: &[u8]) -> Self {
        let u = |at: usize| u32::from_le_bytes(rec[at..at + 4].try_into().expect("4 bytes"));
        Self { a: u(0), b: u(4), lambda: f64::from_le_bytes(rec[8..16].try_into().expect("8 bytes")) }
    }
}

/// Why a checkpoint's resting contacts or sleep states cannot be held.
#[derive(Debug, thiserror::Error)]
pub enum ContactRecordError {
    /// Not a whole number of records.
    #[error("the resting contacts are {len} bytes, not a whole number of {KEYED_LEN}-byte records")]
    Length {
        /// Bytes given.
        len: usize,
    },
    /// A record names no grain or wall of the scene.
    #[error("resting contact ({a}, {b}) names no grain pair or wall of the scene's {grains} grains")]
    Names {
        /// Its first id.
        a: u32,
        /// Its second id or wall code.
        b: u32,
        /// Grains of the scene.
        grains: usize,
    },
    /// A grain's sleep state that names no grain, or a flag other than 0 or 1.
    #[error("sleep state of grain {id} (flag {asleep}) names no grain of the scene's {grains}, or no flag")]
    Sleep {
        /// The grain's id.
        id: u32,
        /// Its flag.
        asleep: u32,
        /// Grains of the scene.
        grains: usize,
    },
    /// An impulse that is no finite number ≥ 0.
    #[error("resting contact ({a}, {b}) has impulse {lambda}, not a finite number ≥ 0")]
    Impulse {
        /// Its first id.
        a: u32,
        /// Its second id or wall code.
        b: u32,
        /// The impulse.
        lambda: f64,
    },
}

/// One rank's resting contacts (see the module docs).
#[derive(Clone, Debug)]
pub(super) struct RankResting {
    /// The one-process solver's state, indexed by this rank's canonical pairs and slots.
    pub(super) rest: Resting,
    /// Impulses to hold at the next step, by ids: carried across an exchange ...
    carried: Vec<Keyed>,
    /// ... and handed over by the neighbours (or read from a checkpoint).
    inbox: Vec<Keyed>,
    /// The dense arrays are to be refitted (the grains' slots or the pairs changed).
    stale: bool,
    /// Per slab of this rank, the last step's floor impulse through the resting contacts and
    /// resting sweeps.
    pub(super) floor: Vec<f64>,
    pub(super) sweeps: Vec<u64>,
    /// Contacts handed to the neighbours and position corrections sent to them, so far.
    handed: u64,
    pushes: u64,
}

impl RankResting {
    pub(super) fn new(cfg: RestingConfig) -> Self {
        Self {
            rest: Resting::new(cfg),
            carried: Vec::new(),
            inbox: Vec::new(),
            stale: true,
            floor: Vec::new(),
            sweeps: Vec::new(),
            handed: 0,
            pushes: 0,
        }
    }

    /// Before an exchange renumbers the grains (slots `id`) or a build the pairs (`pair_ids`):
    /// the held impulses by ids.
    pub(super) fn carry(&mut self, id: &[u32], pair_ids: &[[u32; 2]]) {
        for h in &self.rest.held {
            let k = if h.j >= WALL_BASE {
                Keyed { a: id[h.i as usize], b: h.j, lambda: h.lambda }
            } else {
                let [a, b] = pair_ids[h.slot as usize];
                Keyed { a, b, lambda: h.lambda }
            };
            self.carried.push(k);
        }
        self.rest.held.clear();
        self.stale = true;
    }

    /// Before the contacts are found: the dense arrays fitted to the canonical pairs
    /// `pair_ids` and `n` grains (after an exchange), then the carried and handed-over
    /// impulses held by ids (`slot_of`: each id's slot, `u32::MAX` if not here). A pair not
    /// among this rank's is dropped: it cannot touch in its slabs before the next build.
    pub(super) fn hold<const D: usize>(&mut self, n: usize, pair_ids: &[[u32; 2]], slot_of: &[u32]) {
        let walls = 2 * D;
        let r = &mut self.rest;
        if self.stale || r.lambda_pair.len() != pair_ids.len() || r.lambda_wall.len() != n * walls {
            // the pairs and slots change only at an exchange, after `carry`: nothing is held
            debug_assert!(r.held.is_empty());
            r.held.clear();
            r.lambda_pair.clear();
            r.lambda_pair.resize(pair_ids.len(), ABSENT);
            r.lambda_wall.clear();
            r.lambda_wall.resize(n * walls, ABSENT);
            self.stale = false;
        }
        let slot = |id: u32| slot_of.get(id as usize).copied().filter(|&s| (s as usize) < n);
        for k in self.carried.drain(..).chain(self.inbox.drain(..)) {
            let Some(i) = slot(k.a) else { continue };
            if k.b >= WALL_BASE {
                let s = i as usize * walls + (k.b - WALL_BASE) as usize;
                if s < r.lambda_wall.len() {
                    r.lambda_wall[s] = k.lambda;
                    r.held.push(Held { i, j: k.b, slot: s as u32, lambda: k.lambda });
                }
            } else if let (Some(j), Ok(p)) = (slot(k.b), pair_ids.binary_search(&[k.a, k.b])) {
                r.lambda_pair[p] = k.lambda;
                r.held.push(Held { i, j, slot: p as u32, lambda: k.lambda });
            }
        }
    }

    /// No contact on any rank this step: none held for the next.
    pub(super) fn none_held(&mut self, slabs: usize) {
        let r = &mut self.rest;
        for h in r.held.drain(..) {
            let a = if h.j >= WALL_BASE { &mut r.lambda_wall } else { &mut r.lambda_pair };
            a[h.slot as usize] = ABSENT;
        }
        self.inbox.clear();
        self.floor.clear();
        self.floor.resize(slabs, 0.0);
        self.sweeps.clear();
        self.sweeps.resize(slabs, 0);
    }
}

impl<const D: usize> RankSweeps<D> {
    /// Before an exchange: the resting impulses carried by ids.
    pub fn carry_resting(&mut self, grains: &Grains<D>) {
        if let Some(r) = self.rest.as_mut() {
            r.carry(&grains.id, &self.pair_ids);
        }
    }

    /// After the build, relink or refresh of a step, before [`Self::find`]: the resting
    /// impulses held by ids (those carried and those the neighbours handed over).
    pub fn hold_resting(&mut self, grains: &Grains<D>) {
        if let Some(r) = self.rest.as_mut() {
            r.hold::<D>(grains.len(), &self.pair_ids, &self.slot_of);
        }
    }

    /// The resting contacts handed to the neighbours and the position corrections sent to
    /// them so far (zeros without the resting solver).
    pub fn resting_traffic(&self) -> (u64, u64) {
        self.rest.as_ref().map_or((0, 0), |r| (r.handed, r.pushes))
    }

    /// The resting contacts this rank holds between two steps, by ids ([`KEYED_LEN`] bytes
    /// each): its own of the last step and those its neighbours handed it (a checkpoint's).
    pub fn resting_records(&self, grains: &Grains<D>, out: &mut Vec<u8>) {
        let Some(r) = self.rest.as_ref() else { return };
        for h in &r.rest.held {
            let k = if h.j >= WALL_BASE {
                Keyed { a: grains.id[h.i as usize], b: h.j, lambda: h.lambda }
            } else {
                let [a, b] = self.pair_ids[h.slot as usize];
                Keyed { a, b, lambda: h.lambda }
            };
            k.put(out);
        }
        for k in &r.inbox {
            k.put(out);
        }
    }

    /// Start from the one-process solver's held contacts (`held`: slots `i`, `j` of the
    /// grains `id`, impulse), as the settler leaves them: held by ids at the first step.
    pub fn start_resting(&mut self, id: &[u32], held: impl Iterator<Item = (u32, u32, f64)>) {
        let Some(r) = self.rest.as_mut() else { return };
        for (i, j, lambda) in held {
            let Some(&a) = id.get(i as usize) else { continue };
            let k = if j >= WALL_BASE {
                Keyed { a, b: j, lambda }
            } else {
                let Some(&b) = id.get(j as usize) else { continue };
                Keyed { a: a.min(b), b: a.max(b), lambda }
            };
            r.inbox.push(k);
        }
    }

    /// Continue from a checkpoint's resting contacts (every rank's [`Self::resting_records`]
    /// of a scene of `grains` grains): each rank holds those among its pairs at its first step.
    pub fn resume_resting(&mut self, bytes: &[u8], grains: usize) -> Result<(), ContactRecordError> {
        let Some(r) = self.rest.as_mut() else { return Ok(()) };
        if !bytes.len().is_multiple_of(KEYED_LEN) {
            return Err(ContactRecordError::Length { len: bytes.len() });
        }
        for rec in bytes.chunks_exact(KEYED_LEN) {
            let k = Keyed::get(rec);
            let wall = k.b >= WALL_BASE;
            let named = (k.a as usize) < grains
                && if wall { ((k.b - WALL_BASE) as usize) < 2 * D } else { k.a < k.b && (k.b as usize) < grains };
            if !named {
                return Err(ContactRecordError::Names { a: k.a, b: k.b, grains });
            }
            if !(k.lambda.is_finite() && k.lambda >= 0.0) {
                return Err(ContactRecordError::Impulse { a: k.a, b: k.b, lambda: k.lambda });
            }
            r.inbox.push(k);
        }
        Ok(())
    }

    /// After the resting solve: the position correction (step 4) — the top slab's pushes of
    /// the ghosts from above sent to their owner, the rank below's of this rank's grains
    /// applied, then this rank's contact by contact — and the impulses kept; the edge slabs'
    /// contacts handed to the neighbours that hold their grains; the floor's impulse per slab.
    pub(super) fn settle<L: PhaseLink>(
        &mut self,
        grains: &mut Grains<D>,
        domain: &Domain<D>,
        link: &mut L,
    ) -> Result<(), L::Error> {
        let Some(r) = self.rest.as_mut() else { return Ok(()) };
        let (lo, hi) = (self.mine.start as usize, self.mine.end as usize);
        let (below, above) = (lo > 0, hi < self.slabs.len());
        let [down, up, from_below, from_above] = &mut self.bufs;
        let (contacts, watch, up_sent) = (&self.contacts, &self.watch, &self.up_sent);
        let (rest, id, rad) = (&r.rest, &grains.id, &grains.radius);
        let keyed = |c: usize| {
            let k = &contacts[c];
            let lambda = rest.lam[c];
            if k.j >= WALL_BASE {
                Keyed { a: id[k.i as usize], b: k.j, lambda }
            } else {
                let (a, b) = (id[k.i as usize], id[k.j as usize]);
                Keyed { a: a.min(b), b: a.max(b), lambda }
            }
        };
        let ends = |c: usize| {
            let k = &contacts[c];
            [Some(k.i as usize), (k.j < WALL_BASE).then_some(k.j as usize)]
        };
        down.clear();
        up.clear();
        down.extend_from_slice(&0u32.to_le_bytes());
        up.extend_from_slice(&0u32.to_le_bytes());
        let (mut handed, mut pushes) = (0u64, 0u64);
        if above {
            // the top slab's pushes of ghosts from above, in contact order
            let mut count = 0u32;
            for c in self.slabs.contacts_of(hi - 1) {
                let k = &contacts[c];
                if k.j >= WALL_BASE {
                    continue;
                }
                let Some(shift) = rest.correction(c, k, rad) else { continue };
                let (i, j) = (k.i as usize, k.j as usize);
                for (g, push) in [(i, -(k.n * (shift * rest.inv_i[c]))), (j, k.n * (shift * rest.inv_j[c]))] {
                    if watch[g] & UP != 0 {
                        up.extend_from_slice(&((g - self.above.start) as u32).to_le_bytes());
                        for x in push.iter() {
                            up.extend_from_slice(&x.to_le_bytes());
                        }
                        count += 1;
                    }
                }
            }
            up[..4].copy_from_slice(&count.to_le_bytes());
            pushes += u64::from(count);
            for c in self.slabs.contacts_of(hi - 1) {
                let held = |g: usize| (g < up_sent.len() && up_sent[g]) || watch[g] & UP != 0;
                if ends(c).into_iter().flatten().all(held) {
                    keyed(c).put(up);
                    handed += 1;
                }
            }
        }
        if below {
            for c in self.slabs.contacts_of(lo) {
                if ends(c).into_iter().flatten().all(|g| watch[g] & DOWN != 0) {
                    keyed(c).put(down);
                    handed += 1;
                }
            }
        }
        link.shift(down, up, from_below, from_above)?;
        r.handed += handed;
        r.pushes += pushes;
        let push_len = 4 + 8 * D;
        for (bytes, from_above) in [(&*from_below, false), (&*from_above, true)] {
            if bytes.is_empty() {
                continue;
            }
            let malformed = || link.malformed(from_above);
            let count = u32::from_le_bytes(bytes[..4.min(bytes.len())].try_into().map_err(|_| malformed())?) as usize;
            let pushes = count.checked_mul(push_len).filter(|&p| 4 + p <= bytes.len()).ok_or_else(malformed)?;
            let (pushes, keys) = bytes[4..].split_at(pushes);
            if (from_above && count > 0) || !keys.len().is_multiple_of(KEYED_LEN) {
                return Err(malformed());
            }
            for rec in pushes.chunks_exact(push_len) {
                let place = u32::from_le_bytes(rec[..4].try_into().expect("4 bytes")) as usize;
                let push =
                    Vector::<D>::from_fn(|d, _| f64::from_le_bytes(rec[4 + 8 * d..12 + 8 * d].try_into().expect("8")));
                let Some(&g) = self.to_below.get(place) else { return Err(malformed()) };
                if !push.iter().all(|x| x.is_finite()) {
                    return Err(malformed());
                }
                let x = &mut grains.pos[g as usize];
                *x += push;
                domain.wrap(x);
            }
            for rec in keys.chunks_exact(KEYED_LEN) {
                let k = Keyed::get(rec);
                if !(k.lambda.is_finite() && k.lambda >= 0.0) {
                    return Err(malformed());
                }
                r.inbox.push(k);
            }
        }
        r.rest.finish(&self.contacts, grains, domain);
        r.floor.clear();
        // the floor's impulse contact by contact as in one process (`Resting::floor_share`)
        let rest = &r.rest;
        for b in lo..hi {
            let mut total = 0.0;
            for c in self.slabs.contacts_of(b) {
                if let Some(share) = rest.floor_share(c, &self.contacts[c]) {
                    total += share;
                }
            }
            r.floor.push(total);
        }
        Ok(())
    }
}

/// The warm start (the resting solver's step 1) as a sweep kernel: one visit per contact that
/// carried load in the last step, applying its impulse; nothing revisited.
pub(super) struct WarmStart<'a, const D: usize> {
    pub(super) contacts: &'a [Contact<D>],
    pub(super) lam: &'a [f64],
    pub(super) inv_i: &'a [f64],
    pub(super) inv_j: &'a [f64],
    pub(super) vel: *mut Vector<D>,
    /// Per grain: set when its velocity changed.
    pub(super) dirty: *mut u8,
}

// SAFETY: `visit` writes only its contact's two grains' velocities and marks.
unsafe impl<const D: usize> Sync for WarmStart<'_, D> {}
unsafe impl<const D: usize> Kernel for WarmStart<'_, D> {
    #[inline(always)]
    fn ends(&self, c: u32) -> [u32; 2] {
        let k = &self.contacts[c as usize];
        [k.i, k.j]
    }

    #[inline(always)]
    fn candidate(&self, c: u32) -> bool {
        self.lam[c as usize] > 0.0
    }

    #[inline(always)]
    unsafe fn visit(&self, ci: u32, _: &mut Tally) -> [bool; 2] {
        let c = ci as usize;
        let k = &self.contacts[c];
        let d = self.lam[c];
        let i = k.i as usize;
        // the one-process warm start's update (`resting::apply`), through the raw pointers
        unsafe {
            *self.vel.add(i) -= k.n * (d * self.inv_i[c]);
            *self.dirty.add(i) = 1;
            if k.j < WALL_BASE {
                let j = k.j as usize;
                *self.vel.add(j) += k.n * (d * self.inv_j[c]);
                *self.dirty.add(j) = 1;
            }
        }
        [false, false]
    }
}
