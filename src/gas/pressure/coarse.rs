//! The coarse level of the block preconditioner: one unknown per block of the lattice's
//! decomposition.
//!
//! Block Jacobi (MIC(0) per slab, [`super::pcg`]) cuts every coupling between slabs, so a
//! smooth error that varies from slab to slab — the vertical pressure profile of a bed — is
//! corrected only one slab per iteration (measured on the paper's fluidized bed: 6.6 PCG
//! iterations per step with natural-order MIC(0), 10–15 with 4–10 slabs). The coarse level
//! restores it: with `R` the aggregation of each slab's unknown nodes (`(R r)_b = Σ_{i ∈ b} r_i`,
//! Dirichlet nodes excluded), the preconditioner is the additive two-level
//!
//! ```text
//!   P⁻¹ r = P_bj⁻¹ r + Rᵀ E⁻¹ R r,     E = R M Rᵀ  (Galerkin),
//! ```
//!
//! symmetric positive definite as a sum of two. Slabs couple only to their neighbours (the
//! stencil reaches one layer), so `E` is tridiagonal, `E_bb = Σ_{i,j ∈ b} m_ij`,
//! `E_{b,b+1} = Σ_{i ∈ b, j ∈ b+1} m_ij`, and the coarse solve is a Thomas sweep over the
//! blocks (serial; a few operations per block). `r · P⁻¹ r = r · P_bj⁻¹ r + (R r) · E⁻¹ (R r)`,
//! so PCG needs no extra pass over the nodes for it.

/// The coarse system and its per-block vectors.
#[derive(Clone, Debug, Default)]
pub struct Coarse {
    /// Per block `[E_bb, E_{b,b+1}]` (the second zero for the last block).
    pub entries: Vec<f64>,
    /// Thomas factors: `1 / (E_bb - E_{b-1,b} c_{b-1})` and `c_b = E_{b,b+1}` times it.
    inv: Vec<f64>,
    c: Vec<f64>,
    /// Coarse residual `R r`, per block.
    pub residual: Vec<f64>,
    /// Coarse correction `E⁻¹ R r`, per block.
    pub correction: Vec<f64>,
}

impl Coarse {
    /// The coarse level over `blocks` blocks.
    pub fn new(blocks: usize) -> Self {
        Self {
            entries: vec![0.0; 2 * blocks],
            inv: vec![0.0; blocks],
            c: vec![0.0; blocks],
            residual: vec![0.0; blocks],
            correction: vec![0.0; blocks],
        }
    }

    /// Factor `E` from [`Self::entries`].
    pub fn factor(&mut self) {
        let mut c_prev = 0.0;
        let mut e_prev = 0.0;
        for b in 0..self.inv.len() {
            let (diag, up) = (self.entries[2 * b], self.entries[2 * b + 1]);
            // A block of Dirichlet nodes only (a one-layer block under an open top) has no
            // coarse unknown: its row and couplings are zero, and so is its correction (its
            // pivot would be 0 and the Thomas sweep would divide by it).
            let pivot = diag - e_prev * c_prev;
            let inv = if pivot != 0.0 { 1.0 / pivot } else { 0.0 };
            self.inv[b] = inv;
            self.c[b] = up * inv;
            c_prev = self.c[b];
            e_prev = up;
        }
    }

    /// `correction = E⁻¹ residual`; returns `residual · correction`.
    pub fn solve(&mut self) -> f64 {
        let n = self.inv.len();
        let mut y_prev = 0.0;
        for b in 0..n {
            let e_prev = if b > 0 { self.entries[2 * b - 1] } else { 0.0 };
            let y = (self.residual[b] - e_prev * y_prev) * self.inv[b];
            self.correction[b] = y;
            y_prev = y;
        }
        for b in (0..n.saturating_sub(1)).rev() {
            self.correction[b] -= self.c[b] * self.correction[b + 1];
        }
        self.residual.iter().zip(&self.correction).map(|(r, e)| r * e).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thomas_solves_a_tridiagonal_system() {
        // E = [[4, -1, 0], [-1, 4, -2], [0, -2, 5]], x = [1, 2, 3]
        let mut c = Coarse::new(3);
        c.entries = vec![4.0, -1.0, 4.0, -2.0, 5.0, 0.0];
        c.factor();
        c.residual = vec![2.0, 1.0, 11.0];
        let rx = c.solve();
        for (x, want) in c.correction.iter().zip([1.0, 2.0, 3.0]) {
            assert!((x - want).abs() < 1e-14, "{x} vs {want}");
        }
        assert!((rx - (2.0 + 2.0 + 33.0)).abs() < 1e-12);
    }

    #[test]
    fn a_block_without_unknowns_gets_no_correction() {
        // the last block holds Dirichlet nodes only (one layer under an open top): its row is
        // zero; the others solve as before, [[4, -1], [-1, 4]] x = [2, 7] → x = [1, 2]
        let mut c = Coarse::new(3);
        c.entries = vec![4.0, -1.0, 4.0, 0.0, 0.0, 0.0];
        c.factor();
        c.residual = vec![2.0, 7.0, 0.0];
        let rx = c.solve();
        assert!(rx.is_finite() && c.correction.iter().all(|x| x.is_finite()), "{:?}", c.correction);
        for (x, want) in c.correction.iter().zip([1.0, 2.0, 0.0]) {
            assert!((x - want).abs() < 1e-14, "{x} vs {want}");
        }
    }
}
