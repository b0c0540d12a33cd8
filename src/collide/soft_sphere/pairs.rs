//! The soft-sphere pair list: a cell sort, a half Verlet list in CSR form, per-pair
//! constants and tangential history, and a block partition for deterministic parallel force
//! accumulation.
//!
//! * **Cells**: the grains sorted into cells of side ≥ `2 r_max + skin`
//!   ([`crate::neighbors::CellList`], binned by [`Binning::Inverse`]); the resulting cell
//!   order is also the permutation used to reorder the grains for locality.
//! * **Pairs**: for grain `i`, every `j > i` in the `3^D` surrounding cells with
//!   `|x_j − x_i| < r_i + r_j + skin` (minimum image), stored as `nbr[start[i]..start[i+1]]`.
//!   Valid until some grain has moved `skin / 2` from where it was at the build.
//! * **Per pair**: the dashpot prefactor `c(r) √(m* k)` (one square root per pair per build
//!   rather than per contact per sub-step) and, with friction, the tangential spring
//!   elongation `ξ`. `ξ` survives a rebuild and a reordering: before the rebuild the non-zero
//!   `ξ` are saved keyed by the stable grain ids `(min id, max id)`, and looked up after.
//! * **Blocks**: contiguous grain ranges `[b_k, b_{k+1})` such that every pair whose first
//!   grain is in block `k` has its second grain before `b_{k+2}`. Even blocks therefore write
//!   to disjoint force ranges and can run concurrently, then odd blocks: the force sum on each
//!   grain is done in one fixed order whatever the number of threads.

use crate::domain::Domain;
use crate::neighbors::{Binning, CellList};
use crate::space::Vector;

/// The half Verlet list of the soft-sphere backend (see the module docs): the candidate pairs
/// `i < j` with `|x_j − x_i| < r_i + r_j + skin` at the build, their per-pair state, the wall
/// candidates and the block partition of the force pass.
#[derive(Clone, Debug, Default)]
pub struct PairList<const D: usize> {
    /// The Verlet skin `s` added to `r_i + r_j` (a length, > 0).
    pub skin: f64,
    /// The grains by cell ([`Binning::Inverse`]), sorted by [`Self::sort_cells`].
    cells: Cells<D>,
    /// Row offsets: the partners of grain `i` are `nbr[start[i]..start[i + 1]]`.
    pub start: Vec<u32>,
    /// The partners `j > i` of every row, in the order the cells around `i` were searched
    /// (the order the force pass sums them in).
    pub nbr: Vec<u32>,
    /// Per pair: its first grain (the row of `start`), derived from `start` (not saved).
    pub owner: Vec<u32>,
    /// Per pair: scratch of the force pass (the pairs its candidate test keeps; not saved).
    pub keep: Vec<u32>,
    /// Per pair: the dashpot prefactor `c(θ) √(m* k)` of (M21)/(M22) (`docs/model.md` §11),
    /// `γ = c √(m* k)` with `c` calibrated at the pair's sub-step `θ`.
    pub damp: Vec<f64>,
    /// Per pair (with friction; empty without): the tangential spring elongation `ξ`.
    pub hist: Vec<Vector<D>>,
    /// Per pair: 1 if the pair was in contact at the last force pass (the linear law's edge
    /// treatment). Carried over a rebuild by looking each new pair up in the old list.
    pub touch: Vec<u8>,
    /// Per pair: the flags the running force pass writes (scratch, not saved), swapped with
    /// `touch` when the pass is complete ([`Self::swap_touch`]).
    pub touch_new: Vec<u8>,
    old_start: Vec<u32>,
    old_nbr: Vec<u32>,
    old_touch: Vec<u8>,
    old_damp: Vec<f64>,
    /// Block boundaries `b_0 = 0 < b_1 < … = n`: every pair whose first grain is in block
    /// `k` has its second before `b_{k+2}` (even blocks, then odd ones, write disjoint grains).
    pub blocks: Vec<u32>,
    /// Grains within `skin` of a wall at the build, one entry `8 i + 2 axis + side` per grain
    /// and wall (ascending), and their split by block: `walls[wall_start[b]..wall_start[b+1]]`
    /// are the wall candidates of block `b`.
    pub walls: Vec<u32>,
    /// Per block: where its wall candidates start in `walls` (one entry more than blocks).
    pub wall_start: Vec<u32>,
    ref_pos: Vec<Vector<D>>,
    saved: Vec<(u64, Vector<D>)>,
    /// Scratch of a build: the chunks' shares (not saved).
    parts: Vec<Part>,
    /// Builds so far (the reordering schedule counts them).
    pub builds: u64,
}

/// The list's cells: a [`CellList`] binned by [`Binning::Inverse`], checkpointed in the layout
/// the list has always written ([`CellList::save_inverse`]).
#[derive(Clone, Debug, Default)]
struct Cells<const D: usize>(CellList<D>);

impl<const D: usize> crate::persist::Codec for Cells<D> {
    fn encode(&self, e: &mut crate::persist::Encoder) {
        self.0.save_inverse(e);
    }
    fn decode(d: &mut crate::persist::Decoder<'_>) -> Result<Self, crate::persist::DecodeError> {
        let mut c = CellList::new();
        c.load_inverse(d)?;
        Ok(Self(c))
    }
}

/// Grains per chunk of rows of a list build (the unit of its parallel work; fixed, so the
/// list does not depend on the number of threads).
const BUILD_CHUNK: usize = 1024;

/// One chunk's share of a list build (scratch, not saved): per row its pair count, the pairs
/// with their touch flags and dashpot prefactors, and the wall candidates.
#[derive(Clone, Debug, Default)]
struct Part {
    len: Vec<u32>,
    nbr: Vec<u32>,
    touch: Vec<u8>,
    damp: Vec<f64>,
    walls: Vec<u32>,
}

/// `f(c, part_c)` for every chunk, in parallel with the `parallel` feature on a pool of
/// several threads.
fn each_part(parts: &mut [Part], f: impl Fn(usize, &mut Part) + Sync + Send) {
    #[cfg(feature = "parallel")]
    if rayon::current_num_threads() > 1 && parts.len() > 1 {
        use rayon::prelude::*;
        parts.par_iter_mut().enumerate().with_max_len(1).for_each(|(c, p)| f(c, p));
        return;
    }
    for (c, p) in parts.iter_mut().enumerate() {
        f(c, p);
    }
}

/// The wall-candidate entry of grain `i` and the wall `(axis, side)`.
#[inline(always)]
fn wall_entry(i: usize, axis: usize, side: usize) -> u32 {
    ((i as u32) << 3) | (2 * axis + side) as u32
}

#[inline(always)]
fn key(a: u32, b: u32) -> u64 {
    let (lo, hi) = if a < b { (a, b) } else { (b, a) };
    ((lo as u64) << 32) | hi as u64
}

impl<const D: usize> PairList<D> {
    /// An empty list with the skin `skin`; built by [`Self::sort_cells`] and [`Self::build`].
    pub fn new(skin: f64) -> Self {
        Self { skin, ..Default::default() }
    }

    /// Reference positions of the last build.
    #[inline]
    pub fn ref_pos(&self) -> &[Vector<D>] {
        &self.ref_pos
    }

    /// Number of candidate pairs.
    pub fn len(&self) -> usize {
        self.nbr.len()
    }

    /// Sort grains into cells of side ≥ `cutoff`; fills [`order`](Self::order).
    pub fn sort_cells(&mut self, domain: &Domain<D>, pos: &[Vector<D>], cutoff: f64) {
        self.cells.0.build_binned(domain, pos, cutoff, Binning::Inverse);
    }

    /// The grains in cell order (of the last [`Self::sort_cells`]): the permutation a
    /// reordering for locality applies.
    pub fn order(&self) -> &[u32] {
        self.cells.0.order()
    }

    /// Save the non-zero tangential history keyed by grain ids (call before a rebuild).
    pub fn save_history(&mut self, ids: &[u32]) {
        self.saved.clear();
        if self.hist.len() != self.nbr.len() {
            return;
        }
        for i in 0..self.start.len().saturating_sub(1) {
            for p in self.start[i] as usize..self.start[i + 1] as usize {
                let h = self.hist[p];
                if h != Vector::<D>::zeros() {
                    self.saved.push((key(ids[i], ids[self.nbr[p] as usize]), h));
                }
            }
        }
        self.saved.sort_unstable_by_key(|e| e.0);
    }

    /// Build the pair list from the cells of the last [`sort_cells`](Self::sort_cells) call.
    /// `damp_of(i, j)` gives the per-pair dashpot prefactor of a pair new to the list; with
    /// `history` the saved tangential history is restored by `ids`. `prev[i]` is grain `i`'s
    /// index in the previous list (`None`: the same order), used to carry the touch flags and
    /// the dashpot prefactors of the pairs already in it over (with `keep_damp` only those of
    /// the pairs in contact, set at the contact's start; the others are `damp_of`'s).
    #[allow(clippy::too_many_arguments)]
    pub fn build(
        &mut self,
        domain: &Domain<D>,
        pos: &[Vector<D>],
        radius: &[f64],
        ids: &[u32],
        history: bool,
        block_target: usize,
        prev: Option<&[u32]>,
        keep_damp: bool,
        damp_of: impl Fn(usize, usize) -> f64 + Sync,
    ) {
        let n = pos.len();
        std::mem::swap(&mut self.start, &mut self.old_start);
        std::mem::swap(&mut self.nbr, &mut self.old_nbr);
        std::mem::swap(&mut self.touch, &mut self.old_touch);
        std::mem::swap(&mut self.damp, &mut self.old_damp);
        // The touch flags and the dashpot prefactors of the pairs already in the old list are
        // carried over (the prefactor is a function of the two masses and the sub-step, so the
        // copy has the bits a new evaluation would give; with `keep_damp` a contact's own is
        // kept), the others computed.
        let carry = self.old_start.len() == n + 1
            && self.old_touch.len() == self.old_nbr.len()
            && self.old_damp.len() == self.old_nbr.len();
        // Rows in fixed chunks of BUILD_CHUNK grains (in parallel with the `parallel` feature),
        // joined in chunk order: the list is the same for any number of threads.
        let mut parts = std::mem::take(&mut self.parts);
        parts.resize_with(n.div_ceil(BUILD_CHUNK), Part::default);
        {
            let this = &*self;
            let rows = |c: usize| c * BUILD_CHUNK..((c + 1) * BUILD_CHUNK).min(n);
            each_part(&mut parts, |c, part| {
                this.search_rows(rows(c), domain, pos, radius, carry.then_some(prev), keep_damp, &damp_of, part)
            });
        }
        self.start.clear();
        self.nbr.clear();
        self.touch.clear();
        self.damp.clear();
        self.owner.clear();
        self.walls.clear();
        self.start.push(0);
        let mut i = 0u32;
        for part in &parts {
            for &len in &part.len {
                self.start.push(self.start[i as usize] + len);
                self.owner.extend(std::iter::repeat_n(i, len as usize));
                i += 1;
            }
            self.nbr.extend_from_slice(&part.nbr);
            self.touch.extend_from_slice(&part.touch);
            self.damp.extend_from_slice(&part.damp);
            self.walls.extend_from_slice(&part.walls);
        }
        self.parts = parts;
        self.keep.clear();
        self.keep.resize(self.nbr.len(), 0);
        self.hist.clear();
        if history {
            self.hist.resize(self.nbr.len(), Vector::zeros());
            if !self.saved.is_empty() {
                for i in 0..n {
                    for p in self.start[i] as usize..self.start[i + 1] as usize {
                        let k = key(ids[i], ids[self.nbr[p] as usize]);
                        if let Ok(s) = self.saved.binary_search_by_key(&k, |e| e.0) {
                            self.hist[p] = self.saved[s].1;
                        }
                    }
                }
            }
        }
        self.make_blocks(n, block_target);
        self.wall_start.clear();
        for &b in &self.blocks {
            self.wall_start.push(self.walls.partition_point(|&w| w >> 3 < b) as u32);
        }
        self.ref_pos.clear();
        self.ref_pos.extend_from_slice(pos);
        self.builds += 1;
    }

    /// The pairs, their carried-over touch flags and dashpot prefactors, and the wall
    /// candidates of the grains `rows`, into `part` (row by row, as [`Self::build`] lists them).
    /// `carry = Some(prev)`: the old list is there to carry from (`prev` as in `build`).
    #[allow(clippy::too_many_arguments)]
    fn search_rows(
        &self,
        rows: std::ops::Range<usize>,
        domain: &Domain<D>,
        pos: &[Vector<D>],
        radius: &[f64],
        carry: Option<Option<&[u32]>>,
        keep_damp: bool,
        damp_of: &(impl Fn(usize, usize) -> f64 + Sync),
        part: &mut Part,
    ) {
        part.len.clear();
        part.nbr.clear();
        part.touch.clear();
        part.damp.clear();
        part.walls.clear();
        let skin = self.skin;
        for i in rows.clone() {
            let before = part.nbr.len();
            let xi = &pos[i];
            let ri = radius[i];
            self.cells.0.for_each_cell_around(domain, xi, |cell| {
                // a cell lists its grains in ascending order (a stable sort): the later ones
                // are a tail
                let later = cell.partition_point(|&j| j as usize <= i);
                for &j in &cell[later..] {
                    let ju = j as usize;
                    let reach = ri + radius[ju] + skin;
                    if domain.delta(xi, &pos[ju]).norm_squared() < reach * reach {
                        part.nbr.push(j);
                    }
                }
            });
            part.len.push((part.nbr.len() - before) as u32);
        }
        let mut p = 0;
        for (row, i) in rows.clone().enumerate() {
            for _ in 0..part.len[row] {
                let j = part.nbr[p] as usize;
                p += 1;
                let (mut touch, mut damp) = (0, None);
                if let Some(prev) = carry {
                    let old = |i: usize| prev.map_or(i, |q| q[i] as usize);
                    let (oi, oj) = (old(i), old(j));
                    let (a, b) = if oi < oj { (oi, oj) } else { (oj, oi) };
                    let row = self.old_start[a] as usize..self.old_start[a + 1] as usize;
                    if let Some(q) = self.old_nbr[row.clone()].iter().position(|&x| x as usize == b) {
                        let q = row.start + q;
                        touch = self.old_touch[q];
                        if !keep_damp || touch != 0 {
                            damp = Some(self.old_damp[q]);
                        }
                    }
                }
                part.touch.push(touch);
                part.damp.push(damp.unwrap_or_else(|| damp_of(i, j)));
            }
        }
        for i in rows {
            let (x, r) = (&pos[i], radius[i]);
            for k in (0..D).filter(|&k| !domain.periodic[k]) {
                if x[k] - r < skin {
                    part.walls.push(wall_entry(i, k, 0));
                }
                if domain.size[k] - x[k] - r < skin {
                    part.walls.push(wall_entry(i, k, 1));
                }
            }
        }
    }

    /// `owner` from `start`, and the scratch `keep` sized to the pairs.
    fn fill_owner(&mut self) {
        self.owner.clear();
        for i in 0..self.start.len().saturating_sub(1) {
            let len = (self.start[i + 1] - self.start[i]) as usize;
            self.owner.extend(std::iter::repeat_n(i as u32, len));
        }
        self.keep.clear();
        self.keep.resize(self.nbr.len(), 0);
    }

    /// Greedy block partition: blocks of at least `target` grains, each extended so that the
    /// pairs of the previous block end inside it.
    fn make_blocks(&mut self, n: usize, target: usize) {
        self.blocks.clear();
        self.blocks.push(0);
        let (mut s, mut need) = (0usize, 0usize);
        while s < n {
            let e = (s + target.max(1)).max(need).min(n);
            need = e;
            for i in s..e {
                let (a, b) = (self.start[i] as usize, self.start[i + 1] as usize);
                for &j in &self.nbr[a..b] {
                    need = need.max(j as usize + 1);
                }
            }
            self.blocks.push(e as u32);
            s = e;
        }
    }

    /// The force pass is complete: its flags become the last pass's.
    pub fn swap_touch(&mut self) {
        std::mem::swap(&mut self.touch, &mut self.touch_new);
    }

    /// Size the scratch flags of a force pass to the pairs.
    pub fn size_touch_new(&mut self) {
        self.touch_new.resize(self.nbr.len(), 0);
    }

    /// Number of blocks.
    pub fn num_blocks(&self) -> usize {
        self.blocks.len().saturating_sub(1)
    }

    /// Largest index distance `j − i` over the pairs (a measure of locality).
    pub fn span(&self) -> usize {
        let mut s = 0;
        for i in 0..self.start.len().saturating_sub(1) {
            for &j in &self.nbr[self.start[i] as usize..self.start[i + 1] as usize] {
                s = s.max(j as usize - i);
            }
        }
        s
    }
}

impl<const D: usize> PairList<D> {
    crate::persist::persisted!(
        skin, cells, start, nbr, damp, hist, touch, blocks, walls, wall_start, ref_pos, saved, builds
    );

    /// Checkpoint: the whole list, tangential history included.
    pub(crate) fn save_state(&self, e: &mut crate::persist::Encoder) {
        self.save_fields(e);
    }
    /// Restore, checked against the scene's grain count (see [`crate::persist`]). The force
    /// kernels run unchecked and in parallel over blocks on the strength of these invariants,
    /// so all of them are checked: a CSR list of pairs `i < j < n`, one dashpot and touch flag
    /// per pair, a block partition of `0..n` whose pairs end inside the next block, wall
    /// candidates ascending and split by block, one reference position per grain. The cell
    /// arrays and the saved history are rebuilt before every use and need no check.
    pub(crate) fn load_state(
        &mut self,
        d: &mut crate::persist::Decoder<'_>,
    ) -> Result<(), crate::persist::DecodeError> {
        let n = d.grains("the soft-sphere pair list")?;
        let mut l = Self::new(self.skin);
        l.load_fields(d)?;
        if l.skin.to_bits() != self.skin.to_bits() {
            return Err(crate::persist::DecodeError::Value {
                what: "the soft-sphere skin",
                reason: format!("the checkpoint has {:e}, the scene gives {:e}", l.skin, self.skin),
            });
        }
        l.check_loaded(n)?;
        l.fill_owner();
        *self = l;
        Ok(())
    }

    fn check_loaded(&self, n: usize) -> Result<(), crate::persist::DecodeError> {
        use crate::persist::{DecodeError, check_csr, check_finite, check_len};
        let value = |what, reason: &str| Err(DecodeError::Value { what, reason: reason.into() });
        if self.start.is_empty() {
            // never built: the next step builds it
            if !(self.nbr.is_empty() && self.blocks.is_empty() && self.walls.is_empty() && self.wall_start.is_empty()) {
                return value("the soft-sphere pair list", "pairs without an offset table");
            }
            return Ok(());
        }
        check_csr("the soft-sphere pair offsets", &self.start, n, self.nbr.len())?;
        for i in 0..n {
            for &j in &self.nbr[self.start[i] as usize..self.start[i + 1] as usize] {
                if !(j as usize > i && (j as usize) < n) {
                    return Err(DecodeError::Index { what: "the soft-sphere pairs", index: j as u64, bound: n as u64 });
                }
            }
        }
        check_len("the soft-sphere pair dashpots", self.damp.len(), self.nbr.len())?;
        check_len("the soft-sphere pair contact flags", self.touch.len(), self.nbr.len())?;
        // the candidate test adds them to a count of kept pairs
        if self.touch.iter().any(|&t| t > 1) {
            return value("the soft-sphere pair contact flags", "a flag is not 0 or 1");
        }
        if !self.hist.is_empty() {
            check_len("the soft-sphere tangential history", self.hist.len(), self.nbr.len())?;
        }
        let b = &self.blocks;
        if b.len() < 2 || b[0] != 0 || b[b.len() - 1] as usize != n || b.windows(2).any(|w| w[0] >= w[1]) {
            return value("the soft-sphere blocks", "not a partition of the grains into ascending blocks");
        }
        let nb = b.len() - 1;
        for k in 0..nb {
            let end = b[(k + 2).min(nb)] as usize;
            let last = self.start[b[k + 1] as usize] as usize;
            if self.nbr[self.start[b[k] as usize] as usize..last].iter().any(|&j| j as usize >= end) {
                return value("the soft-sphere blocks", "a pair reaches past the next block");
            }
        }
        if let Some(&w) = self.walls.iter().find(|&&w| (w >> 3) as usize >= n || (w & 7) as usize >= 2 * D) {
            return Err(DecodeError::Index {
                what: "the soft-sphere wall candidates",
                index: w as u64,
                bound: 8 * n as u64,
            });
        }
        if self.walls.windows(2).any(|w| w[0] >= w[1]) {
            return value("the soft-sphere wall candidates", "not ascending");
        }
        check_len("the soft-sphere wall split", self.wall_start.len(), b.len())?;
        for (k, &w) in self.wall_start.iter().enumerate() {
            if w as usize != self.walls.partition_point(|&g| g >> 3 < b[k]) {
                return value("the soft-sphere wall split", "does not split the wall candidates by block");
            }
        }
        check_len("the soft-sphere reference positions", self.ref_pos.len(), n)?;
        check_finite("the soft-sphere reference positions", self.ref_pos.iter().flat_map(|x| x.iter()))?;
        check_finite("the soft-sphere pair dashpots", self.damp.iter())?;
        Ok(())
    }
}
