//! `Simulation<D>`: composes the stages of one step; knows no backend's internals.
//!
//! One step (`docs/model.md` §12):
//! grains → deposit on the grid → pressure step → pressure acceleration on each grain
//! (eq. 17) → grain step with collisions. A dry scene has no gas stage at all.

use crate::collide::{Collider, CollisionBackend, CollisionError, StepStats};
use crate::domain::Domain;
use crate::gas::{Gas, GasError};
use crate::grains::Grains;
/// Why a state cannot be restored ([`Simulation::restore`]).
pub use crate::persist::DecodeError;

/// Why a step failed: the simulation went unstable (exit status 3 of the program); each
/// message names the limit crossed and a safe value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The collision backend's limit (an overlap, a sub-step).
    #[error(transparent)]
    Collision(#[from] CollisionError),
    /// The pressure step (a solver that did not converge, a non-finite pressure).
    #[error(transparent)]
    Gas(#[from] GasError),
    /// A grain outside the box or not finite.
    #[error("grain {grain} left the box at step {step} (position {position:?}); reduce collisions.dt")]
    LeftBox {
        /// The step at which it was found.
        step: u64,
        /// Its slot (storage index).
        grain: usize,
        /// Its position.
        position: Vec<f64>,
    },
}

/// Running totals between two outputs.
#[derive(Clone, Copy, Debug, Default)]
pub struct Tally {
    /// Steps taken.
    pub steps: u64,
    /// Σ step lengths (the interval's duration; under a fixed dt `steps · dt` up to round-off).
    pub elapsed: f64,
    /// Σ collisions (time-of-contact) or active contacts (soft-sphere) over the steps.
    pub collisions: u64,
    /// The largest overlap of the interval, as a fraction of the smaller diameter of the pair.
    pub max_overlap: f64,
    /// Σ floor impulse ([`StepStats::floor_impulse`]).
    pub floor_impulse: f64,
}

impl Tally {
    fn add(&mut self, s: &StepStats, dt: f64) {
        self.steps += 1;
        self.elapsed += dt;
        self.collisions += s.collisions;
        self.max_overlap = self.max_overlap.max(s.max_overlap);
        self.floor_impulse += s.floor_impulse;
    }
}

/// The coupled simulation: grains in a box, a collision backend, and optionally the gas.
///
/// Built from a scene by [`crate::scene::build`], or by hand (a dry 2D box here; add the gas
/// with `sim.gas = Some(Gas::try_new(&domain, &GasConfig::default())?)`):
///
/// ```
/// # #[cfg(feature = "time-of-contact")] {
/// use grainflow::collide::{Collider, time_of_contact::TimeOfContact};
/// use grainflow::{domain::Domain, grains::Grains, sim::Simulation, space::Vector};
///
/// let mut grains = Grains::<2>::with_capacity(2);
/// grains.push(Vector::<2>::new(2.0, 0.5), Vector::<2>::zeros(), 0.25, 0);
/// grains.push(Vector::<2>::new(2.0, 2.0), Vector::<2>::zeros(), 0.25, 0);
/// let domain = Domain::new(Vector::<2>::new(4.0, 4.0), [false, false]);
/// let collider = Collider::TimeOfContact(TimeOfContact::new(0.8, 0.1));
/// // gravity 1/Fr with Fr = 1 (docs/model.md (M16)), dt = 1e-3
/// let mut sim = Simulation::new(grains, domain, collider, 1.0, 1e-3);
/// sim.advance_steps(1000)?;
/// assert!((sim.time() - 1.0).abs() < 1e-12);
/// assert!(sim.grains.pos[1][1] < 2.0, "the upper grain fell");
/// assert!(sim.grains.pos[1][1] > sim.grains.pos[0][1], "and came to rest on the lower one");
/// # }
/// # Ok::<(), grainflow::sim::SimError>(())
/// ```
#[derive(Debug)]
pub struct Simulation<const D: usize> {
    /// The grains (storage reordered by cell from time to time: [`Grains::id`] is a grain's
    /// identity, not its slot).
    pub grains: Grains<D>,
    /// The box.
    pub domain: Domain<D>,
    /// The collision backend.
    pub collider: Collider<D>,
    /// The gas; `None` in a dry scene (no grid, no pressure step).
    pub gas: Option<Gas<D>>,
    /// Froude number (eq. 10: scales the pressure acceleration).
    pub froude: f64,
    /// Gravity in model units, `1/Fr` (eq. 11), zero if switched off.
    pub gravity: f64,
    /// Grain time step: the scene's fixed dt, or with [`Self::clock`] the length of the last
    /// step taken (the first step's before any).
    pub dt: f64,
    /// The adaptive time step (`collisions.dt = "adaptive"`, `docs/model.md` §15): `None`
    /// under a fixed dt.
    pub clock: Option<crate::timestep::AdaptiveDt>,
    /// Steps taken.
    pub step: u64,
    /// Tally since the last [`take_tally`](Self::take_tally).
    pub tally: Tally,
}

/// How often the grains are scanned for non-finite values (steps).
const FINITE_CHECK_EVERY: u64 = 64;

impl<const D: usize> Simulation<D> {
    /// A simulation at t = 0 of `grains` in `domain`, colliding by `collider`, under gravity
    /// `gravity` (model units, 1/Fr; eq. 11) with the grain step `dt` (τ); dry (set
    /// [`Self::gas`] for the gas) and with Fr = 1 (set [`Self::froude`]).
    pub fn new(grains: Grains<D>, domain: Domain<D>, collider: Collider<D>, gravity: f64, dt: f64) -> Self {
        Self {
            grains,
            domain,
            collider,
            gas: None,
            froude: 1.0,
            gravity,
            dt,
            clock: None,
            step: 0,
            tally: Tally::default(),
        }
    }

    /// Simulated time.
    pub fn time(&self) -> f64 {
        match &self.clock {
            Some(c) => c.time(),
            None => self.step as f64 * self.dt,
        }
    }

    /// The duration of a tally's interval: `steps · dt` under a fixed dt (as the times are),
    /// the sum of the step lengths under the adaptive one.
    pub fn tally_duration(&self, tally: &Tally) -> f64 {
        match &self.clock {
            Some(_) => tally.elapsed,
            None => tally.steps as f64 * self.dt,
        }
    }

    /// The length of the coming step: the fixed dt, or the adaptive controller's choice from
    /// the state now (after the step's deposit; `docs/model.md` §15). Tells the collider when
    /// the length changes.
    fn plan_step(&mut self) -> f64 {
        let Some(clock) = self.clock.as_mut() else { return self.dt };
        let b = bound_of(
            &self.grains,
            &self.domain,
            &self.collider,
            self.gravity,
            self.gas.as_ref(),
            self.froude,
            (clock.cfg.d_min, clock.cfg.factor),
        );
        let h = clock.plan(b.dt);
        if h.to_bits() != self.dt.to_bits() {
            self.collider.dt_changed(self.dt, h);
            self.dt = h;
        }
        h
    }

    /// The adaptive dt's bound (M25)–(M27) of the state now (`docs/model.md` §15), `d_min` the
    /// smallest grain diameter: the time-of-contact backend's Verlet pairs when its list is
    /// built (with the gap share `1 − 1/f` of the controller's factor `f`, none without a
    /// controller), the gas fields as last deposited. The controller follows it from
    /// [`Self::advance`], after the step's deposit.
    pub fn dt_bound(&self, d_min: f64) -> crate::timestep::Bound {
        let factor = self.clock.as_ref().map_or(1.0, |c| c.cfg.factor);
        let (grains, domain, collider) = (&self.grains, &self.domain, &self.collider);
        bound_of(grains, domain, collider, self.gravity, self.gas.as_ref(), self.froude, (d_min, factor))
    }

    /// Advance one step: deposit → pressure step → pressure acceleration (eq. 17) → grain
    /// step with collisions. A dry scene runs only the last stage.
    ///
    /// A gas-only scene (no grains) runs only the pressure step: nothing is deposited (the
    /// fields stay as built, or as prescribed by [`Gas::set_solid_fraction`], so the implicit
    /// backends keep their factorisation), and the collider is not called.
    pub fn advance(&mut self) -> Result<StepStats, SimError> {
        let grainless = self.grains.is_empty();
        if let (Some(gas), false) = (self.gas.as_mut(), grainless) {
            gas.deposit(&self.grains);
        }
        let t = self.time();
        let dt = self.plan_step();
        if let Some(gas) = self.gas.as_mut() {
            gas.try_step(t, dt)?;
            if !grainless {
                gas.grain_acceleration_deposited(&mut self.grains, self.froude);
            }
        }
        let s = if grainless {
            StepStats::default()
        } else {
            self.collider.step(&mut self.grains, &self.domain, self.gravity, dt, self.step)?
        };
        self.step += 1;
        if let Some(c) = self.clock.as_mut() {
            c.finish(dt);
        }
        self.tally.add(&s, dt);
        if self.step.is_multiple_of(FINITE_CHECK_EVERY) {
            self.check_state()?;
        }
        Ok(s)
    }

    /// Count a step of length `dt` that was taken outside [`Self::advance`] (a run across
    /// ranks steps the grains itself): the step number and the tally, as `advance` counts them.
    pub fn count_step(&mut self, s: &StepStats, dt: f64) {
        self.step += 1;
        self.tally.add(s, dt);
    }

    /// Advance `n` steps.
    pub fn advance_steps(&mut self, n: u64) -> Result<(), SimError> {
        for _ in 0..n {
            self.advance()?;
        }
        Ok(())
    }

    /// Fail if any grain is non-finite or outside the box.
    pub fn check_state(&self) -> Result<(), SimError> {
        if let Some((grain, field)) = self.grains.first_non_finite() {
            return Err(CollisionError::NonFinite { step: self.step, grain, field }.into());
        }
        for (i, (x, &r)) in self.grains.pos.iter().zip(&self.grains.radius).enumerate() {
            // a grain may overlap a wall by part of its radius, never cross it
            if !self.domain.contains(x, 0.0) {
                let _ = r;
                return Err(SimError::LeftBox { step: self.step, grain: i, position: x.iter().copied().collect() });
            }
        }
        Ok(())
    }

    /// Return and reset the tally.
    pub fn take_tally(&mut self) -> Tally {
        std::mem::take(&mut self.tally)
    }
}

/// [`Simulation::dt_bound`] of the parts (so that the controller, another part, can follow it).
#[cfg_attr(not(feature = "time-of-contact"), allow(unused_variables))]
fn bound_of<const D: usize>(
    grains: &Grains<D>,
    domain: &Domain<D>,
    collider: &Collider<D>,
    gravity: f64,
    gas: Option<&Gas<D>>,
    froude: f64,
    (d_min, factor): (f64, f64),
) -> crate::timestep::Bound {
    let neighbours = match collider {
        #[cfg(feature = "time-of-contact")]
        Collider::TimeOfContact(toc) if toc.verlet().is_built_for(grains.len()) => Some(crate::timestep::Neighbours {
            pairs: toc.verlet().pairs(),
            skin: toc.verlet().skin,
            gap_share: crate::timestep::gap_share(factor),
        }),
        _ => None,
    };
    crate::timestep::bound(grains, domain, neighbours, gravity, gas, froude, d_min)
}

impl Tally {
    crate::persist::persisted!(steps, elapsed, collisions, max_overlap, floor_impulse);
}
crate::persist::codec_by_fields!(Tally);

impl<const D: usize> Simulation<D> {
    crate::persist::persisted!(dt, gravity, froude, step, tally, grains);

    /// Checkpoint: everything a bit-identical continuation needs (grains, step, tally,
    /// collider and gas state, the adaptive controller's). `dt` (under a fixed dt), gravity and
    /// Fr come from the scene and are checked.
    pub(crate) fn save_state(&self, e: &mut crate::persist::Encoder) {
        self.save_fields(e);
        self.collider.save_state(e);
        e.put(&self.gas.is_some());
        if let Some(g) = &self.gas {
            g.save_state(e);
        }
        e.put(&self.clock.is_some());
        if let Some(c) = &self.clock {
            c.save_state(e);
        }
    }

    /// The state a bit-identical continuation needs, as bytes: restore it with
    /// [`Self::restore`] into a simulation built from the same scene (the bytes of a
    /// `checkpoint.bin` body; the format is the crate's own and versioned by it).
    ///
    /// ```
    /// # #[cfg(feature = "time-of-contact")] {
    /// use grainflow::collide::{Collider, time_of_contact::TimeOfContact};
    /// use grainflow::{domain::Domain, grains::Grains, sim::Simulation, space::Vector};
    /// let new = || {
    ///     let mut g = Grains::<2>::with_capacity(1);
    ///     g.push(Vector::<2>::new(1.0, 1.0), Vector::<2>::new(0.3, 0.0), 0.25, 0);
    ///     let collider = Collider::TimeOfContact(TimeOfContact::new(0.8, 0.1));
    ///     Simulation::new(g, Domain::new(Vector::<2>::new(2.0, 2.0), [false; 2]), collider, 1.0, 1e-3)
    /// };
    /// let mut a = new();
    /// a.advance_steps(100)?;
    /// let mut b = new();
    /// b.restore(&a.snapshot())?;
    /// a.advance_steps(100)?;
    /// b.advance_steps(100)?;
    /// assert_eq!(a.grains.pos, b.grains.pos);
    /// # }
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn snapshot(&self) -> Vec<u8> {
        let mut e = crate::persist::Encoder::new();
        self.save_state(&mut e);
        e.buf
    }

    /// Restore a [`Self::snapshot`] of a simulation built from the same scene. Every part is
    /// checked against this simulation's sizes; a refused restore leaves the grains as built.
    pub fn restore(&mut self, state: &[u8]) -> Result<(), DecodeError> {
        self.load_state(&mut crate::persist::Decoder::new(state))
    }

    /// The sizes a checkpoint of this simulation must match.
    pub(crate) fn bounds(&self) -> crate::persist::Bounds {
        crate::persist::Bounds { grains: Some(self.grains.len()), nodes: self.gas.as_ref().map(|g| g.grid().len()) }
    }

    /// Restore into a simulation built from the same scene. Every part is checked against the
    /// scene ([`Self::bounds`]); a refused load leaves the grains as built.
    pub(crate) fn load_state(
        &mut self,
        d: &mut crate::persist::Decoder<'_>,
    ) -> Result<(), crate::persist::DecodeError> {
        use crate::persist::DecodeError::Invalid;
        d.set_bounds(self.bounds());
        let (scene, built) =
            ([("dt", self.dt), ("gravity", self.gravity), ("froude", self.froude)], self.grains.clone());
        self.load_fields_checked(d, |s, d| {
            for ((what, mine), theirs) in scene.into_iter().zip([s.dt, s.gravity, s.froude]) {
                if what == "dt" && s.clock.is_some() {
                    // the length of the last step: the controller's, checked with it below
                    if !(theirs.is_finite() && theirs > 0.0) {
                        return Err(Invalid(format!("the checkpoint has dt = {theirs:e}")));
                    }
                } else if theirs.to_bits() != mine.to_bits() {
                    return Err(Invalid(format!("the checkpoint has {what} = {theirs:e}, the scene gives {mine:e}")));
                }
            }
            check_grains(&s.grains, &built, &s.domain, s.step)?;
            s.collider.load_state(d)?;
            s.collider.check_loaded(&s.grains)?;
            let has_gas: bool = d.get()?;
            match (has_gas, s.gas.as_mut()) {
                (true, Some(g)) => g.load_state(d)?,
                (false, None) => {}
                (true, None) => return Err(Invalid("the checkpoint has gas, the scene has none".into())),
                (false, Some(_)) => return Err(Invalid("the scene has gas, the checkpoint has none".into())),
            }
            let has_clock: bool = d.get()?;
            match (has_clock, s.clock.as_mut()) {
                (true, Some(c)) => c.load_state(d),
                (false, None) => Ok(()),
                (true, None) => Err(Invalid("the checkpoint has an adaptive dt, the scene a fixed one".into())),
                (false, Some(_)) => Err(Invalid("the scene has an adaptive dt, the checkpoint a fixed one".into())),
            }
        })
    }
}

/// Loaded grains against the ones the scene built: as many, every number finite, every centre
/// in the box, identities a permutation of `0..n` with the radius, mass and tag the scene gave
/// each, collision steps not after `step`.
fn check_grains<const D: usize>(
    g: &Grains<D>,
    built: &Grains<D>,
    domain: &Domain<D>,
    step: u64,
) -> Result<(), crate::persist::DecodeError> {
    use crate::persist::{DecodeError, check_finite, check_indices, check_len};
    let n = built.len();
    check_len("the grains", g.len(), n)?;
    check_finite("the grain positions", g.pos.iter().flat_map(|x| x.iter()))?;
    check_finite("the grain velocities", g.vel.iter().flat_map(|x| x.iter()))?;
    check_finite("the grain gas accelerations", g.accel.iter().flat_map(|x| x.iter()))?;
    let value = |what, reason: String| DecodeError::Value { what, reason };
    if let Some(i) = (0..n).find(|&i| !domain.contains(&g.pos[i], 0.0)) {
        return Err(value("the grain positions", format!("grain {i} lies outside the box")));
    }
    check_indices("the grain identities", &g.id, n)?;
    // radius, mass and tag of every identity are the scene's (they never change in a run)
    let mut of_id = vec![usize::MAX; n];
    for (i, &id) in built.id.iter().enumerate() {
        of_id[id as usize] = i;
    }
    let mut seen = vec![false; n];
    for (i, &id) in g.id.iter().enumerate() {
        if std::mem::replace(&mut seen[id as usize], true) {
            return Err(value("the grain identities", format!("identity {id} appears twice")));
        }
        let k = of_id[id as usize];
        let same = |a: f64, b: f64| a.to_bits() == b.to_bits();
        let tag_ok = g.tag[i] == built.tag[k] || built.tag[k] == crate::grains::TAG_FROM_CHECKPOINT;
        if !(same(g.radius[i], built.radius[k]) && same(g.mass[i], built.mass[k]) && tag_ok) {
            return Err(value(
                "the grains",
                format!(
                    "grain {i} (identity {id}) has radius {:e}, mass {:e}, tag {}; the scene's are {:e}, {:e}, {}",
                    g.radius[i], g.mass[i], g.tag[i], built.radius[k], built.mass[k], built.tag[k]
                ),
            ));
        }
    }
    if let Some(i) = (0..n).find(|&i| g.last_collision[i] != crate::grains::NEVER && g.last_collision[i] > step) {
        return Err(value(
            "the grains' last collisions",
            format!("grain {i} collided after the checkpoint's step {step}"),
        ));
    }
    Ok(())
}
