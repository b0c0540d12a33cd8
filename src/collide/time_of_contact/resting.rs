//! Resting contacts by non-smooth contact dynamics (Moreau–Jean), inside the time-of-contact
//! backend: a packed bed carries its weight through contact impulses instead of repeated
//! collisions. The scheme, its deviations from the paper and its measurements:
//! `paper/dense_bed.md`.
//!
//! Under the elastic rule alone a resting column of `L` grains hands the `g Δt` it gains per
//! step to the floor by elastic exchanges that run up and down the column: O(L) collisions per
//! grain and step. Here every overlapping contact carries an accumulated normal impulse
//! `λ_c ≥ 0`, kept from step to step (warm start), and each step
//!
//! 1. **warm start**: the contacts present in the previous step apply their previous impulse;
//! 2. **impacts** (the paper's rules, untouched): the time-of-contact sweeps collide the
//!    contacts that are new this step (no contact in the last one) and approach faster than
//!    `v_rest = c_rest (g + |a_i| + |a_j|) Δt` — restitution `r`, the elastic rule for grains
//!    that collided in this or the previous step. A contact that persists is resting: it is the
//!    resting solve's alone, with no restitution. Where nothing presses grains together
//!    (`v_rest = 0`: no gravity, no gas force) there is no resting regime and every touching
//!    contact that carried no load is an impact, as in the paper;
//! 3. **resting solve**: projected Gauss–Seidel on the velocity-level Signorini condition
//!    ```text
//!    λ_c ≥ 0,   u_c ≥ 0,   λ_c u_c = 0,     u_c = (w_j − w_i)·n̂_c,   w = v + ½ a Δt      (R1)
//!    ```
//!    where `w` is the velocity the coming free flight moves with (`x ← x + Δt (v + ½ a Δt)`),
//!    so that a satisfied contact neither closes nor opens in the next flight: a bed at rest
//!    stays where it is, with no position drift and no restitution (`e = 0` below `v_rest`).
//!    Each update is `λ_c ← max(0, λ_c − m_eff u_c)` on the *accumulated* impulse (a warm
//!    impulse that now pushes too hard is taken back, which is what keeps an unconverged warm
//!    start from heating the bed); sweeps revisit only the contacts of grains whose velocity
//!    changed by more than `tol · g Δt` (default 3: a bed at rest moves at ~`g Δt`; a strict
//!    `tol` of 1e-3 gave the same bed energy at 100× the sweeps), up to `max_sweeps`;
//!    A contact, once made, stays one while its gap is below `margin (r_i + r_j)`; its
//!    condition then reads `u_c ≥ −gap/Δt` (it may close the gap in one step), so contacts at
//!    touching distance do not flicker in and out of the list and lose their impulse;
//! 4. **position correction** (split impulse): a load-bearing contact whose overlap exceeds
//!    `slop` of the smaller diameter is pushed apart by `β` of the excess, positions only — the
//!    velocities, hence the kinetic energy, are not touched.
//!
//! In a bed at rest the warm start is the exact answer (gravity is the same every step), the
//! first sweep finds every `u_c` at round-off and the step costs O(contacts): independent of
//! the bed's depth. A change of load (a grain landing on top) travels `max_sweeps` contacts per
//! step at most and is finished over the next steps.
//!
//! The impulses are held per Verlet pair (a dense array indexed like the list's pairs) and per
//! grain and wall; between list builds a contact finds its impulse by its pair index, across a
//! build (and the grain reordering that may follow it) by its two grains.

use super::colour::{Kernel, SweepSlabs, Tally};
use super::{Contact, WALL_BASE, floor};
use crate::grains::Grains;
use crate::neighbors::VerletList;
use crate::space::Vector;

/// The resting-contact solver's settings (scene keys under `[collisions]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RestingConfig {
    /// `c_rest`: a contact that is not load-bearing is an impact (time-of-contact rules) only if
    /// it approaches faster than `c_rest (g + |a_i| + |a_j|) Δt`.
    pub impact_factor: f64,
    /// Sweeps stop revisiting a grain whose velocity changed by less than `tol · g Δt`.
    pub tolerance: f64,
    /// At most this many sweeps per step.
    pub max_sweeps: u32,
    /// Overlap (fraction of the smaller diameter) tolerated without position correction.
    pub slop: f64,
    /// Fraction `β` of the excess overlap removed per step by the position correction.
    pub correction: f64,
    /// A contact stays one, once made, until its gap exceeds this fraction of `r_i + r_j`
    /// (its constraint then reads `u_c ≥ −gap/Δt`).
    pub margin: f64,
}

impl Default for RestingConfig {
    fn default() -> Self {
        Self { impact_factor: 4.0, tolerance: 3.0, max_sweeps: 20, slop: 2e-3, correction: 0.2, margin: 0.02 }
    }
}

/// Marks a pair or wall that was no contact in the last step (impulses are ≥ 0).
pub(super) const ABSENT: f64 = -1.0;

/// A contact at the end of a step, in that step's storage numbering: grain `i`,
/// partner `j` (a grain, or `WALL_BASE + 2·axis + side`), where its impulse sits in the dense
/// arrays (`slot`: pair index, or `grain · 2D + wall`), and the impulse.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct Held {
    pub(super) i: u32,
    pub(super) j: u32,
    pub(super) slot: u32,
    pub(super) lambda: f64,
}

impl crate::persist::Codec for Held {
    const MIN_BYTES: usize = 20;
    fn encode(&self, e: &mut crate::persist::Encoder) {
        e.put(&self.i);
        e.put(&self.j);
        e.put(&self.slot);
        e.put(&self.lambda);
    }
    fn decode(d: &mut crate::persist::Decoder<'_>) -> Result<Self, crate::persist::DecodeError> {
        Ok(Self { i: d.get()?, j: d.get()?, slot: d.get()?, lambda: d.get()? })
    }
}

/// What the resting solve did in one step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RestingStats {
    /// Sweeps of the resting solve.
    pub sweeps: u64,
    /// Contact updates (one per contact per sweep it was visited in).
    pub updates: u64,
    /// Contacts corrected in position.
    pub corrected: u64,
    /// Contacts that were none in the last step.
    pub new_contacts: u64,
    /// Contacts (pairs and walls) this step.
    pub contacts: u64,
}

/// Accumulated contact impulses and the solver's workspace.
#[derive(Clone, Debug)]
pub struct Resting {
    /// Sweeps, margin and the position correction.
    pub cfg: RestingConfig,
    /// Impulse per Verlet pair of build `build`; [`ABSENT`] where the pair was no contact in
    /// the last step.
    pub(super) lambda_pair: Vec<f64>,
    /// Impulse per grain and wall (`grain · 2D + 2·axis + side`).
    pub(super) lambda_wall: Vec<f64>,
    /// Verlet build the dense arrays are indexed for (`u64::MAX`: to be rebuilt from `held`).
    build: u64,
    /// Load-bearing contacts at the end of the last step.
    pub(super) held: Vec<Held>,
    /// Per contact of the current step: impulse, `m_eff`, inverse masses, bias `½ Δt Δa·n̂`,
    /// dense slot.
    pub(super) lam: Vec<f64>,
    pub(super) meff: Vec<f64>,
    pub(super) inv_i: Vec<f64>,
    pub(super) inv_j: Vec<f64>,
    pub(super) bias: Vec<f64>,
    pub(super) slot: Vec<u32>,
    /// Per contact: the approach speed above which it is an impact (infinite if load-bearing).
    pub(super) impact_speed: Vec<f64>,
    /// Scratch: per-grain pair CSR of a new list, inverse permutation.
    pair_start: Vec<u32>,
    pair_of: Vec<u32>,
    cursor: Vec<u32>,
    inverse: Vec<u32>,
    /// Last step's tallies.
    pub stats: RestingStats,
    /// Total impulse the floor gave in the last step (the floor load × Δt).
    pub floor_impulse: f64,
    /// Diagnostics (off unless [`Self::tally_per_grain`]): contact updates each grain took part
    /// in since the tally was switched on, in storage order (follows reorderings).
    pub grain_updates: Option<Vec<u64>>,
}

impl Resting {
    /// No contacts held yet.
    pub fn new(cfg: RestingConfig) -> Self {
        Self {
            cfg,
            lambda_pair: Vec::new(),
            lambda_wall: Vec::new(),
            build: u64::MAX,
            held: Vec::new(),
            lam: Vec::new(),
            meff: Vec::new(),
            inv_i: Vec::new(),
            inv_j: Vec::new(),
            bias: Vec::new(),
            slot: Vec::new(),
            impact_speed: Vec::new(),
            pair_start: Vec::new(),
            pair_of: Vec::new(),
            cursor: Vec::new(),
            inverse: Vec::new(),
            stats: RestingStats::default(),
            floor_impulse: 0.0,
            grain_updates: None,
        }
    }

    /// The contacts held at the end of the last step: grain `i`, partner `j` (a grain, or a
    /// wall code `≥ WALL_BASE`; storage slots) and the impulse.
    pub fn held_contacts(&self) -> impl Iterator<Item = (u32, u32, f64)> + '_ {
        self.held.iter().map(|h| (h.i, h.j, h.lambda))
    }

    /// Count the contact updates per grain from now on (a diagnostic: `examples/dense_bed.rs`).
    pub fn tally_per_grain(&mut self, n: usize) {
        self.grain_updates = Some(vec![0; n]);
    }

    /// Pair `p` of the current Verlet list was a contact in the last step.
    #[inline(always)]
    pub fn held_pair(&self, p: u32) -> bool {
        self.lambda_pair[p as usize] >= 0.0
    }

    /// Grain `i` touched wall `w` (`2·axis + side`) in the last step.
    #[inline(always)]
    pub fn held_wall<const D: usize>(&self, i: usize, w: usize) -> bool {
        self.lambda_wall[i * 2 * D + w] >= 0.0
    }

    /// Forget every contact (the next step starts cold: all contacts new).
    pub fn reset(&mut self) {
        self.held.clear();
        self.build = u64::MAX;
    }

    /// Scale every held impulse by `f` (the step length changed by `f`).
    pub fn rescale(&mut self, f: f64) {
        for h in &mut self.held {
            h.lambda *= f;
        }
        self.build = u64::MAX;
    }

    /// Bring the dense impulse arrays to the current Verlet list. After a build (or a resume),
    /// the held contacts are found again by their grains; `perm` is the reordering applied to
    /// the grains since the held list was written (new slot `k` holds old grain `perm[k]`).
    pub fn sync<const D: usize>(&mut self, verlet: &VerletList<D>, n: usize, perm: Option<&[u32]>) {
        let walls = 2 * D;
        if self.build == verlet.builds() && self.lambda_wall.len() == n * walls && perm.is_none() {
            return;
        }
        let pairs = verlet.pairs();
        self.lambda_pair.clear();
        self.lambda_pair.resize(pairs.len(), ABSENT);
        self.lambda_wall.clear();
        self.lambda_wall.resize(n * walls, ABSENT);
        self.build = verlet.builds();
        if let (Some(p), Some(t)) = (perm, self.grain_updates.as_mut()) {
            crate::grains::permute_into(t, p, &mut Vec::new());
        }
        if self.held.is_empty() {
            return;
        }
        if let Some(p) = perm {
            self.inverse.clear();
            self.inverse.resize(p.len(), 0);
            for (k, &old) in p.iter().enumerate() {
                self.inverse[old as usize] = k as u32;
            }
        }
        crate::neighbors::incidence(
            n,
            pairs.len(),
            |p| pairs[p],
            &mut self.pair_start,
            &mut self.pair_of,
            &mut self.cursor,
        );
        let inverse = &self.inverse;
        let map = |g: u32| if perm.is_some() { inverse[g as usize] } else { g };
        let mut kept = 0;
        for h in 0..self.held.len() {
            let Held { i, j, lambda, .. } = self.held[h];
            if i as usize >= n || (j < WALL_BASE && j as usize >= n) {
                continue;
            }
            let i = map(i);
            let found = if j >= WALL_BASE {
                let s = i * walls as u32 + (j - WALL_BASE);
                self.lambda_wall[s as usize] = lambda;
                Some((j, s))
            } else {
                let j = map(j);
                let (a, b) = (self.pair_start[i as usize] as usize, self.pair_start[i as usize + 1] as usize);
                self.pair_of[a..b].iter().find(|&&p| pairs[p as usize] == [i.min(j), i.max(j)]).map(|&p| {
                    self.lambda_pair[p as usize] = lambda;
                    (j, p)
                })
            };
            if let Some((j, slot)) = found {
                self.held[kept] = Held { i, j, slot, lambda };
                kept += 1;
            }
        }
        self.held.truncate(kept);
    }

    /// Start of the contact phase: look up each contact's impulse, set up the per-contact
    /// constants and, if `warm`, apply the warm start (step 1) in contact order (across ranks
    /// the sweeps apply it: `ranked::rest`). `contacts[c].p` is the pair slot of contact `c`
    /// (ignored for walls).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn begin<const D: usize>(
        &mut self,
        contacts: &[Contact<D>],
        grains: &mut Grains<D>,
        gravity: f64,
        dt: f64,
        immovable: impl Fn(usize) -> bool,
        warm: bool,
    ) {
        for v in
            [&mut self.lam, &mut self.meff, &mut self.inv_i, &mut self.inv_j, &mut self.bias, &mut self.impact_speed]
        {
            v.clear();
        }
        self.slot.clear();
        let mut gvec = Vector::<D>::zeros();
        gvec[D - 1] = -gravity;
        let (vel, mass, accel) = (&mut grains.vel, &grains.mass, &grains.accel);
        let c_rest = self.cfg.impact_factor * dt;
        let mut fresh = 0u64;
        for k in contacts.iter() {
            let i = k.i as usize;
            let ii = if immovable(i) { 0.0 } else { 1.0 / mass[i] };
            let (lam, slot, ij, bias, aj) = if k.j >= WALL_BASE {
                let s = i * 2 * D + (k.j - WALL_BASE) as usize;
                // the wall is the partner: w_j = 0, u = −w_i·n̂
                (self.lambda_wall[s], s as u32, 0.0, -0.5 * dt * (accel[i] + gvec).dot(&k.n), 0.0)
            } else {
                let j = k.j as usize;
                let ij = if immovable(j) { 0.0 } else { 1.0 / mass[j] };
                (self.lambda_pair[k.p as usize], k.p, ij, 0.5 * dt * (accel[j] - accel[i]).dot(&k.n), accel[j].norm())
            };
            // a contact kept open within the margin may close its gap in this step
            let bias = bias + (-k.overlap).max(0.0) / dt;
            let sum = ii + ij;
            let v_rest = c_rest * (gravity + accel[i].norm() + aj);
            // with nothing pressing grains together (v_rest = 0) a contact kept open within the
            // margin is inactive: the paper's rules alone decide
            let active = sum > 0.0 && (k.overlap > 0.0 || v_rest > 0.0);
            self.meff.push(if active { 1.0 / sum } else { 0.0 });
            self.inv_i.push(ii);
            self.inv_j.push(ij);
            self.bias.push(bias);
            self.slot.push(slot);
            // a contact that persists from the last step is resting (where something presses the
            // grains together: v_rest > 0); a new one is an impact if it approaches faster than
            // v_rest. A contact kept open within the margin is never one: it does not touch.
            let resting = lam > 0.0 || k.overlap <= 0.0 || (lam >= 0.0 && v_rest > 0.0);
            self.impact_speed.push(if resting { f64::INFINITY } else { v_rest });
            fresh += (lam < 0.0) as u64;
            let lam = lam.max(0.0);
            self.lam.push(lam);
            if warm && lam > 0.0 {
                apply(k, lam, ii, ij, vel);
            }
        }
        self.stats.new_contacts = fresh;
        self.stats.contacts = contacts.len() as u64;
    }

    /// The resting solve (step 3): projected Gauss–Seidel on (R1), sweeps on a worklist of
    /// the contacts of grains whose velocity changed, run over the slabs in colour order
    /// ([`super::colour`]; at most `max_sweeps` per slab). `adj_start`/`adj` is the grain →
    /// contact CSR of the `n` grains.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn solve<const D: usize>(
        &mut self,
        contacts: &[Contact<D>],
        vel: &mut [Vector<D>],
        slabs: &mut SweepSlabs,
        n: usize,
        adj_start: &[u32],
        adj: &[u32],
        gdt: f64,
    ) {
        let kernel = Pgs {
            contacts,
            vel: vel.as_mut_ptr(),
            lam: self.lam.as_mut_ptr(),
            meff: &self.meff,
            inv_i: &self.inv_i,
            inv_j: &self.inv_j,
            bias: &self.bias,
            tol: self.cfg.tolerance * gdt,
            grain_updates: self.grain_updates.as_mut().map(|t| t.as_mut_ptr()),
            dirty: None,
        };
        let out = slabs.run(&kernel, n, adj_start, adj, 1, self.cfg.max_sweeps as u64, u64::MAX);
        self.stats.sweeps = out.sweeps;
        self.stats.updates = out.tally.updates;
    }

    /// Position correction (step 4) for load-bearing contacts overlapping by more than the slop,
    /// then the impulses written back for the next step's warm start.
    pub(super) fn finish<const D: usize>(
        &mut self,
        contacts: &[Contact<D>],
        grains: &mut Grains<D>,
        domain: &crate::domain::Domain<D>,
    ) {
        let pos = &mut grains.pos;
        let rad = &grains.radius;
        let mut corrected = 0u64;
        let mut floor_total = 0.0;
        for h in &self.held {
            if h.j >= WALL_BASE {
                self.lambda_wall[h.slot as usize] = ABSENT;
            } else {
                self.lambda_pair[h.slot as usize] = ABSENT;
            }
        }
        self.held.clear();
        for (c, k) in contacts.iter().enumerate() {
            let lam = self.lam[c];
            let i = k.i as usize;
            if k.j >= WALL_BASE {
                self.lambda_wall[self.slot[c] as usize] = lam;
            } else {
                self.lambda_pair[self.slot[c] as usize] = lam;
            }
            if let Some(share) = self.floor_share(c, k) {
                floor_total += share;
            }
            self.held.push(Held { i: k.i, j: k.j, slot: self.slot[c], lambda: lam });
            // split impulse: positions only
            if let Some(shift) = self.correction(c, k, rad) {
                let (ii, ij) = (self.inv_i[c], self.inv_j[c]);
                pos[i] -= k.n * (shift * ii);
                domain.wrap(&mut pos[i]);
                if k.j < WALL_BASE {
                    let j = k.j as usize;
                    pos[j] += k.n * (shift * ij);
                    domain.wrap(&mut pos[j]);
                }
                corrected += 1;
            }
        }
        self.stats.corrected = corrected;
        self.floor_impulse = floor_total;
    }

    /// What contact `c` (`k`) hands the floor this step, if anything: a floor contact its
    /// impulse; a pair with a sleeping partner (immovable: inverse mass 0) the vertical impulse
    /// that partner took (`i` receives `−n̂ λ`, `j` receives `+n̂ λ`).
    #[inline]
    pub(super) fn floor_share<const D: usize>(&self, c: usize, k: &Contact<D>) -> Option<f64> {
        let lam = self.lam[c];
        if k.j >= WALL_BASE {
            (k.j == floor::<D>()).then_some(lam)
        } else if self.inv_i[c] == 0.0 {
            Some(k.n[D - 1] * lam)
        } else if self.inv_j[c] == 0.0 {
            Some(-(k.n[D - 1] * lam))
        } else {
            None
        }
    }

    /// The position correction of contact `c` (`k`; step 4), if it carries load and overlaps
    /// past the slop: the shift `β (overlap − slop d_min) m_eff`, which moves grain `i` by
    /// `−n̂ shift / m_i` and `j` by `+n̂ shift / m_j`.
    #[inline]
    pub(super) fn correction<const D: usize>(&self, c: usize, k: &Contact<D>, rad: &[f64]) -> Option<f64> {
        if self.lam[c] <= 0.0 {
            return None;
        }
        let i = k.i as usize;
        let dmin = if k.j >= WALL_BASE { 2.0 * rad[i] } else { 2.0 * rad[i].min(rad[k.j as usize]) };
        let excess = k.overlap - self.cfg.slop * dmin;
        (excess > 0.0).then(|| self.cfg.correction * excess * self.meff[c])
    }

    crate::persist::persisted!(held, floor_impulse);

    /// Checkpoint: the load-bearing contacts with their impulses (the dense arrays are rebuilt
    /// from them at the next step).
    pub(crate) fn save_state(&self, e: &mut crate::persist::Encoder) {
        self.save_fields(e);
    }
    /// Restore, checked against the scene: every held contact's grains below the grain count, a
    /// wall code that names a wall, impulses finite and ≥ 0.
    pub(crate) fn load_state<const D: usize>(
        &mut self,
        d: &mut crate::persist::Decoder<'_>,
    ) -> Result<(), crate::persist::DecodeError> {
        let n = d.grains("the resting contacts")?;
        self.load_fields_checked(d, |s, _| s.check_held::<D>(n))?;
        self.build = u64::MAX;
        Ok(())
    }

    /// The restored contacts name grains and walls of the scene; impulses finite and ≥ 0.
    fn check_held<const D: usize>(&self, n: usize) -> Result<(), crate::persist::DecodeError> {
        use crate::persist::DecodeError;
        for h in &self.held {
            let wall = h.j >= WALL_BASE;
            if h.i as usize >= n || (!wall && h.j as usize >= n) || (wall && h.j - WALL_BASE >= 2 * D as u32) {
                return Err(DecodeError::Value {
                    what: "the resting contacts",
                    reason: format!("contact ({}, {}) names no grain or wall of the scene's {n} grains", h.i, h.j),
                });
            }
            if !(h.lambda.is_finite() && h.lambda >= 0.0) {
                return Err(DecodeError::Value {
                    what: "the resting impulses",
                    reason: format!("impulse {} is not a finite number ≥ 0", h.lambda),
                });
            }
        }
        crate::persist::check_finite("the floor impulse", [&self.floor_impulse])
    }
}

/// Apply impulse `d` along the contact: it pushes `i` away from its partner (along −n̂).
#[inline(always)]
pub(super) fn apply<const D: usize>(k: &Contact<D>, d: f64, ii: f64, ij: f64, vel: &mut [Vector<D>]) {
    let i = k.i as usize;
    vel[i] -= k.n * (d * ii);
    if k.j < WALL_BASE {
        vel[k.j as usize] += k.n * (d * ij);
    }
}

/// The resting solve's kernel: one projected Gauss–Seidel update of (R1) per visit.
pub(super) struct Pgs<'a, const D: usize> {
    pub(super) contacts: &'a [Contact<D>],
    pub(super) vel: *mut Vector<D>,
    pub(super) lam: *mut f64,
    pub(super) meff: &'a [f64],
    pub(super) inv_i: &'a [f64],
    pub(super) inv_j: &'a [f64],
    pub(super) bias: &'a [f64],
    /// A grain whose velocity changed by more than this is revisited.
    pub(super) tol: f64,
    pub(super) grain_updates: Option<*mut u64>,
    /// Across ranks: per grain, set when its velocity changed at all (a neighbour holding it
    /// learns of changes below `tol` too; [`super::ranked`]).
    pub(super) dirty: Option<*mut u8>,
}

// SAFETY: `visit` writes only its contact's impulse and its two grains' velocities (and tallies).
unsafe impl<const D: usize> Sync for Pgs<'_, D> {}
unsafe impl<const D: usize> Kernel for Pgs<'_, D> {
    #[inline(always)]
    fn ends(&self, c: u32) -> [u32; 2] {
        let k = &self.contacts[c as usize];
        [k.i, k.j]
    }

    #[inline(always)]
    fn candidate(&self, _: u32) -> bool {
        true
    }

    #[inline(always)]
    unsafe fn visit(&self, ci: u32, _: &mut Tally) -> [bool; 2] {
        let c = ci as usize;
        let k = &self.contacts[c];
        let i = k.i as usize;
        let wall = k.j >= WALL_BASE;
        unsafe {
            if let Some(t) = self.grain_updates {
                *t.add(i) += 1;
                if !wall {
                    *t.add(k.j as usize) += 1;
                }
            }
            let vi = *self.vel.add(i);
            let u = if wall { -vi.dot(&k.n) } else { (*self.vel.add(k.j as usize) - vi).dot(&k.n) } + self.bias[c];
            let old = *self.lam.add(c);
            let lam = (old - u * self.meff[c]).max(0.0);
            let d = lam - old;
            if d == 0.0 {
                return [false, false];
            }
            *self.lam.add(c) = lam;
            if let Some(dirty) = self.dirty {
                *dirty.add(i) = 1;
                if !wall {
                    *dirty.add(k.j as usize) = 1;
                }
            }
            let (ii, ij) = (self.inv_i[c], self.inv_j[c]);
            *self.vel.add(i) -= k.n * (d * ii);
            if !wall {
                *self.vel.add(k.j as usize) += k.n * (d * ij);
            }
            [d.abs() * ii > self.tol, !wall && d.abs() * ij > self.tol]
        }
    }
}
