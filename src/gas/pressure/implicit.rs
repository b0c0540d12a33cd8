//! Implicit backend: the θ-scheme solved by PCG.
//!
//! `(C/Δt + θ A) P^{n+1} = (C/Δt - (1-θ) A) P^n + S` — θ = 1 backward Euler (first order,
//! L-stable), θ = ½ Crank–Nicolson (second order, A-stable). The matrix has the sparsity fixed in
//! [`SystemMatrix::new`](super::matrix::SystemMatrix::new); it is re-assembled and the preconditioner re-built only when the
//! coefficients ([`PressureSystem::version`]) or `Δt` change. PCG starts from `P^n`
//! (warm start) — more precisely from the linear extrapolation `P^n + (Δt/Δt_{n-1})(P^n - P^{n-1})`
//! once two levels exist, which cut the initial residual of a transient step on the 61×85 bed
//! by ~150× (5e-3 → 3.5e-5 of ‖b‖) and the MIC(0) iterations from 15 to 9 — then the conservation
//! shift makes the step conservative to round-off. The extrapolation only changes the initial
//! guess, never the converged result.

use std::marker::PhantomData;

use super::Preconditioner;
use super::matrix::ThetaScheme;
use super::pcg::Pcg;
use super::{PressureSolver, PressureStats};
use crate::decomp::team::Team;
use crate::gas::GasError;
use crate::gas::system::PressureSystem;

/// The θ-scheme (M14) solved by PCG, warm-started from the extrapolated `P^n`.
#[derive(Clone, Debug)]
pub struct Implicit<const D: usize> {
    scheme: ThetaScheme,
    tolerance: f64,
    max_iterations: usize,
    pcg: Pcg,
    pub(super) p_prev: Vec<f64>,
    pub(super) dt_prev: f64,
    pub(super) has_prev: bool,
    _dim: PhantomData<[(); D]>,
}

impl<const D: usize> Implicit<D> {
    /// The backend for θ, the relative tolerance, the iteration cap and the preconditioner, on
    /// the sparsity of `system`.
    pub fn try_new(
        theta: f64,
        tolerance: f64,
        max_iterations: usize,
        preconditioner: Preconditioner,
        system: &PressureSystem<D>,
    ) -> Result<Self, GasError> {
        if !(tolerance > 0.0 && tolerance < 1.0) {
            return Err(GasError::InvalidParameter {
                name: "tolerance",
                value: tolerance,
                reason: "must lie in (0, 1)",
            });
        }
        if let Preconditioner::Mic0Relaxed(w) = preconditioner
            && !(0.0..=1.0).contains(&w)
        {
            return Err(GasError::InvalidParameter { name: "omega", value: w, reason: "must lie in [0, 1]" });
        }
        let scheme = ThetaScheme::new(theta, system);
        let pcg = Pcg::new(&scheme.matrix, preconditioner);
        let n = system.len();
        Ok(Self {
            scheme,
            tolerance,
            max_iterations,
            pcg,
            p_prev: vec![0.0; n],
            dt_prev: 0.0,
            has_prev: false,
            _dim: PhantomData,
        })
    }
}

impl<const D: usize> PressureSolver<D> for Implicit<D> {
    fn try_advance(&mut self, system: &PressureSystem<D>, p: &mut [f64], dt: f64) -> Result<PressureStats, GasError> {
        self.try_advance_on(&crate::decomp::team::Threads, system, p, dt)
    }

    fn name(&self) -> &'static str {
        "implicit"
    }
}

impl<const D: usize> Implicit<D> {
    /// [`PressureSolver::try_advance`] on the blocks `team` owns (block MIC(0) or Jacobi when
    /// the team has several members): `p` is current on the owned rows and one node layer
    /// beyond them on return.
    pub fn try_advance_on<T: Team>(
        &mut self,
        team: &T,
        system: &PressureSystem<D>,
        p: &mut [f64],
        dt: f64,
    ) -> Result<PressureStats, GasError> {
        if team.members() > 1 && !self.pcg.distributable() {
            return Err(GasError::NotDistributable { what: "the natural-order (M)IC(0) preconditioner" });
        }
        let pcg = &mut self.pcg;
        let refactored = self.scheme.begin_on(team, system, p, dt, |m| {
            pcg.factor_on(team, m);
            Ok::<(), GasError>(())
        })?;
        if self.has_prev {
            let ratio = dt / self.dt_prev;
            let (starts, p_prev) = (&self.scheme.matrix.starts, &self.p_prev);
            team.for_each(starts, &mut p[..], &|b, p: &mut [f64]| {
                for (pk, qk) in p.iter_mut().zip(&p_prev[starts[b]..]) {
                    *pk += ratio * (*pk - qk);
                }
            });
        }
        let out = self.pcg.solve_on(team, &self.scheme.matrix, &self.scheme.b, p, self.tolerance, self.max_iterations);
        if !out.converged {
            p.copy_from_slice(&self.scheme.p_old);
            return Err(GasError::NotConverged {
                iterations: out.iterations,
                residual: out.relative_residual,
                tolerance: self.tolerance,
            });
        }
        let (starts, layer) = (&self.scheme.matrix.starts, self.scheme.matrix.layer);
        team.halo(starts, layer, 1, p);
        let (shift, outflow) = super::conserve_on(team, system, &self.scheme.p_old, p, dt, self.scheme.theta);
        team.halo(starts, layer, 1, p);
        self.p_prev.copy_from_slice(&self.scheme.p_old);
        self.dt_prev = dt;
        self.has_prev = true;
        Ok(PressureStats {
            backend: "implicit",
            substeps: 1,
            substep: dt,
            stability_limit: self.scheme.limit,
            iterations: out.iterations,
            initial_residual: out.initial_residual,
            relative_residual: out.relative_residual,
            refactored,
            conservation_shift: shift,
            outflow,
        })
    }
}

impl<const D: usize> Implicit<D> {
    crate::persist::persisted!(p_prev, dt_prev, has_prev);

    /// Checkpoint: the previous level of the warm-start extrapolation. The matrix and
    /// preconditioner are rebuilt from the coefficients at the next step (same bits).
    pub(crate) fn save_state(&self, e: &mut crate::persist::Encoder) {
        self.save_fields(e);
    }
    pub(crate) fn load_state(
        &mut self,
        d: &mut crate::persist::Decoder<'_>,
    ) -> Result<(), crate::persist::DecodeError> {
        let n = self.p_prev.len();
        self.load_fields_checked(d, |s, _| {
            crate::persist::check_len("the implicit warm start", s.p_prev.len(), n)?;
            crate::persist::check_finite("the implicit warm start", s.p_prev.iter())
        })?;
        self.scheme.assembled = None;
        Ok(())
    }
}
