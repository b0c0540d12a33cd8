//! The adaptive time step (`collisions.dt = "adaptive"`, `docs/model.md` §15).
//!
//! Before every step the bound (M25)–(M27) is evaluated from the current state alone (the
//! grains' velocities and accelerations, the deposit the step has just made, the pressure
//! coefficients), so the dt history is a function of the state: bit-identical on resume (the
//! controller's own few numbers are in the checkpoint) and for any thread count (maxima and
//! minima do not depend on the order they are taken in). The controller dt follows the bound
//! within a floor and a ceiling, by at most `factor` per change; an increase waits `every`
//! steps after the last change, a decrease happens at the step the bound falls below dt (the
//! safe direction). Output times are landed on exactly: the last step before an output is
//! shortened to end on it (a remainder below two steps is split into two equal steps, and the
//! dt does not grow within the last two steps before an output, so no step is shorter than
//! 0.4 of the controller dt).

use crate::domain::Domain;
use crate::gas::Gas;
use crate::gas::pressure::SolverConfig;
use crate::grains::Grains;
use crate::persist::{DecodeError, Decoder, Encoder};
use crate::space::random_close_packing;

/// The fraction of the smallest diameter two grains (or a grain and a wall) close per step at
/// the fastest approach speed (the recommended dt's rule, [`crate::scene::recommended_dt`],
/// applied to the approach speeds now; it keeps overlaps under 1 % of a diameter).
pub const MOTION_FRACTION: f64 = 0.005;
/// The share of the closing per step `δ = MOTION_FRACTION · d_min` to which the adaptive dt's
/// time-of-contact rule relieves the overlaps the impacts leave (M29): a contact held pressed
/// keeps at most `δ/2`, and a step's flight closes it by the rest of `δ` before the next relief.
pub const RELIEF_FRACTION: f64 = 0.5;
/// The fraction of the Verlet skin a grain moves per step at most (M25).
pub const SKIN_FRACTION: f64 = 0.25;
/// The fraction of the shortest drag relaxation time `Fr (κ φs)_min` a step may last (M26).
pub const GAS_RELAXATION_FRACTION: f64 = 0.01;
/// The fraction of the explicit backend's sub-step cap a step may use (M27).
pub const EXPLICIT_CAP_FRACTION: f64 = 0.5;

/// The controller's parameters (`collisions.dt_*` keys; the scene resolves the defaults).
#[derive(Clone, Debug, PartialEq)]
pub struct AdaptiveConfig {
    /// Smallest grain diameter (the length of (M25)).
    pub d_min: f64,
    /// Multiplies the bound (`collisions.dt_safety`, default 1).
    pub safety: f64,
    /// Floor (`collisions.dt_min`; raised to the soft-sphere contact sub-step).
    pub dt_min: f64,
    /// Ceiling (`collisions.dt_max`).
    pub dt_max: f64,
    /// Steps between increases (`collisions.dt_every`).
    pub every: u64,
    /// Largest change per change (`collisions.dt_factor`, > 1).
    pub factor: f64,
    /// Interval between the times the steps land on exactly (the run's `output_every`).
    pub output_every: f64,
}

/// Which part of the bound sets it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Limit {
    /// The motion bound (M25): the fastest grain.
    Motion,
    /// The drag relaxation of the gas coupling (M26).
    Gas,
    /// The explicit pressure backend's sub-step cap (M27).
    Explicit,
}

/// The bound (M25)–(M27) of the state now, before the safety factor, floor and ceiling.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bound {
    /// The bound: the least of (M25)–(M27).
    pub dt: f64,
    /// The one that sets it.
    pub limit: Limit,
    /// Fastest grain speed `max |v_i|`.
    pub speed: f64,
    /// Fastest approach speed (over the Verlet pairs and walls; `max |v_i|` without them).
    pub approach: f64,
    /// Largest grain acceleration `max |a_i − g ẑ|`.
    pub accel: f64,
}

/// Where the approach speeds of (M25) come from: the time-of-contact backend's Verlet list
/// (pairs within the skin at its build, the list valid) and its skin; `None`: every grain's
/// own speed stands for the approach speeds (the recommended dt's per-grain rule).
pub struct Neighbours<'a> {
    /// The Verlet pairs `[i, j]`.
    pub pairs: &'a [[u32; 2]],
    /// The Verlet skin `s` of (M25).
    pub skin: f64,
    /// The share `c` of a pair's (or wall's) gap its closing in one step may spend on top of
    /// `δ` (M25): `1 − 1/f` for a controller that falls by at most `f` per step (the most it can
    /// follow, [`gap_share`]); 0 gives the rule without gaps.
    pub gap_share: f64,
}

/// The share `c = 1 − 1/f` of a gap that (M25) lets one step spend, `f` the controller's largest
/// change per step (`collisions.dt_factor`).
///
/// A pair closing at `u` under the bound `Δt_k = (δ + c g_k)/u` keeps the gap
/// `g_{k+1} = g_k − u Δt_k ≥ (1 − c) g_k − δ`, so its bound falls to no less than `(1 − c) Δt_k`
/// per step: at `c = 1 − 1/f` exactly as fast as the controller may fall, and the step on which
/// the pair meets closes it by at most `δ` past contact.
pub fn gap_share(factor: f64) -> f64 {
    if factor > 1.0 { 1.0 - 1.0 / factor } else { 0.0 }
}

/// The bound (M25)–(M27) of the state now: (M25) from the grains, (M26) and (M27) from the gas
/// (after the step's deposit, whose fields and coefficients are the state's).
///
/// (M25) with a neighbour list: the least over its pairs and the walls within the skin of the
/// root of `u_ij Δt + a Δt² = δ + c g_ij` for a gap `g_ij ≥ 0`, `= max(δ − ξ_ij, ρ)` for an
/// overlap `ξ_ij = −g_ij` (`u_ij` the approach speed, `c = Neighbours::gap_share`,
/// `ρ = RELIEF_FRACTION δ`), and `Δt ≤ s / (4 max_i |v_i|)`; without it the root of
/// `v Δt + a Δt² = δ` at the fastest grain speed `v`.
pub fn bound<const D: usize>(
    grains: &Grains<D>,
    domain: &Domain<D>,
    neighbours: Option<Neighbours<'_>>,
    gravity: f64,
    gas: Option<&Gas<D>>,
    froude: f64,
    d_min: f64,
) -> Bound {
    let (mut v2, mut a2) = (0.0f64, 0.0f64);
    for (v, a) in grains.vel.iter().zip(&grains.accel) {
        v2 = v2.max(v.norm_squared());
        let mut acc = *a;
        acc[D - 1] -= gravity;
        a2 = a2.max(acc.norm_squared());
    }
    if grains.is_empty() {
        a2 = gravity * gravity;
    }
    let (v, a) = (v2.sqrt(), a2.sqrt());
    let delta = MOTION_FRACTION * d_min;
    // (M25): u dt + a dt² = reach, the positive root written without cancellation
    let root = |u: f64, reach: f64| {
        if a == 0.0 {
            return if u > 0.0 { reach / u } else { f64::INFINITY };
        }
        let w = u + (u * u + 4.0 * a * reach).sqrt();
        if w > 0.0 { 2.0 * reach / w } else { f64::INFINITY }
    };
    // the least of `t` and `root(u, reach)`; the root is taken only where it can be less
    // (`u t + a t² ≥ reach` within round-off), so the least is exact and the pass over the
    // pairs mostly free of square roots
    let lower = |t: f64, u: f64, reach: f64| {
        if !t.is_finite() || u * t + a * t * t >= reach * (1.0 - 1e-12) { t.min(root(u, reach)) } else { t }
    };
    let (approach, motion) = match neighbours {
        Some(nb) => {
            let (pos, vel, r) = (&grains.pos, &grains.vel, &grains.radius);
            let c = nb.gap_share;
            // the closing a step may make: δ and the share c of a gap, or δ less an overlap the
            // contact already has (at least ρ = RELIEF_FRACTION δ, to which the relief (M29)
            // brings it back: a deeper one is held by the relief or the resting solver)
            let reach = |gap: f64| {
                if gap >= 0.0 { delta + c * gap } else { (delta + gap).max(RELIEF_FRACTION * delta) }
            };
            let (mut u, mut t) = (0.0f64, f64::INFINITY);
            for &[i, j] in nb.pairs {
                let (i, j) = (i as usize, j as usize);
                let d = domain.delta(&pos[i], &pos[j]);
                let dist = d.norm();
                if dist > 0.0 {
                    let un = (-(vel[j] - vel[i]).dot(&d) / dist).max(0.0);
                    u = u.max(un);
                    t = lower(t, un, reach(dist - r[i] - r[j]));
                }
            }
            for i in 0..grains.len() {
                for k in 0..D {
                    if domain.periodic[k] {
                        continue;
                    }
                    let (low, high) = (pos[i][k] - r[i], domain.size[k] - pos[i][k] - r[i]);
                    if low < nb.skin {
                        let un = (-vel[i][k]).max(0.0);
                        u = u.max(un);
                        t = lower(t, un, reach(low));
                    }
                    if high < nb.skin {
                        let un = vel[i][k].max(0.0);
                        u = u.max(un);
                        t = lower(t, un, reach(high));
                    }
                }
            }
            // a pair outside the list is farther apart than the skin less the grains'
            // displacements since its build: no grain moves more than a quarter skin per step
            let skin = if v > 0.0 { SKIN_FRACTION * nb.skin / v } else { f64::INFINITY };
            (u, t.min(skin))
        }
        None => (v, root(v, delta)),
    };
    let mut b = Bound { dt: motion, limit: Limit::Motion, speed: v, approach, accel: a };
    if let Some(gas) = gas {
        if !grains.is_empty() {
            // (M26): the drag relaxation time of the densest node, Fr · (κ/κ0) φs (cut φs), with
            // φs read at most at random close packing: a node above it is a deposit overshoot
            // (up to the cap φs,max = 0.9 of (M8)), whose relaxation time no grain has
            let f = gas.fields();
            let rcp = random_close_packing::<D>();
            let at_rcp = gas.config().flux.permeability(rcp) * rcp;
            let relax = f
                .permeability
                .iter()
                .zip(&f.solid_fraction)
                .map(|(k, &p)| if p > rcp { at_rcp } else { k * p })
                .fold(f64::INFINITY, f64::min);
            let g = GAS_RELAXATION_FRACTION * froude * relax;
            if g < b.dt {
                (b.dt, b.limit) = (g, Limit::Gas);
            }
        }
        if let SolverConfig::Explicit { max_substeps } = gas.config().solver {
            // (M27): within the sub-step cap, with room to spare
            let e = EXPLICIT_CAP_FRACTION * max_substeps as f64 * gas.system().explicit_limit();
            if e < b.dt {
                (b.dt, b.limit) = (e, Limit::Explicit);
            }
        }
    }
    b
}

/// The adaptive controller's state: the time, the controller dt and its bookkeeping. Saved in
/// checkpoints; everything else it uses is the state's.
#[derive(Clone, Debug, PartialEq)]
pub struct AdaptiveDt {
    /// Floor, ceiling, safety and the rise rule (from the scene).
    pub cfg: AdaptiveConfig,
    /// Simulated time (exactly `k · output_every` on the output `k`).
    t: f64,
    /// The controller dt (0 before the first step: it starts at the bound).
    dt: f64,
    /// Steps since the last change of the controller dt.
    since: u64,
    /// Output times landed on so far (the time 0 not counted).
    landed: u64,
    /// The last step ended on an output time.
    on_output: bool,
    /// Changes of the controller dt so far.
    changes: u64,
    /// The step being taken ends on an output time ([`Self::plan`] → [`Self::finish`]).
    landing: bool,
}

impl AdaptiveDt {
    /// A controller at time 0.
    pub fn new(cfg: AdaptiveConfig) -> Self {
        Self { cfg, t: 0.0, dt: 0.0, since: 0, landed: 0, on_output: false, changes: 0, landing: false }
    }

    /// Simulated time.
    pub fn time(&self) -> f64 {
        self.t
    }

    /// The controller dt (the step length but for the shortened steps before an output).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Output times landed on so far.
    pub fn outputs_landed(&self) -> u64 {
        self.landed
    }

    /// The last step ended on an output time.
    pub fn on_output(&self) -> bool {
        self.on_output
    }

    /// Changes of the controller dt so far.
    pub fn changes(&self) -> u64 {
        self.changes
    }

    /// The next output time.
    fn stop(&self) -> f64 {
        (self.landed + 1) as f64 * self.cfg.output_every
    }

    /// Follow the bound (the state's, before the safety factor) and return the length of the
    /// coming step.
    pub fn plan(&mut self, bound: f64) -> f64 {
        let c = &self.cfg;
        let want = (c.safety * bound).min(c.dt_max).max(c.dt_min);
        if self.dt == 0.0 {
            self.dt = want;
        } else if want < self.dt {
            self.dt = want.max(self.dt / c.factor);
            self.since = 0;
            self.changes += 1;
        } else if want > self.dt && self.since >= c.every && self.stop() - self.t >= 2.0 * c.factor * self.dt {
            // (not in the last steps before an output: they split the remainder)
            self.dt = want.min(self.dt * c.factor);
            self.since = 0;
            self.changes += 1;
        }
        let rest = self.stop() - self.t;
        self.landing = rest <= self.dt;
        if self.landing {
            rest
        } else if rest < 2.0 * self.dt {
            0.5 * rest
        } else {
            self.dt
        }
    }

    /// The step of length `h` (from [`Self::plan`]) was taken.
    pub fn finish(&mut self, h: f64) {
        self.since += 1;
        self.on_output = self.landing;
        if self.landing {
            self.t = self.stop();
            self.landed += 1;
        } else {
            self.t += h;
        }
    }

    crate::persist::persisted!(t, dt, since, landed, on_output, changes);

    pub(crate) fn save_state(&self, e: &mut Encoder) {
        self.save_fields(e);
    }

    pub(crate) fn load_state(&mut self, d: &mut Decoder<'_>) -> Result<(), DecodeError> {
        let mut s = self.clone();
        s.load_fields(d)?;
        let value = |reason: String| DecodeError::Value { what: "the adaptive time step", reason };
        if !(s.t.is_finite() && s.t >= 0.0) {
            return Err(value(format!("the time {} is no time", s.t)));
        }
        if !(s.dt == 0.0 || (s.dt.is_finite() && s.dt >= s.cfg.dt_min && s.dt <= s.cfg.dt_max)) {
            return Err(value(format!(
                "dt = {:e} lies outside the scene's [{:e}, {:e}]",
                s.dt, s.cfg.dt_min, s.cfg.dt_max
            )));
        }
        let last = s.landed as f64 * s.cfg.output_every;
        if !(s.t >= last && s.t < s.stop()) {
            return Err(value(format!(
                "t = {} does not lie between output {} (t = {last}) and the next",
                s.t, s.landed
            )));
        }
        s.landing = false;
        *self = s;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> AdaptiveConfig {
        AdaptiveConfig {
            d_min: 0.35,
            safety: 1.0,
            dt_min: 1e-6,
            dt_max: 1e-2,
            every: 4,
            factor: 1.25,
            output_every: 0.1,
        }
    }

    /// Increases wait `every` steps and are limited by the factor; decreases are immediate and
    /// limited by the factor; the outputs are landed on exactly and no step is shorter than 0.4
    /// of the controller dt (a decrease within a split remainder: `1/(2 · 1.25)`).
    #[test]
    fn follows_the_bound_within_its_rules_and_lands_on_outputs() {
        let mut c = AdaptiveDt::new(cfg());
        let mut taken = Vec::new();
        let mut outputs = Vec::new();
        for i in 0..2000 {
            let bound = if i < 300 {
                1e-3
            } else if i < 600 {
                4e-3
            } else {
                1e-4
            };
            let before = c.dt;
            let h = c.plan(bound);
            if before > 0.0 {
                let r = c.dt / before;
                assert!((1.0 / 1.25 - 1e-12..=1.25 + 1e-12).contains(&r), "step {i}: ratio {r}");
            }
            assert!(h <= c.dt * (1.0 + 1e-12) && h >= 0.4 * c.dt, "step {i}: h {h} dt {}", c.dt);
            c.finish(h);
            taken.push(c.dt);
            if c.on_output() {
                outputs.push(c.time());
            }
        }
        for (k, t) in outputs.iter().enumerate() {
            assert_eq!(t.to_bits(), ((k + 1) as f64 * 0.1).to_bits(), "output {k} lands exactly");
        }
        assert_eq!(taken[299], 1e-3);
        assert!((taken[599] - 4e-3).abs() < 1e-15, "reached the larger bound: {}", taken[599]);
        assert!((taken[700] - 1e-4).abs() < 1e-15, "fell to the smaller bound: {}", taken[700]);
    }

    /// Zero speed, zero acceleration: no motion bound; a falling grain: the root of (M25).
    #[test]
    fn motion_bound_is_the_root_of_m25() {
        use crate::space::Vector;
        let mut g = Grains::<2>::with_capacity(1);
        g.push(Vector::<2>::new(1.0, 1.0), Vector::<2>::new(0.0, -2.0), 0.25, 0);
        let domain = Domain::new(Vector::<2>::new(2.0, 2.0), [false; 2]);
        let b = bound(&g, &domain, None, 1.0, None, 1.0, 0.5);
        let delta = MOTION_FRACTION * 0.5;
        // no neighbour list: the grain's speed stands for the approach speed
        assert!((2.0 * b.dt + b.dt * b.dt - delta).abs() < 1e-15, "{b:?}");
        assert_eq!(b.limit, Limit::Motion);
        let b0 = bound(&g, &domain, None, 0.0, None, 1.0, 0.5);
        assert!((b0.dt - delta / 2.0).abs() < 1e-15);
        // alone in the middle of the box with an (empty) list: the skin bound
        let nb = Neighbours { pairs: &[], skin: 0.1, gap_share: 0.2 };
        let b1 = bound(&g, &domain, Some(nb), 0.0, None, 1.0, 0.5);
        assert!((b1.dt - SKIN_FRACTION * 0.1 / 2.0).abs() < 1e-15, "{b1:?}");
    }

    /// A pair already overlapping and approaching (a relief or a resting contact pushed it in):
    /// its closing counts against what is left of `δ`, so the step leaves at most `δ`; the rule
    /// with the full `δ` (session 10) would leave `δ` plus the overlap it had.
    #[test]
    fn an_overlapping_pair_closes_only_what_is_left_of_delta() {
        use crate::space::Vector;
        let (d, speed) = (0.5, 2.0);
        let delta = MOTION_FRACTION * d;
        let domain = Domain::new(Vector::<2>::new(20.0, 20.0), [false; 2]);
        for overlap in [0.2 * delta, 0.4 * delta, 0.8 * delta] {
            let mut g = Grains::<2>::with_capacity(2);
            g.push(Vector::<2>::new(10.0 - 0.5 * (d - overlap), 10.0), Vector::<2>::new(speed, 0.0), 0.5 * d, 0);
            g.push(Vector::<2>::new(10.0 + 0.5 * (d - overlap), 10.0), Vector::<2>::new(-speed, 0.0), 0.5 * d, 0);
            let nb = Neighbours { pairs: &[[0, 1]], skin: 0.15, gap_share: gap_share(1.25) };
            let b = bound(&g, &domain, Some(nb), 0.0, None, 1.0, d);
            let after = overlap + 2.0 * speed * b.dt;
            let reach = (delta - overlap).max(RELIEF_FRACTION * delta);
            assert!((2.0 * speed * b.dt - reach).abs() <= 1e-12 * reach, "{b:?} overlap {overlap}");
            // at most δ where the overlap is within the relief's ρ, δ/2 more than it otherwise
            let most = if overlap <= RELIEF_FRACTION * delta { delta } else { overlap + RELIEF_FRACTION * delta };
            assert!(after <= most * (1.0 + 1e-12), "overlap {overlap} → {after} past {most}");
        }
    }

    /// Two grains closing head-on at a constant speed under the controller following (M25)
    /// with the gap share `1 − 1/f`: the step on which they meet closes them by at most `δ`
    /// past contact, in fewer steps than the rule without gaps; a larger share overshoots it
    /// (the controller cannot fall as fast as its bound).
    #[test]
    fn a_closing_pair_meets_within_delta_under_the_gap_share() {
        use crate::space::Vector;
        let (skin, d, gap0, speed) = (0.15, 0.5, 0.14, 1.0);
        let domain = Domain::new(Vector::<2>::new(20.0, 20.0), [false; 2]);
        let delta = MOTION_FRACTION * d;
        let approach = |share: f64| {
            let mut g = Grains::<2>::with_capacity(2);
            g.push(Vector::<2>::new(10.0 - 0.5 * (d + gap0), 10.0), Vector::<2>::new(speed, 0.0), 0.5 * d, 0);
            g.push(Vector::<2>::new(10.0 + 0.5 * (d + gap0), 10.0), Vector::<2>::new(-speed, 0.0), 0.5 * d, 0);
            let mut c = AdaptiveDt::new(AdaptiveConfig { d_min: d, dt_max: 1.0, output_every: 100.0, ..cfg() });
            for step in 1.. {
                let nb = Neighbours { pairs: &[[0, 1]], skin, gap_share: share };
                let b = bound(&g, &domain, Some(nb), 0.0, None, 1.0, d);
                let h = c.plan(b.dt);
                for i in 0..2 {
                    let v = g.vel[i];
                    g.pos[i] += v * h;
                }
                c.finish(h);
                let gap = (g.pos[1] - g.pos[0]).norm() - d;
                if gap < 0.0 {
                    return (step, -gap);
                }
            }
            unreachable!()
        };
        let f = cfg().factor;
        let (steps0, past0) = approach(0.0);
        let (steps, past) = approach(gap_share(f));
        assert!(past0 <= delta * (1.0 + 1e-9) && past <= delta * (1.0 + 1e-9), "{past0} {past} past δ = {delta}");
        assert!(steps < steps0, "{steps} steps with the gap share, {steps0} without");
        let (_, over) = approach(0.9);
        assert!(over > delta, "a share 0.9 > 1 − 1/f closes {over} past contact, δ = {delta}");
    }
}
