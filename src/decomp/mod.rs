//! # The spatial decomposition: the box cut into blocks that own lattice nodes and grains
//!
//! One decomposition serves every parallel stage of a step, and is laid out so that the same
//! blocks and exchanges can later be carried by MPI ranks instead of threads (the way one
//! communication layer serves both in LAMMPS):
//!
//! - **Blocks** ([`Slabs`]) are slabs of whole node layers along the vertical axis (the last
//!   one, the slowest-varying index of the lattice, so a block's nodes are one contiguous index
//!   range). Block `b` owns the node layers `j_b ≤ j < j_{b+1}` and the lattice cells whose
//!   lower node layer it owns: its faces are the planes `x_{D-1} = j_b l`, lattice cell faces,
//!   and each cell belongs to exactly one block.
//! - **Grains** belong to the block of the lattice cell that holds their halo point (eq. 13):
//!   a grain's `2^D` halo nodes then lie in its block's layers and, for the upper corners of a
//!   cell in the block's top layer, in the **ghost layer** `j_{b+1}`, the first layer of the
//!   block above ([`GrainBins`] sorts the grains into blocks, stable in grain order).
//! - **Ghost layers**: a block reads one node layer beyond each face (the nearest-neighbour
//!   stencils of eqs. 8 and 16, `∇P`) and a deposit writes one ghost layer above, which the
//!   owner adds to its own sums in a fixed order (own grains first, then the block below's).
//! - **Order**: the layout depends only on the lattice and a block size, never on the number
//!   of threads; work runs over the blocks through [`exec`], whose reduction tree is fixed by
//!   the number of blocks. Block `b` has colour `b mod 2`: blocks of one colour share no ghost
//!   layer.
//!
//! The split axis must not be periodic (the vertical never is); a periodic or one-layer
//! lattice gets one block. Slabs along a horizontal axis (strided index ranges) and boxes are
//! the natural extension for wide, flat boxes.

pub mod exec;
pub mod team;

use std::ops::Range;

/// Default block size: the number of lattice nodes a block aims at (whole layers, at least
/// one). Measured on the paper's scenes (`paper/parallel.md`): small enough for 2D slabs of
/// 61-node layers to give ~10 blocks, large enough that a block's work dwarfs a fork.
pub const BLOCK_NODES: usize = 512;

/// Slabs of whole node layers along the last axis of a lattice of `nodes` nodes per axis.
#[derive(Clone, Debug, PartialEq)]
pub struct Slabs {
    /// Nodes per layer (the stride of the last axis).
    layer: usize,
    /// Layer boundaries: block `b` owns layers `bounds[b]..bounds[b + 1]`.
    bounds: Vec<usize>,
    /// Node boundaries `bounds[b] × layer` (the split points of node arrays).
    node_start: Vec<usize>,
    /// Block of each layer.
    block_of_layer: Vec<u32>,
}

impl Slabs {
    /// Blocks of about `block_nodes` nodes (whole layers, at least one per block), the
    /// remainder spread evenly: with `L` layers of `n` nodes, `B = max(1, ⌊L n / block_nodes⌋)`
    /// blocks (at most `L`), block `b` starting at layer `⌊b L / B⌋`. One block if the last
    /// axis is periodic.
    pub fn new(nodes: &[usize], periodic_last: bool, block_nodes: usize) -> Self {
        let (&layers, rest) = nodes.split_last().expect("a lattice has at least one axis");
        let layer: usize = rest.iter().product();
        let total = layers * layer;
        let blocks = if periodic_last { 1 } else { (total / block_nodes.max(1)).clamp(1, layers.max(1)) };
        let bounds: Vec<usize> = (0..=blocks).map(|b| b * layers / blocks).collect();
        let node_start = bounds.iter().map(|&j| j * layer).collect();
        let mut block_of_layer = vec![0u32; layers];
        for b in 0..blocks {
            block_of_layer[bounds[b]..bounds[b + 1]].fill(b as u32);
        }
        Self { layer, bounds, node_start, block_of_layer }
    }

    /// Number of blocks.
    #[inline]
    pub fn len(&self) -> usize {
        self.bounds.len() - 1
    }

    /// No blocks.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Nodes per layer.
    #[inline]
    pub fn layer(&self) -> usize {
        self.layer
    }

    /// The node layers block `b` owns.
    #[inline]
    pub fn layers(&self, b: usize) -> Range<usize> {
        self.bounds[b]..self.bounds[b + 1]
    }

    /// The nodes block `b` owns (one contiguous index range).
    #[inline]
    pub fn nodes(&self, b: usize) -> Range<usize> {
        self.node_start[b]..self.node_start[b + 1]
    }

    /// Node boundaries of the blocks, `len() + 1` entries: the split points for [`exec`].
    #[inline]
    pub fn node_starts(&self) -> &[usize] {
        &self.node_start
    }

    /// The block that owns node layer `j`.
    #[inline]
    pub fn block_of_layer(&self, j: usize) -> usize {
        self.block_of_layer[j] as usize
    }

    /// The block that owns node `k`.
    #[inline]
    pub fn block_of_node(&self, k: usize) -> usize {
        self.block_of_layer(k / self.layer)
    }

    /// Colour of block `b` (`b mod 2`): blocks of one colour share no ghost layer.
    #[inline]
    pub fn colour(&self, b: usize) -> usize {
        b % 2
    }

    /// The ghost layer below block `b` (the top layer of block `b - 1`), if any.
    #[inline]
    pub fn ghost_below(&self, b: usize) -> Option<Range<usize>> {
        (b > 0).then(|| self.node_start[b] - self.layer..self.node_start[b])
    }

    /// The ghost layer above block `b` (the first layer of block `b + 1`), if any.
    #[inline]
    pub fn ghost_above(&self, b: usize) -> Option<Range<usize>> {
        (b + 1 < self.len()).then(|| self.node_start[b + 1]..self.node_start[b + 1] + self.layer)
    }
}

/// Grains sorted into blocks: a counting sort by block, stable in grain order (so each block
/// visits its grains in the order of the grain arrays), run over fixed chunks of
/// [`GRAIN_CHUNK`] grains. Workspace only: capacities persist, a step allocates nothing once
/// the grain count is steady.
#[derive(Clone, Debug, Default)]
pub struct GrainBins {
    /// Per chunk and block, the number of the chunk's grains in the block, then (after the
    /// prefix sum) where they go in `list`: entry `chunk × blocks + block`.
    counts: Vec<u32>,
    /// Block boundaries in `list`.
    start: Vec<usize>,
    /// Grain indices, block by block.
    list: Vec<u32>,
    /// Chunk boundaries over the grains.
    chunks: Vec<usize>,
}

/// Grains per chunk of the grain-parallel passes (fixed: the chunks do not depend on threads).
pub const GRAIN_CHUNK: usize = 2048;

/// `[0, c, 2c, …, n]`: the chunk boundaries of `n` items in chunks of `chunk`, into `out`.
pub fn chunk_starts(n: usize, chunk: usize, out: &mut Vec<usize>) {
    out.clear();
    out.extend((0..n.div_ceil(chunk)).map(|c| c * chunk));
    out.push(n);
    if out.len() == 1 {
        out.push(n);
    }
}

impl GrainBins {
    /// Sort the grains by `block[i]` (each `< blocks`).
    pub fn sort(&mut self, block: &[u32], blocks: usize) {
        let n = block.len();
        chunk_starts(n, GRAIN_CHUNK, &mut self.chunks);
        let nc = self.chunks.len() - 1;
        self.counts.clear();
        self.counts.resize(nc * blocks, 0);
        let chunks = &self.chunks;
        exec::for_each(chunks, exec::PerBlock(&mut self.counts, blocks), &|c, counts: exec::PerBlock<'_, u32>| {
            for &b in &block[chunks[c]..chunks[c + 1]] {
                counts.0[b as usize] += 1;
            }
        });
        // exclusive prefix sum in (block, chunk) order: block-major, then grain order
        self.start.clear();
        let mut at = 0u32;
        for b in 0..blocks {
            self.start.push(at as usize);
            for c in 0..nc {
                let e = &mut self.counts[c * blocks + b];
                let k = *e;
                *e = at;
                at += k;
            }
        }
        self.start.push(n);
        self.list.resize(n, 0);
        let list = SharedList(self.list.as_mut_ptr());
        exec::for_each(chunks, exec::PerBlock(&mut self.counts, blocks), &|c, cursor: exec::PerBlock<'_, u32>| {
            let list = &list;
            for i in chunks[c]..chunks[c + 1] {
                let slot = &mut cursor.0[block[i] as usize];
                // SAFETY: the prefix sum gives every (chunk, block) pair its own range of
                // `list`, and each chunk writes only through its own cursors.
                unsafe { *list.0.add(*slot as usize) = i as u32 };
                *slot += 1;
            }
        });
    }

    /// The grains of block `b`, in grain order.
    #[inline]
    pub fn block(&self, b: usize) -> &[u32] {
        &self.list[self.start[b]..self.start[b + 1]]
    }
}

/// The grain list as seen by the chunks of [`GrainBins::sort`] (disjoint writes).
struct SharedList(*mut u32);
// SAFETY: used only for the disjoint writes documented at the use.
unsafe impl Sync for SharedList {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slabs_cover_the_layers() {
        let s = Slabs::new(&[61, 85], false, 512);
        assert_eq!(s.len(), 10);
        assert_eq!(s.layers(0).start, 0);
        assert_eq!(s.layers(s.len() - 1).end, 85);
        assert_eq!(*s.node_starts().last().unwrap(), 61 * 85);
        for b in 0..s.len() {
            assert!(!s.layers(b).is_empty());
            for j in s.layers(b) {
                assert_eq!(s.block_of_layer(j), b);
            }
        }
        assert_eq!(s.ghost_below(0), None);
        assert_eq!(s.ghost_above(1), Some(s.nodes(2).start..s.nodes(2).start + 61));
        assert_eq!(Slabs::new(&[4, 4, 6], true, 1).len(), 1);
        assert_eq!(Slabs::new(&[4, 3], false, 1).len(), 3);
    }

    #[test]
    fn bins_are_stable() {
        let block: Vec<u32> = (0..5000u32).map(|i| (i * 7919) % 3).collect();
        let mut bins = GrainBins::default();
        bins.sort(&block, 3);
        for b in 0..3 {
            let l = bins.block(b);
            assert!(l.windows(2).all(|w| w[0] < w[1]));
            assert!(l.iter().all(|&i| block[i as usize] == b as u32));
        }
        assert_eq!((0..3).map(|b| bins.block(b).len()).sum::<usize>(), 5000);
    }
}
