//! Normal contact laws and the damping that reproduces a restitution coefficient.
//!
//! Both laws are written for an overlap `δ = r_i + r_j − |x_j − x_i| > 0` and the approach
//! speed `u = −(v_j − v_i)·n̂` (positive while the grains close in), with the pair's
//! effective mass `m* = m_i m_j / (m_i + m_j)` (a wall has infinite mass: `m* = m_i`).
//!
//! **Linear spring–dashpot**: `F_n = k δ + γ u`, `γ = c_lin(r) √(m* k)`. The binary
//! collision is a damped harmonic oscillator `m* δ'' + γ δ' + k δ = 0` started at `δ = 0`,
//! `δ' = u₀`; it ends when `δ` returns to zero, after `t_c = π / (ω₀ √(1 − ζ²))`, with
//! `ω₀ = √(k/m*)` and damping ratio `ζ = γ / (2√(m* k))`, leaving with
//! `u_out = −r u₀`, `r = exp(−π ζ / √(1 − ζ²))`. Inverting:
//!
//! ```text
//!     ζ = −ln r / √(π² + ln² r),        γ = −2 ln r √(m* k / (π² + ln² r)),
//! ```
//!
//! so `c_lin(r) = 2ζ`; `r = 1` gives `γ = 0`, `r → 0` gives critical damping `ζ = 1`
//! (`c_lin = 2`: the pair never separates by itself, it creeps apart or stays together).
//!
//! **Hertz with Tsuji damping**: `F_n = k δ^{3/2} + α(r) √(m* k) δ^{1/4} u` (Tsuji, Tanaka &
//! Ishida, Powder Technol. 71, 239 (1992); analysed by Antypov & Elliott, EPL 94, 50004
//! (2011)). With `δ = D x`, `t = T s`, `T = √(m*/k) D^{-1/4}`, `D = (u₀ √(m*/k))^{4/5}` the
//! collision becomes `x'' = −x^{3/2} − α x^{1/4} x'`, `x(0) = 0`, `x'(0) = 1`: free of `u₀`,
//! so the restitution depends on `α` alone. `α(r)` is obtained here by integrating that
//! dimensionless equation (RK4) and bisecting, once per backend construction, rather than by a
//! fitted polynomial; the undamped solution also gives the Hertz contact time
//! `t_c = S₀ (m*/k)^{2/5} u₀^{-1/5}`, `S₀ ≈ 3.218`.
//! The published closed form `α = √5 β`, `β = −ln r/√(ln² r + π²)` (Tsuji et al. in the form the
//! Hertz–Mindlin codes use) agrees with this map to the integrator's accuracy
//! (`tests::hertz_alpha_matches_tsuji`).
//!
//! **Both laws in the kernel**: the contact edges are integrated in time (the force at the
//! first evaluation of a contact and the correction after its end carry the impulse the
//! midpoint kicks miss: [`linear_start_force`], [`linear_end_force`], [`hertz_start_force`],
//! [`hertz_end_force`]), and the damping coefficient is calibrated for the discrete scheme
//! ([`Calibration`]) as a function of the sub-step in the collision's own time unit `θ`:
//! `h √(k/m*)` (linear, one per pair) or `h (k/m*)^{2/5} u₀^{1/5}` (Hertz: the impact speed
//! `u₀` is known at the contact's start, so each contact gets its own coefficient then).
//!
//! Neither law clamps the normal force at zero: near the end of a damped contact the dashpot
//! pulls slightly. This is what makes the relations above exact (a clamped dashpot returns a
//! larger `r` than the one asked for, markedly so for small `r`).

/// Damping ratio `ζ(r) = −ln r / √(π² + ln² r)` of the linear law (`docs/model.md` (M21)):
/// the continuous-time binary collision then restitutes `r`.
///
/// ```
/// use grainflow::collide::soft_sphere::law::{linear_damping_ratio, linear_restitution};
/// let zeta = linear_damping_ratio(0.8);
/// assert!((linear_restitution(zeta) - 0.8).abs() < 1e-12);
/// assert_eq!(linear_damping_ratio(1.0), 0.0);
/// ```
pub fn linear_damping_ratio(r: f64) -> f64 {
    if r <= 0.0 {
        1.0
    } else if r >= 1.0 {
        0.0
    } else {
        let l = r.ln();
        -l / (std::f64::consts::PI * std::f64::consts::PI + l * l).sqrt()
    }
}

/// Restitution of the linear law for a damping ratio `ζ < 1` (the inverse of
/// [`linear_damping_ratio`]).
pub fn linear_restitution(zeta: f64) -> f64 {
    if zeta >= 1.0 { 0.0 } else { (-std::f64::consts::PI * zeta / (1.0 - zeta * zeta).sqrt()).exp() }
}

/// Solve the dimensionless damped Hertz collision `x'' = −x^{3/2} − α x^{1/4} x'` from
/// `x = 0`, `x' = 1`. Returns `(restitution, duration)`; restitution is 0 if the contact has
/// not ended by `s = 50`.
pub fn hertz_collision(alpha: f64) -> (f64, f64) {
    let acc = |x: f64, v: f64| {
        let xp = x.max(0.0);
        let s = xp.sqrt();
        -(xp * s) - alpha * s.sqrt() * v
    };
    let h = 1e-3;
    let (mut x, mut v, mut t) = (0.0f64, 1.0f64, 0.0f64);
    while t < 50.0 {
        let (k1x, k1v) = (v, acc(x, v));
        let (k2x, k2v) = (v + 0.5 * h * k1v, acc(x + 0.5 * h * k1x, v + 0.5 * h * k1v));
        let (k3x, k3v) = (v + 0.5 * h * k2v, acc(x + 0.5 * h * k2x, v + 0.5 * h * k2v));
        let (k4x, k4v) = (v + h * k3v, acc(x + h * k3x, v + h * k3v));
        let xn = x + h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
        let vn = v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        if t > 0.0 && xn <= 0.0 {
            // linear interpolation of the crossing
            let f = x / (x - xn);
            return (-(v + f * (vn - v)), t + f * h);
        }
        x = xn;
        v = vn;
        t += h;
    }
    (0.0, f64::INFINITY)
}

/// Largest Tsuji coefficient searched; its restitution is the smallest a Hertz contact offers.
pub const HERTZ_ALPHA_MAX: f64 = 5.0;

/// Tsuji coefficient `α(r)` of the Hertz law, by bisection on [`hertz_collision`]. The
/// restitution falls to zero near `α ≈ 2.3` (the contact no longer ends within `s = 50`);
/// `r = 0` returns that threshold.
pub fn hertz_alpha(r: f64) -> f64 {
    if r >= 1.0 {
        return 0.0;
    }
    let (mut lo, mut hi) = (0.0f64, HERTZ_ALPHA_MAX);
    for _ in 0..48 {
        let mid = 0.5 * (lo + hi);
        if hertz_collision(mid).0 > r {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Spring impulse the midpoint kick misses at a contact edge, as a force over one sub-step
/// (`k = 1`). The overlap is linear in time near the edge, `δ = u (t − t₀)`; the kick
/// windows `[t_n − h/2, t_n + h/2]` then give `k u τ h` where the contact contributes
/// `k u (τ + h/2)²/2` (`τ = t_n − t₀` at the start, `t₀ − t_n` at the end, `τ ∈ (0, h]`):
///
/// ```text
///     ΔF = k u (τ − h/2)² / (2h) = k |δ − δ_prev| (τ/h − ½)² / 2,   τ/h = δ_in/(δ_in − δ_out),
/// ```
///
/// with `δ_in > 0 ≥ δ_out` the overlaps inside and outside the contact (repulsive, ≥ 0).
#[inline(always)]
pub fn spring_edge(ov_in: f64, ov_out: f64) -> f64 {
    let d = ov_in - ov_out;
    let x = ov_in / d - 0.5;
    0.5 * d * x * x
}

/// Linear-law normal force at the first evaluation of a contact that began during the last
/// drift (`δ > 0 ≥ δ_prev`), chosen so that the kick window `[t_n − h/2, t_n + h/2]` carries
/// the contact's impulse since its start `t₀`. The dashpot's impulse is exact in terms of the
/// overlap, `∫ γ u dt = γ δ(t_n + h/2)`, with `δ(t_n + h/2) = δ + ½h u` (`u` the predicted
/// approach speed); the spring's is `k (δ + ΔF)` ([`spring_edge`]):
///
/// ```text
///     F_n = k (δ + ΔF) + γ (δ + ½h u)/h.
/// ```
///
/// This makes the error of the restitution nearly independent of the contact phase (the
/// phase-independent rest is calibrated away, [`linear_calibrated_coefficient`]).
#[inline(never)]
#[cold]
pub fn linear_start_force(k: f64, damp: f64, ov: f64, ov_prev: f64, u: f64, h: f64) -> f64 {
    k * (ov + spring_edge(ov, ov_prev)) + damp * (ov + 0.5 * h * u) / h
}

/// Linear-law correction on the first evaluation after a contact ended during the last drift
/// (`δ ≤ 0 < δ_prev`, at `t* = t_n − h + τ`, `τ/h = δ_prev/(δ_prev − δ)`). The last kick
/// window in contact, `[t_n − 3h/2, t_n − h/2]`, carried the full dashpot `γ u h`; the
/// contact covered `τ + h/2` of it (negative part if `τ < h/2`), and the spring missed
/// [`spring_edge`]:
///
/// ```text
///     F_n = γ u (τ/h − ½) + k ΔF       (u: the drift's approach speed, negative: separating).
/// ```
#[inline(never)]
#[cold]
pub fn linear_end_force(k: f64, damp: f64, ov: f64, ov_prev: f64, u: f64) -> f64 {
    damp * u * (ov_prev / (ov_prev - ov) - 0.5) + k * spring_edge(ov_prev, ov)
}

/// Restitution of a head-on binary collision of the linear law as the kernel integrates it,
/// in units `m* = k = 1` (so `h = θ = ω₀ h`, the sub-step in radians of the undamped
/// oscillation), impact speed 1, damping coefficient `c` (`γ = c √(m* k)`) and contact
/// phase `φ ∈ (0, 1]` (the first overlap is `φ h`). The scheme is the kernel's, step for
/// step, in the pair's relative coordinate `d = |x_j − x_i|` (exact: every operation of the
/// kernel is linear in the two grains' velocities, `d'' = F_n/m*`):
///
/// ```text
///     v ← v + h F/m*,   v_p = v + ½h F/m*,   d ← d + h v,   δ = s − d,   δ_prev = δ + h v
///     δ > 0:          F = k δ − γ v_p        ([`linear_start_force`] on the first overlap)
///     δ ≤ 0 < δ_prev: F = [`linear_end_force`], once; the collision is over
/// ```
///
/// The linear law is homogeneous in the impact speed, so the result holds at any speed.
pub fn linear_discrete_restitution(c: f64, theta: f64, phase: f64) -> f64 {
    let h = theta;
    discrete_restitution(
        h,
        phase,
        |ov, ov_prev, u| linear_start_force(1.0, c, ov, ov_prev, u, h),
        |ov, u| ov + c * u,
        |ov, ov_prev, u| linear_end_force(1.0, c, ov, ov_prev, u),
    )
}

/// The binary collision of the discrete scheme in its own time unit, shared by both laws:
/// `start`, `body` and `end` are the law's force at a contact's first evaluation, while it
/// lasts and at its last (each given the overlap, the previous overlap where it takes one, and
/// the approach speed). Returns the speed after the collision (the restitution, the impact
/// speed being 1).
fn discrete_restitution(
    h: f64,
    phase: f64,
    start: impl Fn(f64, f64, f64) -> f64,
    body: impl Fn(f64, f64) -> f64,
    end: impl Fn(f64, f64, f64) -> f64,
) -> f64 {
    let s = 1.0;
    let (mut d, mut v, mut f) = (s + (2.0 - phase) * h, -1.0f64, 0.0f64);
    let max_steps = (200.0 / h) as usize + 10;
    for _ in 0..max_steps {
        v += f * h;
        let vp = v + 0.5 * h * f;
        d += v * h;
        let ov = s - d;
        let ov_prev = s - (d - v * h);
        if ov > 0.0 {
            f = if ov_prev <= 0.0 { start(ov, ov_prev, -vp) } else { body(ov, -vp) };
        } else if ov_prev > 0.0 {
            f = end(ov, ov_prev, -v);
            return v + f * h;
        } else {
            f = 0.0;
        }
    }
    0.0
}

/// Hertz-law normal force at the first evaluation of a contact that began during the last
/// drift (`δ > 0 ≥ δ_prev`): like [`linear_start_force`], the force that makes the kick
/// window `[t_n − h/2, t_n + h/2]` carry the contact's impulse since its start `t₀`. The
/// overlap grows at `w = (δ − δ_prev)/h` over the drift, so the spring's impulse is
/// `∫ k δ^{3/2} dt = (2/5) k δ_s^{5/2} / w` with `δ_s = δ + ½h w`; the Tsuji dashpot's is exact in
/// the overlap whatever its history, `∫ γ δ^{1/4} u dt = (4/5) γ δ_e^{5/4}`, with the predicted
/// `δ_e = δ + ½h u`:
///
/// ```text
///     F_n = [ (2/5) k δ_s^{5/2} / w + (4/5) γ δ_e^{5/4} ] / h.
/// ```
#[inline(never)]
#[cold]
pub fn hertz_start_force(k: f64, damp: f64, ov: f64, ov_prev: f64, u: f64, h: f64) -> f64 {
    let w = (ov - ov_prev) / h;
    let s = ov + 0.5 * h * w;
    let e = (ov + 0.5 * h * u).max(0.0);
    (0.4 * k * s * s * s.sqrt() / w + 0.8 * damp * e * e.sqrt().sqrt()) / h
}

/// Hertz-law correction on the first evaluation after a contact ended during the last drift
/// (`δ ≤ 0 < δ_prev`), as [`linear_end_force`]: the last kick window in contact,
/// `[t_n − 3h/2, t_n − h/2]`, carried `F(δ_prev) h`; along the drift line (separating at
/// `w = (δ_prev − δ)/h`, overlap `δ_s = δ_prev + ½h w` at the window's start) the contact's
/// impulse from there to its end is `(2/5) k δ_s^{5/2}/w − (4/5) γ δ_s^{5/4}`:
///
/// ```text
///     F_n = [ (2/5) k δ_s^{5/2}/w − (4/5) γ δ_s^{5/4} ] / h − k δ_prev^{3/2} − γ δ_prev^{1/4} u
/// ```
///
/// (`u`: the drift's approach speed, negative: separating).
#[inline(never)]
#[cold]
pub fn hertz_end_force(k: f64, damp: f64, ov: f64, ov_prev: f64, u: f64, h: f64) -> f64 {
    let w = (ov_prev - ov) / h;
    if w.is_nan() || w <= 0.0 {
        return 0.0;
    }
    let s = ov_prev + 0.5 * h * w;
    let qs = s.sqrt().sqrt();
    let q = ov_prev.sqrt();
    (0.4 * k * s * s * qs * qs / w - 0.8 * damp * s * qs) / h - k * ov_prev * q - damp * q.sqrt() * u
}

/// Restitution of a head-on binary collision of the Hertz law as the kernel integrates it:
/// [`linear_discrete_restitution`]'s scheme with the Hertz force ([`Hertz`],
/// [`hertz_start_force`], [`hertz_end_force`]), in units `m* = k = 1` and impact speed 1. The
/// Hertz collision is homogeneous too (see the module docs: `δ = D x`, `t = T s`), so the
/// discrete one depends on the sub-step in the collision's own time unit alone,
///
/// ```text
///     θ = h / T = h (k/m*)^{2/5} u₀^{1/5}       (u₀: the impact speed),
/// ```
///
/// not on `u₀` otherwise: a contact's `θ` is known once its impact speed is, at its start.
pub fn hertz_discrete_restitution(c: f64, theta: f64, phase: f64) -> f64 {
    let h = theta;
    discrete_restitution(
        h,
        phase,
        |ov, ov_prev, u| hertz_start_force(1.0, c, ov, ov_prev, u, h),
        |ov, u| Hertz::eval(1.0, c, ov, u).force,
        |ov, ov_prev, u| hertz_end_force(1.0, c, ov, ov_prev, u, h),
    )
}

/// Contact phases averaged over in [`linear_calibrated_coefficient`].
pub const CALIBRATION_PHASES: usize = 8;

/// The damping coefficient `c` for which the discrete binary collision
/// ([`linear_discrete_restitution`]), averaged over [`CALIBRATION_PHASES`] contact phases
/// `φ = (k + ½)/N`, restitutes `r` at the sub-step `θ = ω₀ h`:
///
/// ```text
///     (1/N) Σ_k r_h(c; θ, φ_k) = r,      found by bisection on c ∈ [0, min(4, 1.9/θ)],
/// ```
///
/// (`r_h` falls monotonically with `c`). `θ → 0` gives the continuous `c = 2ζ(r)`; `r = 1`
/// gives 0, `r = 0` the critical `c = 2`.
pub fn linear_calibrated_coefficient(r: f64, theta: f64) -> f64 {
    let c0 = 2.0 * linear_damping_ratio(r);
    if r <= 0.0 || r >= 1.0 || theta <= 0.0 {
        return c0;
    }
    let mean = |c: f64| {
        (0..CALIBRATION_PHASES)
            .map(|k| linear_discrete_restitution(c, theta, (k as f64 + 0.5) / CALIBRATION_PHASES as f64))
            .sum::<f64>()
            / CALIBRATION_PHASES as f64
    };
    // The explicit dashpot is stable for γh/m* = cθ < 2.
    let (mut lo, mut hi) = (0.0f64, (1.9 / theta).min(4.0));
    for _ in 0..44 {
        let mid = 0.5 * (lo + hi);
        if mean(mid) > r {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The Tsuji coefficient `c` for which the discrete Hertz binary collision
/// ([`hertz_discrete_restitution`]), averaged over [`CALIBRATION_PHASES`] contact phases,
/// restitutes `r` at the sub-step `θ = h (k/m*)^{2/5} u₀^{1/5}` (the counterpart of
/// [`linear_calibrated_coefficient`]). `θ → 0` gives the continuous [`hertz_alpha`].
pub fn hertz_calibrated_coefficient(r: f64, theta: f64) -> f64 {
    hertz_calibrated_from(r, hertz_alpha(r), theta)
}

/// [`hertz_calibrated_coefficient`] given the continuous `c0 = α(r)`: bisection on
/// `c ∈ [0.7 c0, 1.4 c0]` (the discrete scheme restitutes a little less than the continuous
/// one, `r_h` falls monotonically with `c`), or on `[0, min(HERTZ_ALPHA_MAX, 1.9/θ)]` if that
/// does not bracket `r`.
fn hertz_calibrated_from(r: f64, c0: f64, theta: f64) -> f64 {
    if r <= 0.0 || r >= 1.0 || theta <= 0.0 {
        return c0;
    }
    let mean = |c: f64| {
        (0..CALIBRATION_PHASES)
            .map(|k| hertz_discrete_restitution(c, theta, (k as f64 + 0.5) / CALIBRATION_PHASES as f64))
            .sum::<f64>()
            / CALIBRATION_PHASES as f64
    };
    let (mut lo, mut hi) = (0.7 * c0, 1.4 * c0);
    if !(mean(lo) > r && mean(hi) <= r) {
        (lo, hi) = (0.0, (1.9 / theta).min(HERTZ_ALPHA_MAX));
    }
    for _ in 0..44 {
        let mid = 0.5 * (lo + hi);
        if mean(mid) > r {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// `c(θ)` of a law tabulated on `θ ∈ [0, θ_max]` (built once per backend), read by linear
/// interpolation: `θ_k = k θ_max / N`, `c(θ) = c_k + (c_{k+1} − c_k)(θ/Δθ − k)`. Beyond
/// `θ_max` the last value is used.
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    /// `N / θ_max`.
    scale: f64,
    table: Vec<f64>,
}

/// Intervals of [`Calibration`]'s table.
pub const CALIBRATION_INTERVALS: usize = 48;

impl Calibration {
    /// Tabulate `c(θ)` of the linear law ([`linear_calibrated_coefficient`]) for restitution
    /// `r` up to `θ_max`.
    pub fn linear(r: f64, theta_max: f64) -> Self {
        Self::tabulate(theta_max, |t| linear_calibrated_coefficient(r, t))
    }

    /// Tabulate `c(θ)` of the Hertz law ([`hertz_calibrated_coefficient`]) up to `θ_max`.
    pub fn hertz(r: f64, theta_max: f64) -> Self {
        let c0 = hertz_alpha(r);
        Self::tabulate(theta_max, |t| hertz_calibrated_from(r, c0, t))
    }

    fn tabulate(theta_max: f64, c: impl Fn(f64) -> f64) -> Self {
        let n = CALIBRATION_INTERVALS;
        let table = (0..=n).map(|k| c(theta_max * k as f64 / n as f64)).collect();
        Self { scale: n as f64 / theta_max, table }
    }

    /// `c` at `θ`.
    pub fn coefficient(&self, theta: f64) -> f64 {
        let n = self.table.len() - 1;
        let x = (theta * self.scale).clamp(0.0, n as f64);
        let k = (x as usize).min(n - 1);
        let f = x - k as f64;
        self.table[k] + (self.table[k + 1] - self.table[k]) * f
    }
}

/// The normal law a kernel is compiled for (static dispatch: one monomorphised kernel per law).
///
/// Both laws keep touch flags and integrate the contact edges in time ([`Self::start_force`],
/// [`Self::end_force`]), and both have their dashpot calibrated for the discrete scheme
/// ([`Calibration`]) at the sub-step `θ` of the contact in its own time unit
/// ([`Self::theta`]).
pub trait NormalLaw: Copy + Send + Sync + 'static {
    /// True if `θ` depends on the impact speed (Hertz): the dashpot prefactor is then set per
    /// contact at its start, from the approach speed over the drift that began it.
    const PER_CONTACT: bool;

    /// Normal force (repulsive positive) and the factor `s(δ)` that scales the tangential
    /// spring and dashpot: `k_t(δ) = κ k s(δ)`, `γ_t(δ) = κ γ_pair s_γ(δ)`.
    fn eval(k: f64, damp: f64, overlap: f64, approach: f64) -> NormalForce;

    /// Force at the first evaluation of a contact ([`linear_start_force`], [`hertz_start_force`]).
    fn start_force(k: f64, damp: f64, ov: f64, ov_prev: f64, u: f64, h: f64) -> f64;

    /// Correction at the first evaluation after a contact's end ([`linear_end_force`],
    /// [`hertz_end_force`]).
    fn end_force(k: f64, damp: f64, ov: f64, ov_prev: f64, u: f64, h: f64) -> f64;

    /// The sub-step `h` in the contact's own time unit for effective mass `m_eff` and impact
    /// speed `speed`: `h √(k/m*)` (linear), `h (k/m*)^{2/5} u₀^{1/5}` (Hertz).
    fn theta(k: f64, m_eff: f64, h: f64, speed: f64) -> f64;
}

/// Output of [`NormalLaw::eval`].
#[derive(Clone, Copy, Debug)]
pub struct NormalForce {
    /// The normal force `F_n` (repulsive positive): (M21) or (M22) of `docs/model.md` §11.
    pub force: f64,
    /// Stiffness scale: 1 (linear) or `√δ` (Hertz, Mindlin-like tangential stiffness).
    pub stiff: f64,
    /// Dashpot scale: 1 (linear) or `δ^{1/4}` (Hertz).
    pub damp: f64,
}

/// `F_n = k δ + γ u`.
#[derive(Clone, Copy, Debug)]
pub struct Linear;

/// `F_n = k δ^{3/2} + γ δ^{1/4} u`.
#[derive(Clone, Copy, Debug)]
pub struct Hertz;

impl NormalLaw for Linear {
    const PER_CONTACT: bool = false;
    #[inline(always)]
    fn eval(k: f64, damp: f64, overlap: f64, approach: f64) -> NormalForce {
        NormalForce { force: k * overlap + damp * approach, stiff: 1.0, damp: 1.0 }
    }
    #[inline(always)]
    fn start_force(k: f64, damp: f64, ov: f64, ov_prev: f64, u: f64, h: f64) -> f64 {
        linear_start_force(k, damp, ov, ov_prev, u, h)
    }
    #[inline(always)]
    fn end_force(k: f64, damp: f64, ov: f64, ov_prev: f64, u: f64, _h: f64) -> f64 {
        linear_end_force(k, damp, ov, ov_prev, u)
    }
    #[inline(always)]
    fn theta(k: f64, m_eff: f64, h: f64, _speed: f64) -> f64 {
        h * (k / m_eff).sqrt()
    }
}

impl NormalLaw for Hertz {
    const PER_CONTACT: bool = true;
    #[inline(always)]
    fn start_force(k: f64, damp: f64, ov: f64, ov_prev: f64, u: f64, h: f64) -> f64 {
        hertz_start_force(k, damp, ov, ov_prev, u, h)
    }
    #[inline(always)]
    fn end_force(k: f64, damp: f64, ov: f64, ov_prev: f64, u: f64, h: f64) -> f64 {
        hertz_end_force(k, damp, ov, ov_prev, u, h)
    }
    #[inline(always)]
    fn theta(k: f64, m_eff: f64, h: f64, speed: f64) -> f64 {
        h * (k / m_eff).powf(0.4) * speed.abs().powf(0.2)
    }
    #[inline(always)]
    fn eval(k: f64, damp: f64, overlap: f64, approach: f64) -> NormalForce {
        let s = overlap.sqrt();
        let q = s.sqrt();
        NormalForce { force: k * overlap * s + damp * q * approach, stiff: s, damp: q }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linear_relation_inverts() {
        for r in [0.05, 0.1, 0.5, 0.8, 0.99] {
            let z = linear_damping_ratio(r);
            assert!((linear_restitution(z) - r).abs() < 1e-12);
        }
        assert_eq!(linear_damping_ratio(0.0), 1.0);
        assert_eq!(linear_damping_ratio(1.0), 0.0);
    }

    #[test]
    fn hertz_undamped_is_elastic() {
        let (e, s0) = hertz_collision(0.0);
        assert!((e - 1.0).abs() < 1e-6, "{e}");
        assert!((s0 - 3.218).abs() < 2e-3, "{s0}");
    }

    #[test]
    fn hertz_calibration_restitutes_r() {
        for r in [0.1, 0.5, 0.95] {
            for theta in [0.05, 0.16, 0.3] {
                let c = hertz_calibrated_coefficient(r, theta);
                let mean = (0..CALIBRATION_PHASES)
                    .map(|k| hertz_discrete_restitution(c, theta, (k as f64 + 0.5) / CALIBRATION_PHASES as f64))
                    .sum::<f64>()
                    / CALIBRATION_PHASES as f64;
                assert!((mean - r).abs() < 1e-9 * r, "r={r} θ={theta}: {mean}");
                // at every phase, not only on average: the edges are integrated in time
                for k in 0..10 {
                    let e = hertz_discrete_restitution(c, theta, (k as f64 + 0.05) / 10.0);
                    assert!((e - r).abs() < 5e-3 * r, "r={r} θ={theta} phase {k}: {e}");
                }
            }
        }
    }

    /// The published relation (Tsuji et al. 1992, as the Hertz–Mindlin codes write it:
    /// `γ = 2√(5/6) β √(S_n m*)`, `S_n = 2E*√(R*δ)`, `β = −ln e/√(ln² e + π²)`; with
    /// `F = k δ^{3/2}`, `k = (4/3) E* √R*`, that is `α = √5 β`) against the numerical map.
    #[test]
    fn hertz_alpha_matches_tsuji() {
        for r in [0.1, 0.3, 0.5, 0.8, 0.95] {
            let l = f64::ln(r);
            let tsuji = 5f64.sqrt() * -l / (l * l + std::f64::consts::PI * std::f64::consts::PI).sqrt();
            assert!((hertz_collision(tsuji).0 - r).abs() < 1e-4 * r.max(0.5), "r={r}");
            assert!((hertz_alpha(r) - tsuji).abs() < 1e-3 * tsuji, "r={r}: {} vs {tsuji}", hertz_alpha(r));
        }
    }

    #[test]
    fn hertz_alpha_reproduces_r() {
        for r in [0.1, 0.5, 0.8] {
            let a = hertz_alpha(r);
            assert!((hertz_collision(a).0 - r).abs() < 1e-6);
        }
    }
}
