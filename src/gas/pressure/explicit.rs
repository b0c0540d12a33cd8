//! Explicit backend: forward Euler in flux form with automatic sub-stepping.
//!
//! `P_k ← P_k + h / c_k [ S_k - Σ_{f ∋ k} T_f (P_k - P_m) ]` on every unknown, `h ≤ h_max`,
//! `h_max = min_k c_k / Σ_{f ∋ k} T_f` ([`PressureSystem::explicit_limit`]). At or below
//! `h_max` the update is a convex combination of old values (discrete maximum principle) and is
//! stable; the step `dt` is cut into `m = ⌈dt / h_max⌉` equal sub-steps. If `m` would exceed
//! `max_substeps` the step is refused with [`GasError::ExplicitSubstepCap`] before anything is
//! changed. With the paper's `Pe = 2e-4`, `h_max ≈ 7e-6 τ` in 2D: a grain step of `1e-3 τ`
//! costs ~140 sub-steps.
//!
//! Each sub-step is conservative to round-off: the flux through a face is computed once and
//! added to one node and subtracted from the other, and the volume leaving through the
//! Dirichlet nodes is accumulated sub-step by sub-step.

use std::marker::PhantomData;

use super::{PressureSolver, PressureStats};
use crate::gas::GasError;
use crate::gas::system::PressureSystem;

/// Forward Euler in flux form with automatic sub-stepping under the stability limit (§6).
#[derive(Clone, Debug)]
pub struct Explicit<const D: usize> {
    max_substeps: usize,
    tendency: Vec<f64>,
    _dim: PhantomData<[(); D]>,
}

impl<const D: usize> Explicit<D> {
    /// The backend, refusing a step that needs more than `max_substeps` sub-steps.
    pub fn try_new(max_substeps: usize, system: &PressureSystem<D>) -> Result<Self, GasError> {
        if max_substeps == 0 {
            return Err(GasError::InvalidParameter { name: "max_substeps", value: 0.0, reason: "must be at least 1" });
        }
        Ok(Self { max_substeps, tendency: vec![0.0; system.len()], _dim: PhantomData })
    }

    /// Sub-steps needed for a step `dt` under `system`, and the sub-step length.
    pub fn plan(&self, system: &PressureSystem<D>, dt: f64) -> (usize, f64, f64) {
        let limit = system.explicit_limit();
        let m = (dt / limit).ceil().max(1.0);
        let m = if m.is_finite() && m < usize::MAX as f64 { m as usize } else { usize::MAX };
        (m, dt / m as f64, limit)
    }
}

impl<const D: usize> PressureSolver<D> for Explicit<D> {
    fn try_advance(&mut self, system: &PressureSystem<D>, p: &mut [f64], dt: f64) -> Result<PressureStats, GasError> {
        let (m, h, limit) = self.plan(system, dt);
        if m > self.max_substeps {
            return Err(GasError::ExplicitSubstepCap { dt, limit, needed: m, cap: self.max_substeps });
        }
        let mut outflow = 0.0;
        let faces = system.faces();
        for _ in 0..m {
            outflow += h * system.outflow_rate(p);
            self.tendency.copy_from_slice(&system.source);
            for (face, &t) in faces.iter().zip(&system.transmissibility) {
                let (a, b) = (face.lower as usize, face.upper as usize);
                let flux = t * (p[a] - p[b]);
                self.tendency[a] -= flux;
                self.tendency[b] += flux;
            }
            for (k, pk) in p.iter_mut().enumerate() {
                if !system.dirichlet[k] {
                    *pk += h * self.tendency[k] / system.storage[k];
                }
            }
        }
        Ok(PressureStats {
            backend: "explicit",
            substeps: m,
            substep: h,
            stability_limit: limit,
            outflow,
            ..Default::default()
        })
    }

    fn name(&self) -> &'static str {
        "explicit"
    }
}
