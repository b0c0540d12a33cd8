//! The soft-sphere passes' blocks: the per-block results, reduced in block order, and the
//! loop that runs the blocks of one parity at once (`super::pairs`: even blocks write disjoint
//! force ranges, then odd ones).

use super::WallForces;
use crate::space::Vector;

/// Per-block results of a pass, reduced in block order.
#[derive(Clone, Copy, Debug)]
pub(super) struct BlockOut<const D: usize> {
    pub(super) contacts: u64,
    pub(super) max_overlap: f64,
    pub(super) wall: WallForces<D>,
    /// Some grain moved more than half a skin since the list build.
    pub(super) far: bool,
    /// The sum of every velocity component after a kick without a drift (the end of a step):
    /// the finiteness probe (a NaN or an infinity in any velocity makes it non-finite; finite
    /// velocities overflow it only past ~1e304, where `Σ v²`, the probe before, overflowed
    /// past ~1e154).
    pub(super) probe: f64,
}

impl<const D: usize> BlockOut<D> {
    /// Combine the motion results (the far flag and the finiteness probe) of `m` into `self`.
    #[inline]
    pub(super) fn merge_motion(mut self, m: BlockOut<D>) -> Self {
        self.far |= m.far;
        self.probe += m.probe;
        self
    }
}

impl<const D: usize> Default for BlockOut<D> {
    fn default() -> Self {
        Self { contacts: 0, max_overlap: 0.0, wall: [[Vector::zeros(); 2]; D], far: false, probe: 0.0 }
    }
}

/// Run `f(b, out_b)` for every block (`parity None`) or every block of one parity, in
/// parallel when the `parallel` feature is on and the current rayon pool has several threads.
pub(super) fn for_blocks<const D: usize>(
    outs: &mut [BlockOut<D>],
    parity: Option<usize>,
    f: impl Fn(usize, &mut BlockOut<D>) + Sync + Send,
) {
    let pick = |b: usize| parity.is_none_or(|p| b % 2 == p);
    #[cfg(feature = "parallel")]
    if rayon::current_num_threads() > 1 && outs.len() > 1 {
        use rayon::prelude::*;
        outs.par_iter_mut().enumerate().with_max_len(1).for_each(|(b, o)| {
            if pick(b) {
                f(b, o)
            }
        });
        return;
    }
    for (b, o) in outs.iter_mut().enumerate() {
        if pick(b) {
            f(b, o);
        }
    }
}
