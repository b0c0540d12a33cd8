//! The soft-sphere backend's configuration: the normal law, friction, the stiffness and
//! restitution (`docs/model.md` §11), and the wall-force type of its diagnostics.

use crate::space::Vector;

/// Normal contact law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ContactLaw {
    /// `F_n = k δ + γ u`.
    Linear,
    /// `F_n = k δ^{3/2} + α √(m* k) δ^{1/4} u`; `k` is then in force / length^{3/2}. The
    /// sub-step is sized by the contact time at impact speed `reference_speed` (faster impacts
    /// are shorter, as `u^{-1/5}`).
    Hertz {
        /// The impact speed `u₀` (l/τ) whose contact time sizes the sub-step.
        reference_speed: f64,
    },
}

/// Coulomb friction with a tangential spring.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Friction {
    /// Coulomb coefficient `μ ≥ 0` (grain–grain and grain–wall).
    pub mu: f64,
    /// `κ = k_t / k_n`, typically 2/7.
    pub tangential_stiffness_ratio: f64,
}

impl Friction {
    /// Friction coefficient `mu` with `k_t = 2/7 k_n`.
    pub fn new(mu: f64) -> Self {
        Self { mu, tangential_stiffness_ratio: 2.0 / 7.0 }
    }
}

/// Parameters of [`SoftSphere`](super::SoftSphere).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SoftSphereConfig {
    /// Normal stiffness `k` (force/length for the linear law, force/length^{3/2} for Hertz).
    pub stiffness: f64,
    /// Coefficient of normal restitution `r ∈ [0, 1]` of a binary collision.
    pub restitution: f64,
    /// The normal law: (M21) or (M22) of `docs/model.md` §11.
    pub law: ContactLaw,
    /// `None`: smooth frictionless grains and walls (the paper's model).
    pub friction: Option<Friction>,
    /// Sub-steps per contact time (default 20; at least 4).
    pub substeps_per_contact: f64,
    /// Verlet skin (a length, > 0).
    pub skin: f64,
    /// Overlap, as a fraction of the smaller diameter, above which a step fails (default 0.1).
    pub overlap_limit: f64,
}

impl Default for SoftSphereConfig {
    fn default() -> Self {
        Self {
            stiffness: 2e4,
            restitution: 0.8,
            law: ContactLaw::Linear,
            friction: None,
            substeps_per_contact: 20.0,
            skin: 0.1,
            overlap_limit: 0.1,
        }
    }
}

/// A rejected [`SoftSphereConfig`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SoftSphereConfigError {
    /// A parameter out of its range.
    #[error("soft_sphere.{field} = {value}: must be {expected}")]
    Invalid {
        /// The parameter's name.
        field: &'static str,
        /// Its value.
        value: f64,
        /// The range it must be in.
        expected: &'static str,
    },
    /// A feature the soft-sphere contacts do not carry across ranks yet.
    #[error("soft_sphere: {what} is not carried across ranks yet (run it in one process)")]
    NotAcrossRanks {
        /// The feature (friction, a periodic vertical axis).
        what: &'static str,
    },
}

/// Wall faces as `[axis][side]` (`side 0`: the wall at 0, `side 1`: the wall at `L`).
pub type WallForces<const D: usize> = [[Vector<D>; 2]; D];
