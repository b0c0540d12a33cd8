//! Soft-sphere DEM: grains interpenetrate slightly and repel with a spring–dashpot contact
//! force (the alternative to time-of-contact collisions named in paper §II B).
//!
//! # Contact force
//! For a pair `(i, j)` with unit normal `n̂ = (x_j − x_i)/|x_j − x_i|`, overlap
//! `δ = r_i + r_j − |x_j − x_i| > 0`, effective mass `m* = m_i m_j/(m_i + m_j)` and approach
//! speed `u = −(v_j − v_i)·n̂`, grain `j` receives `+F_n n̂ − F_t` and grain `i` the opposite
//! (Newton's third law is applied per pair, each pair visited once). The normal law is
//! either (see [`law`] for the derivations)
//!
//! * linear: `F_n = k δ + γ u`, `γ = −2 ln r √(m* k / (π² + ln² r))` (critical damping
//!   `γ = 2√(m* k)` at `r = 0`, none at `r = 1`): a binary collision restitutes `r` exactly
//!   in continuous time. The kernel uses `γ = c(θ) √(m* k)` instead, calibrated per pair for
//!   its sub-step `θ = h √(k/m*)` so that the *discrete* binary collision restitutes `r`
//!   ([`law::Calibration`]). The contact edges are integrated exactly in time.
//! * Hertz: `F_n = k δ^{3/2} + α(r) √(m* k) δ^{1/4} u` (Tsuji damping; `α(r)` solved
//!   numerically so that a binary collision restitutes `r` at any impact speed). The kernel
//!   uses `α(θ)` calibrated for its sub-step in the collision's time unit,
//!   `θ = h (k/m*)^{2/5} u₀^{1/5}`, set per contact at its start from the impact speed `u₀`
//!   ([`law::hertz_calibrated_coefficient`]); its contact edges are integrated in time too.
//!
//! Walls are smooth planes of infinite mass (`m* = m_i`, same law and `k`).
//!
//! # Friction (optional)
//! Coulomb friction with a tangential spring (Cundall & Strack): each contact carries an
//! elongation `ξ` (kept in the tangent plane, magnitude preserved), `ξ ← ξ + v_t h` with the
//! contact-point slip velocity `v_t` (including `ω × r`), trial force
//! `F_t = k_t ξ + γ_t v_t` on grain `i`, `k_t = κ k s(δ)`, `γ_t = κ γ s_γ(δ)` with
//! `κ = tangential_stiffness_ratio` (2/7 by default: with the sphere's tangential effective mass
//! `2/7 m*`, tangential and normal oscillations then have the same frequency and damping ratio)
//! and `s = 1` (linear) or `s = √δ, s_γ = δ^{1/4}` (Hertz). If `|F_t| > μ max(F_n, 0)` the
//! force is scaled back to the cone and `ξ = (F_t − γ_t v_t)/k_t` (slip). With friction the
//! grains rotate: `I ω̇ = Σ r_c × F_t` with `I = 2/(D+2) m R²` ([`spin`]); walls then exert
//! friction too. Without friction no angular state is kept.
//!
//! # Time integration
//! Velocity Verlet with the backend's own sub-step `h = min(dt, t_c / substeps_per_contact)`,
//! `t_c = π / √(k / m*_min)` (linear: the undamped contact time of the two lightest grains) or
//! the Hertz contact time at `reference_speed`. One coupled step `dt` is `⌈dt/h⌉` sub-steps
//! of `dt/⌈dt/h⌉`:
//!
//! ```text
//!     v ← v + ½h a(x, v),   x ← x + h v,   F ← F(x, v),   v ← v + ½h a(x, v),
//!     a = F/m − g ẑ + accel   (accel: the per-grain gas acceleration, constant over dt)
//! ```
//!
//! The dashpot and the tangential spring are evaluated with the half-step velocity (the one
//! that moved the grains). The contact forces at the end of a step are kept for the first
//! half-kick of the next step: after editing positions or velocities from outside, call
//! [`CollisionBackend::invalidate`].
//!
//! # Performance
//! Structure of arrays, a half Verlet list in CSR form over cell-sorted grains (the grains are
//! reordered by cell with [`Grains::permute`] every few rebuilds), the per-pair dashpot
//! prefactor cached at each rebuild, no allocation per step once the buffers have grown. With
//! the `parallel` feature the force pass runs on blocks of grains (each pair ends in its own or
//! the next block, `soft_sphere/pairs.rs`): even blocks concurrently, then odd blocks, each
//! writing both grains of its pairs directly; the result is
//! bit-identical for any number of threads. A step of one sub-step is two passes (two
//! fork–joins): the first half-kick and drift run inside the even pass, the last half-kick
//! inside the odd pass (`substep.rs`); frictional kernels keep a motion pass of their own.

mod blocks;
mod config;
mod kernel;
pub mod law;
pub(crate) mod pairs;
pub mod spin;
mod state;
mod substep;
pub mod two_sided;

pub use config::{ContactLaw, Friction, SoftSphereConfig, SoftSphereConfigError, WallForces};
use kernel::BlockOut;
use substep::substeps_of;

use super::{CollisionBackend, CollisionError, StepStats};
use crate::domain::Domain;
use crate::grains::{Grains, PermuteWork, permute_into};
use crate::space::Vector;
use law::{Hertz, Linear, NormalLaw};
use pairs::PairList;
use spin::{Spin, inertia_factor};

/// Rebuilds between two reorderings of the grains by cell.
const REORDER_EVERY: u64 = 8;
/// Blocks have at least this many grains (and are at least `n / MAX_BLOCKS` long).
const MIN_BLOCK: usize = 128;
const MAX_BLOCKS: usize = 64;

/// The soft-sphere collision backend.
#[derive(Clone, Debug)]
pub struct SoftSphere<const D: usize> {
    cfg: SoftSphereConfig,
    /// `c(r)`: `γ = c √(m* k)` (linear: `2ζ`; Hertz: Tsuji `α`), the continuous value.
    damp_coef: f64,
    /// `c(θ)` calibrated for the discrete scheme at the contact's sub-step `θ` in its own time
    /// unit (linear: `h √(k/m*)`; Hertz: `h (k/m*)^{2/5} u₀^{1/5}`, set at each contact's start).
    calib: law::Calibration,
    /// The sub-step the per-pair and per-wall dashpot prefactors were computed for (NaN: none).
    h_damp: f64,
    /// Per grain and axis: the wall dashpot prefactor `c(θ_i) √(m_i k)` (linear: `θ_i = h √(k/m_i)`,
    /// the same on every axis; Hertz: set at the contact's start from its impact speed, the
    /// reference speed's until then).
    wall_damp: Vec<[f64; D]>,
    /// Per grain: bit `2 axis + side` set if the grain touched that wall at the last force pass.
    wall_touch: Vec<u8>,
    /// Written by the running force pass, swapped with `wall_touch` when it is complete.
    wall_touch_new: Vec<u8>,
    scratch_u8: Vec<u8>,
    list: PairList<D>,
    force: Vec<Vector<D>>,
    /// Predicted end-of-sub-step velocities `v + ½h a` (the dashpot's velocity).
    vpred: Vec<Vector<D>>,
    inv_mass: Vec<f64>,
    torque: Vec<Spin>,
    omega: Vec<Spin>,
    wpred: Vec<Spin>,
    inv_inertia: Vec<f64>,
    wall_hist: Vec<[Vector<D>; D]>,
    ids: Vec<u32>,
    perm: Vec<u32>,
    scratch_spin: Vec<Spin>,
    scratch_vec: Vec<Vector<D>>,
    scratch_wall: Vec<[Vector<D>; D]>,
    scratch_damp: Vec<[f64; D]>,
    permute_work: PermuteWork<D>,
    outs: Vec<BlockOut<D>>,
    ready: bool,
    min_mass: f64,
    max_radius: f64,
    wall_impulse: WallForces<D>,
    wall_time: f64,
    reorders: u64,
}

impl<const D: usize> SoftSphere<D> {
    /// Validate `cfg` and set up the backend.
    pub fn try_new(cfg: SoftSphereConfig) -> Result<Self, SoftSphereConfigError> {
        let bad = |field, value, expected| Err(SoftSphereConfigError::Invalid { field, value, expected });
        if !(cfg.stiffness.is_finite() && cfg.stiffness > 0.0) {
            return bad("stiffness", cfg.stiffness, "finite and > 0");
        }
        if !(0.0..=1.0).contains(&cfg.restitution) {
            return bad("restitution", cfg.restitution, "in [0, 1]");
        }
        if !(cfg.substeps_per_contact.is_finite() && cfg.substeps_per_contact >= 4.0) {
            return bad("substeps_per_contact", cfg.substeps_per_contact, "finite and ≥ 4 (20 recommended)");
        }
        if !(cfg.skin.is_finite() && cfg.skin > 0.0) {
            return bad("skin", cfg.skin, "finite and > 0");
        }
        if !(cfg.overlap_limit > 0.0 && cfg.overlap_limit < 1.0) {
            return bad("overlap_limit", cfg.overlap_limit, "in (0, 1)");
        }
        if let ContactLaw::Hertz { reference_speed } = cfg.law {
            if !(reference_speed.is_finite() && reference_speed > 0.0) {
                return bad("reference_speed", reference_speed, "finite and > 0");
            }
        }
        if let Some(f) = cfg.friction {
            if !(f.mu.is_finite() && f.mu >= 0.0) {
                return bad("friction.mu", f.mu, "finite and ≥ 0");
            }
            if !(f.tangential_stiffness_ratio.is_finite() && f.tangential_stiffness_ratio > 0.0) {
                return bad("friction.tangential_stiffness_ratio", f.tangential_stiffness_ratio, "finite and > 0");
            }
        }
        let damp_coef = match cfg.law {
            ContactLaw::Linear => 2.0 * law::linear_damping_ratio(cfg.restitution),
            ContactLaw::Hertz { .. } => law::hertz_alpha(cfg.restitution),
        };
        // The lightest pair has θ = ω₀ h ≤ π / substeps_per_contact (linear) or, at the
        // reference speed, θ ≤ S₀ / substeps_per_contact (Hertz; faster impacts have θ ∝ u₀^{1/5},
        // tabulated up to 4× the reference θ, impacts 4⁵ ≈ 1000× the reference speed).
        let calib = match cfg.law {
            ContactLaw::Linear => {
                law::Calibration::linear(cfg.restitution, std::f64::consts::PI / cfg.substeps_per_contact * 1.001)
            }
            ContactLaw::Hertz { .. } => {
                law::Calibration::hertz(cfg.restitution, 4.0 * HERTZ_S0 / cfg.substeps_per_contact)
            }
        };
        Ok(Self {
            cfg,
            damp_coef,
            calib,
            h_damp: f64::NAN,
            wall_damp: Vec::new(),
            wall_touch: Vec::new(),
            wall_touch_new: Vec::new(),
            scratch_u8: Vec::new(),
            list: PairList::new(cfg.skin),
            force: Vec::new(),
            vpred: Vec::new(),
            inv_mass: Vec::new(),
            torque: Vec::new(),
            omega: Vec::new(),
            wpred: Vec::new(),
            inv_inertia: Vec::new(),
            wall_hist: Vec::new(),
            ids: Vec::new(),
            perm: Vec::new(),
            scratch_spin: Vec::new(),
            scratch_vec: Vec::new(),
            scratch_wall: Vec::new(),
            scratch_damp: Vec::new(),
            permute_work: PermuteWork::default(),
            outs: Vec::new(),
            ready: false,
            min_mass: 0.0,
            max_radius: 0.0,
            wall_impulse: [[Vector::zeros(); 2]; D],
            wall_time: 0.0,
            reorders: 0,
        })
    }

    /// The configuration the backend was built with.
    pub fn config(&self) -> &SoftSphereConfig {
        &self.cfg
    }

    /// The dashpot coefficient `c(r)` with `γ = c √(m* k)` of the continuous contact.
    pub fn damping_coefficient(&self) -> f64 {
        self.damp_coef
    }

    /// The dashpot coefficient the kernel uses for effective mass `m_eff` at sub-step `h`,
    /// calibrated so that the discrete binary collision restitutes `r`: linear law `c(θ)`,
    /// `θ = h √(k/m_eff)` ([`law::linear_calibrated_coefficient`]); Hertz `c(θ)`,
    /// `θ = h (k/m_eff)^{2/5} u₀^{1/5}` at the impact speed `u₀ = reference_speed`
    /// ([`law::hertz_calibrated_coefficient`]; the kernel sets it per contact at the impact
    /// speed of each).
    pub fn discrete_damping_coefficient(&self, m_eff: f64, h: f64) -> f64 {
        damping_of(&self.calib, self.cfg.law, self.damp_coef, self.cfg.stiffness, h, m_eff)
    }

    /// Dashpot prefactor `c(θ) √(m* k)` of every pair and wall contact for sub-step `h`
    /// (Hertz: of every contact not under way, whose prefactor was set at its start).
    fn refresh_damping(&mut self, grains: &Grains<D>) {
        self.fill_wall_damp(grains);
        let (calib, law, c, k, h) = (&self.calib, self.cfg.law, self.damp_coef, self.cfg.stiffness, self.h_damp);
        let keep = self.per_contact();
        let mass = &grains.mass;
        let l = &mut self.list;
        for i in 0..l.start.len().saturating_sub(1) {
            for p in l.start[i] as usize..l.start[i + 1] as usize {
                if keep && l.touch.get(p).is_some_and(|&t| t != 0) {
                    continue;
                }
                let j = l.nbr[p] as usize;
                let me = mass[i] * mass[j] / (mass[i] + mass[j]);
                l.damp[p] = damping_of(calib, law, c, k, h, me) * (k * me).sqrt();
            }
        }
    }

    /// Contact time used to size the sub-step, for effective mass `m_eff`.
    pub fn contact_time(&self, m_eff: f64) -> f64 {
        let k = self.cfg.stiffness;
        match self.cfg.law {
            ContactLaw::Linear => std::f64::consts::PI / (k / m_eff).sqrt(),
            ContactLaw::Hertz { reference_speed } => HERTZ_S0 * (m_eff / k).powf(0.4) * reference_speed.powf(-0.2),
        }
    }

    /// The sub-step `t_c / substeps_per_contact` for these grains, `t_c` from the two lightest
    /// grains (`m* = m_min / 2`). A step `dt` runs `⌈dt / h⌉` sub-steps.
    pub fn recommended_substep(&self, grains: &Grains<D>) -> f64 {
        let m = grains.mass.iter().copied().fold(f64::INFINITY, f64::min);
        self.substep_for(m)
    }

    fn substep_for(&self, min_mass: f64) -> f64 {
        self.contact_time(0.5 * min_mass) / self.cfg.substeps_per_contact
    }

    /// Sub-steps a coupled step `dt` takes.
    pub fn substeps(&self, grains: &Grains<D>, dt: f64) -> u64 {
        substeps_of(dt, self.recommended_substep(grains))
    }

    /// Angular velocities (3-vectors; only `z` is used in 2D); empty without friction.
    pub fn angular_velocity(&self) -> &[Spin] {
        &self.omega
    }

    /// Mutable angular velocities (to set an initial spin; empty without friction until the
    /// first step).
    pub fn angular_velocity_mut(&mut self) -> &mut [Spin] {
        &mut self.omega
    }

    /// Time-averaged force exerted by the grains on each wall since the last
    /// [`reset_wall_forces`](Self::reset_wall_forces), as `[axis][side]` (the floor is
    /// `[D-1][0]`; its load is `−F_z`). Accumulated per sub-step, so the average over a window
    /// equals the momentum the walls took divided by the window length.
    pub fn mean_wall_forces(&self) -> WallForces<D> {
        let mut w = self.wall_impulse;
        if self.wall_time > 0.0 {
            for a in w.iter_mut() {
                for f in a.iter_mut() {
                    *f /= self.wall_time;
                }
            }
        }
        w
    }

    /// Start a new wall-force averaging window.
    pub fn reset_wall_forces(&mut self) {
        self.wall_impulse = [[Vector::zeros(); 2]; D];
        self.wall_time = 0.0;
    }

    /// Neighbour-list builds and grain reorderings so far.
    pub fn rebuilds(&self) -> (u64, u64) {
        (self.list.builds, self.reorders)
    }

    /// Candidate pairs and blocks of the current list.
    pub fn list_stats(&self) -> (usize, usize, usize) {
        (self.list.len(), self.list.num_blocks(), self.list.span())
    }

    fn friction_on(&self) -> bool {
        self.cfg.friction.is_some()
    }

    /// The dashpot prefactors of contacts under way are their own (set at their start).
    fn per_contact(&self) -> bool {
        matches!(self.cfg.law, ContactLaw::Hertz { .. })
    }

    /// Bring the per-grain state in line with `grains` (new grains, or reordered by id).
    fn prepare(&mut self, grains: &mut Grains<D>, domain: &Domain<D>) -> Result<(), CollisionError> {
        let n = grains.len();
        let fr = self.friction_on();
        if self.ids.len() == n && self.ids != grains.id && fr {
            // Grains were reordered outside: carry the spin and wall history over by id.
            let max_id = grains.id.iter().copied().max().unwrap_or(0) as usize;
            let mut slot = vec![u32::MAX; max_id + 1];
            for (k, &id) in self.ids.iter().enumerate() {
                if (id as usize) < slot.len() {
                    slot[id as usize] = k as u32;
                }
            }
            let (om, wh) = (self.omega.clone(), self.wall_hist.clone());
            for (k, &id) in grains.id.iter().enumerate() {
                let s = slot[id as usize];
                if s != u32::MAX {
                    self.omega[k] = om[s as usize];
                    self.wall_hist[k] = wh[s as usize];
                } else {
                    self.omega[k] = Spin::zeros();
                    self.wall_hist[k] = [Vector::zeros(); D];
                }
            }
        } else if self.ids.len() != n {
            self.omega.clear();
            self.wall_hist.clear();
            self.list.hist.clear();
            if fr {
                self.omega.resize(n, Spin::zeros());
                self.wall_hist.resize(n, [Vector::zeros(); D]);
            }
        }
        // Contact flags restart from the geometry (the initial force pass sets them).
        self.wall_touch.clear();
        self.wall_touch.resize(n, 0);
        self.list.touch.clear();
        self.force.clear();
        self.force.resize(n, Vector::zeros());
        self.torque.clear();
        if fr {
            self.torque.resize(n, Spin::zeros());
        }
        self.min_mass = grains.mass.iter().copied().fold(f64::INFINITY, f64::min);
        self.max_radius = grains.max_radius();
        self.vpred.clear();
        self.vpred.extend_from_slice(&grains.vel);
        self.wpred.clear();
        self.wpred.extend_from_slice(&self.omega);
        self.rebuild(grains, domain, true);
        self.ready = true;
        Ok(())
    }

    fn refresh_per_grain(&mut self, grains: &Grains<D>) {
        self.inv_mass.clear();
        self.inv_mass.extend(grains.mass.iter().map(|m| 1.0 / m));
        self.inv_inertia.clear();
        if self.friction_on() {
            let c = inertia_factor::<D>();
            self.inv_inertia.extend(grains.mass.iter().zip(&grains.radius).map(|(m, r)| 1.0 / (c * m * r * r)));
        }
        self.ids.clear();
        self.ids.extend_from_slice(&grains.id);
        self.fill_wall_damp(grains);
    }

    /// The wall dashpot prefactors for the sub-step `h_damp`; Hertz contacts under way keep
    /// theirs (`wall_damp` is then in the grains' order: permuted with them).
    fn fill_wall_damp(&mut self, grains: &Grains<D>) {
        let (calib, law, c, k, h) = (&self.calib, self.cfg.law, self.damp_coef, self.cfg.stiffness, self.h_damp);
        let n = grains.len();
        let keep = self.per_contact() && self.wall_damp.len() == n && self.wall_touch.len() == n;
        if !keep {
            self.wall_damp.clear();
            self.wall_damp.resize(n, [0.0; D]);
        }
        for (i, &m) in grains.mass.iter().enumerate() {
            let g = damping_of(calib, law, c, k, h, m) * (k * m).sqrt();
            let touch = if keep { self.wall_touch[i] } else { 0 };
            for (ax, w) in self.wall_damp[i].iter_mut().enumerate() {
                if touch & (3 << (2 * ax)) == 0 {
                    *w = g;
                }
            }
        }
    }

    /// Rebuild the pair list, reordering the grains by cell first if due. Forces must be zero
    /// (they are, between the drift and the force pass).
    fn rebuild(&mut self, grains: &mut Grains<D>, domain: &Domain<D>, force_reorder: bool) {
        let fr = self.friction_on();
        if fr {
            // `ids` is the order the current list was built in.
            self.list.save_history(&self.ids);
        }
        let cutoff = 2.0 * self.max_radius + self.cfg.skin;
        self.list.sort_cells(domain, &grains.pos, cutoff);
        let reorder = force_reorder || self.list.builds.is_multiple_of(REORDER_EVERY);
        if reorder {
            self.perm.clear();
            self.perm.extend_from_slice(self.list.order());
            grains.permute(&self.perm, &mut self.permute_work);
            permute_into(&mut self.vpred, &self.perm, &mut self.scratch_vec);
            if fr {
                permute_into(&mut self.wpred, &self.perm, &mut self.scratch_spin);
                permute_into(&mut self.omega, &self.perm, &mut self.scratch_spin);
                permute_into(&mut self.wall_hist, &self.perm, &mut self.scratch_wall);
            }
            permute_into(&mut self.wall_touch, &self.perm, &mut self.scratch_u8);
            if self.per_contact() && self.wall_damp.len() == grains.len() {
                permute_into(&mut self.wall_damp, &self.perm, &mut self.scratch_damp);
            }
            self.list.sort_cells(domain, &grains.pos, cutoff);
            self.reorders += 1;
            // the per-grain constants follow the grains (between reorderings they are as they
            // were: same grains, same order, and a new sub-step refreshes the dashpots itself)
            self.refresh_per_grain(grains);
        }
        let n = grains.len();
        let target = MIN_BLOCK.max(n.div_ceil(MAX_BLOCKS));
        let (calib, law, c, k, h) = (&self.calib, self.cfg.law, self.damp_coef, self.cfg.stiffness, self.h_damp);
        let mass = &grains.mass;
        let prev = if reorder { Some(&self.perm[..]) } else { None };
        let keep = self.per_contact();
        self.list.build(domain, &grains.pos, &grains.radius, &grains.id, fr, target, prev, keep, |i, j| {
            let me = mass[i] * mass[j] / (mass[i] + mass[j]);
            damping_of(calib, law, c, k, h, me) * (k * me).sqrt()
        });
        let nb = self.list.num_blocks();
        self.outs.clear();
        self.outs.resize(nb, BlockOut::default());
    }
}

/// `c` for effective mass `m_eff` at sub-step `h` (NaN: not known yet, the continuous `c`):
/// calibrated at `θ` (Hertz: at the reference speed).
#[inline]
fn damping_of(calib: &law::Calibration, law: ContactLaw, c: f64, k: f64, h: f64, m_eff: f64) -> f64 {
    if !h.is_finite() {
        return c;
    }
    calib.coefficient(match law {
        ContactLaw::Linear => Linear::theta(k, m_eff, h, 1.0),
        ContactLaw::Hertz { reference_speed } => Hertz::theta(k, m_eff, h, reference_speed),
    })
}

/// Undamped Hertz contact time in units of `(m*/k)^{2/5} u^{-1/5}` (see [`law`]).
pub const HERTZ_S0: f64 = 3.218_065;

impl<const D: usize> CollisionBackend<D> for SoftSphere<D> {
    fn name(&self) -> &'static str {
        "soft_sphere"
    }

    fn invalidate(&mut self) {
        self.ready = false;
    }

    fn step(
        &mut self,
        grains: &mut Grains<D>,
        domain: &Domain<D>,
        gravity: f64,
        dt: f64,
        step: u64,
    ) -> Result<StepStats, CollisionError> {
        if grains.is_empty() {
            return Ok(StepStats::default());
        }
        let fr = self.friction_on();
        let p = domain.periodic.iter().any(|&q| q);
        macro_rules! dispatch {
            ($f:ident ( $($arg:expr),* )) => {
                match (self.cfg.law, fr, p) {
                    (ContactLaw::Linear, false, false) => self.$f::<Linear, false, false>($($arg),*),
                    (ContactLaw::Linear, false, true) => self.$f::<Linear, false, true>($($arg),*),
                    (ContactLaw::Linear, true, false) => self.$f::<Linear, true, false>($($arg),*),
                    (ContactLaw::Linear, true, true) => self.$f::<Linear, true, true>($($arg),*),
                    (ContactLaw::Hertz { .. }, false, false) => self.$f::<Hertz, false, false>($($arg),*),
                    (ContactLaw::Hertz { .. }, false, true) => self.$f::<Hertz, false, true>($($arg),*),
                    (ContactLaw::Hertz { .. }, true, false) => self.$f::<Hertz, true, false>($($arg),*),
                    (ContactLaw::Hertz { .. }, true, true) => self.$f::<Hertz, true, true>($($arg),*),
                }
            };
        }
        // The lightest grain is cached while the grains are the same.
        let m_min = if self.ready && self.ids.len() == grains.len() {
            self.min_mass
        } else {
            grains.mass.iter().copied().fold(f64::INFINITY, f64::min)
        };
        let h = dt / substeps_of(dt, self.substep_for(m_min)) as f64;
        if h != self.h_damp {
            self.h_damp = h;
            if self.ready && self.ids.len() == grains.len() {
                self.refresh_damping(grains);
            }
        }
        if !self.ready || self.ids.len() != grains.len() {
            self.prepare(grains, domain)?;
            // Contact forces at the initial state, for the first half-kick.
            dispatch!(forces(grains, domain, gravity, 0.0, None, None));
        }
        dispatch!(run(grains, domain, gravity, dt, step))
    }
}
