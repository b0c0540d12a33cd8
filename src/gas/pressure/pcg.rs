//! Preconditioned conjugate gradients on a CSR matrix, one right-hand side, no allocation per
//! solve, block by block over the lattice's decomposition.
//!
//! Preconditioners (all symmetric positive definite for the M-matrices of eq. 8):
//! - [`Preconditioner::Jacobi`] — `diag(M)⁻¹`;
//! - [`Preconditioner::Ic0`] — incomplete Cholesky with no fill, in the D-ILU form
//!   `P = (D + L) D⁻¹ (D + Lᵀ)` with `L` the strict lower part of `M` and
//!   `d_i = m_ii - Σ_{j<i} m_ij² / d_j` — for the 5/7-point stencil in natural ordering this is
//!   exactly IC(0), stored as one vector `D⁻¹`;
//! - [`Preconditioner::Mic0`]: modified IC(0) (Gustafsson), the same with a fraction `ω` of the
//!   dropped fill-in `Σ_{j<i} (m_ij / d_j) Σ_{l > j, l ≠ i, l ∉ row i} m_jl` moved to the
//!   diagonal so that `P` keeps the row sums of `M` (`ω = 1`; [`Preconditioner::Mic0Relaxed`]
//!   takes another `ω`);
//! - [`Preconditioner::BlockMic0`]: block Jacobi over the blocks of the lattice's
//!   decomposition ([`crate::decomp::Slabs`]), MIC(0) of each diagonal block (the couplings
//!   cut at the block faces dropped; lumping them onto the diagonal to keep the row sums of `M`
//!   measured worse, 14.5 against 10.0 iterations per step on the fluidized bed), plus the
//!   coarse level of [`super::coarse`] (one unknown
//!   per block) that carries the smooth error across the blocks. Factor and solves run block
//!   by block in parallel; its iterations depend on the block size (fixed by the geometry),
//!   never on the threads.
//!
//! The natural-order factorisations (IC(0), MIC(0)) are one block: their triangular solves are
//! sequential. Everything else — the product, the dot products, the vector updates — runs over
//! the blocks of [`SystemMatrix::starts`], every reduction summed block by block in the fixed
//! tree of [`crate::decomp::exec`], so the iterates are bit-identical for any thread count.
//!
//! Stopping rule: `‖b - M x‖₂ ≤ tol ‖b‖₂` on the recursively updated residual.

use super::Preconditioner;
use super::coarse::Coarse;
use super::factor::{Triangle, dropped_fill, pivot};
use super::matrix::SystemMatrix;
use super::wavefront::{SharedVec, Wavefront};
use crate::decomp::exec::{self, PerBlock, Rows};
use crate::decomp::team::{Team, Threads};

impl Preconditioner {
    fn omega(self) -> Option<f64> {
        match self {
            Preconditioner::Jacobi => None,
            Preconditioner::Ic0 => Some(0.0),
            Preconditioner::Mic0 | Preconditioner::BlockMic0 => Some(1.0),
            Preconditioner::Mic0Relaxed(w) => Some(w),
        }
    }
}

/// Outcome of one PCG solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PcgOutcome {
    /// Iterations taken.
    pub iterations: usize,
    /// `‖b − M x₀‖ / ‖b‖` of the initial guess.
    pub initial_residual: f64,
    /// `‖r‖ / ‖b‖` at the end (the recursive residual).
    pub relative_residual: f64,
    /// Whether it reached the tolerance.
    pub converged: bool,
}

/// The PCG solver with its preconditioner and workspace (no allocation per solve).
#[derive(Clone, Debug)]
pub struct Pcg {
    preconditioner: Preconditioner,
    /// Row boundaries of the preconditioner's blocks: the matrix's blocks, or `[0, n]`.
    blocks: Vec<usize>,
    /// `D⁻¹` of the (M)IC(0) factor, or `diag(M)⁻¹` for Jacobi.
    inv_d: Vec<f64>,
    /// Dropped fill pairs `(entry i→j, entry j→l)` with `j < i`, `l > j`, `l ≠ i`, `l ∉ row i`,
    /// `j` and `l` in the block of `i`: flattened, indexed by `fill_ptr[i]..fill_ptr[i+1]`.
    fill: Vec<(u32, u32)>,
    fill_ptr: Vec<usize>,
    /// Strict lower part inside the blocks scaled by the row pivot, `D⁻¹ L` (compact CSR,
    /// ascending columns so that the latency-critical neighbour `i - 1` comes last).
    lower: Triangle,
    /// Strict upper part inside the blocks scaled by the row pivot, `D⁻¹ U` (descending
    /// columns: `i + 1` last).
    upper: Triangle,
    /// The pipelined sweeps of the natural-order factorisations (IC(0), MIC(0)).
    wave: Option<Box<Wavefront>>,
    /// The coarse level (block MIC(0) only), over the matrix's blocks.
    coarse: Option<Box<Coarse>>,
    r: Vec<f64>,
    z: Vec<f64>,
    d: Vec<f64>,
    q: Vec<f64>,
    /// Each block's `‖r‖²`, `r·z` and coarse residual of an iteration (block MIC(0)).
    leaves: Vec<f64>,
}

impl Pcg {
    /// The solver for the sparsity of `matrix` (preconditioner built by [`Self::factor`]).
    pub fn new(matrix: &SystemMatrix, preconditioner: Preconditioner) -> Self {
        let n = matrix.n;
        let blocks = if preconditioner.blocked() { matrix.starts.clone() } else { vec![0, n] };
        let (fill, fill_ptr) = dropped_fill(matrix, &blocks);
        Self {
            preconditioner,
            inv_d: vec![0.0; n],
            fill,
            fill_ptr,
            lower: Triangle::new(matrix, &blocks, false),
            upper: Triangle::new(matrix, &blocks, true),
            wave: (!preconditioner.blocked()).then(|| Box::new(Wavefront::new(n, matrix.layer))),
            coarse: (preconditioner == Preconditioner::BlockMic0).then(|| Box::new(Coarse::new(blocks.len() - 1))),
            blocks,
            r: vec![0.0; n],
            z: vec![0.0; n],
            d: vec![0.0; n],
            q: vec![0.0; n],
            leaves: vec![0.0; 3 * (matrix.starts.len() - 1)],
        }
    }

    /// Build the preconditioner for the current values of `matrix`, block by block (the
    /// natural-order factorisations: in a pipelined sweep). Falls back to the unmodified
    /// pivot when a modified one is not positive.
    pub fn factor(&mut self, m: &SystemMatrix) {
        self.factor_on(&Threads, m)
    }

    /// True if the preconditioner acts block by block, so that the blocks can be owned by
    /// different ranks ([`Self::factor_on`], [`Self::solve_on`] with a rank team): Jacobi and
    /// block MIC(0). The natural-order sweeps of (M)IC(0) run on the threads of one process.
    pub fn distributable(&self) -> bool {
        self.preconditioner.blocked()
    }

    /// [`Self::factor`] on the blocks `team` owns (the natural-order factorisations: on the
    /// threads of this process only, see [`Self::distributable`]).
    pub fn factor_on<T: Team>(&mut self, team: &T, m: &SystemMatrix) {
        let omega = self.preconditioner.omega();
        let blocks = &self.blocks;
        let (fill, fill_ptr) = (&self.fill, &self.fill_ptr);
        if let (Some(wave), Some(omega)) = (&self.wave, omega)
            && wave.pipelines()
        {
            let inv_d = SharedVec::new(&mut self.inv_d);
            wave.forward(&|lo, hi| {
                for i in lo..hi {
                    // SAFETY: row i is this segment's; the pivots it reads are those of its lower
                    // neighbours, written earlier in the segment or published by the sweep.
                    unsafe {
                        inv_d.set(i, pivot(m, &fill[fill_ptr[i]..fill_ptr[i + 1]], omega, i, 0, |j| inv_d.get(j)))
                    };
                }
            });
        } else {
            let coarse_on = self.coarse.is_some();
            let mut no_coarse = [0.0; 2];
            let entries = match &mut self.coarse {
                Some(c) => &mut c.entries[..],
                None => &mut no_coarse[..],
            };
            let data = (&mut self.inv_d[..], PerBlock(entries, if coarse_on { 2 } else { 0 }));
            team.for_each(blocks, data, &|blk, (inv_d, entries): (&mut [f64], PerBlock<'_, f64>)| {
                let (lo, hi) = (blocks[blk], blocks[blk + 1]);
                if coarse_on {
                    // E_bb and E_{b,b+1} over the unknown rows (none refers to a Dirichlet one)
                    let (mut within, mut up) = (0.0, 0.0);
                    for i in (lo..hi).filter(|&i| !m.dirichlet[i]) {
                        for e in m.row_ptr()[i]..m.row_ptr()[i + 1] {
                            match m.col()[e] {
                                j if j >= hi => up += m.val()[e],
                                j if j >= lo => within += m.val()[e],
                                _ => {}
                            }
                        }
                    }
                    entries.0[0] = within;
                    entries.0[1] = up;
                }
                for (li, i) in (lo..hi).enumerate() {
                    inv_d[li] = match omega {
                        None => 1.0 / m.val()[m.diag[i]],
                        Some(omega) => pivot(m, &fill[fill_ptr[i]..fill_ptr[i + 1]], omega, i, lo, |j| inv_d[j - lo]),
                    };
                }
            });
        }
        // D⁻¹ L and D⁻¹ U, row by row
        let (lower_src, upper_src, inv_d) = (&self.lower.src, &self.upper.src, &self.inv_d);
        let starts = &m.starts;
        let data = (
            Rows { ptr: &self.lower.ptr, val: &mut self.lower.val[..] },
            Rows { ptr: &self.upper.ptr, val: &mut self.upper.val[..] },
        );
        team.for_each(starts, data, &|blk, (lower, upper): (Rows<'_, f64>, Rows<'_, f64>)| {
            for (src, rows) in [(lower_src, lower), (upper_src, upper)] {
                let base = rows.ptr[0];
                for (li, i) in (starts[blk]..starts[blk + 1]).enumerate() {
                    for e in rows.ptr[li]..rows.ptr[li + 1] {
                        rows.val[e - base] = m.val()[src[e] as usize] * inv_d[i];
                    }
                }
            }
        });
        if let Some(c) = &mut self.coarse {
            team.share(&mut c.entries, 2);
            c.factor();
        }
    }

    /// `z = P⁻¹ r` on the preconditioner block starting at row `lo` (`r`, `z`: its rows);
    /// returns `r · z` over the block.
    #[inline]
    fn precondition_block(&self, lo: usize, r: &[f64], z: &mut [f64]) -> f64 {
        let inv_d = &self.inv_d[lo..lo + r.len()];
        if self.preconditioner.omega().is_none() {
            let mut rz = 0.0;
            for ((zi, ri), di) in z.iter_mut().zip(r).zip(inv_d) {
                *zi = ri * di;
                rz += ri * *zi;
            }
            return rz;
        }
        self.triangular_solves(lo, r, z);
        r.iter().zip(z.iter()).map(|(a, b)| a * b).sum()
    }

    /// `z = (D + U)⁻¹ D (D + L)⁻¹ r` on the block starting at row `lo` (`r`, `z`: its rows),
    /// serially on plain slices: the sweeps of [`Self::precondition_pipelined`] on one thread.
    #[inline]
    fn triangular_solves(&self, lo: usize, r: &[f64], z: &mut [f64]) {
        let inv_d = &self.inv_d[lo..lo + r.len()];
        // (D + L) w = r  ⇔  w_i = d_i⁻¹ r_i - Σ_{j<i} (d_i⁻¹ m_ij) w_j. The neighbour `i - 1`,
        // when present, is the last entry of the row: its value is carried in a register so
        // that the loop-carried dependency is one multiply-add, not a store-load round trip.
        let tl = &self.lower;
        let mut prev = 0.0;
        for li in 0..r.len() {
            let i = lo + li;
            let (a, b) = (tl.ptr[i], tl.ptr[i + 1]);
            let chained = b > a && tl.col[b - 1] as usize + 1 == i;
            let end = if chained { b - 1 } else { b };
            let mut s = r[li] * inv_d[li];
            for (v, &c) in tl.val[a..end].iter().zip(&tl.col[a..end]) {
                s -= v * z[c as usize - lo];
            }
            if chained {
                s -= tl.val[b - 1] * prev;
            }
            z[li] = s;
            prev = s;
        }
        // (D + U) z = D w  ⇔  z_i = w_i - Σ_{j>i} (d_i⁻¹ m_ij) z_j (descending columns: `i + 1`
        // last, carried in a register likewise).
        let tu = &self.upper;
        let mut prev = 0.0;
        for li in (0..r.len()).rev() {
            let i = lo + li;
            let (a, b) = (tu.ptr[i], tu.ptr[i + 1]);
            let chained = b > a && tu.col[b - 1] as usize == i + 1;
            let end = if chained { b - 1 } else { b };
            let mut s = z[li];
            for (v, &c) in tu.val[a..end].iter().zip(&tu.col[a..end]) {
                s -= v * z[c as usize - lo];
            }
            if chained {
                s -= tu.val[b - 1] * prev;
            }
            z[li] = s;
            prev = s;
        }
    }

    /// `z = P⁻¹ r` of a natural-order factorisation in the pipelined sweeps of `wave`, the
    /// same arithmetic row by row as [`Self::precondition_block`] (the same bits); returns
    /// `r · z` summed over the matrix's blocks.
    fn precondition_pipelined(&self, wave: &Wavefront, starts: &[usize], r: &[f64], z: &mut [f64]) -> f64 {
        if !wave.pipelines() {
            self.triangular_solves(0, r, z);
            let z = &*z;
            return exec::sum(starts, (), &|b, ()| dot(&r[starts[b]..starts[b + 1]], &z[starts[b]..starts[b + 1]]));
        }
        let (tl, tu, inv_d) = (&self.lower, &self.upper, &self.inv_d);
        let zs = SharedVec::new(z);
        // SAFETY (both sweeps): each segment writes its own rows; the rows it reads are its
        // lower (upper) neighbours, written earlier in the segment or published by the sweep.
        wave.forward(&|lo, hi| unsafe {
            let mut prev = 0.0;
            for i in lo..hi {
                let (a, b) = (tl.ptr[i], tl.ptr[i + 1]);
                let chained = b > a && tl.col[b - 1] as usize + 1 == i;
                let end = if chained { b - 1 } else { b };
                let mut s = r[i] * inv_d[i];
                for (v, &c) in tl.val[a..end].iter().zip(&tl.col[a..end]) {
                    s -= v * zs.get(c as usize);
                }
                if chained {
                    // the segment's first row reads its left neighbour from the strip before
                    s -= tl.val[b - 1] * if i == lo { zs.get(i - 1) } else { prev };
                }
                zs.set(i, s);
                prev = s;
            }
        });
        wave.backward(&|lo, hi| unsafe {
            let mut prev = 0.0;
            for i in (lo..hi).rev() {
                let (a, b) = (tu.ptr[i], tu.ptr[i + 1]);
                let chained = b > a && tu.col[b - 1] as usize == i + 1;
                let end = if chained { b - 1 } else { b };
                let mut s = zs.get(i);
                for (v, &c) in tu.val[a..end].iter().zip(&tu.col[a..end]) {
                    s -= v * zs.get(c as usize);
                }
                if chained {
                    s -= tu.val[b - 1] * if i + 1 == hi { zs.get(i + 1) } else { prev };
                }
                zs.set(i, s);
                prev = s;
            }
        });
        // r · z over the matrix's blocks (not the sweep's segments, which depend on threads)
        let z = &*z;
        exec::sum(starts, (), &|b, ()| dot(&r[starts[b]..starts[b + 1]], &z[starts[b]..starts[b + 1]]))
    }

    /// `z = P⁻¹ r` over all blocks, without the coarse level; returns `r · z` (summed in the
    /// blocks' tree) and, with `coarse`, writes the coarse residual `R r`.
    fn precondition<T: Team>(
        &self,
        team: &T,
        m: &SystemMatrix,
        r: &[f64],
        z: &mut [f64],
        coarse: Option<&mut Coarse>,
    ) -> f64 {
        if let Some(wave) = &self.wave {
            return self.precondition_pipelined(wave, &m.starts, r, z);
        }
        let blocks = &self.blocks;
        let (rc, stride) = match coarse {
            Some(c) => (&mut c.residual[..], 1),
            None => (&mut [][..], 0),
        };
        let rz =
            team.sum(blocks, (z, PerBlock(&mut rc[..], stride)), &|b, (z, rc): (&mut [f64], PerBlock<'_, f64>)| {
                let (lo, hi) = (blocks[b], blocks[b + 1]);
                if stride == 1 {
                    rc.0[0] = unknown_sum(m, lo, &r[lo..hi]);
                }
                self.precondition_block(lo, &r[lo..hi], z)
            });
        if stride == 1 {
            team.share(rc, 1);
        }
        rz
    }

    /// Solve `M x = b` from the initial guess in `x`.
    pub fn solve(&mut self, m: &SystemMatrix, b: &[f64], x: &mut [f64], tol: f64, max_iterations: usize) -> PcgOutcome {
        self.solve_on(&Threads, m, b, x, tol, max_iterations)
    }

    /// [`Self::solve`] on the blocks `team` owns: the rows of `x` outside them (but one node
    /// layer either side) are neither read nor written; every reduction is the fixed tree over
    /// all blocks, so the iterates are those of one process, bit for bit. Needs a
    /// [`Self::distributable`] preconditioner unless `team` owns every block.
    pub fn solve_on<T: Team>(
        &mut self,
        team: &T,
        m: &SystemMatrix,
        b: &[f64],
        x: &mut [f64],
        tol: f64,
        max_iterations: usize,
    ) -> PcgOutcome {
        let starts = &m.starts;
        team.halo(starts, m.layer, 1, x);
        let mut r = std::mem::take(&mut self.r);
        let mut z = std::mem::take(&mut self.z);
        let mut d = std::mem::take(&mut self.d);
        let mut q = std::mem::take(&mut self.q);
        let mut coarse = self.coarse.take();
        let mut leaves = std::mem::take(&mut self.leaves);
        // r = b - M x; ‖b‖², ‖r‖²
        let [bb, mut rr] = team.sums(starts, &mut r[..], &|blk, r: &mut [f64]| {
            let (mut bb, mut rr) = (0.0, 0.0);
            for (ri, i) in r.iter_mut().zip(starts[blk]..) {
                *ri = b[i] - m.row_dot(i, x);
                bb += b[i] * b[i];
                rr += *ri * *ri;
            }
            [bb, rr]
        });
        let bnorm = bb.sqrt();
        let out = if bnorm == 0.0 {
            x.fill(0.0);
            PcgOutcome { iterations: 0, initial_residual: 0.0, relative_residual: 0.0, converged: true }
        } else {
            let initial = rr.sqrt() / bnorm;
            let target = (tol * bnorm).powi(2);
            let mut iterations = 0;
            // the block preconditioners fuse into the residual update (one pass per iteration)
            let fused = self.preconditioner.blocked();
            if rr > target {
                let mut rz = self.precondition(team, m, &r, &mut z, coarse.as_deref_mut());
                if let Some(c) = &mut coarse {
                    rz += c.solve();
                }
                direction(team, m, &mut d, &z, None, coarse.as_deref());
                while iterations < max_iterations {
                    iterations += 1;
                    // q = M d, d·q (d one layer beyond the owned blocks first)
                    team.halo(starts, m.layer, 1, &mut d);
                    let dq = team.sum(starts, &mut q[..], &|blk, q: &mut [f64]| {
                        let lo = starts[blk];
                        for (qi, i) in q.iter_mut().zip(lo..) {
                            *qi = m.row_dot(i, &d);
                        }
                        dot(&d[lo..lo + q.len()], q)
                    });
                    let alpha = rz / dq;
                    // x += α d, r -= α q, ‖r‖² (and, fused, z = P_bj⁻¹ r, r·z, R r)
                    type Piece<'a> = (&'a mut [f64], &'a mut [f64], &'a mut [f64]);
                    let coarse_on = coarse.is_some();
                    let pass = |blk: usize, (x, r, z): Piece<'_>| {
                        let lo = starts[blk];
                        let hi = lo + x.len();
                        let rr = update(alpha, &d[lo..hi], &q[lo..hi], x, r);
                        if !fused {
                            return [rr, 0.0, 0.0];
                        }
                        let rc = if coarse_on { unknown_sum(m, lo, r) } else { 0.0 };
                        [rr, self.precondition_block(lo, r, z), rc]
                    };
                    let data = (&mut x[..], &mut r[..], &mut z[..]);
                    let [rr_new, rz_new] = match (&mut coarse, fused) {
                        // the coarse residual R r goes to every member with the sums
                        (Some(c), true) => {
                            let [rr, rz, _] = team.sums_and_leaves(starts, data, &pass, &mut leaves);
                            for (e, leaf) in c.residual.iter_mut().zip(leaves.chunks_exact(3)) {
                                *e = leaf[2];
                            }
                            [rr, rz]
                        }
                        _ => {
                            let [rr, rz, _] = team.sums(starts, data, &pass);
                            [rr, rz]
                        }
                    };
                    rr = rr_new;
                    if rr <= target {
                        break;
                    }
                    let mut rz_new = if fused { rz_new } else { self.precondition(team, m, &r, &mut z, None) };
                    if let Some(c) = &mut coarse {
                        if !fused {
                            team.share(&mut c.residual, 1);
                        }
                        rz_new += c.solve();
                    }
                    let beta = rz_new / rz;
                    rz = rz_new;
                    direction(team, m, &mut d, &z, Some(beta), coarse.as_deref());
                }
            }
            let relative = rr.sqrt() / bnorm;
            PcgOutcome { iterations, initial_residual: initial, relative_residual: relative, converged: rr <= target }
        };
        self.r = r;
        self.z = z;
        self.d = d;
        self.q = q;
        self.coarse = coarse;
        self.leaves = leaves;
        out
    }
}

/// Lanes of the block sums: independent partial sums break the floating-point add chain and
/// let the compiler vectorise (the order is fixed by the block's length alone).
const LANES: usize = 8;

/// `a · b` with `LANES` partial sums.
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; LANES];
    let (ca, cb) = (a.chunks_exact(LANES), b.chunks_exact(LANES));
    let tail: f64 = ca.remainder().iter().zip(cb.remainder()).map(|(x, y)| x * y).sum();
    for (xa, xb) in ca.zip(cb) {
        for l in 0..LANES {
            acc[l] += xa[l] * xb[l];
        }
    }
    acc.iter().sum::<f64>() + tail
}

/// `x += α d`, `r -= α q`, returning `r · r` (`LANES` partial sums).
#[inline]
fn update(alpha: f64, d: &[f64], q: &[f64], x: &mut [f64], r: &mut [f64]) -> f64 {
    let mut acc = [0.0; LANES];
    let n = r.len() / LANES * LANES;
    for (((xc, rc), dc), qc) in x[..n]
        .chunks_exact_mut(LANES)
        .zip(r[..n].chunks_exact_mut(LANES))
        .zip(d[..n].chunks_exact(LANES))
        .zip(q[..n].chunks_exact(LANES))
    {
        for l in 0..LANES {
            xc[l] += alpha * dc[l];
            rc[l] -= alpha * qc[l];
            acc[l] += rc[l] * rc[l];
        }
    }
    let mut tail = 0.0;
    for i in n..r.len() {
        x[i] += alpha * d[i];
        r[i] -= alpha * q[i];
        tail += r[i] * r[i];
    }
    acc.iter().sum::<f64>() + tail
}

/// `Σ r_i` over the unknown rows of the block starting at row `lo` (`r`: its rows): the
/// block's entry of the coarse residual `R r`.
#[inline]
fn unknown_sum(m: &SystemMatrix, lo: usize, r: &[f64]) -> f64 {
    r.iter().zip(&m.dirichlet[lo..]).filter(|(_, dir)| !**dir).map(|(ri, _)| ri).sum()
}

/// The search direction `d = z + Rᵀ e + β d` (`e` the coarse correction, if any; `β = None`:
/// the first direction, `d = z + Rᵀ e`).
fn direction<T: Team>(
    team: &T,
    m: &SystemMatrix,
    d: &mut [f64],
    z: &[f64],
    beta: Option<f64>,
    coarse: Option<&Coarse>,
) {
    let starts = &m.starts;
    team.for_each(starts, d, &|blk, d: &mut [f64]| {
        let lo = starts[blk];
        let z = &z[lo..lo + d.len()];
        match (coarse, beta) {
            (None, None) => d.copy_from_slice(z),
            (None, Some(beta)) => {
                for (di, zi) in d.iter_mut().zip(z) {
                    *di = zi + beta * *di;
                }
            }
            (Some(c), beta) => {
                let e = c.correction[blk];
                let beta = beta.unwrap_or(0.0);
                for ((di, zi), &dir) in d.iter_mut().zip(z).zip(&m.dirichlet[lo..]) {
                    let zi = if dir { *zi } else { zi + e };
                    *di = if beta == 0.0 { zi } else { zi + beta * *di };
                }
            }
        }
    });
}
