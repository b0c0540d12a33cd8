//! Collision backends: one trait, one module per backend.
//!
//! A backend advances the grains through one time step of length `dt` in a constant
//! per-step acceleration (gravity `-g ẑ` plus the per-grain gas acceleration in
//! [`Grains::accel`]) and resolves contacts. The time loop holds a [`Collider`] and never
//! looks inside it: static dispatch through one `match` per step, the per-grain loops live in
//! the backend.

use crate::domain::Domain;
use crate::grains::Grains;

#[cfg(feature = "time-of-contact")]
pub mod time_of_contact;
#[cfg(feature = "time-of-contact")]
pub use time_of_contact::{RestingConfig, RestingStats, SleepConfig, TimeOfContact};

#[cfg(feature = "soft-sphere")]
pub mod soft_sphere;
#[cfg(feature = "soft-sphere")]
pub use soft_sphere::{ContactLaw, Friction, SoftSphere, SoftSphereConfig, SoftSphereConfigError};

/// What a step did, for diagnostics and stability checks.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepStats {
    /// Collisions (time-of-contact) or active contacts (soft-sphere) this step.
    pub collisions: u64,
    /// Largest overlap this step, as a fraction of the smaller diameter of the pair.
    pub max_overlap: f64,
    /// Sweeps of the contact list (time-of-contact) or sub-steps (soft-sphere).
    pub iterations: u64,
    /// Upward impulse the floor gave the grains this step (time-of-contact: collisions and
    /// resting impulses; 0 where the backend does not measure it). Averaged over time and
    /// divided by `Δt`, the floor load, to compare with the bed's weight.
    pub floor_impulse: f64,
}

/// A step the collision backend refuses (an instability, exit status 3), naming the limit
/// and a safe value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CollisionError {
    /// Time-of-contact: the sweeps of one step did not settle (§8).
    #[error(
        "collision sweeps did not converge at step {step}: {collisions} collisions in {sweeps} sweeps \
         (limit {limit}); the grains move too far per step — reduce collisions.dt (at most {safe_dt:.3e})"
    )]
    SweepsDidNotConverge {
        /// The step.
        step: u64,
        /// Sweeps taken.
        sweeps: u64,
        /// Collisions in them.
        collisions: u64,
        /// The collision cap.
        limit: u64,
        /// A dt that would do.
        safe_dt: f64,
    },
    /// Two grains (or a grain and a wall) overlap by more than the limit.
    #[error(
        "overlap limit crossed at step {step}: overlap {overlap:.3} of a diameter exceeds {limit}; \
         reduce collisions.dt (at most {safe_dt:.3e})"
    )]
    OverlapTooLarge {
        /// The step.
        step: u64,
        /// The overlap, in diameters.
        overlap: f64,
        /// The limit, in diameters.
        limit: f64,
        /// A dt that would do.
        safe_dt: f64,
    },
    /// Soft-sphere: the contacts are too soft for the grains' speeds (the sub-step follows the
    /// contact time, so a smaller dt does not help).
    #[error(
        "overlap limit crossed at step {step}: overlap {overlap:.3} of a diameter exceeds {limit}; the soft-sphere \
         contacts are too soft for these speeds: raise collisions.stiffness = {stiffness} to at least \
         {safe_stiffness:.3e} (a smaller collisions.dt does not help: each contact is sub-stepped)"
    )]
    SoftOverlap {
        /// The step.
        step: u64,
        /// The overlap, in diameters.
        overlap: f64,
        /// The limit, in diameters.
        limit: f64,
        /// The scene's `collisions.stiffness`.
        stiffness: f64,
        /// A stiffness that would do.
        safe_stiffness: f64,
    },
    /// A grain's position or velocity is no longer finite.
    #[error("grain {grain} has a non-finite {field} at step {step}: the simulation went unstable")]
    NonFinite {
        /// The step.
        step: u64,
        /// The grain's slot.
        grain: usize,
        /// `position` or `velocity`.
        field: &'static str,
    },
}

/// The contract every collision backend honours.
pub trait CollisionBackend<const D: usize> {
    /// Scene name of the backend.
    fn name(&self) -> &'static str;

    /// Advance `grains` by `dt` at step index `step`, with gravity `g` along `-ẑ`.
    fn step(
        &mut self,
        grains: &mut Grains<D>,
        domain: &Domain<D>,
        gravity: f64,
        dt: f64,
        step: u64,
    ) -> Result<StepStats, CollisionError>;

    /// Forget cached neighbour information (after grains were moved or reordered externally).
    fn invalidate(&mut self);

    /// The step length changes from `old` to `new`: rescale what the backend carries from step
    /// to step in units of a step (time-of-contact: the resting impulses, `λ ∝ Δt`).
    fn dt_changed(&mut self, old: f64, new: f64) {
        let _ = (old, new);
    }
}

/// The backend a scene picked. One variant per compiled-in backend (with none compiled in,
/// the enum is empty and the `match *self {}` arms below still type-check).
// One collider per simulation: the variants' sizes do not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum Collider<const D: usize> {
    /// Time-of-contact collisions (`docs/model.md` §8–§10).
    #[cfg(feature = "time-of-contact")]
    TimeOfContact(TimeOfContact<D>),
    /// Soft-sphere DEM (`docs/model.md` §11).
    #[cfg(feature = "soft-sphere")]
    SoftSphere(SoftSphere<D>),
}

impl<const D: usize> CollisionBackend<D> for Collider<D> {
    fn name(&self) -> &'static str {
        match *self {
            #[cfg(feature = "time-of-contact")]
            Collider::TimeOfContact(ref b) => b.name(),
            #[cfg(feature = "soft-sphere")]
            Collider::SoftSphere(ref b) => b.name(),
        }
    }

    #[inline]
    fn step(
        &mut self,
        grains: &mut Grains<D>,
        domain: &Domain<D>,
        gravity: f64,
        dt: f64,
        step: u64,
    ) -> Result<StepStats, CollisionError> {
        let _ = (&grains, domain, gravity, dt, step);
        match *self {
            #[cfg(feature = "time-of-contact")]
            Collider::TimeOfContact(ref mut b) => b.step(grains, domain, gravity, dt, step),
            #[cfg(feature = "soft-sphere")]
            Collider::SoftSphere(ref mut b) => b.step(grains, domain, gravity, dt, step),
        }
    }

    fn invalidate(&mut self) {
        match *self {
            #[cfg(feature = "time-of-contact")]
            Collider::TimeOfContact(ref mut b) => b.invalidate(),
            #[cfg(feature = "soft-sphere")]
            Collider::SoftSphere(ref mut b) => b.invalidate(),
        }
    }

    fn dt_changed(&mut self, old: f64, new: f64) {
        let _ = (old, new);
        match *self {
            #[cfg(feature = "time-of-contact")]
            Collider::TimeOfContact(ref mut b) => b.dt_changed(old, new),
            #[cfg(feature = "soft-sphere")]
            Collider::SoftSphere(ref mut b) => b.dt_changed(old, new),
        }
    }
}

impl<const D: usize> Collider<D> {
    /// Checkpoint: the backend's name, then its state.
    pub(crate) fn save_state(&self, e: &mut crate::persist::Encoder) {
        e.put(&self.name().to_string());
        match *self {
            #[cfg(feature = "time-of-contact")]
            Collider::TimeOfContact(ref b) => b.save_state(e),
            #[cfg(feature = "soft-sphere")]
            Collider::SoftSphere(ref b) => b.save_state(e),
        }
    }

    /// Restore a state written by [`save_state`](Self::save_state) into a collider built from
    /// the same scene.
    pub(crate) fn load_state(
        &mut self,
        d: &mut crate::persist::Decoder<'_>,
    ) -> Result<(), crate::persist::DecodeError> {
        let name: String = d.get()?;
        if name != self.name() {
            return Err(crate::persist::DecodeError::Invalid(format!(
                "the checkpoint holds {name} collision state, the scene uses {}",
                self.name()
            )));
        }
        match *self {
            #[cfg(feature = "time-of-contact")]
            Collider::TimeOfContact(ref mut b) => b.load_state(d),
            #[cfg(feature = "soft-sphere")]
            Collider::SoftSphere(ref mut b) => b.load_state(d),
        }
    }

    /// After `load_state`: the restored state against the restored grains
    /// (what the lists cache about them must be what the grains say).
    pub fn check_loaded(&self, grains: &Grains<D>) -> Result<(), crate::persist::DecodeError> {
        let _ = grains;
        match *self {
            #[cfg(feature = "time-of-contact")]
            Collider::TimeOfContact(_) => Ok(()),
            #[cfg(feature = "soft-sphere")]
            Collider::SoftSphere(ref b) => b.check_loaded(grains),
        }
    }
}
