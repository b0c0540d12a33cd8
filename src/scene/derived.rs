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
    /// The recommended fixed dt ([`recommended_dt`], τ).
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
    /// Gravity in model units, `1/Fr` (eq. 11; 0 with `physics.gravity = false`).
    pub gravity: f64,
    /// The speed the recommended dt follows from (U0): the largest of the free-fall speed
    /// `√(2 g L_z)` (dry) or the Darcy settling speed at the cutoff plus the injected gas's
    /// superficial speed (gas), 4σ of the initial velocities and the fastest grain.
    pub characteristic_speed: f64,
    /// The area (2D) or volume (3D) fraction of the filled region (`random`, `settled`).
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
    /// The floor of dt (τ; default the recommended dt / 100).
    pub dt_min: f64,
    /// The ceiling of dt (τ; default 10× the recommended dt, at most `run.output_every`).
    pub dt_max: f64,
    /// The factor on the bound (M25)–(M27), in (0, 1].
    pub safety: f64,
    /// Steps between two increases.
    pub every: u64,
    /// The largest change of dt per change, in (1, 2].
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
