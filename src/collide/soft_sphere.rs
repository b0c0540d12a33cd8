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
//!   ([`law::LinearCalibration`]). The contact edges are integrated exactly in time.
//! * Hertz: `F_n = k δ^{3/2} + α(r) √(m* k) δ^{1/4} u` (Tsuji damping; `α(r)` solved
//!   numerically so that a binary collision restitutes `r` at any impact speed).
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
//! the `parallel` feature the force pass runs on blocks of grains (see [`pairs`]): even blocks
//! concurrently, then odd blocks, each writing both grains of its pairs directly; the result is
//! bit-identical for any number of threads.

pub mod law;
pub mod pairs;
pub mod spin;
mod state;

use super::{CollisionBackend, CollisionError, StepStats};
use crate::domain::Domain;
use crate::grains::{Grains, PermuteWork, permute_into};
use crate::space::Vector;
use law::{Hertz, Linear, NormalLaw};
use pairs::PairList;
use spin::{Spin, inertia_factor, moment, spin_cross};

/// Normal contact law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ContactLaw {
    /// `F_n = k δ + γ u`.
    Linear,
    /// `F_n = k δ^{3/2} + α √(m* k) δ^{1/4} u`; `k` is then in force / length^{3/2}. The
    /// sub-step is sized by the contact time at impact speed `reference_speed` (faster impacts
    /// are shorter, as `u^{-1/5}`).
    Hertz { reference_speed: f64 },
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

/// Parameters of [`SoftSphere`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SoftSphereConfig {
    /// Normal stiffness `k` (force/length for the linear law, force/length^{3/2} for Hertz).
    pub stiffness: f64,
    /// Coefficient of normal restitution `r ∈ [0, 1]` of a binary collision.
    pub restitution: f64,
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
    #[error("soft_sphere.{field} = {value}: must be {expected}")]
    Invalid { field: &'static str, value: f64, expected: &'static str },
}

/// Wall faces as `[axis][side]` (`side 0`: the wall at 0, `side 1`: the wall at `L`).
pub type WallForces<const D: usize> = [[Vector<D>; 2]; D];

/// Per-block results of a pass, reduced in block order.
#[derive(Clone, Copy, Debug)]
struct BlockOut<const D: usize> {
    contacts: u64,
    max_overlap: f64,
    wall: WallForces<D>,
    /// Some grain moved more than half a skin since the list build.
    far: bool,
    speed2: f64,
    vmax2: f64,
}

impl<const D: usize> BlockOut<D> {
    /// Combine the motion results (maxima and the Σ v²) of `m` into `self`.
    #[inline]
    fn merge_motion(mut self, m: BlockOut<D>) -> Self {
        self.far |= m.far;
        if m.vmax2 > self.vmax2 {
            self.vmax2 = m.vmax2;
        }
        self.speed2 += m.speed2;
        self
    }
}

impl<const D: usize> Default for BlockOut<D> {
    fn default() -> Self {
        Self { contacts: 0, max_overlap: 0.0, wall: [[Vector::zeros(); 2]; D], far: false, speed2: 0.0, vmax2: 0.0 }
    }
}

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
    /// Linear law: `c(θ)` calibrated for the discrete scheme at `θ = h √(k/m*)`.
    calib: Option<law::LinearCalibration>,
    /// The sub-step the per-pair and per-wall dashpot prefactors were computed for (NaN: none).
    h_damp: f64,
    /// Per grain: the wall dashpot prefactor `c(θ_i) √(m_i k)`, `θ_i = h √(k/m_i)`.
    wall_damp: Vec<f64>,
    /// Per grain: bit `2 axis + side` set if the grain touched that wall at the last force pass.
    wall_touch: Vec<u8>,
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
    permute_work: PermuteWork<D>,
    outs: Vec<BlockOut<D>>,
    ready: bool,
    min_mass: f64,
    max_radius: f64,
    wall_impulse: WallForces<D>,
    wall_time: f64,
    reorders: u64,
    band: f64,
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
        // The lightest pair has θ = ω₀ h ≤ π / substeps_per_contact.
        let calib = match cfg.law {
            ContactLaw::Linear if cfg.restitution > 0.0 && cfg.restitution < 1.0 => Some(law::LinearCalibration::new(
                cfg.restitution,
                std::f64::consts::PI / cfg.substeps_per_contact * 1.001,
            )),
            _ => None,
        };
        Ok(Self {
            cfg,
            damp_coef,
            calib,
            h_damp: f64::NAN,
            wall_damp: Vec::new(),
            wall_touch: Vec::new(),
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
            permute_work: PermuteWork::default(),
            outs: Vec::new(),
            ready: false,
            min_mass: 0.0,
            max_radius: 0.0,
            wall_impulse: [[Vector::zeros(); 2]; D],
            wall_time: 0.0,
            reorders: 0,
            band: 0.0,
        })
    }

    pub fn config(&self) -> &SoftSphereConfig {
        &self.cfg
    }

    /// The dashpot coefficient `c(r)` with `γ = c √(m* k)` of the continuous contact.
    pub fn damping_coefficient(&self) -> f64 {
        self.damp_coef
    }

    /// The dashpot coefficient the kernel uses for effective mass `m_eff` at sub-step `h`:
    /// linear law `c(θ)`, `θ = h √(k/m_eff)`, calibrated so that the discrete binary collision
    /// restitutes `r` ([`law::linear_calibrated_coefficient`]); Hertz: `α(r)`.
    pub fn discrete_damping_coefficient(&self, m_eff: f64, h: f64) -> f64 {
        damping_of(&self.calib, self.damp_coef, self.cfg.stiffness, h, m_eff)
    }

    /// Dashpot prefactor `c(θ) √(m* k)` of every pair and wall contact for sub-step `h`.
    fn refresh_damping(&mut self, grains: &Grains<D>) {
        self.fill_wall_damp(grains);
        let (calib, c, k, h) = (&self.calib, self.damp_coef, self.cfg.stiffness, self.h_damp);
        let mass = &grains.mass;
        let l = &mut self.list;
        for i in 0..l.start.len().saturating_sub(1) {
            for p in l.start[i] as usize..l.start[i + 1] as usize {
                let j = l.nbr[p] as usize;
                let me = mass[i] * mass[j] / (mass[i] + mass[j]);
                l.damp[p] = damping_of(calib, c, k, h, me) * (k * me).sqrt();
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

    fn fill_wall_damp(&mut self, grains: &Grains<D>) {
        let (calib, c, k, h) = (&self.calib, self.damp_coef, self.cfg.stiffness, self.h_damp);
        self.wall_damp.clear();
        self.wall_damp.extend(grains.mass.iter().map(|&m| damping_of(calib, c, k, h, m) * (k * m).sqrt()));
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
            self.perm.extend_from_slice(&self.list.order);
            grains.permute(&self.perm, &mut self.permute_work);
            permute_into(&mut self.vpred, &self.perm, &mut self.scratch_vec);
            if fr {
                permute_into(&mut self.wpred, &self.perm, &mut self.scratch_spin);
                permute_into(&mut self.omega, &self.perm, &mut self.scratch_spin);
                permute_into(&mut self.wall_hist, &self.perm, &mut self.scratch_wall);
            }
            permute_into(&mut self.wall_touch, &self.perm, &mut self.scratch_u8);
            self.list.sort_cells(domain, &grains.pos, cutoff);
            self.reorders += 1;
        }
        self.refresh_per_grain(grains);
        let n = grains.len();
        let target = MIN_BLOCK.max(n.div_ceil(MAX_BLOCKS));
        let (calib, c, k, h) = (&self.calib, self.damp_coef, self.cfg.stiffness, self.h_damp);
        let mass = &grains.mass;
        let prev = if reorder { Some(&self.perm[..]) } else { None };
        self.list.build(domain, &grains.pos, &grains.radius, &grains.id, fr, target, prev, |i, j| {
            let me = mass[i] * mass[j] / (mass[i] + mass[j]);
            damping_of(calib, c, k, h, me) * (k * me).sqrt()
        });
        let nb = self.list.num_blocks();
        self.outs.clear();
        self.outs.resize(nb, BlockOut::default());
    }

    fn shared<'a>(&'a mut self, grains: &'a mut Grains<D>, domain: &'a Domain<D>, gravity: f64) -> Shared<'a, D> {
        let fr = self.cfg.friction.unwrap_or(Friction { mu: 0.0, tangential_stiffness_ratio: 0.0 });
        let mut g = Vector::<D>::zeros();
        g[D - 1] = -gravity;
        Shared {
            domain,
            pos: grains.pos.as_mut_ptr(),
            vel: grains.vel.as_mut_ptr(),
            vpred: self.vpred.as_mut_ptr(),
            wpred: self.wpred.as_mut_ptr(),
            radius: grains.radius.as_ptr(),
            accel: grains.accel.as_ptr(),
            inv_mass: self.inv_mass.as_ptr(),
            inv_inertia: self.inv_inertia.as_ptr(),
            ref_pos: self.list.ref_pos().as_ptr(),
            start: self.list.start.as_ptr(),
            nbr: self.list.nbr.as_ptr(),
            damp: self.list.damp.as_ptr(),
            wall_damp: self.wall_damp.as_ptr(),
            touch: self.list.touch.as_mut_ptr(),
            wall_touch: self.wall_touch.as_mut_ptr(),
            force: self.force.as_mut_ptr(),
            torque: self.torque.as_mut_ptr(),
            omega: self.omega.as_mut_ptr(),
            hist: self.list.hist.as_mut_ptr(),
            wall_hist: self.wall_hist.as_mut_ptr(),
            blocks: &self.list.blocks,
            walls: &self.list.walls,
            wall_start: &self.list.wall_start,
            k: self.cfg.stiffness,
            kappa: fr.tangential_stiffness_ratio,
            mu: fr.mu,
            gravity: g,
            band: self.band,
            lim2: 0.25 * self.cfg.skin * self.cfg.skin,
        }
    }

    /// Force pass over all blocks: even blocks, then odd blocks. With `then = Some((kick,
    /// drift))` the motion of the next half-kick (and drift) is fused into the odd pass: once
    /// odd block `b` is done, blocks `b` and `b + 1` (and block 0 for `b = 1`) have all their
    /// forces, and nothing else running reads them, so they are kicked while still in cache.
    fn forces<L: NormalLaw, const FR: bool, const P: bool>(
        &mut self,
        grains: &mut Grains<D>,
        domain: &Domain<D>,
        gravity: f64,
        h: f64,
        then: Option<(f64, f64)>,
    ) -> BlockOut<D> {
        let mut outs = std::mem::take(&mut self.outs);
        let nb = outs.len();
        {
            let sh = self.shared(grains, domain, gravity);
            for_blocks(&mut outs, Some(0), |b, o| {
                // SAFETY: block b writes grains [blocks[b], blocks[b+2]) and its own pairs;
                // blocks of one parity are two apart, so their write ranges are disjoint.
                unsafe { sh.pair_forces::<L, FR, P>(b, h, o) };
                if nb == 1 {
                    if let Some((kick, drift)) = then {
                        *o = o.merge_motion(unsafe { sh.motion_any::<FR, P>(0, kick, drift) });
                    }
                }
            });
            for_blocks(&mut outs, Some(1), |b, o| {
                // SAFETY: as above; the motion touches blocks b, b+1 (and 0 for b = 1), which
                // no other odd block reads or writes.
                unsafe { sh.pair_forces::<L, FR, P>(b, h, o) };
                if let Some((kick, drift)) = then {
                    let lo = if b == 1 { 0 } else { b };
                    for k in lo..(b + 2).min(nb) {
                        *o = o.merge_motion(unsafe { sh.motion_any::<FR, P>(k, kick, drift) });
                    }
                }
            });
        }
        let mut total = BlockOut::default();
        for o in &outs {
            total.contacts += o.contacts;
            total.max_overlap = total.max_overlap.max(o.max_overlap);
            for (ta, oa) in total.wall.iter_mut().zip(&o.wall) {
                for (t, w) in ta.iter_mut().zip(oa) {
                    *t += w;
                }
            }
            total = total.merge_motion(*o);
        }
        self.outs = outs;
        if let Some((_, drift)) = then {
            self.band = 2.0 * drift * total.vmax2.sqrt() * (1.0 + 1e-9);
        }
        total
    }

    /// Kick by `kick`, then (if `drift > 0`) predict, drift and zero the forces, all blocks.
    fn motion<const FR: bool, const P: bool>(
        &mut self,
        grains: &mut Grains<D>,
        domain: &Domain<D>,
        gravity: f64,
        kick: f64,
        drift: f64,
    ) -> BlockOut<D> {
        let mut outs = std::mem::take(&mut self.outs);
        {
            let sh = self.shared(grains, domain, gravity);
            for_blocks(&mut outs, None, |b, o| {
                // SAFETY: block b touches only grains [blocks[b], blocks[b+1]).
                *o = BlockOut::default().merge_motion(unsafe { sh.motion_any::<FR, P>(b, kick, drift) });
            });
        }
        let mut total = BlockOut::default();
        for o in &outs {
            total = total.merge_motion(*o);
        }
        self.outs = outs;
        self.band = 2.0 * drift * total.vmax2.sqrt() * (1.0 + 1e-9);
        total
    }

    fn run<L: NormalLaw, const FR: bool, const P: bool>(
        &mut self,
        grains: &mut Grains<D>,
        domain: &Domain<D>,
        gravity: f64,
        dt: f64,
        step: u64,
    ) -> Result<StepStats, CollisionError> {
        let n_sub = substeps_of(dt, self.substep_for(self.min_mass));
        let h = dt / n_sub as f64;
        let mut max_overlap = 0.0f64;
        let mut contacts = 0;
        let mut floor_impulse = 0.0;
        let mut m = self.motion::<FR, P>(grains, domain, gravity, 0.5 * h, h);
        for s in 0..n_sub {
            if !m.speed2.is_finite() {
                return Err(self.non_finite(grains, step));
            }
            if m.far {
                self.rebuild(grains, domain, false);
            }
            let then = if s + 1 == n_sub { (0.5 * h, 0.0) } else { (h, h) };
            let out = self.forces::<L, FR, P>(grains, domain, gravity, h, Some(then));
            for (ia, oa) in self.wall_impulse.iter_mut().zip(&out.wall) {
                for (i, w) in ia.iter_mut().zip(oa) {
                    *i += w * h;
                }
            }
            self.wall_time += h;
            // the grains push the floor down; the floor pushes them up
            floor_impulse -= out.wall[D - 1][0][D - 1] * h;
            contacts = out.contacts;
            max_overlap = max_overlap.max(out.max_overlap);
            if max_overlap > self.cfg.overlap_limit {
                self.ready = false;
                // the sub-step follows the contact time, so dt is not the remedy: the overlap of a
                // contact at a given speed scales as k^(-1/2) (linear) or k^(-2/5) (Hertz)
                let ratio = max_overlap / (0.5 * self.cfg.overlap_limit);
                let power = if matches!(self.cfg.law, ContactLaw::Hertz { .. }) { 2.5 } else { 2.0 };
                return Err(CollisionError::SoftOverlap {
                    step,
                    overlap: max_overlap,
                    limit: self.cfg.overlap_limit,
                    stiffness: self.cfg.stiffness,
                    safe_stiffness: self.cfg.stiffness * ratio.powf(power),
                });
            }
            m = out;
        }
        if !m.speed2.is_finite() {
            return Err(self.non_finite(grains, step));
        }
        Ok(StepStats { collisions: contacts, max_overlap, iterations: n_sub, floor_impulse })
    }

    fn non_finite(&mut self, grains: &Grains<D>, step: u64) -> CollisionError {
        self.ready = false;
        let (grain, field) = grains.first_non_finite().unwrap_or((0, "velocity"));
        CollisionError::NonFinite { step, grain, field }
    }
}

/// `⌈dt / h⌉`, at least 1.
fn substeps_of(dt: f64, h: f64) -> u64 {
    ((dt / h) * (1.0 - 1e-12)).ceil().max(1.0) as u64
}

/// `c` for effective mass `m_eff` at sub-step `h`: calibrated (linear law) or the constant `c`.
#[inline]
fn damping_of(calib: &Option<law::LinearCalibration>, c: f64, k: f64, h: f64, m_eff: f64) -> f64 {
    match calib {
        Some(t) if h.is_finite() => t.coefficient(h * (k / m_eff).sqrt()),
        _ => c,
    }
}

/// Undamped Hertz contact time in units of `(m*/k)^{2/5} u^{-1/5}` (see [`law`]).
pub const HERTZ_S0: f64 = 3.218_065;

/// Run `f(b, out_b)` for every block (`parity None`) or every block of one parity, in
/// parallel when the `parallel` feature is on and the current rayon pool has several threads.
fn for_blocks<const D: usize>(
    outs: &mut [BlockOut<D>],
    parity: Option<usize>,
    f: impl Fn(usize, &mut BlockOut<D>) + Sync + Send,
) {
    let pick = |b: usize| parity.is_none_or(|p| b % 2 == p);
    #[cfg(feature = "parallel")]
    if rayon::current_num_threads() > 1 && outs.len() > 1 {
        use rayon::prelude::*;
        outs.par_iter_mut().enumerate().with_max_len(1).for_each(|(b, o)| {
            if pick(b) {
                f(b, o)
            }
        });
        return;
    }
    for (b, o) in outs.iter_mut().enumerate() {
        if pick(b) {
            f(b, o);
        }
    }
}

/// Raw views of everything the kernels read and write. The kernels are `unsafe`: the caller
/// guarantees that concurrently running blocks touch disjoint grains (see [`pairs`]).
struct Shared<'a, const D: usize> {
    domain: &'a Domain<D>,
    pos: *mut Vector<D>,
    vel: *mut Vector<D>,
    vpred: *mut Vector<D>,
    wpred: *mut Spin,
    radius: *const f64,
    accel: *const Vector<D>,
    inv_mass: *const f64,
    inv_inertia: *const f64,
    ref_pos: *const Vector<D>,
    start: *const u32,
    nbr: *const u32,
    damp: *const f64,
    /// Per pair: in contact at the last force pass (linear law).
    touch: *mut u8,
    /// Per grain: bit `2 axis + side` set if touching that wall at the last force pass.
    wall_touch: *mut u8,
    /// Per grain: the wall dashpot prefactor `c(θ_i) √(m_i k)`.
    wall_damp: *const f64,
    force: *mut Vector<D>,
    torque: *mut Spin,
    omega: *mut Spin,
    hist: *mut Vector<D>,
    wall_hist: *mut [Vector<D>; D],
    blocks: &'a [u32],
    walls: &'a [u32],
    wall_start: &'a [u32],
    k: f64,
    kappa: f64,
    mu: f64,
    gravity: Vector<D>,
    /// `2 h max|v|`: how far a pair can have moved apart or together during the drift.
    band: f64,
    /// `(skin/2)²`.
    lim2: f64,
}

// SAFETY: the pointers are only dereferenced inside the block kernels, whose write sets are
// disjoint for blocks running at the same time.
unsafe impl<const D: usize> Sync for Shared<'_, D> {}
unsafe impl<const D: usize> Send for Shared<'_, D> {}

/// Tangential force on grain `i` from a contact whose partner's contact point slips at `w`
/// relative to `i`'s over the drift (elongating the spring `xi`) and at `w_pred` at the end of
/// the sub-step (the dashpot's velocity).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn tangential<const D: usize>(
    xi: &mut Vector<D>,
    n: &Vector<D>,
    w: &Vector<D>,
    w_pred: &Vector<D>,
    f_n: f64,
    kt: f64,
    gt: f64,
    mu: f64,
    h: f64,
) -> Vector<D> {
    let dx = w - n * w.dot(n);
    let vt = w_pred - n * w_pred.dot(n);
    let old = *xi;
    let m0 = old.norm_squared();
    let mut x = old - n * old.dot(n);
    let m1 = x.norm_squared();
    if m1 > 0.0 {
        x *= (m0 / m1).sqrt();
    }
    x += dx * h;
    let mut ft = x * kt + vt * gt;
    let lim = mu * f_n.max(0.0);
    let f2 = ft.norm_squared();
    if f2 > lim * lim {
        ft *= if f2 > 0.0 { lim / f2.sqrt() } else { 0.0 };
        x = if kt > 0.0 { (ft - vt * gt) / kt } else { Vector::zeros() };
    }
    *xi = x;
    ft
}

impl<const D: usize> Shared<'_, D> {
    /// Contact forces of the pairs whose first grain is in block `b`, plus its wall contacts.
    ///
    /// The dashpot uses the predicted velocities `vpred`. With the linear law, the first
    /// evaluation of a contact applies [`law::linear_start_force`] and the first evaluation
    /// after its end adds [`law::linear_end_force`]. The edges are recognised by the touch
    /// flags, and the edge time within the drift comes from the overlaps before and after it
    /// (`τ/h = δ_in/(δ_in − δ_out)`).
    #[inline(always)]
    unsafe fn pair_forces<L: NormalLaw, const FR: bool, const P: bool>(&self, b: usize, h: f64, out: &mut BlockOut<D>) {
        let (lo, hi) = (self.blocks[b] as usize, self.blocks[b + 1] as usize);
        let mut contacts = 0u64;
        let mut max_ov = 0.0f64;
        let mut wall: WallForces<D> = [[Vector::zeros(); 2]; D];
        let dom = self.domain;
        // Edge treatment (linear law): the touch flags record which contacts were active at the
        // previous force pass, so the first and the first-after-last evaluation of a contact
        // are recognised exactly (not from round-off-prone back-drifted positions).
        let track = L::EDGE_WEIGHT;
        let edge = track && h > 0.0;
        let band = self.band;
        unsafe {
            for i in lo..hi {
                let xi = *self.pos.add(i);
                let vi = *self.vpred.add(i);
                let ri = *self.radius.add(i);
                let mut fi = Vector::<D>::zeros();
                let mut ti = Spin::zeros();
                let (p0, p1) = (*self.start.add(i) as usize, *self.start.add(i + 1) as usize);
                for p in p0..p1 {
                    let j = *self.nbr.add(p) as usize;
                    let xj = *self.pos.add(j);
                    let d = if P { dom.delta(&xi, &xj) } else { xj - xi };
                    let rj = *self.radius.add(j);
                    let s = ri + rj;
                    let d2 = d.norm_squared();
                    let sb = s + band;
                    if d2 >= sb * sb {
                        if FR {
                            *self.hist.add(p) = Vector::zeros();
                        }
                        continue;
                    }
                    if d2 >= s * s {
                        if FR {
                            *self.hist.add(p) = Vector::zeros();
                        }
                        if track && *self.touch.add(p) != 0 {
                            *self.touch.add(p) = 0;
                            if edge {
                                // The contact ended during the drift: add the edge impulses
                                // of [t − 3h/2, t*] the last kicks got wrong.
                                let back = d - (*self.vel.add(j) - *self.vel.add(i)) * h;
                                let ov_prev = (s - back.norm()).max(0.0);
                                let dist = d2.sqrt();
                                let n = d / dist;
                                let ov = s - dist;
                                let u = -(*self.vel.add(j) - *self.vel.add(i)).dot(&n);
                                let f = n * law::linear_end_force(self.k, *self.damp.add(p), ov, ov_prev, u);
                                fi -= f;
                                *self.force.add(j) += f;
                            }
                        }
                        continue;
                    }
                    let dist = d2.sqrt();
                    let n = if dist > 0.0 { d * (1.0 / dist) } else { unit::<D>(D - 1) };
                    let ov = s - dist;
                    // max of δ / (2 min(r_i, r_j)), with the division only for a new maximum
                    let dmin = 2.0 * ri.min(rj);
                    if ov > max_ov * dmin {
                        max_ov = ov / dmin;
                    }
                    contacts += 1;
                    let vr = *self.vpred.add(j) - vi;
                    let u = -vr.dot(&n);
                    let damp = *self.damp.add(p);
                    let mut nf = L::eval(self.k, damp, ov, u);
                    if track && *self.touch.add(p) == 0 {
                        *self.touch.add(p) = 1;
                        if edge {
                            // First evaluation of a contact: it stands for [t0, t + h/2].
                            let back = d - (*self.vel.add(j) - *self.vel.add(i)) * h;
                            let ov_prev = (s - back.norm()).min(0.0);
                            nf.force = law::linear_start_force(self.k, damp, ov, ov_prev, u, h);
                        }
                    }
                    let mut f = n * nf.force; // on j
                    if FR {
                        // Lever arms to the contact point, r − δ/2 (they add up to |x_j − x_i|,
                        // so the pair's torques conserve angular momentum exactly).
                        let (ai, aj) = (ri - 0.5 * ov, rj - 0.5 * ov);
                        let arm = |w: &Spin, v: &Spin| w * ai + v * aj;
                        let (wi, wj) = (*self.omega.add(i), *self.omega.add(j));
                        let slip = *self.vel.add(j) - *self.vel.add(i) - spin_cross::<D>(&arm(&wi, &wj), &n);
                        let (qi, qj) = (*self.wpred.add(i), *self.wpred.add(j));
                        let slip_pred = vr - spin_cross::<D>(&arm(&qi, &qj), &n);
                        let ft = tangential(
                            &mut *self.hist.add(p),
                            &n,
                            &slip,
                            &slip_pred,
                            nf.force,
                            self.kappa * self.k * nf.stiff,
                            self.kappa * damp * nf.damp,
                            self.mu,
                            h,
                        );
                        f -= ft;
                        ti += moment::<D>(&(n * ai), &ft);
                        *self.torque.add(j) += moment::<D>(&(n * aj), &ft);
                    }
                    fi -= f;
                    *self.force.add(j) += f;
                }
                *self.force.add(i) += fi;
                if FR {
                    *self.torque.add(i) += ti;
                }
            }
            // Walls: smooth (or frictional) planes of infinite mass; only the grains that were
            // within a skin of a wall at the list build can touch one.
            let (w0, w1) = (self.wall_start[b] as usize, self.wall_start[b + 1] as usize);
            for &wi_ in &self.walls[w0..w1] {
                let i = wi_ as usize;
                let xi = *self.pos.add(i);
                let vi = *self.vpred.add(i);
                let ri = *self.radius.add(i);
                let mut fi = Vector::<D>::zeros();
                let mut ti = Spin::zeros();
                // Walls: smooth (or frictional) planes of infinite mass.
                for ax in 0..D {
                    if dom.periodic[ax] {
                        continue;
                    }
                    for side in 0..2 {
                        let ov = if side == 0 { ri - xi[ax] } else { xi[ax] + ri - dom.size[ax] };
                        let sign = if side == 0 { -1.0 } else { 1.0 };
                        if ov <= 0.0 {
                            // One history per axis: forget it when neither wall of the axis
                            // touches (a grain is smaller than the box).
                            let other = if side == 0 { xi[ax] + ri - dom.size[ax] } else { ri - xi[ax] };
                            if FR && other <= 0.0 {
                                (*self.wall_hist.add(i))[ax] = Vector::zeros();
                            }
                            let bit = 1u8 << (2 * ax + side);
                            if track && *self.wall_touch.add(i) & bit != 0 {
                                *self.wall_touch.add(i) &= !bit;
                                if edge {
                                    let n = unit::<D>(ax) * sign;
                                    let ov_prev = (ov - h * (*self.vel.add(i)).dot(&n)).max(0.0);
                                    let u = (*self.vel.add(i)).dot(&n);
                                    let damp = *self.wall_damp.add(i);
                                    let f = n * law::linear_end_force(self.k, damp, ov, ov_prev, u);
                                    fi -= f;
                                    wall[ax][side] += f;
                                }
                            }
                            continue;
                        }
                        let n = unit::<D>(ax) * sign; // towards the wall
                        max_ov = max_ov.max(ov / (2.0 * ri));
                        contacts += 1;
                        let u = vi.dot(&n);
                        let damp = *self.wall_damp.add(i);
                        let mut nf = L::eval(self.k, damp, ov, u);
                        let bit = 1u8 << (2 * ax + side);
                        if track && *self.wall_touch.add(i) & bit == 0 {
                            *self.wall_touch.add(i) |= bit;
                            if edge {
                                let ov_prev = (ov - h * (*self.vel.add(i)).dot(&n)).min(0.0);
                                nf.force = law::linear_start_force(self.k, damp, ov, ov_prev, u, h);
                            }
                        }
                        let mut f = n * nf.force; // on the wall
                        if FR {
                            let slip = -*self.vel.add(i) - spin_cross::<D>(&(*self.omega.add(i) * ri), &n);
                            let slip_pred = -vi - spin_cross::<D>(&(*self.wpred.add(i) * ri), &n);
                            let ft = tangential(
                                &mut (*self.wall_hist.add(i))[ax],
                                &n,
                                &slip,
                                &slip_pred,
                                nf.force,
                                self.kappa * self.k * nf.stiff,
                                self.kappa * damp * nf.damp,
                                self.mu,
                                h,
                            );
                            f -= ft;
                            ti += moment::<D>(&(n * ri), &ft);
                        }
                        fi -= f;
                        wall[ax][side] += f;
                    }
                }
                *self.force.add(i) += fi;
                if FR {
                    *self.torque.add(i) += ti;
                }
            }
        }
        out.contacts = contacts;
        out.max_overlap = max_ov;
        out.wall = wall;
    }

    #[inline(always)]
    unsafe fn motion_any<const FR: bool, const P: bool>(&self, b: usize, kick: f64, h: f64) -> BlockOut<D> {
        unsafe {
            if h > 0.0 { self.motion::<FR, P, true>(b, kick, h) } else { self.motion::<FR, P, false>(b, kick, h) }
        }
    }

    /// Kick the grains of block `b` by `kick`; with `DRIFT` also predict the end-of-sub-step
    /// velocity `v + ½h a`, drift by `h`, zero their forces and flag a grain that has moved
    /// half a skin since the list build. `speed2 = Σ v²` doubles as the finiteness probe.
    #[inline(always)]
    unsafe fn motion<const FR: bool, const P: bool, const DRIFT: bool>(
        &self,
        b: usize,
        kick: f64,
        h: f64,
    ) -> BlockOut<D> {
        let (lo, hi) = (self.blocks[b] as usize, self.blocks[b + 1] as usize);
        let mut far = false;
        let mut s2 = 0.0f64;
        let mut vmax2 = 0.0f64;
        let dom = self.domain;
        let half = 0.5 * h;
        let lim2 = self.lim2;
        unsafe {
            for i in lo..hi {
                let f = &mut *self.force.add(i);
                let v = &mut *self.vel.add(i);
                let a = *f * *self.inv_mass.add(i) + *self.accel.add(i) + self.gravity;
                *v += a * kick;
                let v2 = v.norm_squared();
                s2 += v2;
                if v2 > vmax2 {
                    vmax2 = v2;
                }
                if FR {
                    let t = &mut *self.torque.add(i);
                    let alpha = *t * *self.inv_inertia.add(i);
                    let w = &mut *self.omega.add(i);
                    *w += alpha * kick;
                    if DRIFT {
                        *self.wpred.add(i) = *w + alpha * half;
                        *t = Spin::zeros();
                    }
                }
                if DRIFT {
                    *self.vpred.add(i) = *v + a * half;
                    let x = &mut *self.pos.add(i);
                    *x += *v * h;
                    let r = &*self.ref_pos.add(i);
                    let d2 = if P {
                        dom.wrap(x);
                        dom.delta(r, x).norm_squared()
                    } else {
                        (*x - r).norm_squared()
                    };
                    far |= d2 > lim2;
                    *f = Vector::zeros();
                }
            }
        }
        BlockOut { far, speed2: s2, vmax2, ..BlockOut::default() }
    }
}

#[inline(always)]
fn unit<const D: usize>(k: usize) -> Vector<D> {
    let mut e = Vector::<D>::zeros();
    e[k] = 1.0;
    e
}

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
            dispatch!(forces(grains, domain, gravity, 0.0, None));
        }
        dispatch!(run(grains, domain, gravity, dt, step))
    }
}
