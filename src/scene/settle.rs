//! Settling an `init = "settled"` bed before the run: for a time (`grains.settle = "time"`) or
//! to rest (`"converged"`), with the scene's collider or, under time-of-contact, contact
//! dynamics and sleeping (`docs/model.md` §9, §10).

use super::collider::make_collider;
use super::derived::{BedReport, recommended_dt};
use super::limits;
use super::spec::{Backend, InitKind, Resting, Settle, SettleAgainst};
use super::{SceneError, SceneSpec};
use crate::collide::CollisionBackend;
use crate::sim::Simulation;
use crate::space::Vector;

enum SettleError {
    Sim(crate::sim::SimError),
    Scene(SceneError),
}

/// Relative kinetic energy below which a bed counts as at rest (`grains.settle = "converged"`):
/// `E_kin < 1e-6 E_pot`, the potential energy above the floor.
pub const SETTLE_KINETIC: f64 = 1e-6;
/// Largest change of the mean grain height over one settle window, in mean diameters.
pub const SETTLE_HEIGHT: f64 = 1e-4;
/// The settle window (τ): the criterion is checked at the end of each.
pub const SETTLE_WINDOW: f64 = 0.5;

/// Settle until the bed is at rest (`grains.settle = "converged"`): under the time-of-contact
/// backend the bed settles with contact dynamics and sleeping (`collisions.resting`,
/// `collisions.sleep`), whatever the scene's own choice, since those carry a resting bed without
/// boiling; the scene's collider takes over afterwards. Every [`SETTLE_WINDOW`] the kinetic
/// energy is compared with the potential energy above the floor and the mean height with that of
/// the window before; the bed is settled when `E_kin < SETTLE_KINETIC E_pot` and the mean
/// height moved less than `SETTLE_HEIGHT` mean diameters. Not settled within `cap` τ: refused,
/// naming both numbers.
// without a collision backend no collider is made: what follows it is unreachable
#[cfg_attr(not(any(feature = "time-of-contact", feature = "soft-sphere")), allow(unreachable_code, unused_variables))]
fn settle_converged<const D: usize>(
    sim: &mut Simulation<D>,
    spec: &SceneSpec,
    skin: f64,
    speed: f64,
    cap: f64,
    d_min: f64,
) -> Result<f64, SettleError> {
    let mut settling = spec.clone();
    if settling.collisions.backend == Backend::TimeOfContact {
        settling.collisions.resting = Resting::ContactDynamics;
        settling.collisions.sleep = true;
    }
    let settle_collider = make_collider::<D>(&settling, skin, speed, None).map_err(SettleError::Scene)?;
    let scene_collider = std::mem::replace(&mut sim.collider, settle_collider);
    let g = sim.gravity.max(1e-3);
    let saved_dt = sim.dt;
    let dt = settle_dt(sim, d_min);
    sim.dt = dt;
    let window = (SETTLE_WINDOW / dt).ceil() as u64;
    let windows = (cap / (window as f64 * dt)).ceil().max(1.0) as u64;
    let m = sim.grains.total_measure().max(1e-300);
    let d_mean = 2.0 * sim.grains.radius.iter().sum::<f64>() / sim.grains.len().max(1) as f64;
    let z = D - 1;
    let mean_height = |gr: &crate::grains::Grains<D>| {
        gr.mass.iter().zip(&gr.pos).zip(&gr.radius).map(|((m, x), r)| m * (x[z] - r)).sum::<f64>() / m
    };
    let mut last = mean_height(&sim.grains);
    let (mut ratio, mut drift) = (f64::INFINITY, f64::INFINITY);
    let mut done = false;
    for _ in 0..windows {
        sim.advance_steps(window).map_err(SettleError::Sim)?;
        let h = mean_height(&sim.grains);
        ratio = sim.grains.kinetic_energy() / (m * g * h).max(1e-300);
        drift = (h - last).abs() / d_mean;
        last = h;
        if ratio < SETTLE_KINETIC && drift < SETTLE_HEIGHT {
            done = true;
            break;
        }
    }
    if !done {
        return Err(SettleError::Scene(SceneError::invalid(
            "grains.settle_time",
            cap,
            format!(
                "the bed did not settle within {cap} τ: kinetic/potential energy {ratio:.2e} (needs < {SETTLE_KINETIC:e}), mean height moved {drift:.2e} d in the last {SETTLE_WINDOW} τ (needs < {SETTLE_HEIGHT:e}); raise grains.settle_time"
            ),
        )));
    }
    for v in sim.grains.vel.iter_mut() {
        *v = Vector::zeros();
    }
    for l in sim.grains.last_collision.iter_mut() {
        *l = crate::grains::NEVER;
    }
    for c in sim.grains.collisions.iter_mut() {
        *c = 0;
    }
    let took = sim.time();
    sim.collider = scene_collider;
    sim.dt = saved_dt;
    sim.step = 0;
    sim.take_tally();
    Ok(took)
}

/// The time step of [`settle`]: grains fall at most a few diameters, speeds ~ √(2 g · 5 d).
fn settle_dt<const D: usize>(sim: &Simulation<D>, d_min: f64) -> f64 {
    let g = sim.gravity.max(1e-3);
    recommended_dt(d_min, (2.0 * g * 5.0 * d_min * 4.0).sqrt()).min(sim.dt.max(1e-6) * 10.0)
}

/// Pour and settle: let the packed mixture fall under gravity for `time`, then (if `relax`)
/// relax it to rest — velocities zeroed every 0.1 τ until, 0.1 τ after a quench, the rms speed
/// is below `2 g Δt` (the speed a resting grain picks up in two steps), or for at most `time`
/// more — and stop every grain.
fn settle<const D: usize>(
    sim: &mut Simulation<D>,
    time: f64,
    d_min: f64,
    relax: bool,
) -> Result<(), crate::sim::SimError> {
    let g = sim.gravity.max(1e-3);
    let saved_dt = sim.dt;
    let dt = settle_dt(sim, d_min);
    sim.dt = dt;
    let steps = (time / dt).ceil() as u64;
    sim.advance_steps(steps)?;
    let window = (0.1 / dt).ceil() as u64;
    let rest2 = (2.0 * g * dt).powi(2);
    for _ in 0..if relax { steps.div_ceil(window) } else { 0 } {
        for v in sim.grains.vel.iter_mut() {
            *v = Vector::zeros();
        }
        sim.advance_steps(window)?;
        let m = sim.grains.total_measure();
        if 2.0 * sim.grains.kinetic_energy() < rest2 * m {
            break;
        }
    }
    for v in sim.grains.vel.iter_mut() {
        *v = Vector::zeros();
    }
    for l in sim.grains.last_collision.iter_mut() {
        *l = crate::grains::NEVER;
    }
    for c in sim.grains.collisions.iter_mut() {
        *c = 0;
    }
    sim.dt = saved_dt;
    sim.step = 0;
    sim.take_tally();
    // the bed is where it settled: its contacts stay (their impulses scaled to the new step)
    sim.collider.dt_changed(dt, saved_dt);
    Ok(())
}

/// The bed of `init = "settled"` (when `settle`; a restart's checkpoint replaces it): settled
/// for a time or to rest, measured, and for `settle_against = "top"` mirrored to the lid;
/// then, with `grains.layers`, coloured in horizontal layers. Returns the bed's report.
pub(super) fn settle_bed<const D: usize>(
    sim: &mut Simulation<D>,
    spec: &SceneSpec,
    skin: f64,
    char_speed: f64,
    rest: Option<f64>,
    d_min: f64,
    settle_grains: bool,
) -> Result<Option<BedReport>, SceneError> {
    let mut bed = None;
    let Some(g) = &spec.grains else { return Ok(bed) };
    if g.init == InitKind::Settled && settle_grains {
        let converged = g.settle == Some(Settle::Converged);
        let t = g.settle_time.unwrap_or(if converged { 20.0 } else { 2.0 });
        let n = (t / settle_dt(sim, d_min)).ceil();
        if n.is_nan() || n > limits::MAX_STEPS {
            return Err(SceneError::invalid(
                "grains.settle_time",
                t,
                format!("settling would take {n:.3e} steps, more than {:e}", limits::MAX_STEPS),
            ));
        }
        let failed = |e: crate::sim::SimError| SceneError::Init {
            key: "grains.init".into(),
            value: "\"settled\"".into(),
            reason: format!("settling failed: {e}"),
        };
        let took = if converged {
            settle_converged(sim, spec, skin, char_speed, t, d_min).map_err(|e| match e {
                SettleError::Sim(e) => failed(e),
                SettleError::Scene(e) => e,
            })?
        } else {
            // relaxing to rest pays where resting contacts carry the bed; under the elastic
            // rule alone the bed boils at ~g Δt per layer and never meets the rest criterion
            let relax = spec.collisions.backend == Backend::TimeOfContact
                && spec.collisions.resting == Resting::ContactDynamics;
            settle(sim, t, d_min, relax).map_err(failed)?;
            t
        };
        let dz = spec.gas.as_ref().map_or(1.0, |g| g.lattice);
        bed = Some(BedReport::measure(sim, dz, took));
        if g.settle_against == Some(SettleAgainst::Top) {
            // the cell inverted at rest: mirror the bed to the lid (the packing gravity
            // reversed would have made); a fresh collider, so that no warm-started floor
            // contact or sleeper outlives the flip
            let h = sim.domain.size[D - 1];
            for p in sim.grains.pos.iter_mut() {
                p[D - 1] = h - p[D - 1];
            }
            sim.collider = make_collider::<D>(spec, skin, char_speed, rest)?;
        }
    }
    if let Some(layers) = g.layers {
        if g.init == InitKind::Settled && !settle_grains {
            // coloured by the settled heights: the checkpoint's tags stand
            sim.grains.tag.fill(crate::grains::TAG_FROM_CHECKPOINT);
        } else {
            super::init::colour_layers(&mut sim.grains, layers);
        }
    }
    Ok(bed)
}
