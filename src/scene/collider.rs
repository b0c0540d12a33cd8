//! The scene's collision backend (`[collisions]`) made from its resolved keys.

use super::spec::SceneSpec;
use super::{SceneError, compiled_collision_backends};
use crate::collide::Collider;

/// The scene's collider. `rest`: the sleep rest speed when the scene leaves it to the default
/// (under the adaptive dt the fixed run's `10 g Δt`; `None`: the default).
pub(crate) fn make_collider<const D: usize>(
    spec: &SceneSpec,
    skin: f64,
    speed: f64,
    rest: Option<f64>,
) -> Result<Collider<D>, SceneError> {
    let c = &spec.collisions;
    let _ = (skin, speed, rest);
    match c.backend {
        #[cfg(feature = "time-of-contact")]
        super::spec::Backend::TimeOfContact => {
            use super::spec::{DEFAULT_SWEEP_SLABS, Resting};
            let slabs = c.sweep_slabs.unwrap_or(DEFAULT_SWEEP_SLABS) as usize;
            let mut toc = crate::collide::TimeOfContact::new(c.restitution, skin).with_sweep_slabs(slabs);
            if c.sleep {
                // contact dynamics holds a bed at ½ g Δt: the rest speed follows dt; the elastic
                // rule's bed boils at ~g Δt per layer: an absolute rest speed
                let mut cfg = if c.resting == Resting::ContactDynamics {
                    crate::collide::SleepConfig::default()
                } else {
                    crate::collide::SleepConfig::elastic_rule()
                };
                if let Some(w) = c.sleep_window {
                    cfg.window = w;
                }
                if cfg.speed.is_none() {
                    cfg.speed = rest;
                }
                if let Some(v) = c.sleep_speed {
                    cfg.speed = Some(v);
                    cfg.wake_speed = 5.0 * v;
                }
                toc = toc.with_sleep(cfg);
            }
            if c.resting == Resting::ContactDynamics {
                let mut cfg = crate::collide::RestingConfig::default();
                if let Some(k) = c.resting_sweeps {
                    cfg.max_sweeps = k;
                }
                toc = toc.with_resting(cfg);
            }
            Ok(Collider::TimeOfContact(toc))
        }
        #[cfg(feature = "soft-sphere")]
        super::spec::Backend::SoftSphere => {
            use super::spec::Law;
            use crate::collide::{ContactLaw, Friction, SoftSphere, SoftSphereConfig};
            let mut cfg = SoftSphereConfig { restitution: c.restitution, skin, ..SoftSphereConfig::default() };
            if let Some(k) = c.stiffness {
                cfg.stiffness = k;
            }
            if c.law == Some(Law::Hertz) {
                cfg.law = ContactLaw::Hertz { reference_speed: speed };
            }
            if let Some(mu) = c.friction {
                cfg.friction = Some(Friction::new(mu));
            }
            if let Some(n) = c.substeps_per_contact {
                cfg.substeps_per_contact = n;
            }
            SoftSphere::try_new(cfg)
                .map(Collider::SoftSphere)
                .map_err(|e| SceneError::invalid("collisions", "(table)", e.to_string()))
        }
        #[allow(unreachable_patterns)]
        other => Err(SceneError::invalid(
            "collisions.backend",
            format!("\"{other}\""),
            format!("compiled in: {}", compiled_collision_backends().join(", ")),
        )),
    }
}
