//! The time-of-contact step's per-grain and per-pair stages over fixed chunks: the contact
//! lists built chunk by chunk, on as many threads as the pool has, and joined in chunk order.
//!
//! A scan over items `0..n` (Verlet pairs, awake grains) that appends what it finds to a list
//! is cut into the fixed chunks of [`crate::decomp::exec::over_chunks`]; each chunk scans its
//! items in order into a list of its own, and the lists are appended in chunk order. The
//! joined list is, item for item, the one a single scan of `0..n` gives, so the sweeps that
//! run over it see the same contacts in the same order for any number of threads; the
//! largest overlap is a maximum (exact in any order). Off a pool the scan runs once, straight
//! into the output. The chunk lists keep their capacity: a steady step allocates nothing.

use crate::decomp::exec::{self, PerBlock};

/// Verlet pairs per chunk of the contact search.
pub const PAIR_CHUNK: usize = 4096;

/// Per-chunk lists (a workspace, not state).
#[derive(Clone, Debug)]
pub struct ChunkLists<T> {
    lists: Vec<Vec<T>>,
}

impl<T> Default for ChunkLists<T> {
    fn default() -> Self {
        Self { lists: Vec::new() }
    }
}

impl<T: Send + Clone> ChunkLists<T> {
    /// Append to `out` what `scan(lo, hi, list)` lists for the chunks `lo..hi` of `0..n`
    /// (`chunk` items each), in chunk order; return the largest of the scans' results
    /// (each ≥ 0, e.g. an overlap).
    pub fn gather(
        &mut self,
        n: usize,
        chunk: usize,
        out: &mut Vec<T>,
        scan: &(impl Fn(usize, usize, &mut Vec<T>) -> f64 + Sync),
    ) -> f64 {
        if n <= chunk || !exec::in_pool() {
            return scan(0, n, out);
        }
        let nc = exec::chunks(n, chunk);
        if self.lists.len() < nc {
            self.lists.resize_with(nc, Vec::new);
        }
        let lists = PerBlock(&mut self.lists[..nc], 1);
        let largest = exec::over_chunks(
            n,
            chunk,
            lists,
            &|c, l: PerBlock<'_, Vec<T>>| {
                let list = &mut l.0[0];
                list.clear();
                scan(c * chunk, ((c + 1) * chunk).min(n), list)
            },
            &f64::max,
        );
        for l in &self.lists[..nc] {
            out.extend_from_slice(l);
        }
        largest
    }
}
