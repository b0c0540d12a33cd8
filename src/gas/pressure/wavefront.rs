//! Pipelined sweeps of the natural-order factorisations (IC(0), MIC(0)): the factor and both
//! triangular solves of [`super::pcg`] on several threads, with the serial sweep's bits.
//!
//! In natural order (axis 0 fastest, the vertical slowest) row `i` of the lower triangle of
//! eq. 8's matrix refers only to lower neighbours in its own node layer and to the node below,
//! `i - s_{D-1}`. Cut every layer into the same `S` strips of consecutive nodes: strip `s` of
//! layer `j` then needs strip `s - 1` of layer `j` (its horizontal lower neighbours, and
//! through it strips `< s - 1`) and strip `s` of layer `j - 1` (the node below). Strip `s` is
//! one task sweeping its layers upwards; before each layer it waits until strip `s - 1` has
//! published that layer (an acquire load of a counter the other task releases). The upper
//! triangle runs the mirror image: strips from the last, layers downwards. Every node is
//! computed by the serial sweep's arithmetic from the same inputs, so the result is the same
//! bits whatever the strips and threads; the strips only set how much runs at once (the
//! pipeline fills in `S - 1` layers).
//!
//! With one thread (or off a pool) the sweep is the serial one, a single segment. The tasks run in the fixed tree of [`crate::decomp::exec`], the strip every other waits
//! for first: with one thread they run strip after strip, with more a task waits only on a
//! strip that is already running (rayon runs the left half of a join itself and only lends
//! the right), so the waits cannot deadlock. A waiting task spins briefly, then yields.

use crate::decomp::exec;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Nodes per strip the cut aims at (each strip's share of a layer is one segment of work
/// between two waits). 24 made the 61-node layers of the 2D bed two strips of ~30 nodes,
/// ~0.1 µs of work per wait: on 2 threads the pressure stage then cost more than on one
/// (0.80 → 1.02 ms per step on the shared machine; with 64, so one strip and the serial
/// sweeps there, 0.93 → 0.78 ms: `paper/scaling.md`). The 3D bed's 231-node layers get 3.
const STRIP_NODES: usize = 64;
/// At most this many strips.
const MAX_STRIPS: usize = 16;

/// A progress counter on its own cache line.
#[derive(Debug, Default)]
#[repr(align(128))]
struct Progress(AtomicUsize);

/// The pipelined natural-order sweeps: each node layer cut into strips, strip `s` of layer
/// `j` run after strip `s − 1` of layer `j` and strip `s` of layer `j − 1`.
#[derive(Debug)]
pub struct Wavefront {
    layer: usize,
    layers: usize,
    /// Strip boundaries within a layer (`S + 1` offsets).
    strips: Vec<usize>,
    /// `0, 1, …, S`: the tree over the strips.
    tree: Vec<usize>,
    progress: Vec<Progress>,
}

impl Clone for Wavefront {
    fn clone(&self) -> Self {
        Self::new(self.layer * self.layers, self.layer)
    }
}

impl Wavefront {
    /// The strips of a lattice of `n` nodes in layers of `layer` nodes.
    pub fn new(n: usize, layer: usize) -> Self {
        let layer = layer.max(1);
        let s = (layer / STRIP_NODES).clamp(1, MAX_STRIPS);
        Self {
            layer,
            layers: n / layer,
            strips: (0..=s).map(|k| k * layer / s).collect(),
            tree: (0..=s).collect(),
            progress: (0..s).map(|_| Progress::default()).collect(),
        }
    }

    fn wait(&self, strip: usize, layers_done: usize) {
        let mut spins = 0u32;
        while self.progress[strip].0.load(Ordering::Acquire) < layers_done {
            if spins < 200 {
                std::hint::spin_loop();
                spins += 1;
            } else {
                std::thread::yield_now();
            }
        }
    }

    /// Call `segment(lo, hi)` for the runs of rows `lo..hi` (one strip of one layer) in an
    /// order that respects the lower triangle's dependencies (see the module docs);
    /// `segment` must process its rows in ascending order. Off a pool (one thread) the sweep
    /// is one segment of all rows.
    pub fn forward(&self, segment: &(impl Fn(usize, usize) + Sync)) {
        self.sweep(false, segment)
    }

    /// As [`Self::forward`] for the upper triangle: `segment` must process its rows in
    /// descending order; strips from the last, layers downwards.
    pub fn backward(&self, segment: &(impl Fn(usize, usize) + Sync)) {
        self.sweep(true, segment)
    }

    /// True if the sweeps run pipelined (several strips, on a pool worker of several
    /// threads); otherwise they are one serial segment, and a caller can run the serial code
    /// on plain slices instead (the same arithmetic, without the shared-vector reads that
    /// the compiler must assume alias everything).
    #[inline]
    pub fn pipelines(&self) -> bool {
        self.strips.len() > 2 && exec::in_pool()
    }

    fn sweep(&self, down: bool, segment: &(impl Fn(usize, usize) + Sync)) {
        let ns = self.strips.len() - 1;
        if !self.pipelines() {
            // one thread: the serial sweep, one segment (the same arithmetic row by row)
            segment(0, self.layer * self.layers);
            return;
        }
        for p in &self.progress {
            p.0.store(0, Ordering::Relaxed);
        }
        let task = |t: usize, (): ()| {
            let s = if down { ns - 1 - t } else { t };
            let waits_on = if down { (s + 1 < ns).then_some(s + 1) } else { s.checked_sub(1) };
            for step in 0..self.layers {
                let j = if down { self.layers - 1 - step } else { step };
                if let Some(w) = waits_on {
                    self.wait(w, step + 1);
                }
                let base = j * self.layer;
                segment(base + self.strips[s], base + self.strips[s + 1]);
                self.progress[s].0.store(step + 1, Ordering::Release);
            }
        };
        exec::for_each(&self.tree, (), &task);
    }
}

/// A vector written by the segments of a sweep: each row by exactly one segment, read by
/// later segments only after the counters have published it (see [`Wavefront`]).
pub struct SharedVec(*mut f64);

// SAFETY: the sweeps write every entry from one task and read it from others only after a
// release/acquire pair on the progress counters orders the write before the read.
unsafe impl Sync for SharedVec {}
unsafe impl Send for SharedVec {}

impl SharedVec {
    /// A shared view of `v` (it must outlive every use).
    pub fn new(v: &mut [f64]) -> Self {
        Self(v.as_mut_ptr())
    }

    /// # Safety
    /// `i` is in bounds and its entry was written by an earlier row of the same segment or
    /// published by the sweep's ordering (or is an input no segment writes).
    #[inline(always)]
    pub unsafe fn get(&self, i: usize) -> f64 {
        unsafe { *self.0.add(i) }
    }

    /// # Safety
    /// `i` is in bounds and is a row of the calling segment.
    #[inline(always)]
    pub unsafe fn set(&self, i: usize, v: f64) {
        unsafe { *self.0.add(i) = v }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn forward_sees_its_lower_neighbours() {
        // z_i = 1 + z_{i-1} + z_{i-layer} on a 200-node-wide lattice: each row needs its
        // left and lower neighbour, like the lower triangle
        let (layer, layers) = (200, 7);
        let w = Wavefront::new(layer * layers, layer);
        assert!(w.strips.len() > 2);
        let mut z = vec![0.0; layer * layers];
        let shared = SharedVec::new(&mut z);
        w.forward(&|lo, hi| {
            for i in lo..hi {
                // SAFETY: the rows read are earlier rows of this segment or published ones.
                unsafe {
                    let left = if i % layer > 0 { shared.get(i - 1) } else { 0.0 };
                    let below = if i >= layer { shared.get(i - layer) } else { 0.0 };
                    shared.set(i, 1.0 + left + below);
                }
            }
        });
        let mut serial = vec![0.0; layer * layers];
        for i in 0..serial.len() {
            let left = if i % layer > 0 { serial[i - 1] } else { 0.0 };
            let below = if i >= layer { serial[i - layer] } else { 0.0 };
            serial[i] = 1.0 + left + below;
        }
        assert_eq!(z, serial);
    }
}
