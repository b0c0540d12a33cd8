//! Physical units ↔ the model's nondimensional numbers (paper §II A; `docs/model.md` §1).
//!
//! κ0 = a²/45 (Carman–Kozeny with K = 5, a the grain radius; grainflow takes the largest
//! radius), U0 = κ0 ρ g / μ, τ = l / U0, Pe = ρ g l / P0 (eq. 9), Fr = U0² / (g l) (eq. 11).

use super::SceneError;
use super::spec::UnitsSpec;
use serde::Serialize;

/// The model's scales and numbers derived from `[units]`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Scales {
    /// Permeability scale κ0 (m²).
    pub kappa0: f64,
    /// Velocity unit U0 (m/s).
    pub u0: f64,
    /// Time unit τ (s).
    pub tau: f64,
    /// Péclet number Pe = ρ g l / P0 (eq. 9).
    pub peclet: f64,
    /// Froude number Fr = U0² / (g l) (eq. 11).
    pub froude: f64,
}

/// The scales of `[units]` (every entry a finite number > 0, else refused naming it).
pub fn scales(u: &UnitsSpec) -> Result<Scales, SceneError> {
    for (k, v) in [
        ("units.grain_diameter", u.grain_diameter),
        ("units.grain_density", u.grain_density),
        ("units.gas_viscosity", u.gas_viscosity),
        ("units.pressure", u.pressure),
        ("units.gravity", u.gravity),
        ("units.lattice", u.lattice),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(SceneError::invalid(k, v, "must be a finite number > 0 (SI units)"));
        }
    }
    let a = 0.5 * u.grain_diameter;
    let kappa0 = a * a / 45.0;
    let u0 = kappa0 * u.grain_density * u.gravity / u.gas_viscosity;
    Ok(Scales {
        kappa0,
        u0,
        tau: u.lattice / u0,
        peclet: u.grain_density * u.gravity * u.lattice / u.pressure,
        froude: u0 * u0 / (u.gravity * u.lattice),
    })
}
