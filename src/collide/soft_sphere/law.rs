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
//!
//! Neither law clamps the normal force at zero: near the end of a damped contact the dashpot
//! pulls slightly. This is what makes the relations above exact (a clamped dashpot returns a
//! larger `r` than the one asked for, markedly so for small `r`).

/// Damping ratio `ζ(r)` of the linear law.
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

/// The normal law a kernel is compiled for (static dispatch: one monomorphised kernel per law).
pub trait NormalLaw: Copy + Send + Sync + 'static {
    /// True if the dashpot force jumps at the contact edges (linear law): the kernel then
    /// weights the dashpot on the first and last sub-step of a contact by the fraction of the
    /// sub-step the contact actually covers.
    const EDGE_WEIGHT: bool;

    /// Normal force (repulsive positive) and the factor `s(δ)` that scales the tangential
    /// spring and dashpot: `k_t(δ) = κ k s(δ)`, `γ_t(δ) = κ γ_pair s_γ(δ)`.
    fn eval(k: f64, damp: f64, overlap: f64, approach: f64) -> NormalForce;
}

/// Output of [`NormalLaw::eval`].
#[derive(Clone, Copy, Debug)]
pub struct NormalForce {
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
    const EDGE_WEIGHT: bool = true;
    #[inline(always)]
    fn eval(k: f64, damp: f64, overlap: f64, approach: f64) -> NormalForce {
        NormalForce { force: k * overlap + damp * approach, stiff: 1.0, damp: 1.0 }
    }
}

impl NormalLaw for Hertz {
    const EDGE_WEIGHT: bool = false;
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
    fn hertz_alpha_reproduces_r() {
        for r in [0.1, 0.5, 0.8] {
            let a = hertz_alpha(r);
            assert!((hertz_collision(a).0 - r).abs() < 1e-6);
        }
    }
}
