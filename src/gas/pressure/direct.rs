//! Direct backend (feature `direct`): the θ-scheme solved by faer's sparse Cholesky `LLᵀ`.
//!
//! The reference for the other backends. The symbolic analysis (AMD ordering, elimination
//! tree, supernodes) is done once for the fixed sparsity of [`SystemMatrix`](super::matrix::SystemMatrix); the numeric
//! factorization is redone only when the coefficients or `Δt` change, into preallocated storage
//! and scratch (faer's low-level API: `factorize_symbolic_cholesky`,
//! `SymbolicCholesky::factorize_numeric_llt`, `LltRef::solve_in_place_with_conj`). The matrix is
//! symmetric, so the arrays of its sprs CSR form are also its CSC arrays; the lower triangle is
//! read.

use std::marker::PhantomData;

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{SymbolicCholesky, SymmetricOrdering, factorize_symbolic_cholesky};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

use super::matrix::ThetaScheme;
use super::{PressureSolver, PressureStats};
use crate::gas::GasError;
use crate::gas::system::PressureSystem;

/// The θ-scheme (M14) solved by sparse Cholesky (the reference backend).
pub struct Direct<const D: usize> {
    scheme: ThetaScheme,
    symbolic: SymbolicCholesky<usize>,
    factor: Vec<f64>,
    scratch: MemBuffer,
    _dim: PhantomData<[(); D]>,
}

impl<const D: usize> std::fmt::Debug for Direct<D> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Direct").field("theta", &self.scheme.theta).field("n", &self.scheme.matrix.n).finish()
    }
}

impl<const D: usize> Direct<D> {
    /// The backend for θ on the sparsity of `system` (symbolic analysis done here).
    pub fn try_new(theta: f64, system: &PressureSystem<D>) -> Result<Self, GasError> {
        let scheme = ThetaScheme::new(theta, system);
        let matrix = &scheme.matrix;
        let n = matrix.n;
        let pattern = SymbolicSparseColMatRef::new_checked(n, n, matrix.row_ptr(), None, matrix.col());
        let symbolic = factorize_symbolic_cholesky(pattern, Side::Lower, SymmetricOrdering::Amd, Default::default())
            .map_err(|e| GasError::Factorization(format!("symbolic analysis: {e:?}")))?;
        let req = StackReq::any_of(&[
            symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
            symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
        ]);
        let scratch = MemBuffer::try_new(req).map_err(|e| GasError::Factorization(format!("scratch: {e:?}")))?;
        let factor = vec![0.0; symbolic.len_val()];
        Ok(Self { scheme, symbolic, factor, scratch, _dim: PhantomData })
    }

    /// Nonzeros of the Cholesky factor.
    pub fn factor_len(&self) -> usize {
        self.factor.len()
    }
}

impl<const D: usize> PressureSolver<D> for Direct<D> {
    fn try_advance(&mut self, system: &PressureSystem<D>, p: &mut [f64], dt: f64) -> Result<PressureStats, GasError> {
        let n = self.scheme.matrix.n;
        let (symbolic, factor, scratch) = (&self.symbolic, &mut self.factor, &mut self.scratch);
        let refactored = self.scheme.begin(system, p, dt, |m| {
            let pattern = SymbolicSparseColMatRef::new_checked(n, n, m.row_ptr(), None, m.col());
            let a = SparseColMatRef::new(pattern, m.val());
            symbolic
                .factorize_numeric_llt(
                    factor,
                    a,
                    Side::Lower,
                    LltRegularization::default(),
                    Par::Seq,
                    MemStack::new(scratch),
                    Default::default(),
                )
                .map(|_| ())
                .map_err(|e| GasError::Factorization(format!("numeric LLᵀ: {e:?}")))
        })?;
        p.copy_from_slice(&self.scheme.b);
        let llt = faer::sparse::linalg::cholesky::LltRef::new(&self.symbolic, &self.factor);
        llt.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(p, n, 1),
            Par::Seq,
            MemStack::new(&mut self.scratch),
        );
        let (shift, outflow) = self.scheme.conserve(system, p, dt);
        Ok(PressureStats {
            backend: "direct",
            substeps: 1,
            substep: dt,
            stability_limit: self.scheme.limit,
            refactored,
            conservation_shift: shift,
            outflow,
            ..Default::default()
        })
    }

    fn name(&self) -> &'static str {
        "direct"
    }
}
