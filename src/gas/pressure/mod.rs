//! Pressure backends: advance eq. 8 by one time step.
//!
//! Every backend advances the integrated system of [`PressureSystem`]
//! (`C dP/dt = -A P + S`, see `system.rs`) and reports what it did in [`PressureStats`]:
//!
//! - [`explicit::Explicit`] — forward Euler in flux form, sub-stepping itself under its
//!   stability limit `min_k c_k / Σ T` (never silently unstable);
//! - [`implicit::Implicit`] (feature `implicit-cg`): the θ-scheme
//!   `(C/Δt + θA) P^{n+1} = (C/Δt - (1-θ)A) P^n + S` (θ = 1 backward Euler, θ = ½
//!   Crank–Nicolson), solved by preconditioned conjugate gradients ([`pcg`]) on a CSR matrix of
//!   fixed sparsity, warm-started from `P^n`;
//! - [`direct::Direct`] (feature `direct`): the same θ-scheme solved by faer's sparse Cholesky,
//!   the reference.
//!
//! The implicit backends finish with a *conservation shift*: a uniform shift `δ` of the unknowns
//! chosen so that the sum over unknowns of the linear residual vanishes to round-off. With it the
//! discrete gas ledger (`stored + left = injected - removed + displaced`) closes to round-off
//! whatever the solver tolerance; `δ` is of the order of the solver residual and is reported.

#[cfg(feature = "implicit-cg")]
pub mod coarse;
#[cfg(feature = "direct")]
pub mod direct;
pub mod explicit;
#[cfg(feature = "implicit-cg")]
mod factor;
#[cfg(feature = "implicit-cg")]
pub mod implicit;
#[cfg(any(feature = "implicit-cg", feature = "direct"))]
pub mod matrix;
#[cfg(feature = "implicit-cg")]
pub mod pcg;
#[cfg(feature = "implicit-cg")]
pub mod wavefront;

use super::GasError;
use super::system::PressureSystem;

#[cfg(feature = "direct")]
pub use direct::Direct;
pub use explicit::Explicit;
#[cfg(feature = "implicit-cg")]
pub use implicit::Implicit;
#[cfg(any(feature = "implicit-cg", feature = "direct"))]
pub use matrix::SystemMatrix;

/// PCG preconditioner of the implicit backend (see `pcg.rs`; declared here, whatever the
/// features, so that configurations stay valid when the implicit backend is compiled out).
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
    /// MIC(0) per block of the decomposition (block Jacobi) with a coarse level.
    BlockMic0,
}

impl Preconditioner {
    /// True if the preconditioner acts block by block (Jacobi and block MIC(0)), so that the
    /// blocks can be owned by different ranks.
    #[cfg_attr(not(any(feature = "implicit-cg", feature = "soft-sphere")), allow(dead_code))]
    pub(crate) fn blocked(self) -> bool {
        matches!(self, Preconditioner::Jacobi | Preconditioner::BlockMic0)
    }
}

/// What a backend did during one step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PressureStats {
    /// Backend name.
    pub backend: &'static str,
    /// Explicit: number of sub-steps; implicit/direct: 1.
    pub substeps: usize,
    /// Explicit: sub-step length; implicit/direct: `dt`.
    pub substep: f64,
    /// Explicit: stability limit `min c/ΣT`; implicit/direct: the same number, for reference.
    pub stability_limit: f64,
    /// PCG iterations (0 for the other backends).
    pub iterations: usize,
    /// `‖b - M x‖ / ‖b‖` before the first iteration (warm start quality); 0 when not computed.
    pub initial_residual: f64,
    /// `‖b - M x‖ / ‖b‖` at the end (PCG: recursive residual); 0 for explicit.
    pub relative_residual: f64,
    /// Matrix assembled and preconditioner/factor rebuilt in this step.
    pub refactored: bool,
    /// Conservation shift `δ` applied to the unknowns.
    pub conservation_shift: f64,
    /// Gas volume that left through the Dirichlet nodes during the step.
    pub outflow: f64,
}

/// One kind of pressure solver: advance `p` by `dt` under `system`.
pub trait PressureSolver<const D: usize> {
    /// Advance `p` from `t` to `t + dt` (the sources in `system.source` are step means).
    /// On error `p` is left unchanged.
    fn try_advance(&mut self, system: &PressureSystem<D>, p: &mut [f64], dt: f64) -> Result<PressureStats, GasError>;

    /// Backend name.
    fn name(&self) -> &'static str;
}

/// Solver configuration (all variants exist whatever the features; building a backend whose
/// feature is off is a typed error).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SolverConfig {
    /// Forward Euler with automatic sub-stepping, refusing beyond `max_substeps` per step.
    Explicit {
        /// Sub-steps allowed per step.
        max_substeps: usize,
    },
    /// θ-scheme (M14) + PCG: relative tolerance `‖r‖ ≤ tolerance ‖b‖`.
    Implicit {
        /// θ ∈ [½, 1]: 1 backward Euler, ½ Crank–Nicolson.
        theta: f64,
        /// Relative residual at which PCG stops.
        tolerance: f64,
        /// PCG iteration cap (beyond it: [`GasError::NotConverged`]).
        max_iterations: usize,
        /// The PCG preconditioner.
        preconditioner: Preconditioner,
    },
    /// θ-scheme (M14) + sparse Cholesky.
    Direct {
        /// θ ∈ [½, 1].
        theta: f64,
    },
}

impl SolverConfig {
    /// Backward Euler + MIC(0)-PCG at relative tolerance `tolerance`.
    pub fn implicit(theta: f64, tolerance: f64) -> Self {
        SolverConfig::Implicit { theta, tolerance, max_iterations: 1000, preconditioner: Preconditioner::default() }
    }
}

impl Default for SolverConfig {
    fn default() -> Self {
        Self::implicit(1.0, 1e-6)
    }
}

/// Static dispatch over the backends.
#[derive(Debug)]
pub enum PressureBackend<const D: usize> {
    /// Forward Euler, sub-stepped.
    Explicit(Explicit<D>),
    /// θ-scheme + PCG.
    #[cfg(feature = "implicit-cg")]
    Implicit(Implicit<D>),
    /// θ-scheme + sparse Cholesky.
    #[cfg(feature = "direct")]
    Direct(Direct<D>),
}

impl<const D: usize> PressureBackend<D> {
    /// Build the backend of `cfg` for the sparsity of `system`.
    pub fn try_new(cfg: &SolverConfig, system: &PressureSystem<D>) -> Result<Self, GasError> {
        check_theta(cfg)?;
        match *cfg {
            SolverConfig::Explicit { max_substeps } => Ok(Self::Explicit(Explicit::try_new(max_substeps, system)?)),
            #[cfg(feature = "implicit-cg")]
            SolverConfig::Implicit { theta, tolerance, max_iterations, preconditioner } => {
                Ok(Self::Implicit(Implicit::try_new(theta, tolerance, max_iterations, preconditioner, system)?))
            }
            #[cfg(not(feature = "implicit-cg"))]
            SolverConfig::Implicit { .. } => {
                Err(GasError::BackendDisabled { backend: "implicit", feature: "implicit-cg" })
            }
            #[cfg(feature = "direct")]
            SolverConfig::Direct { theta } => Ok(Self::Direct(Direct::try_new(theta, system)?)),
            #[cfg(not(feature = "direct"))]
            SolverConfig::Direct { .. } => Err(GasError::BackendDisabled { backend: "direct", feature: "direct" }),
        }
    }
}

fn check_theta(cfg: &SolverConfig) -> Result<(), GasError> {
    let theta = match *cfg {
        SolverConfig::Explicit { .. } => return Ok(()),
        SolverConfig::Implicit { theta, .. } | SolverConfig::Direct { theta } => theta,
    };
    if (0.5..=1.0).contains(&theta) {
        Ok(())
    } else {
        Err(GasError::InvalidParameter {
            name: "theta",
            value: theta,
            reason: "the θ-scheme is unconditionally stable only for ½ ≤ θ ≤ 1",
        })
    }
}

impl<const D: usize> PressureBackend<D> {
    /// [`PressureSolver::try_advance`] on the blocks `team` owns: the implicit backend (with a
    /// block preconditioner) across ranks, any backend on the threads of one process.
    pub fn try_advance_on<T: crate::decomp::team::Team>(
        &mut self,
        team: &T,
        system: &PressureSystem<D>,
        p: &mut [f64],
        dt: f64,
    ) -> Result<PressureStats, GasError> {
        match self {
            #[cfg(feature = "implicit-cg")]
            Self::Implicit(s) => s.try_advance_on(team, system, p, dt),
            _ if team.members() == 1 => self.try_advance(system, p, dt),
            _ => Err(GasError::NotDistributable { what: "the explicit and direct pressure backends" }),
        }
    }
}

impl<const D: usize> PressureSolver<D> for PressureBackend<D> {
    #[inline]
    fn try_advance(&mut self, system: &PressureSystem<D>, p: &mut [f64], dt: f64) -> Result<PressureStats, GasError> {
        match self {
            Self::Explicit(s) => s.try_advance(system, p, dt),
            #[cfg(feature = "implicit-cg")]
            Self::Implicit(s) => s.try_advance(system, p, dt),
            #[cfg(feature = "direct")]
            Self::Direct(s) => s.try_advance(system, p, dt),
        }
    }

    fn name(&self) -> &'static str {
        match self {
            Self::Explicit(s) => PressureSolver::<D>::name(s),
            #[cfg(feature = "implicit-cg")]
            Self::Implicit(s) => PressureSolver::<D>::name(s),
            #[cfg(feature = "direct")]
            Self::Direct(s) => PressureSolver::<D>::name(s),
        }
    }
}

/// The conservation shift of the θ-scheme (see the module docs).
///
/// The exact discrete step satisfies, summed over the unknowns,
/// `Σ c (P^{n+1} - P^n) + Δt [θ F(P^{n+1}) + (1-θ) F(P^n)] = Δt Σ S`, with `F` the outflow rate
/// into the Dirichlet nodes. Shifting every unknown by `δ` changes the left side by
/// `δ (Σ c + Δt θ Σ_{boundary} T)`; `δ` is chosen to cancel the discrepancy left by the linear
/// solver. Returns `(δ, outflow volume of the step)`.
#[cfg_attr(not(feature = "direct"), allow(dead_code))]
pub(crate) fn conserve<const D: usize>(
    system: &PressureSystem<D>,
    p_old: &[f64],
    p: &mut [f64],
    dt: f64,
    theta: f64,
) -> (f64, f64) {
    conserve_on(&crate::decomp::team::Threads, system, p_old, p, dt, theta)
}

/// [`conserve`] over the blocks `team` owns: the sums over every block's leaves, the outflow
/// through the open top (its faces lie in the last block and the layer below it) as the last
/// block's owner computes it. `p` and `p_old` must be current one layer beyond the owned blocks.
pub(crate) fn conserve_on<const D: usize, T: crate::decomp::team::Team>(
    team: &T,
    system: &PressureSystem<D>,
    p_old: &[f64],
    p: &mut [f64],
    dt: f64,
    theta: f64,
) -> (f64, f64) {
    let starts = system.slabs().node_starts();
    let last = starts.len() - 2;
    let outflow = |p: &[f64]| team.owners_value(last, if team.owns(last) { system.outflow_rate(p) } else { 0.0 });
    let [stored, storage, source] = team.sums(starts, (), &|b, ()| {
        let (mut stored, mut storage, mut source) = (0.0, 0.0, 0.0);
        for k in starts[b]..starts[b + 1] {
            if !system.dirichlet[k] {
                stored += system.storage[k] * (p[k] - p_old[k]);
                storage += system.storage[k];
                source += system.source[k];
            }
        }
        [stored, storage, source]
    });
    let out_old = outflow(p_old);
    let out_new = outflow(p);
    let conductance = team.owners_value(last, if team.owns(last) { system.boundary_conductance() } else { 0.0 });
    let discrepancy = dt * source - stored - dt * (theta * out_new + (1.0 - theta) * out_old);
    let shift = discrepancy / (storage + dt * theta * conductance);
    team.for_each(starts, &mut p[..], &|b, p: &mut [f64]| {
        for (pk, k) in p.iter_mut().zip(starts[b]..) {
            if !system.dirichlet[k] {
                *pk += shift;
            }
        }
    });
    // the last block's owner shifted its own rows: its outflow is current
    let out_new = outflow(p);
    (shift, dt * (theta * out_new + (1.0 - theta) * out_old))
}

impl<const D: usize> PressureBackend<D> {
    /// Checkpoint: the backend's state carried between steps (only the implicit backend has
    /// any: its warm start; the direct factor and the explicit tendency are recomputed).
    /// The node values the backend carries from step to step (the implicit warm start's
    /// previous level; nothing for the others): with [`Self::warm_start_mut`] and
    /// [`Self::copy_warm_scalars`], what a copy assembled from a team's nodes needs to step on
    /// as this backend would (`gas::nodes`).
    pub(crate) fn warm_start(&self) -> &[f64] {
        match self {
            #[cfg(feature = "implicit-cg")]
            Self::Implicit(s) => &s.p_prev,
            _ => &[],
        }
    }

    /// [`Self::warm_start`], to be overwritten.
    pub(crate) fn warm_start_mut(&mut self) -> &mut [f64] {
        match self {
            #[cfg(feature = "implicit-cg")]
            Self::Implicit(s) => &mut s.p_prev,
            _ => &mut [],
        }
    }

    /// Take the warm start's numbers that are not per node (the last step's length, whether
    /// there was one) from `other`, the same backend.
    pub(crate) fn copy_warm_scalars(&mut self, other: &Self) {
        #[cfg(feature = "implicit-cg")]
        if let (Self::Implicit(a), Self::Implicit(b)) = (self, other) {
            (a.dt_prev, a.has_prev) = (b.dt_prev, b.has_prev);
        }
        #[cfg(not(feature = "implicit-cg"))]
        let _ = (self, other);
    }

    pub(crate) fn save_state(&self, e: &mut crate::persist::Encoder) {
        e.put(&PressureSolver::<D>::name(self).to_string());
        match self {
            #[cfg(feature = "implicit-cg")]
            Self::Implicit(s) => s.save_state(e),
            _ => {}
        }
    }
    pub(crate) fn load_state(
        &mut self,
        d: &mut crate::persist::Decoder<'_>,
    ) -> Result<(), crate::persist::DecodeError> {
        let name: String = d.get()?;
        if name != PressureSolver::<D>::name(self) {
            return Err(crate::persist::DecodeError::Invalid(format!(
                "the checkpoint holds {name} pressure state, the scene uses {}",
                PressureSolver::<D>::name(self)
            )));
        }
        match self {
            #[cfg(feature = "implicit-cg")]
            Self::Implicit(s) => s.load_state(d),
            _ => Ok(()),
        }
    }
}
