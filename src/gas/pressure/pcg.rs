//! Preconditioned conjugate gradients on a CSR matrix, one right-hand side, no allocation per
//! solve.
//!
//! Preconditioners (all symmetric positive definite for the M-matrices of eq. 8):
//! - [`Preconditioner::Jacobi`] — `diag(M)⁻¹`;
//! - [`Preconditioner::Ic0`] — incomplete Cholesky with no fill, in the D-ILU form
//!   `P = (D + L) D⁻¹ (D + Lᵀ)` with `L` the strict lower part of `M` and
//!   `d_i = m_ii - Σ_{j<i} m_ij² / d_j` — for the 5/7-point stencil in natural ordering this is
//!   exactly IC(0), stored as one vector `D⁻¹`;
//! - [`Preconditioner::Mic0`] (default): modified IC(0) (Gustafsson), the same with a fraction
//!   `ω` of the dropped fill-in `Σ_{j<i} (m_ij / d_j) Σ_{l > j, l ≠ i, l ∉ row i} m_jl` moved to the
//!   diagonal so that `P` keeps the row sums of `M`; `ω = 0.95` (ω = 1 is exact MIC, slightly
//!   less robust; measured best in `paper/pressure.md`).
//!
//! Stopping rule: `‖b - M x‖₂ ≤ tol ‖b‖₂` on the recursively updated residual.

use super::matrix::SystemMatrix;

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
}

impl Preconditioner {
    fn omega(self) -> Option<f64> {
        match self {
            Preconditioner::Jacobi => None,
            Preconditioner::Ic0 => Some(0.0),
            Preconditioner::Mic0 => Some(1.0),
            Preconditioner::Mic0Relaxed(w) => Some(w),
        }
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
    /// `D⁻¹` of the (M)IC(0) factor, or `diag(M)⁻¹` for Jacobi.
    inv_d: Vec<f64>,
    /// Dropped fill pairs `(entry i→j, entry j→l)` with `j < i`, `l > j`, `l ≠ i`, `l ∉ row i`:
    /// flattened, indexed by `fill_ptr[i]..fill_ptr[i+1]`.
    fill: Vec<(u32, u32)>,
    fill_ptr: Vec<usize>,
    /// Strict lower part scaled by the row pivot, `D⁻¹ L` (compact CSR, ascending columns so
    /// that the latency-critical neighbour `i - 1` comes last).
    lower: Triangle,
    /// Strict upper part scaled by the row pivot, `D⁻¹ U` (descending columns: `i + 1` last).
    upper: Triangle,
    r: Vec<f64>,
    z: Vec<f64>,
    d: Vec<f64>,
    q: Vec<f64>,
}

impl Pcg {
    pub fn new(matrix: &SystemMatrix, preconditioner: Preconditioner) -> Self {
        let n = matrix.n;
        let (fill, fill_ptr) = dropped_fill(matrix);
        Self {
            preconditioner,
            inv_d: vec![0.0; n],
            fill,
            fill_ptr,
            lower: Triangle::new(matrix, false),
            upper: Triangle::new(matrix, true),
            r: vec![0.0; n],
            z: vec![0.0; n],
            d: vec![0.0; n],
            q: vec![0.0; n],
        }
    }

    /// Build the preconditioner for the current values of `matrix`. Falls back to the
    /// unmodified pivot when a modified one is not positive.
    pub fn factor(&mut self, m: &SystemMatrix) {
        let Some(omega) = self.preconditioner.omega() else {
            for i in 0..m.n {
                self.inv_d[i] = 1.0 / m.val[m.diag[i]];
            }
            return;
        };
        for i in 0..m.n {
            let mut plain = m.val[m.diag[i]];
            for e in m.row_ptr[i]..m.diag[i] {
                let j = m.col[e];
                plain -= m.val[e] * m.val[e] * self.inv_d[j];
            }
            let mut dropped = 0.0;
            for &(eij, ejl) in &self.fill[self.fill_ptr[i]..self.fill_ptr[i + 1]] {
                let j = m.col[eij as usize];
                dropped += m.val[eij as usize] * m.val[ejl as usize] * self.inv_d[j];
            }
            let modified = plain - omega * dropped;
            let di = if modified > 0.0 { modified } else { plain };
            self.inv_d[i] = 1.0 / di;
        }
        self.lower.scale(m, &self.inv_d);
        self.upper.scale(m, &self.inv_d);
    }

    /// `z = P⁻¹ r`.
    #[inline]
    fn precondition(&self, m: &SystemMatrix, r: &[f64], z: &mut [f64]) {
        if self.preconditioner.omega().is_none() {
            for ((zi, ri), di) in z.iter_mut().zip(r).zip(&self.inv_d) {
                *zi = ri * di;
            }
            return;
        }
        // (D + L) w = r  ⇔  w_i = d_i⁻¹ r_i - Σ_{j<i} (d_i⁻¹ m_ij) w_j. The neighbour `i - 1`,
        // when present, is the last entry of the row: its value is carried in a register so
        // that the loop-carried dependency is one multiply-add, not a store-load round trip.
        let lo = &self.lower;
        let mut prev = 0.0;
        for i in 0..m.n {
            let (a, b) = (lo.ptr[i] as usize, lo.ptr[i + 1] as usize);
            let chained = b > a && lo.col[b - 1] as usize + 1 == i;
            let end = if chained { b - 1 } else { b };
            let mut s = r[i] * self.inv_d[i];
            for (v, &c) in lo.val[a..end].iter().zip(&lo.col[a..end]) {
                s -= v * z[c as usize];
            }
            if chained {
                s -= lo.val[b - 1] * prev;
            }
            z[i] = s;
            prev = s;
        }
        // (D + U) z = D w  ⇔  z_i = w_i - Σ_{j>i} (d_i⁻¹ m_ij) z_j (descending columns: `i + 1`
        // last, carried in a register likewise).
        let up = &self.upper;
        let mut prev = 0.0;
        for i in (0..m.n).rev() {
            let (a, b) = (up.ptr[i] as usize, up.ptr[i + 1] as usize);
            let chained = b > a && up.col[b - 1] as usize == i + 1;
            let end = if chained { b - 1 } else { b };
            let mut s = z[i];
            for (v, &c) in up.val[a..end].iter().zip(&up.col[a..end]) {
                s -= v * z[c as usize];
            }
            if chained {
                s -= up.val[b - 1] * prev;
            }
            z[i] = s;
            prev = s;
        }
    }

    /// Solve `M x = b` from the initial guess in `x`.
    pub fn solve(&mut self, m: &SystemMatrix, b: &[f64], x: &mut [f64], tol: f64, max_iterations: usize) -> PcgOutcome {
        let bnorm = dot(b, b).sqrt();
        if bnorm == 0.0 {
            x.fill(0.0);
            return PcgOutcome { iterations: 0, initial_residual: 0.0, relative_residual: 0.0, converged: true };
        }
        let mut r = std::mem::take(&mut self.r);
        let mut z = std::mem::take(&mut self.z);
        let mut d = std::mem::take(&mut self.d);
        let mut q = std::mem::take(&mut self.q);
        m.mul(x, &mut q);
        for ((ri, bi), qi) in r.iter_mut().zip(b).zip(&q) {
            *ri = bi - qi;
        }
        let mut rr = dot(&r, &r);
        let initial = rr.sqrt() / bnorm;
        let target = (tol * bnorm).powi(2);
        let mut iterations = 0;
        if rr > target {
            self.precondition(m, &r, &mut z);
            d.copy_from_slice(&z);
            let mut rz = dot(&r, &z);
            while iterations < max_iterations {
                iterations += 1;
                m.mul(&d, &mut q);
                let alpha = rz / dot(&d, &q);
                rr = update(alpha, &d, &q, x, &mut r);
                if rr <= target {
                    break;
                }
                self.precondition(m, &r, &mut z);
                let rz_new = dot(&r, &z);
                let beta = rz_new / rz;
                rz = rz_new;
                for (di, zi) in d.iter_mut().zip(&z) {
                    *di = zi + beta * *di;
                }
            }
        }
        self.r = r;
        self.z = z;
        self.d = d;
        self.q = q;
        let relative = rr.sqrt() / bnorm;
        PcgOutcome { iterations, initial_residual: initial, relative_residual: relative, converged: rr <= target }
    }
}

/// Lanes of the reductions: independent partial sums break the floating-point add chain and
/// let the compiler vectorise.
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

/// `x += α d`, `r -= α q`, returning `r · r`.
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

/// One strict triangle of the matrix, scaled row by row by the pivot inverse.
#[derive(Clone, Debug)]
struct Triangle {
    ptr: Vec<u32>,
    col: Vec<u32>,
    val: Vec<f64>,
    /// Position in the matrix of each entry.
    src: Vec<u32>,
}

impl Triangle {
    fn new(m: &SystemMatrix, upper: bool) -> Self {
        let (mut ptr, mut col, mut src) = (vec![0u32], Vec::new(), Vec::new());
        for i in 0..m.n {
            if upper {
                for e in (m.diag[i] + 1..m.row_ptr[i + 1]).rev() {
                    col.push(m.col[e] as u32);
                    src.push(e as u32);
                }
            } else {
                for e in m.row_ptr[i]..m.diag[i] {
                    col.push(m.col[e] as u32);
                    src.push(e as u32);
                }
            }
            ptr.push(col.len() as u32);
        }
        let val = vec![0.0; col.len()];
        Self { ptr, col, val, src }
    }

    fn scale(&mut self, m: &SystemMatrix, inv_d: &[f64]) {
        for i in 0..m.n {
            for e in self.ptr[i] as usize..self.ptr[i + 1] as usize {
                self.val[e] = m.val[self.src[e] as usize] * inv_d[i];
            }
        }
    }
}

/// The fill-in pairs that IC(0) drops, row by row (see [`Pcg::fill`]).
fn dropped_fill(m: &SystemMatrix) -> (Vec<(u32, u32)>, Vec<usize>) {
    let mut fill = Vec::new();
    let mut ptr = Vec::with_capacity(m.n + 1);
    ptr.push(0);
    for i in 0..m.n {
        let row_i = &m.col[m.row_ptr[i]..m.row_ptr[i + 1]];
        for eij in m.row_ptr[i]..m.diag[i] {
            let j = m.col[eij];
            for ejl in m.diag[j] + 1..m.row_ptr[j + 1] {
                let l = m.col[ejl];
                if l != i && row_i.binary_search(&l).is_err() {
                    fill.push((eij as u32, ejl as u32));
                }
            }
        }
        ptr.push(fill.len());
    }
    (fill, ptr)
}
