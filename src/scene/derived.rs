//! The numbers a scene resolves to before it runs (`grainflow check` prints them): the time
//! step and step counts, the adaptive dt's bounds, gravity from the Froude number, the settled
//! bed's profile.

use super::limits::MemoryEstimate;
use super::warnings::SceneWarning;
use super::{SceneError, SceneSpec, units, validate::positive};
use crate::sim::Simulation;

/// Numbers derived from a scene, printed by `grainflow check`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Derived {
    pub recommended_dt: f64,
    /// The fixed dt; with `adaptive`, the dt a fixed run would take (the settling's and the
    /// first step's before the controller's).
    pub dt: f64,
    /// Steps of the run (0 with `adaptive`: the count follows from the state).
    pub steps: u64,
    /// Steps between outputs (0 with `adaptive`).
    pub steps_per_output: u64,
    /// Outputs of the run (the time 0 not counted).
    pub outputs: u64,
    /// `collisions.dt = "adaptive"`: the controller's floor and ceiling (`docs/model.md` §15).
    pub adaptive: Option<AdaptiveReport>,
    pub gravity: f64,
    pub characteristic_speed: f64,
    pub grain_fraction: Option<f64>,
    /// The settled bed (`init = "settled"`): mean φs and its profile by height.
    pub bed: Option<BedReport>,
    /// Memory the scene needs, estimated before building it.
    pub memory: MemoryEstimate,
    /// Legal but likely mistakes (printed, not refused).
    #[serde(skip)]
    pub warnings: Vec<SceneWarning>,
}

/// The adaptive dt's resolved parameters (`grainflow check` prints them).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct AdaptiveReport {
    pub dt_min: f64,
    pub dt_max: f64,
    pub safety: f64,
    pub every: u64,
    pub factor: f64,
}

impl Derived {
    /// The run's end time: `outputs · output_every` (as the adaptive clock lands on it).
    pub fn t_end(&self, output_every: f64) -> f64 {
        self.outputs as f64 * output_every
    }

    /// A state at `step`, time `t` is at the end of the run.
    pub fn at_end(&self, step: u64, t: f64, output_every: f64) -> bool {
        match self.adaptive {
            Some(_) => t >= self.t_end(output_every),
            None => step >= self.steps,
        }
    }

    /// A state at `step`, time `t` lies beyond the end of the run.
    pub fn past_end(&self, step: u64, t: f64, output_every: f64) -> bool {
        match self.adaptive {
            Some(_) => t > self.t_end(output_every),
            None => step > self.steps,
        }
    }
}

/// The bed an `init = "settled"` scene starts from.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct BedReport {
    /// Time the settling took (τ; `settle_time` under `grains.settle = "time"`).
    pub settle_time: f64,
    /// Bed height: the top of the highest layer whose φs is at least half the bed's.
    pub height: f64,
    /// Mean φs over the bed's layers, the lowest and the two highest (the surface) left out.
    pub phi_s_mean: f64,
    /// Layer thickness of the profile (the lattice constant; 1 in a dry scene).
    pub dz: f64,
    /// φs by layer of thickness `dz` from the floor up to the bed height.
    pub phi_s_profile: Vec<f64>,
}

impl BedReport {
    pub(super) fn measure<const D: usize>(sim: &Simulation<D>, dz: f64, settle_time: f64) -> Self {
        let z = D - 1;
        let area: f64 = sim.domain.size.iter().take(z).product();
        let prof = crate::diagnostics::sedimentation::profile(&sim.grains, sim.domain.size[z], area, dz);
        let phi = prof.solid_fraction;
        let peak = phi.iter().copied().fold(0.0, f64::max);
        let top = phi.iter().rposition(|&p| p >= 0.5 * peak).map_or(0, |k| k + 1);
        let inner = if top > 3 { &phi[1..top - 2] } else { &phi[..top] };
        let phi_s_mean = inner.iter().sum::<f64>() / inner.len().max(1) as f64;
        Self { settle_time, height: top as f64 * dz, phi_s_mean, dz, phi_s_profile: phi[..top].to_vec() }
    }
}

/// The Froude number: `physics.froude`, or derived from `[units]`, default 1.
pub fn froude(spec: &SceneSpec) -> Result<f64, SceneError> {
    match (&spec.units, spec.physics.froude) {
        (Some(_), Some(fr)) => Err(SceneError::invalid(
            "physics.froude",
            fr,
            "leave it out when [units] is given: Fr follows from the units",
        )),
        (Some(u), None) => Ok(units::scales(u)?.froude),
        (None, Some(fr)) => {
            positive("physics.froude", fr)?;
            Ok(fr)
        }
        (None, None) => Ok(1.0),
    }
}

/// Grain time step recommended for the time-of-contact backend: a grain moves at most
/// `0.005` of the smallest diameter per step at the characteristic speed, which keeps the
/// largest overlap well under 1 % of a diameter.
pub fn recommended_dt(d_min: f64, speed: f64) -> f64 {
    0.005 * d_min / speed.max(1e-12)
}
