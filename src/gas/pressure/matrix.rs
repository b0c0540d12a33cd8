//! The θ-scheme matrix `M = C/Δt + θ A` in CSR form, with a sparsity fixed at construction.
//!
//! Row `k` of an unknown holds `c_k/Δt + θ Σ_{f ∋ k} T_f` on the diagonal and `-θ T_f` for each
//! face to another unknown; a Dirichlet row is the identity and no unknown row refers to a
//! Dirichlet column (they hold `P = 0`), so `M` is symmetric positive definite (the rows are the
//! control-volume integrals of eq. 8). Columns are sorted within each row. Re-assembly writes
//! the values in place: each stored entry remembers the face it comes from.
//!
//! The right-hand side is `b = C P^n / Δt - (1-θ) A P^n + S` on unknowns and `0` on Dirichlet
//! rows.
//!
//! Rows are numbered like the nodes, so the rows of a block of the lattice's decomposition
//! ([`crate::decomp::Slabs`]) are one contiguous range: assembly, the right-hand side and the
//! product run block by block, each block writing its own rows (and reading the ghost layers
//! of `x` in the product).

use crate::decomp::exec::{self, Rows};
use crate::gas::system::PressureSystem;

const DIAGONAL: u32 = u32::MAX;

#[derive(Clone, Debug)]
pub struct SystemMatrix {
    pub n: usize,
    pub row_ptr: Vec<usize>,
    pub col: Vec<usize>,
    pub val: Vec<f64>,
    /// Position of the diagonal entry of each row.
    pub diag: Vec<usize>,
    /// Face index of each entry (`DIAGONAL` on the diagonal).
    entry_face: Vec<u32>,
    /// `A P^n` workspace for the right-hand side.
    work: Vec<f64>,
    /// Row boundaries of the blocks (the node boundaries of the system's slabs).
    pub starts: Vec<usize>,
    /// Dirichlet rows (identity rows: no unknown row refers to them).
    pub dirichlet: Vec<bool>,
    /// Rows per node layer (the stride of the vertical axis).
    pub layer: usize,
}

impl SystemMatrix {
    pub fn new<const D: usize>(system: &PressureSystem<D>) -> Self {
        let n = system.len();
        let mut rows: Vec<Vec<(usize, u32)>> = (0..n).map(|k| vec![(k, DIAGONAL)]).collect();
        for (f, face) in system.faces().iter().enumerate() {
            let (a, b) = (face.lower as usize, face.upper as usize);
            if !system.dirichlet[a] && !system.dirichlet[b] {
                rows[a].push((b, f as u32));
                rows[b].push((a, f as u32));
            }
        }
        let mut row_ptr = Vec::with_capacity(n + 1);
        let mut col = Vec::new();
        let mut entry_face = Vec::new();
        let mut diag = Vec::with_capacity(n);
        row_ptr.push(0);
        for mut r in rows {
            r.sort_unstable_by_key(|e| e.0);
            for (c, f) in r {
                if f == DIAGONAL {
                    diag.push(col.len());
                }
                col.push(c);
                entry_face.push(f);
            }
            row_ptr.push(col.len());
        }
        let nnz = col.len();
        let starts = system.slabs().node_starts().to_vec();
        let dirichlet = system.dirichlet.clone();
        let layer = system.slabs().layer();
        Self { n, row_ptr, col, val: vec![0.0; nnz], diag, entry_face, work: vec![0.0; n], starts, dirichlet, layer }
    }

    /// Write `M = C/Δt + θ A` into the fixed sparsity.
    pub fn assemble<const D: usize>(&mut self, system: &PressureSystem<D>, dt: f64, theta: f64) {
        let (starts, entry_face) = (&self.starts, &self.entry_face);
        let rows = Rows { ptr: &self.row_ptr, val: &mut self.val[..] };
        exec::for_each(starts, rows, &|b, rows: Rows<'_, f64>| {
            let base = rows.ptr[0];
            for (i, k) in (starts[b]..starts[b + 1]).enumerate() {
                for e in rows.ptr[i]..rows.ptr[i + 1] {
                    let f = entry_face[e];
                    rows.val[e - base] = if f != DIAGONAL {
                        -theta * system.transmissibility[f as usize]
                    } else if system.dirichlet[k] {
                        1.0
                    } else {
                        system.storage[k] / dt + theta * system.conductance_sum[k]
                    };
                }
            }
        });
    }

    /// `b = C P^n / Δt - (1-θ) A P^n + S` (0 on Dirichlet rows).
    pub fn rhs<const D: usize>(&mut self, system: &PressureSystem<D>, p: &[f64], dt: f64, theta: f64, b: &mut [f64]) {
        // backward Euler (θ = 1) has no explicit part: `A P^n` is not needed
        let explicit = theta < 1.0;
        if explicit {
            system.apply(p, &mut self.work);
        }
        let (starts, work) = (&self.starts, &self.work);
        exec::for_each(starts, b, &|blk, b: &mut [f64]| {
            for (bk, k) in b.iter_mut().zip(starts[blk]..) {
                let old = system.storage[k] * p[k] / dt;
                let old = if explicit { old - (1.0 - theta) * work[k] } else { old };
                *bk = if system.dirichlet[k] { 0.0 } else { old + system.source[k] };
            }
        });
    }

    /// Row `i` of `M x`.
    #[inline(always)]
    pub fn row_dot(&self, i: usize, x: &[f64]) -> f64 {
        let (a, b) = (self.row_ptr[i], self.row_ptr[i + 1]);
        let mut s = 0.0;
        for (v, &c) in self.val[a..b].iter().zip(&self.col[a..b]) {
            s += v * x[c];
        }
        s
    }

    /// `y = M x`.
    #[inline]
    pub fn mul(&self, x: &[f64], y: &mut [f64]) {
        for (i, yi) in y.iter_mut().enumerate() {
            *yi = self.row_dot(i, x);
        }
    }
}

/// The θ-scheme shell the implicit and direct backends share (`docs/model.md` (M14)): the
/// matrix, re-assembled only when the coefficients ([`PressureSystem::version`]) or `Δt`
/// change, the right-hand side, `P^n` kept for the conservation shift, and the explicit
/// stability limit reported with the step. Each backend brings its own solve of `M P^{n+1} = b`.
#[derive(Clone, Debug)]
pub(crate) struct ThetaScheme {
    /// θ: 1 backward Euler, ½ Crank–Nicolson.
    pub(crate) theta: f64,
    pub(crate) matrix: SystemMatrix,
    /// The right-hand side `b` of the step.
    pub(crate) b: Vec<f64>,
    /// `P^n`, the level the step started from.
    pub(crate) p_old: Vec<f64>,
    /// `(version, Δt)` the matrix is assembled (and factored) for; `None`: not yet, or a
    /// factorization failed.
    pub(crate) assembled: Option<(u64, f64)>,
    /// The explicit backend's stability limit for these coefficients (reported, not used).
    pub(crate) limit: f64,
}

impl ThetaScheme {
    pub(crate) fn new<const D: usize>(theta: f64, system: &PressureSystem<D>) -> Self {
        let matrix = SystemMatrix::new(system);
        let n = matrix.n;
        Self { theta, matrix, b: vec![0.0; n], p_old: vec![0.0; n], assembled: None, limit: f64::INFINITY }
    }

    /// Start a step of `Δt` from `p = P^n`: re-assemble `M` if the coefficients or `Δt`
    /// changed and hand it to `factor` (the backend's preconditioner or factorization), then
    /// form `b` and keep `P^n`. Returns whether `M` was re-assembled.
    pub(crate) fn begin<const D: usize, E>(
        &mut self,
        system: &PressureSystem<D>,
        p: &[f64],
        dt: f64,
        factor: impl FnOnce(&SystemMatrix) -> Result<(), E>,
    ) -> Result<bool, E> {
        let key = (system.version, dt);
        let refactored = self.assembled != Some(key);
        if refactored {
            self.assembled = None;
            self.matrix.assemble(system, dt, self.theta);
            factor(&self.matrix)?;
            self.assembled = Some(key);
            self.limit = system.explicit_limit();
        }
        self.matrix.rhs(system, p, dt, self.theta, &mut self.b);
        self.p_old.copy_from_slice(p);
        Ok(refactored)
    }

    /// Finish the step: the conservation shift of `p = P^{n+1}` (`docs/model.md` (M15)).
    /// Returns `(δ, outflow volume of the step)`.
    pub(crate) fn conserve<const D: usize>(&self, system: &PressureSystem<D>, p: &mut [f64], dt: f64) -> (f64, f64) {
        super::conserve(system, &self.p_old, p, dt, self.theta)
    }
}
