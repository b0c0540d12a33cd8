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
//!   decomposition ([`crate::decomp::Slabs`]), MIC(0) inside each block, the couplings cut at
//!   the block faces lumped onto the diagonal (`m̃_ii = m_ii + Σ_{j ∉ block} m_ij`) so that `P`
//!   still keeps the row sums of `M`. Factor and solves run block by block in parallel; its
//!   iterations depend on the block size (fixed by the geometry), never on the threads.
//!
//! The natural-order factorisations (IC(0), MIC(0)) are one block: their triangular solves are
//! sequential. Everything else — the product, the dot products, the vector updates — runs over
//! the blocks of [`SystemMatrix::starts`], every reduction summed block by block in the fixed
//! tree of [`crate::decomp::exec`], so the iterates are bit-identical for any thread count.
//!
//! Stopping rule: `‖b - M x‖₂ ≤ tol ‖b‖₂` on the recursively updated residual.

use super::matrix::SystemMatrix;
use crate::decomp::exec::{self, Rows};

/// PCG preconditioner.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum Preconditioner {
    /// Diagonal scaling.
    Jacobi,
    /// Incomplete Cholesky, no fill.
    Ic0,
    /// Modified incomplete Cholesky, no fill, with `ω = 1` (row sums of M kept).
    #[default]
    Mic0,
    /// Modified incomplete Cholesky with a chosen relaxation `ω ∈ [0, 1]`.
    Mic0Relaxed(f64),
    /// MIC(0) per block of the decomposition (block Jacobi), cut couplings lumped.
    BlockMic0,
}

impl Preconditioner {
    fn omega(self) -> Option<f64> {
        match self {
            Preconditioner::Jacobi => None,
            Preconditioner::Ic0 => Some(0.0),
            Preconditioner::Mic0 | Preconditioner::BlockMic0 => Some(1.0),
            Preconditioner::Mic0Relaxed(w) => Some(w),
        }
    }

    /// True if the preconditioner acts block by block (Jacobi and block MIC(0)).
    fn blocked(self) -> bool {
        matches!(self, Preconditioner::Jacobi | Preconditioner::BlockMic0)
    }
}

/// Outcome of one PCG solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PcgOutcome {
    pub iterations: usize,
    pub initial_residual: f64,
    pub relative_residual: f64,
    pub converged: bool,
}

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
    r: Vec<f64>,
    z: Vec<f64>,
    d: Vec<f64>,
    q: Vec<f64>,
}

impl Pcg {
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
            blocks,
            r: vec![0.0; n],
            z: vec![0.0; n],
            d: vec![0.0; n],
            q: vec![0.0; n],
        }
    }

    /// Build the preconditioner for the current values of `matrix`, block by block. Falls
    /// back to the unmodified pivot when a modified one is not positive.
    pub fn factor(&mut self, m: &SystemMatrix) {
        let omega = self.preconditioner.omega();
        let blocks = &self.blocks;
        let (fill, fill_ptr) = (&self.fill, &self.fill_ptr);
        let (lower_src, upper_src) = (&self.lower.src, &self.upper.src);
        let data = (
            &mut self.inv_d[..],
            Rows { ptr: &self.lower.ptr, val: &mut self.lower.val[..] },
            Rows { ptr: &self.upper.ptr, val: &mut self.upper.val[..] },
        );
        type Piece<'a> = (&'a mut [f64], Rows<'a, f64>, Rows<'a, f64>);
        exec::for_each(blocks, data, &|blk, (inv_d, lower, upper): Piece<'_>| {
            let lo = blocks[blk];
            let Some(omega) = omega else {
                for (v, i) in inv_d.iter_mut().zip(lo..) {
                    *v = 1.0 / m.val[m.diag[i]];
                }
                return;
            };
            for (li, i) in (lo..lo + inv_d.len()).enumerate() {
                let mut plain = m.val[m.diag[i]];
                let mut cut = 0.0;
                for e in m.row_ptr[i]..m.row_ptr[i + 1] {
                    let j = m.col[e];
                    if j < lo || j >= lo + inv_d.len() {
                        cut += m.val[e];
                    } else if j < i {
                        plain -= m.val[e] * m.val[e] * inv_d[j - lo];
                    }
                }
                let mut dropped = 0.0;
                for &(eij, ejl) in &fill[fill_ptr[i]..fill_ptr[i + 1]] {
                    let j = m.col[eij as usize];
                    dropped += m.val[eij as usize] * m.val[ejl as usize] * inv_d[j - lo];
                }
                let modified = plain + omega * (cut - dropped);
                let di = if modified > 0.0 { modified } else { plain };
                inv_d[li] = 1.0 / di;
            }
            for (src, rows) in [(lower_src, lower), (upper_src, upper)] {
                let base = rows.ptr[0];
                for li in 0..inv_d.len() {
                    for e in rows.ptr[li]..rows.ptr[li + 1] {
                        rows.val[e - base] = m.val[src[e] as usize] * inv_d[li];
                    }
                }
            }
        });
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
        r.iter().zip(z.iter()).map(|(a, b)| a * b).sum()
    }

    /// `z = P⁻¹ r` over all blocks; returns `r · z` (summed in the blocks' tree).
    fn precondition(&self, r: &[f64], z: &mut [f64]) -> f64 {
        let blocks = &self.blocks;
        exec::sum(blocks, z, &|b, z: &mut [f64]| self.precondition_block(blocks[b], &r[blocks[b]..blocks[b + 1]], z))
    }

    /// Solve `M x = b` from the initial guess in `x`.
    pub fn solve(&mut self, m: &SystemMatrix, b: &[f64], x: &mut [f64], tol: f64, max_iterations: usize) -> PcgOutcome {
        let starts = &m.starts;
        let mut r = std::mem::take(&mut self.r);
        let mut z = std::mem::take(&mut self.z);
        let mut d = std::mem::take(&mut self.d);
        let mut q = std::mem::take(&mut self.q);
        // r = b - M x; ‖b‖², ‖r‖²
        let [bb, mut rr] = exec::sums(starts, &mut r[..], &|blk, r: &mut [f64]| {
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
                let mut rz = self.precondition(&r, &mut z);
                d.copy_from_slice(&z);
                while iterations < max_iterations {
                    iterations += 1;
                    // q = M d, d·q
                    let dq = exec::sum(starts, &mut q[..], &|blk, q: &mut [f64]| {
                        let mut s = 0.0;
                        for (qi, i) in q.iter_mut().zip(starts[blk]..) {
                            *qi = m.row_dot(i, &d);
                            s += d[i] * *qi;
                        }
                        s
                    });
                    let alpha = rz / dq;
                    // x += α d, r -= α q, ‖r‖² (and, fused, z = P⁻¹ r, r·z)
                    let data = (&mut x[..], &mut r[..], &mut z[..]);
                    let [rr_new, rz_new] =
                        exec::sums(starts, data, &|blk, (x, r, z): (&mut [f64], &mut [f64], &mut [f64])| {
                            let lo = starts[blk];
                            let mut rr = 0.0;
                            for (li, i) in (lo..lo + x.len()).enumerate() {
                                x[li] += alpha * d[i];
                                r[li] -= alpha * q[i];
                                rr += r[li] * r[li];
                            }
                            let rz = if fused { self.precondition_block(lo, r, z) } else { 0.0 };
                            [rr, rz]
                        });
                    rr = rr_new;
                    if rr <= target {
                        break;
                    }
                    let rz_new = if fused { rz_new } else { self.precondition(&r, &mut z) };
                    let beta = rz_new / rz;
                    rz = rz_new;
                    exec::for_each(starts, &mut d[..], &|blk, d: &mut [f64]| {
                        for (di, zi) in d.iter_mut().zip(&z[starts[blk]..]) {
                            *di = zi + beta * *di;
                        }
                    });
                }
            }
            let relative = rr.sqrt() / bnorm;
            PcgOutcome { iterations, initial_residual: initial, relative_residual: relative, converged: rr <= target }
        };
        self.r = r;
        self.z = z;
        self.d = d;
        self.q = q;
        out
    }
}

/// One strict triangle of the matrix restricted to the preconditioner's blocks, scaled row
/// by row by the pivot inverse.
#[derive(Clone, Debug)]
struct Triangle {
    ptr: Vec<usize>,
    col: Vec<u32>,
    val: Vec<f64>,
    /// Position in the matrix of each entry.
    src: Vec<u32>,
}

impl Triangle {
    fn new(m: &SystemMatrix, blocks: &[usize], upper: bool) -> Self {
        let (mut ptr, mut col, mut src) = (vec![0usize], Vec::new(), Vec::new());
        for blk in 0..blocks.len() - 1 {
            let (lo, hi) = (blocks[blk], blocks[blk + 1]);
            for i in lo..hi {
                let entries: Vec<usize> = if upper {
                    (m.diag[i] + 1..m.row_ptr[i + 1]).rev().collect()
                } else {
                    (m.row_ptr[i]..m.diag[i]).collect()
                };
                for e in entries.into_iter().filter(|&e| (lo..hi).contains(&m.col[e])) {
                    col.push(m.col[e] as u32);
                    src.push(e as u32);
                }
                ptr.push(col.len());
            }
        }
        let val = vec![0.0; col.len()];
        Self { ptr, col, val, src }
    }
}

/// The fill-in pairs that IC(0) drops inside the blocks, row by row (see [`Pcg::fill`]).
fn dropped_fill(m: &SystemMatrix, blocks: &[usize]) -> (Vec<(u32, u32)>, Vec<usize>) {
    let mut fill = Vec::new();
    let mut ptr = Vec::with_capacity(m.n + 1);
    ptr.push(0);
    for blk in 0..blocks.len() - 1 {
        let inside = blocks[blk]..blocks[blk + 1];
        for i in inside.clone() {
            let row_i = &m.col[m.row_ptr[i]..m.row_ptr[i + 1]];
            for eij in m.row_ptr[i]..m.diag[i] {
                let j = m.col[eij];
                if !inside.contains(&j) {
                    continue;
                }
                for ejl in m.diag[j] + 1..m.row_ptr[j + 1] {
                    let l = m.col[ejl];
                    if l != i && inside.contains(&l) && row_i.binary_search(&l).is_err() {
                        fill.push((eij as u32, ejl as u32));
                    }
                }
            }
            ptr.push(fill.len());
        }
    }
    (fill, ptr)
}
