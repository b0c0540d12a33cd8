//! Running work over the blocks of a decomposition: a fixed binary tree of blocks, each leaf
//! one block, the tree's shape fixed by the number of blocks alone.
//!
//! [`over`] calls `f(block, data)` once per block, handing each block its own piece of the
//! mutable `data` (split at the block starts, [`Split`]), and combines the blocks' results up
//! the tree: `combine(result(lo..mid), result(mid..hi))` with `mid = (lo + hi) / 2`. The
//! pieces, the calls and the combination order are the same whatever the number of threads, so
//! a sum over blocks is bit-identical on 1, 2 or 64 threads; only which thread runs a subtree
//! changes. With the `parallel` feature, on a worker of a rayon pool of more than one thread
//! ([`install`], [`in_pool`]), the two halves of each subtree run under `rayon::join`;
//! otherwise the same tree runs in order.
//! Nothing is allocated: the recursion lives on the stack.

/// Where a piece of data is cut: after `blocks` blocks, which hold `items` items (nodes,
/// grains, rows).
#[derive(Clone, Copy, Debug)]
pub struct Cut {
    /// Blocks before the cut.
    pub blocks: usize,
    /// Items in those blocks.
    pub items: usize,
}

/// Mutable data that can be cut into two disjoint pieces.
pub trait Split: Sized + Send {
    /// `(self[..at], self[at..])`.
    fn split_at(self, at: Cut) -> (Self, Self);
}

impl Split for () {
    #[inline]
    fn split_at(self, _: Cut) -> (Self, Self) {
        ((), ())
    }
}

/// A slice with one entry per item.
impl<T: Send> Split for &mut [T] {
    #[inline]
    fn split_at(self, at: Cut) -> (Self, Self) {
        self.split_at_mut(at.items)
    }
}

/// A slice with `stride` entries per block (e.g. per-block counters).
pub struct PerBlock<'a, T>(pub &'a mut [T], pub usize);

impl<T: Send> Split for PerBlock<'_, T> {
    #[inline]
    fn split_at(self, at: Cut) -> (Self, Self) {
        let (a, b) = self.0.split_at_mut(at.blocks * self.1);
        (PerBlock(a, self.1), PerBlock(b, self.1))
    }
}

/// The entries of a run of CSR rows: `ptr` holds the row starts of these rows and the end of
/// the last (`ptr.len() = rows + 1`), `val` their entries `ptr[0]..ptr[rows]`.
pub struct Rows<'a, T> {
    /// Row starts and the end of the last row (absolute offsets).
    pub ptr: &'a [usize],
    /// The entries `ptr[0]..ptr[rows]`.
    pub val: &'a mut [T],
}

impl<T: Send> Split for Rows<'_, T> {
    #[inline]
    fn split_at(self, at: Cut) -> (Self, Self) {
        let at = at.items;
        let (va, vb) = self.val.split_at_mut(self.ptr[at] - self.ptr[0]);
        (Rows { ptr: &self.ptr[..=at], val: va }, Rows { ptr: &self.ptr[at..], val: vb })
    }
}

macro_rules! split_tuple {
    ($($name:ident),+) => {
        impl<$($name: Split),+> Split for ($($name,)+) {
            #[inline]
            #[allow(non_snake_case)]
            fn split_at(self, at: Cut) -> (Self, Self) {
                let ($($name,)+) = self;
                $(let $name = $name.split_at(at);)+
                (($($name.0,)+), ($($name.1,)+))
            }
        }
    };
}
split_tuple!(A, B);
split_tuple!(A, B, C);
split_tuple!(A, B, C, E);
split_tuple!(A, B, C, E, F);
split_tuple!(A, B, C, E, F, G);
split_tuple!(A, B, C, E, F, G, H);

/// Threads of the current rayon pool (1 without the `parallel` feature).
pub fn threads() -> usize {
    #[cfg(feature = "parallel")]
    {
        rayon::current_num_threads()
    }
    #[cfg(not(feature = "parallel"))]
    {
        1
    }
}

/// True on a worker of a rayon pool of several threads, outside a [`serial`] section: only
/// there do the blocks fork. A call from outside a pool runs the same tree in order (each fork
/// would otherwise wake the pool from outside, ~10 µs): wrap a run in [`install`] to use the
/// threads.
#[inline]
pub fn in_pool() -> bool {
    #[cfg(feature = "parallel")]
    {
        !SERIAL.with(std::cell::Cell::get)
            && rayon::current_thread_index().is_some()
            && rayon::current_num_threads() > 1
    }
    #[cfg(not(feature = "parallel"))]
    {
        false
    }
}

#[cfg(feature = "parallel")]
thread_local! {
    /// Set inside [`serial`]: the regions run their fixed trees in order on this thread.
    static SERIAL: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Run `op` with every region inside it in order on the calling thread: for stages whose
/// regions are too short to pay for waking the pool (a fork that finds the workers asleep
/// costs ~10 µs; a PCG iteration on the 61 × 85 lattice of Fig. 5 is ~15 µs of work split
/// into three regions). The trees, and so the bits, are the same as on a pool.
pub fn serial<R>(op: impl FnOnce() -> R) -> R {
    #[cfg(feature = "parallel")]
    {
        struct Restore(bool);
        impl Drop for Restore {
            fn drop(&mut self) {
                SERIAL.with(|s| s.set(self.0));
            }
        }
        let _restore = Restore(SERIAL.with(|s| s.replace(true)));
        op()
    }
    #[cfg(not(feature = "parallel"))]
    {
        op()
    }
}

/// [`serial`] if `work < min_work` (both in the caller's unit: nodes, grains), else `op` as is.
#[inline]
pub fn serial_below<R>(work: usize, min_work: usize, op: impl FnOnce() -> R) -> R {
    if work < min_work { serial(op) } else { op() }
}

/// Build the global pool once with `threads` workers (`None`: one per core). Without the
/// `parallel` feature every run has one thread and this only checks the number.
pub fn init_threads(threads: Option<usize>) -> Result<(), String> {
    if threads == Some(0) {
        return Err("--threads = 0: must be at least 1".into());
    }
    #[cfg(feature = "parallel")]
    {
        let mut pool = rayon::ThreadPoolBuilder::new();
        if let Some(n) = threads {
            pool = pool.num_threads(n);
        }
        pool.build_global().map_err(|e| format!("cannot start the thread pool: {e}"))
    }
    #[cfg(not(feature = "parallel"))]
    {
        Ok(())
    }
}

/// Run `op` on a worker of the global pool (so that the parallel regions inside it fork
/// directly instead of each waking the pool from outside), or in place without `parallel`.
pub fn install<R: Send>(op: impl FnOnce() -> R + Send) -> R {
    #[cfg(feature = "parallel")]
    {
        rayon::scope(|_| op())
    }
    #[cfg(not(feature = "parallel"))]
    {
        op()
    }
}

/// Call `f(b, piece_b)` for the blocks `b` of `start` (block `b` covers the indices
/// `start[b]..start[b + 1]`; `data` starts at `start[0]`) and combine the results up the fixed
/// tree (see the module docs). `start` must be ascending with at least two entries.
#[inline]
pub fn over<S, R, F, C>(start: &[usize], data: S, f: &F, combine: &C) -> R
where
    S: Split,
    R: Send,
    F: Fn(usize, S) -> R + Sync,
    C: Fn(R, R) -> R + Sync,
{
    let blocks = start.len() - 1;
    let parallel = blocks > 1 && in_pool();
    tree(&|b| start[b], 0, blocks, data, f, combine, parallel)
}

/// [`over`] for the fixed chunks of `chunk` items of a range of `n` items (chunk `c` covers
/// `c·chunk .. min((c + 1)·chunk, n)`; one empty chunk if `n = 0`), without a start array:
/// the grain- and pair-parallel passes. `f(c, piece)` gets the chunk's index; its items start
/// at `c·chunk`.
#[inline]
pub fn over_chunks<S, R, F, C>(n: usize, chunk: usize, data: S, f: &F, combine: &C) -> R
where
    S: Split,
    R: Send,
    F: Fn(usize, S) -> R + Sync,
    C: Fn(R, R) -> R + Sync,
{
    let blocks = n.div_ceil(chunk).max(1);
    let parallel = blocks > 1 && in_pool();
    tree(&|c| (c * chunk).min(n), 0, blocks, data, f, combine, parallel)
}

/// Number of chunks [`over_chunks`] cuts `n` items into.
#[inline]
pub fn chunks(n: usize, chunk: usize) -> usize {
    n.div_ceil(chunk).max(1)
}

fn tree<P, S, R, F, C>(start: &P, lo: usize, hi: usize, data: S, f: &F, combine: &C, parallel: bool) -> R
where
    P: Fn(usize) -> usize + Sync,
    S: Split,
    R: Send,
    F: Fn(usize, S) -> R + Sync,
    C: Fn(R, R) -> R + Sync,
{
    if hi - lo == 1 {
        return f(lo, data);
    }
    let mid = (lo + hi) / 2;
    let (a, b) = data.split_at(Cut { blocks: mid - lo, items: start(mid) - start(lo) });
    let (ra, rb) = if parallel {
        join(|| tree(start, lo, mid, a, f, combine, parallel), || tree(start, mid, hi, b, f, combine, parallel))
    } else {
        (tree(start, lo, mid, a, f, combine, false), tree(start, mid, hi, b, f, combine, false))
    };
    combine(ra, rb)
}

#[inline]
fn join<A: Send, B: Send>(a: impl FnOnce() -> A + Send, b: impl FnOnce() -> B + Send) -> (A, B) {
    #[cfg(feature = "parallel")]
    {
        rayon::join(a, b)
    }
    #[cfg(not(feature = "parallel"))]
    {
        (a(), b())
    }
}

/// `over` without a result.
#[inline]
pub fn for_each<S: Split>(start: &[usize], data: S, f: &(impl Fn(usize, S) + Sync)) {
    over(start, data, f, &|(), ()| ());
}

/// [`over_chunks`] without a result.
#[inline]
pub fn for_each_chunk<S: Split>(n: usize, chunk: usize, data: S, f: &(impl Fn(usize, S) + Sync)) {
    over_chunks(n, chunk, data, f, &|(), ()| ());
}

/// `over` summing one `f64` per block in the tree's fixed order.
#[inline]
pub fn sum<S: Split>(start: &[usize], data: S, f: &(impl Fn(usize, S) -> f64 + Sync)) -> f64 {
    over(start, data, f, &|a, b| a + b)
}

/// `over` summing `N` numbers per block, entry by entry, in the tree's fixed order.
#[inline]
pub fn sums<S: Split, const N: usize>(
    start: &[usize],
    data: S,
    f: &(impl Fn(usize, S) -> [f64; N] + Sync),
) -> [f64; N] {
    over(start, data, f, &|a: [f64; N], b: [f64; N]| std::array::from_fn(|i| a[i] + b[i]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pieces_and_tree_sum() {
        let start = [0usize, 3, 4, 9, 10];
        let mut v = vec![0usize; 10];
        for_each(&start, v.as_mut_slice(), &|b, piece: &mut [usize]| piece.fill(b));
        assert_eq!(v, [0, 0, 0, 1, 2, 2, 2, 2, 2, 3]);
        // ((0 + 1) + (2 + 3)) whatever the threads
        let s = sum(&start, (), &|b, ()| [1e16, 1.0, -1e16, 1.0][b]);
        assert_eq!(s.to_bits(), ((1e16 + 1.0) + (-1e16 + 1.0f64)).to_bits());
    }

    #[test]
    fn serial_sections_nest_and_restore() {
        assert!(!in_pool()); // off a pool
        serial(|| {
            assert!(!in_pool());
            serial(|| assert!(!in_pool()));
            assert!(!in_pool());
        });
        #[cfg(feature = "parallel")]
        {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
            pool.install(|| {
                assert!(in_pool());
                serial_below(10, 100, || assert!(!in_pool()));
                assert!(in_pool(), "restored after the section");
                serial_below(100, 100, || assert!(in_pool()));
                // a panic inside a section restores the flag too
                let r = std::panic::catch_unwind(|| serial(|| panic!("inside")));
                assert!(r.is_err());
                assert!(in_pool());
            });
        }
    }

    #[test]
    fn chunks_cover_the_items() {
        let mut v = vec![0usize; 10];
        for_each_chunk(10, 4, v.as_mut_slice(), &|c, piece: &mut [usize]| piece.fill(c));
        assert_eq!(v, [0, 0, 0, 0, 1, 1, 1, 1, 2, 2]);
        assert_eq!(chunks(10, 4), 3);
        assert_eq!(over_chunks(0, 4, (), &|c, ()| c + 1, &|a, b| a + b), 1);
    }

    #[test]
    fn rows_split_follow_row_pointers() {
        let ptr = [0usize, 2, 5, 6];
        let mut val = [0u8; 6];
        let start = [0usize, 1, 3];
        for_each(&start, Rows { ptr: &ptr, val: &mut val }, &|b, r: Rows<'_, u8>| r.val.fill(b as u8 + 1));
        assert_eq!(val, [1, 1, 2, 2, 2, 2]);
    }
}
