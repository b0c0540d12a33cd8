//! Who runs the blocks of a decomposition: the threads of one process ([`Threads`]), or the
//! ranks that each own a run of blocks (`comm::RankTeam`). A solver written against [`Team`]
//! runs unchanged on either, with the same bits: a sum is always the fixed tree of
//! [`exec`] over the leaves of every block, whoever computed each leaf.

use super::exec::{self, PerBlock, Split};

/// The members that run the blocks of a decomposition, and how their results meet.
pub trait Team {
    /// Number of members (1: this process alone).
    fn members(&self) -> usize;

    /// Whether this member computes block `b`.
    fn owns(&self, b: usize) -> bool;

    /// The run of the `blocks` blocks this member computes.
    fn owned_blocks(&self, blocks: usize) -> std::ops::Range<usize>;

    /// The smallest of every member's `x` (exact in any order).
    fn min(&self, x: f64) -> f64;

    /// The `x` that the owner of block `b` computed, on every member.
    fn owners_value(&self, b: usize, x: f64) -> f64;

    /// `exec::sums` over the blocks this member owns; the leaves of every block meet and are
    /// combined in the fixed tree, so every member gets the same sums.
    fn sums<S: Split, const N: usize>(
        &self,
        start: &[usize],
        data: S,
        f: &(impl Fn(usize, S) -> [f64; N] + Sync),
    ) -> [f64; N];

    /// [`Self::sums`], and every block's `N` results (its leaves, `N` per block) written into
    /// `leaves` on every member: numbers a block's pass computes for everyone (the coarse
    /// level's residual of `gas::pressure::pcg`) travel with the sums (one collective across
    /// ranks). The sums are those of [`Self::sums`], bit for bit.
    fn sums_and_leaves<S: Split, const N: usize>(
        &self,
        start: &[usize],
        data: S,
        f: &(impl Fn(usize, S) -> [f64; N] + Sync),
        leaves: &mut [f64],
    ) -> [f64; N] {
        let blocks = start.len() - 1;
        debug_assert_eq!(leaves.len(), N * blocks, "N leaves per block");
        owned_leaves(start, self.owned_blocks(blocks), data, leaves, f);
        self.share(leaves, N);
        fold(blocks, &|b| std::array::from_fn(|i| leaves[N * b + i]))
    }

    /// [`Self::sums`] of one number per block.
    fn sum<S: Split>(&self, start: &[usize], data: S, f: &(impl Fn(usize, S) -> f64 + Sync)) -> f64 {
        let [s] = self.sums(start, data, &|b, piece| [f(b, piece)]);
        s
    }

    /// `exec::for_each` over the blocks this member owns.
    fn for_each<S: Split>(&self, start: &[usize], data: S, f: &(impl Fn(usize, S) + Sync));

    /// Make the `stride` entries per block of `per_block`, written by each block's owner,
    /// known to every member.
    fn share(&self, per_block: &mut [f64], stride: usize);

    /// Refresh the rows of `v` (`width` numbers per row) that this member reads but does not
    /// own: one node layer (`layer` rows) beyond each end of its blocks `start` (the reach of
    /// the stencils).
    fn halo(&self, start: &[usize], layer: usize, width: usize, v: &mut [f64]);
}

/// The threads of this process (the `rayon` pool, or one thread): every block is its own.
#[derive(Clone, Copy, Debug, Default)]
pub struct Threads;

impl Team for Threads {
    #[inline]
    fn members(&self) -> usize {
        1
    }
    #[inline]
    fn owns(&self, _: usize) -> bool {
        true
    }
    #[inline]
    fn owned_blocks(&self, blocks: usize) -> std::ops::Range<usize> {
        0..blocks
    }
    #[inline]
    fn min(&self, x: f64) -> f64 {
        x
    }
    #[inline]
    fn owners_value(&self, _: usize, x: f64) -> f64 {
        x
    }
    #[inline]
    fn sums<S: Split, const N: usize>(
        &self,
        start: &[usize],
        data: S,
        f: &(impl Fn(usize, S) -> [f64; N] + Sync),
    ) -> [f64; N] {
        exec::sums(start, data, f)
    }
    #[inline]
    fn sum<S: Split>(&self, start: &[usize], data: S, f: &(impl Fn(usize, S) -> f64 + Sync)) -> f64 {
        exec::sum(start, data, f)
    }
    #[inline]
    fn for_each<S: Split>(&self, start: &[usize], data: S, f: &(impl Fn(usize, S) + Sync)) {
        exec::for_each(start, data, f)
    }
    #[inline]
    fn share(&self, _: &mut [f64], _: usize) {}
    #[inline]
    fn halo(&self, _: &[usize], _: usize, _: usize, _: &mut [f64]) {}
}

/// Run `f` on the owned blocks `owned` of `start` only, each writing its `N` results into
/// `leaves` (`N` per block); the other blocks' leaves are left as they are.
pub fn owned_leaves<S: Split, const N: usize>(
    start: &[usize],
    owned: std::ops::Range<usize>,
    data: S,
    leaves: &mut [f64],
    f: &(impl Fn(usize, S) -> [f64; N] + Sync),
) {
    exec::for_each(start, (data, PerBlock(leaves, N)), &|b, (piece, out): (S, PerBlock<'_, f64>)| {
        if owned.contains(&b) {
            out.0.copy_from_slice(&f(b, piece));
        }
    });
}

/// The tree of [`exec::over`] over `blocks` leaves given as `leaf(b)`: the same combination
/// order as `exec::sums` of those leaves.
pub fn fold<const N: usize>(blocks: usize, leaf: &impl Fn(usize) -> [f64; N]) -> [f64; N] {
    fn tree<const N: usize>(lo: usize, hi: usize, leaf: &impl Fn(usize) -> [f64; N]) -> [f64; N] {
        if hi - lo == 1 {
            return leaf(lo);
        }
        let mid = (lo + hi) / 2;
        let (a, b) = (tree(lo, mid, leaf), tree(mid, hi, leaf));
        std::array::from_fn(|i| a[i] + b[i])
    }
    tree(0, blocks, leaf)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fold_of_the_leaves_is_the_tree_sum() {
        let start = [0usize, 3, 4, 9, 10, 12];
        let v: Vec<f64> =
            (0..12).map(|i| 1e16f64.powi(i % 3) * if i % 2 == 0 { 1.0 } else { -1.0 } + i as f64).collect();
        let direct = exec::sums(&start, (), &|b, ()| [v[start[b]..start[b + 1]].iter().sum::<f64>(), b as f64]);
        let mut leaves = vec![0.0; 2 * 5];
        owned_leaves(&start, 0..5, (), &mut leaves, &|b, ()| [v[start[b]..start[b + 1]].iter().sum::<f64>(), b as f64]);
        let folded = fold(5, &|b| [leaves[2 * b], leaves[2 * b + 1]]);
        assert_eq!(direct.map(f64::to_bits), folded.map(f64::to_bits));
    }
}
