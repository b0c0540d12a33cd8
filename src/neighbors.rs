//! Neighbour search: a cell list (counting sort of grains into cubic cells) and a Verlet
//! list of candidate pairs built from it, rebuilt only when some grain has moved more than
//! half the skin since the last build. Nothing here is O(N²); no allocation once the
//! buffers have grown to the problem size.

use crate::domain::Domain;
use crate::space::{Vector, stencil_len};

/// How [`CellList`] puts a coordinate into a cell of side `ℓ = L / n` (`n` cells over the box
/// length `L`): `⌊x / ℓ⌋` or `⌊x · (n / L)⌋`. Both are cell lists of that side, but the two
/// quotients can differ in their last bit, and so put a grain lying on a cell face into
/// different cells: the order of the grains, and so of the pairs and of a reordering by cell,
/// depend on it. Each backend keeps the one its outputs were made with.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Binning {
    /// `⌊x / ℓ⌋` (the time-of-contact lists).
    #[default]
    Length,
    /// `⌊x · (n / L)⌋`, one multiplication (the soft-sphere pair list).
    Inverse,
}

/// Grains sorted into cells of side ≥ `cutoff`.
#[derive(Clone, Debug)]
pub struct CellList<const D: usize> {
    dims: [usize; D],
    /// Per axis: the cell length `ℓ` ([`Binning::Length`]) or its inverse `n / L`
    /// ([`Binning::Inverse`]).
    bin: [f64; D],
    binning: Binning,
    /// `start[c]..start[c+1]` indexes `order` for the grains in cell `c`.
    start: Vec<u32>,
    /// Grain indices sorted by cell (ascending within a cell: the sort is stable).
    order: Vec<u32>,
    cell_of: Vec<u32>,
    /// Linear offsets of the half stencil (self excluded), resolved per cell at query time.
    half: Vec<[i32; D]>,
}

impl<const D: usize> Default for CellList<D> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const D: usize> CellList<D> {
    /// An empty list (one cell); [`Self::build`] sizes it.
    pub fn new() -> Self {
        Self {
            dims: [1; D],
            bin: [1.0; D],
            binning: Binning::Length,
            start: Vec::new(),
            order: Vec::new(),
            cell_of: Vec::new(),
            half: Vec::new(),
        }
    }

    /// Sort `pos` into cells of side at least `cutoff` ([`Binning::Length`]).
    pub fn build(&mut self, domain: &Domain<D>, pos: &[Vector<D>], cutoff: f64) {
        self.build_binned(domain, pos, cutoff, Binning::Length);
    }

    /// Sort `pos` into cells of side at least `cutoff`, binned by `binning`: a stable counting
    /// sort, O(n + cells).
    pub fn build_binned(&mut self, domain: &Domain<D>, pos: &[Vector<D>], cutoff: f64, binning: Binning) {
        self.binning = binning;
        let mut ncell = 1usize;
        for d in 0..D {
            let mut n = ((domain.size[d] / cutoff).floor() as usize).max(1);
            if domain.periodic[d] && n < 3 {
                n = 1;
            }
            self.dims[d] = n;
            self.bin[d] = match binning {
                Binning::Length => domain.size[d] / n as f64,
                Binning::Inverse => n as f64 / domain.size[d],
            };
            ncell *= n;
        }
        if self.half.is_empty() {
            for s in 0..stencil_len::<D>() {
                let mut off = [0i32; D];
                let mut t = s;
                for o in off.iter_mut() {
                    *o = (t % 3) as i32 - 1;
                    t /= 3;
                }
                // Keep offsets whose last non-zero component is positive: one of each ±pair.
                if let Some(&last) = off.iter().rev().find(|&&o| o != 0) {
                    if last > 0 {
                        self.half.push(off);
                    }
                }
            }
        }
        let n = pos.len();
        self.cell_of.resize(n, 0);
        self.start.clear();
        self.start.resize(ncell + 1, 0);
        for (i, x) in pos.iter().enumerate() {
            let c = self.cell_index(x);
            self.cell_of[i] = c as u32;
            self.start[c + 1] += 1;
        }
        for c in 0..ncell {
            self.start[c + 1] += self.start[c];
        }
        self.order.resize(n, 0);
        // Fill using a running cursor stored temporarily in `start` shifted by one.
        for i in 0..n {
            let c = self.cell_of[i] as usize;
            let k = self.start[c];
            self.order[k as usize] = i as u32;
            self.start[c] += 1;
        }
        for c in (1..=ncell).rev() {
            self.start[c] = self.start[c - 1];
        }
        self.start[0] = 0;
    }

    #[inline(always)]
    fn cell_coord(&self, x: &Vector<D>) -> [usize; D] {
        let mut c = [0usize; D];
        for d in 0..D {
            let k = match self.binning {
                Binning::Length => x[d] / self.bin[d],
                Binning::Inverse => x[d] * self.bin[d],
            }
            .floor();
            c[d] = (k.max(0.0) as usize).min(self.dims[d] - 1);
        }
        c
    }

    #[inline(always)]
    fn linear(&self, c: &[usize; D]) -> usize {
        let mut idx = 0;
        for d in (0..D).rev() {
            idx = idx * self.dims[d] + c[d];
        }
        idx
    }

    #[inline(always)]
    fn cell_index(&self, x: &Vector<D>) -> usize {
        self.linear(&self.cell_coord(x))
    }

    /// Grains in cell order (good memory locality for a later reordering).
    pub fn order(&self) -> &[u32] {
        &self.order
    }

    /// Call `f(cell)` with the grains of each cell of the `3^D` stencil around the cell of `x`
    /// (that cell included), in the stencil's order (offsets `-1, 0, 1` on each axis, axis 0
    /// fastest), each cell's grains ascending. An axis of one cell gives its offset 0 only; a
    /// periodic axis wraps, a walled one ends. No cell is visited twice (a periodic axis has
    /// one cell or at least three).
    #[inline]
    pub fn for_each_cell_around(&self, domain: &Domain<D>, x: &Vector<D>, mut f: impl FnMut(&[u32])) {
        let ci = self.cell_coord(x);
        'stencil: for s in 0..stencil_len::<D>() {
            let mut nb = [0usize; D];
            let mut t = s;
            for d in 0..D {
                let off = (t % 3) as i64 - 1;
                t /= 3;
                let nd = self.dims[d] as i64;
                if nd == 1 {
                    if off != 0 {
                        continue 'stencil;
                    }
                    nb[d] = 0;
                    continue;
                }
                let v = ci[d] as i64 + off;
                nb[d] = if v < 0 || v >= nd {
                    if !domain.periodic[d] {
                        continue 'stencil;
                    }
                    v.rem_euclid(nd) as usize
                } else {
                    v as usize
                };
            }
            let c = self.linear(&nb);
            f(&self.order[self.start[c] as usize..self.start[c + 1] as usize]);
        }
    }

    /// Call `f(i, j)` once for every unordered pair of grains in the same or adjacent cells.
    #[inline]
    pub fn for_each_candidate(&self, domain: &Domain<D>, mut f: impl FnMut(u32, u32)) {
        let ncell = self.start.len() - 1;
        let mut coord = [0usize; D];
        for c in 0..ncell {
            let a = &self.order[self.start[c] as usize..self.start[c + 1] as usize];
            for (k, &i) in a.iter().enumerate() {
                for &j in &a[k + 1..] {
                    f(i, j);
                }
            }
            'stencil: for off in &self.half {
                let mut nb = [0usize; D];
                for d in 0..D {
                    let v = coord[d] as i64 + off[d] as i64;
                    let n = self.dims[d] as i64;
                    if v < 0 || v >= n {
                        if !domain.periodic[d] || n == 1 {
                            continue 'stencil;
                        }
                        nb[d] = v.rem_euclid(n) as usize;
                    } else {
                        nb[d] = v as usize;
                    }
                    if n == 1 && off[d] != 0 {
                        continue 'stencil;
                    }
                }
                let cn = self.linear(&nb);
                let b = &self.order[self.start[cn] as usize..self.start[cn + 1] as usize];
                for &i in a {
                    for &j in b {
                        f(i, j);
                    }
                }
            }
            // advance the coordinate of cell c+1 (axis 0 fastest)
            for d in 0..D {
                coord[d] += 1;
                if coord[d] < self.dims[d] {
                    break;
                }
                coord[d] = 0;
            }
        }
    }
}

/// Verlet list: candidate pairs within `r_i + r_j + skin`, valid until some grain has moved
/// more than `skin / 2` since the build.
#[derive(Clone, Debug)]
pub struct VerletList<const D: usize> {
    /// The skin added to `r_i + r_j` (lattice units l).
    pub skin: f64,
    cells: CellList<D>,
    pairs: Vec<[u32; 2]>,
    ref_pos: Vec<Vector<D>>,
    builds: u64,
}

impl<const D: usize> VerletList<D> {
    /// An empty list with `skin`; built at the first [`update`](Self::update).
    pub fn new(skin: f64) -> Self {
        Self { skin, cells: CellList::new(), pairs: Vec::new(), ref_pos: Vec::new(), builds: 0 }
    }

    /// Candidate pairs of the last build.
    #[inline]
    pub fn pairs(&self) -> &[[u32; 2]] {
        &self.pairs
    }

    /// Builds so far.
    pub fn builds(&self) -> u64 {
        self.builds
    }

    /// The list was built for `n` grains and not invalidated since: every pair closer than the
    /// skin is in it.
    pub fn is_built_for(&self, n: usize) -> bool {
        self.ref_pos.len() == n && n > 0
    }

    /// The cell list of the last build.
    pub fn cells(&self) -> &CellList<D> {
        &self.cells
    }

    /// Force a rebuild at the next [`update`](Self::update).
    pub fn invalidate(&mut self) {
        self.ref_pos.clear();
    }

    /// Rebuild if needed; returns true if it rebuilt.
    pub fn update(&mut self, domain: &Domain<D>, pos: &[Vector<D>], radius: &[f64], max_radius: f64) -> bool {
        if self.ref_pos.len() == pos.len() && !self.moved_too_far(domain, pos) {
            return false;
        }
        self.build(domain, pos, radius, max_radius);
        true
    }

    /// As [`update`](Self::update), checking only the grains `movers` for displacement: the
    /// caller guarantees that no other grain moved since the last build (sleepers).
    pub fn update_movers(&mut self, domain: &Domain<D>, pos: &[Vector<D>], radius: &[f64], movers: &[u32]) -> bool {
        if self.ref_pos.len() == pos.len() {
            let far = |&i: &u32| self.left_skin(domain, &self.ref_pos[i as usize], &pos[i as usize]);
            if !movers.iter().any(far) {
                return false;
            }
        }
        self.build(domain, pos, radius, radius.iter().copied().fold(0.0, f64::max));
        true
    }

    /// True if a grain moved more than half the skin since the build: over the fixed grain
    /// chunks (an exact `or`, the same answer on any number of threads).
    /// A grain at `x0` at the last build, now at `x`, has moved more than half the skin.
    #[inline(always)]
    fn left_skin(&self, domain: &Domain<D>, x0: &Vector<D>, x: &Vector<D>) -> bool {
        domain.delta(x0, x).norm_squared() > 0.25 * self.skin * self.skin
    }

    /// True if one of the first `pos.len()` grains moved more than half the skin since the
    /// build (across ranks: the owned grains, which lead the list).
    pub fn left_skin_any(&self, domain: &Domain<D>, pos: &[Vector<D>]) -> bool {
        pos.len() > self.ref_pos.len() || pos.iter().zip(&self.ref_pos).any(|(x, x0)| self.left_skin(domain, x0, x))
    }

    fn moved_too_far(&self, domain: &Domain<D>, pos: &[Vector<D>]) -> bool {
        let chunk = crate::decomp::GRAIN_CHUNK;
        crate::decomp::exec::over_chunks(
            pos.len(),
            chunk,
            (),
            &|c, ()| {
                let (lo, hi) = (c * chunk, ((c + 1) * chunk).min(pos.len()));
                pos[lo..hi].iter().zip(&self.ref_pos[lo..hi]).any(|(x, x0)| self.left_skin(domain, x0, x))
            },
            &|a, b| a || b,
        )
    }

    fn build(&mut self, domain: &Domain<D>, pos: &[Vector<D>], radius: &[f64], max_radius: f64) {
        let cutoff = 2.0 * max_radius + self.skin;
        self.cells.build(domain, pos, cutoff);
        self.pairs.clear();
        let skin = self.skin;
        let pairs = &mut self.pairs;
        self.cells.for_each_candidate(domain, |i, j| {
            let (iu, ju) = (i as usize, j as usize);
            let reach = radius[iu] + radius[ju] + skin;
            if domain.delta(&pos[iu], &pos[ju]).norm_squared() < reach * reach {
                pairs.push(if i < j { [i, j] } else { [j, i] });
            }
        });
        self.ref_pos.clear();
        self.ref_pos.extend_from_slice(pos);
        self.builds += 1;
    }
}

/// Grain → incident items as CSR: `start[g]..start[g + 1]` indexes `items`, which holds, for
/// every grain, the items that touch it in increasing item order. Item `k` touches the grains
/// `ends(k)`; an end `>= n` (a wall) is no grain. `cursor` is scratch. O(n + items), no
/// allocation once the buffers have grown.
pub fn incidence(
    n: usize,
    count: usize,
    ends: impl Fn(usize) -> [u32; 2],
    start: &mut Vec<u32>,
    items: &mut Vec<u32>,
    cursor: &mut Vec<u32>,
) {
    start.clear();
    start.resize(n + 1, 0);
    for k in 0..count {
        for g in ends(k) {
            if (g as usize) < n {
                start[g as usize + 1] += 1;
            }
        }
    }
    for g in 0..n {
        start[g + 1] += start[g];
    }
    items.resize(start[n] as usize, 0);
    cursor.clear();
    cursor.extend_from_slice(&start[..n]);
    for k in 0..count {
        for g in ends(k) {
            if (g as usize) < n {
                let c = &mut cursor[g as usize];
                items[*c as usize] = k as u32;
                *c += 1;
            }
        }
    }
}

use crate::persist::{DecodeError, Decoder, Encoder, check_csr, check_finite, check_indices, check_len};

// checkpointed by the time-of-contact backend (the soft-sphere one keeps its own list)
#[cfg_attr(not(feature = "time-of-contact"), allow(dead_code))]
impl<const D: usize> CellList<D> {
    crate::persist::persisted!(dims, bin, start, order, cell_of, half);

    /// Checkpoint: the whole list (its order is used right after a rebuild).
    pub(crate) fn save_state(&self, e: &mut Encoder) {
        self.save_fields(e);
    }
    /// Restore, checked against the scene's grain count (see [`crate::persist`]): a list never
    /// built is empty; a built one has a cell per `dims`, an offset table over `n` grains, grain
    /// indices `< n`, cell indices `< cells` and a half stencil of unit offsets.
    pub(crate) fn load_state(&mut self, d: &mut Decoder<'_>) -> Result<(), DecodeError> {
        let n = d.grains("the cell list")?;
        let mut c = Self::new();
        c.load_fields(d)?;
        if c.start.is_empty() && c.order.is_empty() && c.cell_of.is_empty() {
            *self = Self { half: c.half, ..Self::new() };
            return self.check_half();
        }
        let mut cells = 1usize;
        for &k in &c.dims {
            cells = cells.checked_mul(k).filter(|_| k > 0).ok_or(DecodeError::Value {
                what: "the cell list's dimensions",
                reason: format!("{:?} is no grid of cells", c.dims),
            })?;
        }
        if c.bin.iter().any(|l| !(l.is_finite() && *l > 0.0)) {
            return Err(DecodeError::Value {
                what: "the cell list's cell lengths",
                reason: "not all finite and > 0".into(),
            });
        }
        check_len("the cell list's grain order", c.order.len(), n)?;
        check_len("the cell list's cell of each grain", c.cell_of.len(), n)?;
        check_csr("the cell list's offsets", &c.start, cells, n)?;
        check_indices("the cell list's grain order", &c.order, n)?;
        check_indices("the cell list's cell of each grain", &c.cell_of, cells)?;
        *self = c;
        self.check_half()
    }

    fn check_half(&self) -> Result<(), DecodeError> {
        if self.half.len() > stencil_len::<D>() || self.half.iter().flatten().any(|o| !(-1..=1).contains(o)) {
            return Err(DecodeError::Value {
                what: "the cell list's stencil",
                reason: "offsets outside -1..=1".into(),
            });
        }
        Ok(())
    }
}

// the soft-sphere pair list's cells, in the layout its checkpoints have always had
#[cfg(feature = "soft-sphere")]
impl<const D: usize> CellList<D> {
    /// Checkpoint in the soft-sphere pair list's layout ([`Binning::Inverse`]): the dimensions
    /// and the inverse cell lengths as lists (empty for a list never built), the offsets, the
    /// grain order and each grain's cell (the stencil is not written).
    pub(crate) fn save_inverse(&self, e: &mut Encoder) {
        use crate::persist::Codec;
        fn list<T: Codec>(v: &[T], e: &mut Encoder) {
            v.len().encode(e);
            v.iter().for_each(|x| x.encode(e));
        }
        let built = !self.start.is_empty();
        list(if built { &self.dims[..] } else { &[] }, e);
        list(if built { &self.bin[..] } else { &[] }, e);
        self.start.encode(e);
        self.order.encode(e);
        self.cell_of.encode(e);
    }

    /// Restore what [`Self::save_inverse`] wrote. The soft-sphere list sorts its cells again
    /// before every use of them, so only the shapes the types need are checked (a dimension and
    /// an inverse length per axis, or none).
    pub(crate) fn load_inverse(&mut self, d: &mut Decoder<'_>) -> Result<(), DecodeError> {
        use crate::persist::Codec;
        let dims: Vec<usize> = Codec::decode(d)?;
        let bin: Vec<f64> = Codec::decode(d)?;
        let (start, order, cell_of) = (Codec::decode(d)?, Codec::decode(d)?, Codec::decode(d)?);
        let mut c = Self { binning: Binning::Inverse, start, order, cell_of, ..Self::new() };
        if !(dims.is_empty() && bin.is_empty()) {
            let (nd, nb) = (dims.len(), bin.len());
            let what = "the soft-sphere cell list's dimensions";
            c.dims = dims.try_into().map_err(|_| DecodeError::Length { what, found: nd, expected: D })?;
            let what = "the soft-sphere cell list's inverse cell lengths";
            c.bin = bin.try_into().map_err(|_| DecodeError::Length { what, found: nb, expected: D })?;
        }
        *self = c;
        Ok(())
    }
}

#[cfg_attr(not(feature = "time-of-contact"), allow(dead_code))]
impl<const D: usize> VerletList<D> {
    crate::persist::persisted!(skin, pairs, ref_pos, builds);

    /// Checkpoint: pairs, reference positions and the build counter (the reordering schedule
    /// of the backends counts builds).
    pub(crate) fn save_state(&self, e: &mut Encoder) {
        self.cells.save_state(e);
        self.save_fields(e);
    }
    /// Restore, checked against the scene (see [`crate::persist`]): the skin is the scene's,
    /// every pair `[i, j]` has `i < j < n`, the reference positions are finite, one per grain
    /// (or none: the list is rebuilt at the next step).
    pub(crate) fn load_state(&mut self, d: &mut Decoder<'_>) -> Result<(), DecodeError> {
        let n = d.grains("the Verlet list")?;
        let mut v = Self::new(self.skin);
        v.cells.load_state(d)?;
        v.load_fields(d)?;
        if v.skin.to_bits() != self.skin.to_bits() {
            return Err(DecodeError::Value {
                what: "the Verlet skin",
                reason: format!("the checkpoint has {:e}, the scene gives {:e}", v.skin, self.skin),
            });
        }
        check_indices("the Verlet pairs", v.pairs.as_flattened(), n)?;
        if let Some(p) = v.pairs.iter().find(|p| p[0] >= p[1]) {
            return Err(DecodeError::Value {
                what: "the Verlet pairs",
                reason: format!("the pair [{}, {}] is not ordered i < j", p[0], p[1]),
            });
        }
        if !v.ref_pos.is_empty() {
            check_len("the Verlet reference positions", v.ref_pos.len(), n)?;
        }
        check_finite("the Verlet reference positions", v.ref_pos.iter().flat_map(|x| x.iter()))?;
        *self = v;
        Ok(())
    }
}
