//! The ranks as a [`Team`]: each rank owns a run of the decomposition's blocks, computes
//! their leaves, and the leaves of every block meet on every rank before the fixed tree
//! combines them — so a solver written against [`Team`] gives one process's bits on any
//! number of ranks.

use std::cell::RefCell;
use std::ops::Range;

use super::{Comm, CommError, get_f64s, put_f64s};
use crate::decomp::exec::{self, Split};
use crate::decomp::team::Team;

/// Rank `r` owns blocks `first[r]..first[r + 1]`, `first[r] = ⌊r B / K⌋` for `B` blocks
/// and `K` ranks.
pub struct RankTeam<'c, C: Comm> {
    comm: &'c C,
    first: Vec<usize>,
    leaves: RefCell<Vec<f64>>,
    buf: RefCell<[Vec<u8>; 4]>,
    /// The all-gathers' bytes and part ends, and their parts' lengths (grown once).
    gathered: RefCell<(Vec<u8>, Vec<usize>)>,
    lens: RefCell<Vec<usize>>,
}

impl<'c, C: Comm> RankTeam<'c, C> {
    /// The ranks of `comm` over `blocks` blocks (at least one block per rank).
    pub fn try_new(comm: &'c C, blocks: usize) -> Result<Self, CommError> {
        let k = comm.size();
        if blocks < k {
            return Err(CommError::TooFewBlocks { ranks: k, blocks });
        }
        Ok(Self::with_runs(comm, (0..=k).map(|r| r * blocks / k).collect()))
    }

    /// The ranks of `comm` over blocks of work `weights[b]` (grains per block, say): each rank
    /// a run of at least one block, each cut where the weight below it is nearest to its share
    /// of the total. Integer weights, the same on every rank, give every rank the same runs.
    pub fn try_balanced(comm: &'c C, weights: &[u64]) -> Result<Self, CommError> {
        let (k, blocks) = (comm.size(), weights.len());
        if blocks < k {
            return Err(CommError::TooFewBlocks { ranks: k, blocks });
        }
        Ok(Self::with_runs(comm, super::slabs::balanced_cuts(weights, k)))
    }

    /// Rank `r` owning blocks `first[r]..first[r + 1]`, with empty buffers.
    fn with_runs(comm: &'c C, first: Vec<usize>) -> Self {
        let (leaves, buf, gathered, lens) = Default::default();
        Self { comm, first, leaves, buf, gathered, lens }
    }

    /// The blocks this rank owns.
    pub fn owned(&self) -> Range<usize> {
        let r = self.comm.rank();
        self.first[r]..self.first[r + 1]
    }

    /// The rank slabs of these blocks: rank `r`'s slab from the first node layer of its first
    /// block to that of the next rank's, in a box of height `height` on a lattice of spacing
    /// `cell` — a grain then belongs to the rank whose blocks own its lattice cell.
    pub fn slabs(&self, blocks: &crate::decomp::Slabs, cell: f64, height: f64) -> super::RankSlabs {
        let k = self.comm.size();
        let mut planes = vec![0.0];
        planes.extend((1..k).map(|r| blocks.layers(self.first[r]).start as f64 * cell));
        planes.push(height);
        super::RankSlabs::from_planes(planes)
    }

    /// The blocks rank `r` owns.
    pub fn owned_by(&self, r: usize) -> Range<usize> {
        self.first[r]..self.first[r + 1]
    }

    /// The runs of blocks: rank `r` owns `first()[r]..first()[r + 1]`.
    pub fn first(&self) -> &[usize] {
        &self.first
    }

    /// Node values handed from one run of blocks per rank to this team's runs (the gas's
    /// blocks owned by their grains' ranks for the deposit, by the lattice's share for the
    /// pressure step, `docs/model.md` §16), for each of `fields`, `(width, v)`: `width`
    /// numbers per node, node `k`'s at `v[width k..]`. On entry each `v` holds the values of
    /// the nodes of blocks `from[r]..from[r + 1]` on rank `r`, and of `held` node layers (of
    /// `layer` nodes) beyond them; on return every rank holds those of its own blocks in this
    /// team and `needed` node layers beyond them (`(held, needed) = layers`). Each value
    /// comes from the one rank whose `from` blocks hold its node, unchanged, so the bits are
    /// those of any other partition; the fields travel together (one all-gather). With
    /// equal runs and `held ≥ needed` nothing moves.
    pub fn redistribute(
        &self,
        from: &[usize],
        (held, needed): (usize, usize),
        start: &[usize],
        layer: usize,
        fields: &mut [(usize, &mut [f64])],
    ) {
        let k = self.comm.size();
        if k == 1 {
            return;
        }
        let plan = Handover { from, to: &self.first, held, needed, start, layer };
        let width: usize = fields.iter().map(|f| f.0).sum();
        // each rank's part: what it sends the others, the same lengths on every rank
        let mut lens = self.lens.borrow_mut();
        lens.clear();
        lens.extend((0..k).map(|s| {
            let nodes: usize = (0..k).filter(|&r| r != s).flat_map(|r| plan.pieces(s, r)).map(|p| p.len()).sum();
            nodes * width * 8
        }));
        if lens.iter().all(|&l| l == 0) {
            return;
        }
        let me = self.comm.rank();
        let mut buf = self.buf.borrow_mut();
        let mine = &mut buf[0];
        mine.clear();
        for r in (0..k).filter(|&r| r != me) {
            for p in plan.pieces(me, r) {
                for (w, v) in fields.iter() {
                    put_f64s(&v[p.start * w..p.end * w], mine);
                }
            }
        }
        let mut g = self.gathered.borrow_mut();
        let (all, ends) = &mut *g;
        self.comm.all_gather_sized(mine, &lens, all, ends).unwrap_or_else(|e| lost(e));
        for (s, part) in super::parts(all, ends).enumerate().filter(|&(s, _)| s != me) {
            let mut at = 0;
            for r in (0..k).filter(|&r| r != s) {
                for p in plan.pieces(s, r) {
                    for (w, v) in fields.iter_mut() {
                        let len = p.len() * *w * 8;
                        if r == me
                            && (at + len > part.len()
                                || !get_f64s(&part[at..at + len], &mut v[p.start * *w..p.end * *w]))
                        {
                            lost(CommError::Malformed {
                                from: s,
                                what: "a handed-over node range of the wrong length",
                            });
                        }
                        at += len;
                    }
                }
            }
        }
    }

    /// Assemble at rank 0, in `whole`, the gas every rank stepped on its blocks: each rank's
    /// owned nodes (`P` and the node fields), the ledger as it is on every rank. `whole` is
    /// needed at rank 0 only (a gas on the same lattice; its own state is overwritten).
    /// `buf` is the caller's message buffer.
    pub fn gather_gas<const D: usize>(
        &self,
        gas: &crate::gas::Gas<D>,
        whole: Option<&mut crate::gas::Gas<D>>,
        buf: &mut (Vec<f64>, Vec<u8>),
    ) -> Result<(), CommError> {
        let starts = gas.slabs().node_starts();
        let nodes = |r: usize| {
            let b = self.owned_by(r);
            starts[b.start]..starts[b.end]
        };
        let (values, bytes) = buf;
        values.clear();
        gas.put_nodes(nodes(self.comm.rank()), values);
        bytes.clear();
        put_f64s(values, bytes);
        let Some(parts) = self.comm.gather(bytes)? else { return Ok(()) };
        let Some(whole) = whole else { return Ok(()) };
        for (r, part) in parts.iter().enumerate() {
            values.resize(part.len() / 8, 0.0);
            if part.len() % 8 != 0 || !get_f64s(part, values) || !whole.set_nodes(nodes(r), values) {
                return Err(CommError::Malformed { from: r, what: "a gas's node values" });
            }
        }
        whole.copy_ledger(gas);
        Ok(())
    }
}

/// Which nodes [`RankTeam::redistribute`] moves: rank `r` needs the nodes of its blocks in
/// `to` and `needed` layers beyond, holds those of its blocks in `from` and `held` layers
/// beyond.
struct Handover<'a> {
    from: &'a [usize],
    to: &'a [usize],
    held: usize,
    needed: usize,
    start: &'a [usize],
    layer: usize,
}

impl Handover<'_> {
    /// The nodes of the blocks `first[r]..first[r + 1]` and `extra` layers beyond.
    fn span(&self, first: &[usize], r: usize, extra: usize) -> Range<usize> {
        let n = *self.start.last().expect("at least one block");
        let (lo, hi) = (self.start[first[r]], self.start[first[r + 1]]);
        lo.saturating_sub(extra * self.layer)..(hi + extra * self.layer).min(n)
    }

    /// The node ranges rank `s` sends rank `r` (ascending; at most two, possibly empty): what
    /// `r` needs and does not hold, of the nodes `s`'s `from` blocks hold.
    fn pieces(&self, s: usize, r: usize) -> impl Iterator<Item = Range<usize>> + use<> {
        let (need, held, src) =
            (self.span(self.to, r, self.needed), self.span(self.from, r, self.held), self.span(self.from, s, 0));
        let cut = |a: Range<usize>| a.start.max(src.start)..a.end.min(src.end).max(a.start.max(src.start));
        let below = cut(need.start..need.end.min(held.start).max(need.start));
        let above = cut(need.start.max(held.end).min(need.end)..need.end);
        [below, above].into_iter().filter(move |_| s != r)
    }
}

/// A failed exchange inside a solver is another rank's failure showing here (a rank that
/// went away, or a malformed message): nothing this rank can recover.
fn lost(e: CommError) -> ! {
    panic!("the ranks lost each other inside a solve: {e}")
}

impl<C: Comm> RankTeam<'_, C> {
    /// Rank `r`'s `x` (`Some(r)`), or the smallest over the ranks (`None`), every rank's
    /// gathered in rank order.
    fn everyone(&self, x: f64, of: Option<usize>) -> f64 {
        let mut buf = self.buf.borrow_mut();
        let mine = &mut buf[0];
        mine.clear();
        put_f64s(&[x], mine);
        let mut g = self.gathered.borrow_mut();
        let (all, ends) = &mut *g;
        self.comm.all_gather_equal(mine, all, ends).unwrap_or_else(|e| lost(e));
        let mut least = f64::INFINITY;
        for (r, p) in super::parts(all, ends).enumerate() {
            let mut v = [0.0];
            if !get_f64s(p, &mut v) {
                lost(CommError::Malformed { from: r, what: "a number of the wrong length" });
            }
            match of {
                Some(o) if o == r => return v[0],
                Some(_) => {}
                None => least = least.min(v[0]),
            }
        }
        least
    }
}

impl<C: Comm> Team for RankTeam<'_, C> {
    fn members(&self) -> usize {
        self.comm.size()
    }

    fn owns(&self, b: usize) -> bool {
        self.owned().contains(&b)
    }

    fn owned_blocks(&self, _: usize) -> Range<usize> {
        self.owned()
    }

    fn min(&self, x: f64) -> f64 {
        self.everyone(x, None)
    }

    fn owners_value(&self, b: usize, x: f64) -> f64 {
        let owner = (0..self.comm.size()).find(|&r| self.owned_by(r).contains(&b)).expect("every block has an owner");
        self.everyone(x, Some(owner))
    }

    fn sums<S: Split, const N: usize>(
        &self,
        start: &[usize],
        data: S,
        f: &(impl Fn(usize, S) -> [f64; N] + Sync),
    ) -> [f64; N] {
        let mut leaves = self.leaves.borrow_mut();
        leaves.resize((start.len() - 1) * N, 0.0);
        self.sums_and_leaves(start, data, f, &mut leaves)
    }

    fn for_each<S: Split>(&self, start: &[usize], data: S, f: &(impl Fn(usize, S) + Sync)) {
        let owned = self.owned();
        exec::for_each(start, data, &|b, piece| {
            if owned.contains(&b) {
                f(b, piece)
            }
        });
    }

    fn share(&self, per_block: &mut [f64], stride: usize) {
        let mut buf = self.buf.borrow_mut();
        let mine = &mut buf[0];
        mine.clear();
        let own = self.owned();
        put_f64s(&per_block[own.start * stride..own.end * stride], mine);
        let mut lens = self.lens.borrow_mut();
        lens.clear();
        lens.extend((0..self.comm.size()).map(|r| self.owned_by(r).len() * stride * 8));
        let mut g = self.gathered.borrow_mut();
        let (all, ends) = &mut *g;
        self.comm.all_gather_sized(mine, &lens, all, ends).unwrap_or_else(|e| lost(e));
        for (r, part) in super::parts(all, ends).enumerate() {
            let theirs = self.owned_by(r);
            if !get_f64s(part, &mut per_block[theirs.start * stride..theirs.end * stride]) {
                lost(CommError::Malformed { from: r, what: "a block share of the wrong length" });
            }
        }
    }

    fn halo(&self, start: &[usize], layer: usize, width: usize, v: &mut [f64]) {
        let (r, k) = (self.comm.rank(), self.comm.size());
        if k == 1 {
            return;
        }
        let own = self.owned();
        let (lo, hi, layer) = (start[own.start] * width, start[own.end] * width, layer * width);
        let mut buf = self.buf.borrow_mut();
        let [down, up, below, above] = &mut *buf;
        down.clear();
        up.clear();
        if r > 0 {
            put_f64s(&v[lo..lo + layer], down);
        }
        if r + 1 < k {
            put_f64s(&v[hi - layer..hi], up);
        }
        self.comm.shift(down, up, below, above).unwrap_or_else(|e| lost(e));
        if r > 0 && !get_f64s(below, &mut v[lo - layer..lo]) {
            lost(CommError::Malformed { from: r - 1, what: "a ghost layer of the wrong length" });
        }
        if r + 1 < k && !get_f64s(above, &mut v[hi..hi + layer]) {
            lost(CommError::Malformed { from: r + 1, what: "a ghost layer of the wrong length" });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Handover;

    /// Every node a rank needs and does not hold comes from exactly one other rank, which
    /// holds it as an owner; nothing else is sent.
    #[test]
    fn a_handover_sends_each_missing_node_once_from_its_owner() {
        let start: Vec<usize> = (0..=7).map(|b| 6 * b).collect(); // 7 blocks of 2 layers of 3 nodes
        let n = *start.last().unwrap();
        let partitions: [&[usize]; 5] = [&[0, 3, 7], &[0, 5, 7], &[0, 1, 7], &[0, 2, 4, 7], &[0, 4, 5, 7]];
        for from in partitions {
            for to in partitions.iter().filter(|t| t.len() == from.len()) {
                for (held, needed) in [(0, 1), (1, 1), (1, 3), (2, 4)] {
                    let plan = Handover { from, to, held, needed, start: &start, layer: 3 };
                    let k = from.len() - 1;
                    for r in 0..k {
                        let (need, have) = (plan.span(to, r, needed), plan.span(from, r, held));
                        let mut got = vec![0; n];
                        for s in 0..k {
                            for p in plan.pieces(s, r) {
                                for node in p {
                                    assert!(plan.span(from, s, 0).contains(&node), "{node} from a rank not its owner");
                                    got[node] += 1;
                                }
                            }
                        }
                        for node in 0..n {
                            let want = usize::from(need.contains(&node) && !have.contains(&node));
                            assert_eq!(
                                got[node], want,
                                "node {node}, rank {r}, {from:?} → {to:?}, layers {held}, {needed}"
                            );
                        }
                    }
                }
            }
        }
        // equal runs with their ghost layers held: nothing moves
        let plan = Handover { from: &[0, 3, 7], to: &[0, 3, 7], held: 1, needed: 1, start: &start, layer: 3 };
        assert!((0..2).all(|s| (0..2).all(|r| plan.pieces(s, r).all(|p| p.is_empty()))));
    }
}
