//! The contact sweeps over horizontal slabs in a fixed colour order (`docs/model.md` §8, M19a;
//! design and measurements in `paper/parallel.md`): the same bits on 1, 2 or 64 threads.
//!
//! - **Slabs.** The box is cut by horizontal planes into `S` slabs (`collisions.sweep_slabs`),
//!   placed at each Verlet build so that every slab holds about the same number of grains and
//!   is at least the contact reach `2 r_max (1 + margin)` thick. The planes follow from the
//!   grains' heights alone (a histogram, cumulated bottom-up), never from the threads.
//! - **Ownership.** Each step a grain belongs to the slab of its height; a contact to the lower
//!   of its grains' slabs (a wall contact to its grain's). Two touching grains are at most one
//!   slab apart, so the contacts of slab `b` touch only grains of slabs `b` and `b + 1`: slabs of
//!   one colour (`b mod 2`) share no grain.
//! - **Phases.** The contact list is sorted by owner slab (stable: within a slab the search's
//!   order stays). A phase runs the slabs of one colour at once, each one sweep of its own
//!   worklist (or more, up to convergence: the `per_phase` of `SweepSlabs::run`) exactly as the
//!   serial loop does; a grain changed at a slab's face queues its contacts owned by the
//!   neighbour slab, which takes them up in its next phase (even slabs, odd, even, … while any
//!   slab has work). With one slab this is the serial loop, item for item.
//! - **Determinism.** Every slab's worklist order, every queue and every tally (summed up the
//!   fixed tree of [`exec`]) depends on the slabs alone.

use crate::decomp::exec;

/// A phase starting from fewer contacts than this runs on the calling thread (a fork that
/// finds the pool asleep costs ~10 µs, a contact visit ~10 ns).
const PHASE_FORK_MIN_CONTACTS: usize = 2048;

/// Histogram bins per contact reach when the planes are placed.
const BINS_PER_REACH: f64 = 4.0;

/// A slab's worklists and what it queued for its neighbours in its last phase.
#[derive(Clone, Debug, Default)]
pub(super) struct SlabWork {
    work: Vec<u32>,
    next: Vec<u32>,
    changed: Vec<u32>,
    /// Contacts owned by the slab below / above that touch a grain this slab changed.
    pub(super) down: Vec<u32>,
    pub(super) up: Vec<u32>,
    /// The changed grains its last phase found marked in [`Sweep::watch`], in the order they
    /// changed (once per sweep).
    pub(super) touched: Vec<u32>,
    /// Marks written so far (the slab's stamps are `k S + b + 1`).
    stamps: u64,
    /// Sweeps this step (all phases).
    pub(super) sweeps: u64,
    /// The slab's tallies this step.
    pub(super) tally: Tally,
}

/// What the visits of one slab added up to.
#[derive(Clone, Debug, Default)]
pub(super) struct Tally {
    pub(super) collisions: u64,
    pub(super) floor_impulse: f64,
    pub(super) updates: u64,
    /// Sleepers the slab woke, in the order it woke them.
    pub(super) woken: Vec<u32>,
}

/// The sums of the slabs' tallies.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Totals {
    pub(super) collisions: u64,
    pub(super) floor_impulse: f64,
    pub(super) updates: u64,
}

impl Totals {
    pub(super) fn add(self, o: &Tally) -> Self {
        Self {
            collisions: self.collisions + o.collisions,
            floor_impulse: self.floor_impulse + o.floor_impulse,
            updates: self.updates + o.updates,
        }
    }
}

/// A sweep rule visited contact by contact: the time-of-contact impacts or the resting solve.
///
/// # Safety
/// [`Kernel::visit`] of a contact owned by slab `b` may write only the state of the contact and
/// of its two grains (which lie in slabs `b` and `b + 1`): the phases run slabs of one colour at
/// once.
pub(super) unsafe trait Kernel: Sync {
    /// The contact's grains (`j ≥` the number of grains: a wall).
    fn ends(&self, c: u32) -> [u32; 2];
    /// Whether contact `c` belongs on a worklist.
    fn candidate(&self, c: u32) -> bool;
    /// Visit contact `c`: which of its grains changed enough to revisit their contacts.
    ///
    /// # Safety
    /// Only from the phase that owns `c` (see the trait).
    unsafe fn visit(&self, c: u32, tally: &mut Tally) -> [bool; 2];
}

/// How a run of phases ended.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Outcome {
    pub(super) tally: Totals,
    /// The most sweeps any slab ran.
    pub(super) sweeps: u64,
    /// The collision cap was crossed (the run stopped).
    pub(super) exceeded: bool,
}

/// Raw marks shared by the slabs of a phase (each writes only its own contacts and grains).
#[derive(Clone, Copy)]
struct Marks {
    grain: *mut u64,
    contact: *mut u64,
}
// SAFETY: the slabs of a phase write disjoint entries (the ownership rule above).
unsafe impl Sync for Marks {}
unsafe impl Send for Marks {}

/// The slabs, the owners and the workspaces of the coloured sweeps.
#[derive(Clone, Debug)]
pub struct SweepSlabs {
    /// Slabs wanted (the planes may merge some: at least the reach thick).
    wanted: usize,
    /// Interior planes, ascending: slab `b` is `planes[b - 1] ≤ z < planes[b]`.
    planes: Vec<f64>,
    /// Owner slab of each grain, this step.
    grain_slab: Vec<u32>,
    /// Contacts of slab `b` after [`Self::order`]: `start[b]..start[b + 1]`.
    start: Vec<u32>,
    even: Vec<SlabWork>,
    odd: Vec<SlabWork>,
    grain_mark: Vec<u64>,
    contact_mark: Vec<u64>,
    histogram: Vec<u32>,
    owner: Vec<u32>,
    /// Scratch of [`Self::order`]: the next free place of each slab.
    cursor: Vec<u32>,
    /// With fixed planes ([`Self::set_planes`]): the slab of each bin's lower edge, bins of
    /// width `1 / inv_bin`.
    bins: Vec<u32>,
    inv_bin: f64,
}

impl SweepSlabs {
    /// `slabs` wanted (at least one).
    pub fn new(slabs: usize) -> Self {
        Self {
            wanted: slabs.max(1),
            planes: Vec::new(),
            grain_slab: Vec::new(),
            start: vec![0, 0],
            even: vec![SlabWork::default()],
            odd: Vec::new(),
            grain_mark: Vec::new(),
            contact_mark: Vec::new(),
            histogram: Vec::new(),
            owner: Vec::new(),
            cursor: Vec::new(),
            bins: Vec::new(),
            inv_bin: 0.0,
        }
    }

    /// Slabs wanted.
    pub fn wanted(&self) -> usize {
        self.wanted
    }

    /// Slabs in use (at least one).
    #[allow(clippy::len_without_is_empty)]
    pub fn len(&self) -> usize {
        self.planes.len() + 1
    }

    /// Place the planes for grains at heights `z` in a box of height `height`: about equal
    /// grain counts per slab, every slab at least `reach` thick.
    pub(super) fn place(&mut self, z: impl Iterator<Item = f64> + Clone, n: usize, height: f64, reach: f64) {
        self.planes.clear();
        self.bins.clear();
        if self.wanted > 1 && n > 0 && height > 2.0 * reach {
            let width = reach / BINS_PER_REACH;
            let bins = (height / width).ceil() as usize;
            self.histogram.clear();
            self.histogram.resize(bins, 0);
            for z in z {
                self.histogram[((z / width).max(0.0) as usize).min(bins - 1)] += 1;
            }
            let mut below = 0usize;
            let mut last = 0.0f64;
            let per = n as f64 / self.wanted as f64;
            for (k, &h) in self.histogram.iter().enumerate() {
                below += h as usize;
                let plane = (k + 1) as f64 * width;
                let next = self.planes.len() + 1;
                if next < self.wanted && below as f64 >= next as f64 * per && plane - last >= reach {
                    self.planes.push(plane);
                    last = plane;
                }
            }
            // the top slab must be as thick too
            while self.planes.last().is_some_and(|&p| height - p < reach) {
                self.planes.pop();
            }
        }
        let s = self.len();
        self.even.resize_with(s.div_ceil(2), SlabWork::default);
        self.odd.resize_with(s / 2, SlabWork::default);
    }

    /// The slab of height `z`.
    #[inline]
    fn slab_of(&self, z: f64) -> u32 {
        if self.bins.is_empty() {
            return self.planes.partition_point(|&p| p <= z) as u32;
        }
        // the bin's first slab, then the one plane a bin can hold: exactly the partition point
        let k = ((z * self.inv_bin).max(0.0) as usize).min(self.bins.len() - 1);
        let mut b = self.bins[k] as usize;
        while b < self.planes.len() && self.planes[b] <= z {
            b += 1;
        }
        while b > 0 && self.planes[b - 1] > z {
            b -= 1;
        }
        b as u32
    }

    /// Sort `contacts` by owner slab (stable), given each grain's height `z(i)`; `ends(c)` are
    /// a contact's grains (`j ≥ n`: a wall). `scratch` receives the old order.
    pub(super) fn order<C: Clone>(
        &mut self,
        n: usize,
        z: impl Fn(usize) -> f64,
        contacts: &mut Vec<C>,
        scratch: &mut Vec<C>,
        ends: impl Fn(&C) -> [u32; 2],
    ) {
        let mut grain_slab = std::mem::take(&mut self.grain_slab);
        grain_slab.clear();
        if self.len() > 1 {
            grain_slab.extend((0..n).map(|i| self.slab_of(z(i))));
        }
        self.grain_slab = grain_slab;
        self.sort_by_owner(n, contacts, scratch, ends);
    }

    /// [`Self::order`] with each grain's slab given (`slab[i]`, as [`Self::slab_at`] gives it).
    pub(super) fn order_by_slab<C: Clone>(
        &mut self,
        slab: &[u32],
        contacts: &mut Vec<C>,
        scratch: &mut Vec<C>,
        ends: impl Fn(&C) -> [u32; 2],
    ) {
        self.grain_slab.clear();
        self.grain_slab.extend_from_slice(slab);
        self.sort_by_owner(slab.len(), contacts, scratch, ends);
    }

    /// The contacts sorted by the owner slab of their grains' slabs (stable); one slab: as they are.
    fn sort_by_owner<C: Clone>(
        &mut self,
        n: usize,
        contacts: &mut Vec<C>,
        scratch: &mut Vec<C>,
        ends: impl Fn(&C) -> [u32; 2],
    ) {
        let s = self.len();
        self.start.clear();
        self.start.resize(s + 1, 0);
        if s == 1 {
            self.start[1] = contacts.len() as u32;
            return;
        }
        self.owner.clear();
        for c in contacts.iter() {
            let [i, j] = ends(c);
            let si = self.grain_slab[i as usize];
            let b = if (j as usize) < n { si.min(self.grain_slab[j as usize]) } else { si };
            self.owner.push(b);
            self.start[b as usize + 1] += 1;
        }
        for b in 0..s {
            self.start[b + 1] += self.start[b];
        }
        std::mem::swap(contacts, scratch);
        contacts.clear();
        contacts.extend(scratch.iter().cloned());
        self.cursor.clear();
        self.cursor.extend_from_slice(&self.start);
        for (c, &b) in scratch.iter().zip(&self.owner) {
            contacts[self.cursor[b as usize] as usize] = c.clone();
            self.cursor[b as usize] += 1;
        }
    }

    /// Zero the marks for `n` grains and `contacts` contacts (each step) and the tallies.
    pub(super) fn reset(&mut self, n: usize, contacts: usize) {
        self.grain_mark.clear();
        self.grain_mark.resize(n, 0);
        self.contact_mark.clear();
        self.contact_mark.resize(contacts, 0);
        for w in self.even.iter_mut().chain(self.odd.iter_mut()) {
            w.stamps = 0;
        }
    }

    /// Run `kernel` over the contacts to convergence: each slab at most `per_phase` sweeps in
    /// a phase (`u64::MAX`: to convergence; 1: the phases interleave sweep by sweep, a coloured
    /// Gauss–Seidel) and `budget` sweeps this call, the run stopped once more than `cap`
    /// collisions were made. `adj_start`/`adj` is the grain → contact CSR of the ordered
    /// contacts.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn run<K: Kernel>(
        &mut self,
        kernel: &K,
        n: usize,
        adj_start: &[u32],
        adj: &[u32],
        per_phase: u64,
        budget: u64,
        cap: u64,
    ) -> Outcome {
        self.begin(kernel);
        let sweep = Sweep { n, adj_start, adj, per_phase, budget, cap, watch: None };
        let mut colour = 0;
        let mut phases = 0;
        loop {
            let queued = self.phase(kernel, colour, &sweep);
            phases += 1;
            let total = self.total();
            if total.collisions > cap {
                return Outcome { tally: total, sweeps: self.max_sweeps(), exceeded: true };
            }
            // both colours run once (the odd slabs' own work); then while anything is left
            if phases >= 2 && queued == 0 && self.idle() {
                break;
            }
            colour = 1 - colour;
        }
        Outcome { tally: self.total(), sweeps: self.max_sweeps(), exceeded: false }
    }

    /// Start a run of phases: every slab's worklist its own candidate contacts, its queues and
    /// tallies empty.
    pub(super) fn begin<K: Kernel>(&mut self, kernel: &K) {
        let start = &self.start[..];
        for (b, w) in slabs_mut(&mut self.even, &mut self.odd) {
            w.work.clear();
            w.down.clear();
            w.up.clear();
            w.touched.clear();
            w.sweeps = 0;
            w.tally.collisions = 0;
            w.tally.floor_impulse = 0.0;
            w.tally.updates = 0;
            w.tally.woken.clear();
            w.work.extend((start[b]..start[b + 1]).filter(|&c| kernel.candidate(c)));
        }
    }

    /// One phase: every slab of `colour` takes up what its neighbours queued and sweeps its
    /// worklist (at most `sweep.per_phase` times). Returns the contacts the phase queued for
    /// the neighbour slabs.
    pub(super) fn phase<K: Kernel>(&mut self, kernel: &K, colour: usize, sweep: &Sweep<'_>) -> usize {
        let marks = Marks { grain: self.grain_mark.as_mut_ptr(), contact: self.contact_mark.as_mut_ptr() };
        let ctx = Ctx { kernel, s: self.len(), start: &self.start, marks, sweep };
        let (mine, theirs) = if colour == 0 { (&mut self.even, &self.odd) } else { (&mut self.odd, &self.even) };
        // one slab: no odd phase
        if mine.is_empty() {
            return 0;
        }
        // the contacts this phase starts from: a phase of a few contacts is not worth waking
        // the pool (the order, and so the bits, are the same either way)
        let pending: usize = mine.iter().map(|w| w.work.len()).sum::<usize>()
            + theirs.iter().map(|w| w.down.len() + w.up.len()).sum::<usize>();
        exec::serial_below(pending, PHASE_FORK_MIN_CONTACTS, || {
            exec::over_chunks(
                mine.len(),
                1,
                &mut mine[..],
                &|k, w: &mut [SlabWork]| {
                    // SAFETY: the slabs of one colour share no grain and own disjoint contacts
                    unsafe { ctx.phase(2 * k + colour, &mut w[0], theirs) }
                },
                &|a: usize, b: usize| a + b,
            )
        })
    }

    /// Contacts left on the slabs' worklists.
    pub(super) fn pending(&self) -> usize {
        self.even.iter().chain(&self.odd).map(|w| w.work.len()).sum()
    }

    /// No slab has work left.
    pub(super) fn idle(&self) -> bool {
        self.even.iter().chain(&self.odd).all(|w| w.work.is_empty())
    }

    /// The tallies summed in slab order.
    pub(super) fn total(&self) -> Totals {
        (0..self.len()).fold(Totals::default(), |t, b| t.add(&self.slab(b).tally))
    }

    /// The grains each slab woke in the last [`Self::run`], slab by slab.
    pub(super) fn woken(&self) -> impl Iterator<Item = &[u32]> {
        (0..self.len()).map(|b| &self.slab(b).tally.woken[..])
    }

    pub(super) fn max_sweeps(&self) -> u64 {
        (0..self.len()).map(|b| self.slab(b).sweeps).max().unwrap_or(0)
    }

    pub(super) fn slab(&self, b: usize) -> &SlabWork {
        if b.is_multiple_of(2) { &self.even[b / 2] } else { &self.odd[b / 2] }
    }

    pub(super) fn slab_mut(&mut self, b: usize) -> &mut SlabWork {
        if b.is_multiple_of(2) { &mut self.even[b / 2] } else { &mut self.odd[b / 2] }
    }

    /// Fixed interior `planes` (ascending) in place of [`Self::place`]'s: across ranks the
    /// slabs are the units the ranks own runs of, the same on any number of ranks.
    pub(super) fn set_planes(&mut self, planes: &[f64]) {
        self.planes.clear();
        self.planes.extend_from_slice(planes);
        // a table of bins no wider than the thinnest slab, each naming the slab its lower edge
        // lies in: the slab of a height is then the table's and at most one plane more
        self.bins.clear();
        let gap = planes.windows(2).map(|w| w[1] - w[0]).chain(planes.first().copied()).fold(f64::INFINITY, f64::min);
        if let Some(&top) = planes.last().filter(|_| gap > 0.0 && gap.is_finite()) {
            let width = gap;
            let count = ((top / width).ceil() as usize + 2).min(1 << 20);
            self.inv_bin = 1.0 / width;
            self.bins.extend((0..count).map(|k| self.planes.partition_point(|&p| p <= k as f64 * width) as u32));
        }
        let s = self.len();
        self.even.resize_with(s.div_ceil(2), SlabWork::default);
        self.odd.resize_with(s / 2, SlabWork::default);
    }

    /// The slab of height `z`.
    pub(super) fn slab_at(&self, z: f64) -> u32 {
        self.slab_of(z)
    }

    /// The contacts slab `b` owns, after [`Self::order`] or [`Self::order_by_slab`].
    pub(super) fn contacts_of(&self, b: usize) -> std::ops::Range<usize> {
        self.start[b] as usize..self.start[b + 1] as usize
    }
}

/// The slabs in order, with their indices.
fn slabs_mut<'a>(even: &'a mut [SlabWork], odd: &'a mut [SlabWork]) -> impl Iterator<Item = (usize, &'a mut SlabWork)> {
    even.iter_mut().enumerate().map(|(k, w)| (2 * k, w)).chain(odd.iter_mut().enumerate().map(|(k, w)| (2 * k + 1, w)))
}

/// What the phases of a run read: the grains, the grain → contact CSR of the ordered contacts,
/// the limits, and (across ranks) which grains the neighbour ranks hold.
pub(super) struct Sweep<'a> {
    pub(super) n: usize,
    pub(super) adj_start: &'a [u32],
    pub(super) adj: &'a [u32],
    /// Sweeps per slab and phase at most.
    pub(super) per_phase: u64,
    /// Sweeps per slab and run at most.
    pub(super) budget: u64,
    /// Collisions per slab past which the run stops.
    pub(super) cap: u64,
    /// Per grain, nonzero if a neighbour rank must learn of its change: a changed grain so
    /// marked is also listed in its slab's [`SlabWork::touched`] (`None`: one process).
    pub(super) watch: Option<&'a [u8]>,
}

/// What a phase reads.
struct Ctx<'a, K> {
    kernel: &'a K,
    s: usize,
    start: &'a [u32],
    marks: Marks,
    sweep: &'a Sweep<'a>,
}

// SAFETY: the marks are written by the owner slabs only (see `Marks`).
unsafe impl<K: Kernel> Sync for Ctx<'_, K> {}

impl<K: Kernel> Ctx<'_, K> {
    /// Slab `b`'s phase: take up what the neighbours queued, sweep to convergence. Returns the
    /// number of contacts it queued for its neighbours.
    ///
    /// # Safety
    /// No other slab of `b`'s colour's neighbourhood runs at the same time.
    unsafe fn phase(&self, b: usize, w: &mut SlabWork, theirs: &[SlabWork]) -> usize {
        let (lo, hi) = (self.start[b], self.start[b + 1]);
        w.down.clear();
        w.up.clear();
        // what the slab below queued upwards and the slab above downwards (their last phase)
        let below = (b > 0).then(|| &theirs[(b - 1) / 2].up);
        let above = (b + 1 < self.s).then(|| &theirs[b.div_ceil(2)].down);
        if below.is_some_and(|q| !q.is_empty()) || above.is_some_and(|q| !q.is_empty()) {
            let stamp = self.stamp(b, w);
            for &c in &w.work {
                unsafe { *self.marks.contact.add(c as usize) = stamp };
            }
            for &c in below.into_iter().flatten().chain(above.into_iter().flatten()) {
                let m = unsafe { &mut *self.marks.contact.add(c as usize) };
                if *m != stamp {
                    *m = stamp;
                    if self.kernel.candidate(c) {
                        w.work.push(c);
                    }
                }
            }
        }
        let mut sweeps = 0;
        w.touched.clear();
        let sw = self.sweep;
        while !w.work.is_empty() && sweeps < sw.per_phase {
            if w.sweeps >= sw.budget || w.tally.collisions > sw.cap {
                w.work.clear();
                break;
            }
            sweeps += 1;
            w.sweeps += 1;
            let stamp = self.stamp(b, w);
            w.changed.clear();
            w.tally.updates += w.work.len() as u64;
            for &c in &w.work {
                let changed = unsafe { self.kernel.visit(c, &mut w.tally) };
                let ends = self.kernel.ends(c);
                for (g, ch) in ends.into_iter().zip(changed) {
                    if ch && (g as usize) < sw.n {
                        let m = unsafe { &mut *self.marks.grain.add(g as usize) };
                        if *m != stamp {
                            *m = stamp;
                            w.changed.push(g);
                            if sw.watch.is_some_and(|v| v[g as usize] != 0) {
                                w.touched.push(g);
                            }
                        }
                    }
                }
            }
            w.next.clear();
            for &g in &w.changed {
                let g = g as usize;
                for &c in &sw.adj[sw.adj_start[g] as usize..sw.adj_start[g + 1] as usize] {
                    if c < lo {
                        w.down.push(c);
                    } else if c >= hi {
                        w.up.push(c);
                    } else {
                        let m = unsafe { &mut *self.marks.contact.add(c as usize) };
                        if *m != stamp {
                            *m = stamp;
                            if self.kernel.candidate(c) {
                                w.next.push(c);
                            }
                        }
                    }
                }
            }
            std::mem::swap(&mut w.work, &mut w.next);
        }
        w.down.len() + w.up.len()
    }

    /// A new stamp of slab `b`, unique among all slabs' this step.
    #[inline]
    fn stamp(&self, b: usize, w: &mut SlabWork) -> u64 {
        w.stamps += 1;
        w.stamps * self.s as u64 + b as u64 + 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A bed in the lower third of a box: the planes cut it into slabs of about equal grain
    /// counts, every slab at least the reach thick, the box above in the top slab.
    #[test]
    fn planes_balance_grains_and_keep_the_reach() {
        let z: Vec<f64> = (0..3000).map(|k| 10.0 * ((k as f64 * 0.618_034) % 1.0)).collect();
        let mut s = SweepSlabs::new(8);
        let reach = 0.51;
        s.place(z.iter().copied(), z.len(), 30.0, reach);
        assert_eq!(s.len(), 8);
        let mut edges = vec![0.0];
        edges.extend(&s.planes);
        edges.push(30.0);
        for w in edges.windows(2) {
            assert!(w[1] - w[0] >= reach, "slab {w:?} thinner than the reach");
        }
        let mut counts = vec![0usize; s.len()];
        for &h in &z {
            counts[s.slab_of(h) as usize] += 1;
        }
        for &c in &counts {
            // quantiles on bins of a quarter reach: within a bin's worth of grains of 3000 / 8
            assert!((c as f64 - 375.0).abs() < 3000.0 / 10.0 * 0.51 / 4.0 + 1.0, "{counts:?}");
        }
    }

    /// A box lower than two reaches, or one slab wanted: no plane.
    #[test]
    fn thin_boxes_keep_one_slab() {
        let mut s = SweepSlabs::new(16);
        s.place([0.1, 0.5, 0.7].into_iter(), 3, 1.0, 0.51);
        assert_eq!(s.len(), 1);
        let mut one = SweepSlabs::new(1);
        one.place([0.1, 5.0, 9.0].into_iter(), 3, 10.0, 0.51);
        assert_eq!(one.len(), 1);
    }

    /// Contacts sorted by owner slab (the lower of their grains'; a wall's its grain's), stable.
    #[test]
    fn contacts_sorted_by_owner_stably() {
        let mut s = SweepSlabs::new(2);
        s.planes = vec![1.0];
        let z = [0.5, 1.5, 0.9, 1.2];
        // (i, j, tag); j = 99: a wall
        let mut contacts = vec![(1u32, 3u32, 0), (0, 2, 1), (3, 99, 2), (2, 1, 3), (1, 99, 4)];
        let mut scratch = Vec::new();
        s.order(4, |i| z[i], &mut contacts, &mut scratch, |c| [c.0, c.1]);
        let tags: Vec<i32> = contacts.iter().map(|c| c.2).collect();
        assert_eq!(tags, [1, 3, 0, 2, 4]);
        assert_eq!(s.start, [0, 2, 5]);
    }
}
