//! Sleeping grains: a settled bed that does not pay for carrying its own weight (issue #8,
//! "grains at rest deep in a settled bed cost less than moving ones").
//!
//! Under the elastic rule a resting column of `n` grains receives `g Δt` of downward speed per
//! step in free flight and gives it back through the floor by elastic exchanges that travel up
//! and down the column: O(n²) collisions per column and step, O(n) per grain. A 50 τ
//! sedimentation run, whose bed grows to ~40 layers, spends over 90 % of its time there.
//!
//! A grain **falls asleep** when (i) its speed stayed below the rest speed for
//! [`SleepConfig::slow_steps`] consecutive steps, (ii) the pressure acceleration on it is below `wake_accel · g`, and (iii) it is
//! *supported*: it touches the floor, or a sleeping grain whose centre lies below its own
//! (`(x_j − x_i)·ẑ < 0`). An asleep grain does not move: free flight skips it, its
//! velocity is zero, and a pair of sleepers is no contact. An awake grain meets a sleeper as
//! an immovable obstacle (reflected like at a wall, with the same restitution rule) unless it
//! approaches faster than `wake_speed`, or has already been reflected off sleepers
//! [`MAX_SLEEPER_HITS`] times in the step (wedged), which wakes the sleeper first and collides
//! the two normally. A sleeper **wakes** when its pressure acceleration exceeds `wake_accel · g`
//! (fluidization), when it lost its support, or when it is struck faster than `wake_speed`.
//! Wakes cascade: a grain whose only support woke loses its support at the next support pass
//! (every [`SUPPORT_EVERY`] steps; the gas test runs every step).
//!
//! What a sleeper costs: nothing in free flight and the wall search (only the awake list is
//! visited) and nothing in the contact search (the candidate pairs exclude pairs of sleepers;
//! the list is remade at a Verlet rebuild or when grains fell asleep, and a woken grain's pairs
//! are appended); what remains per step is one flag test per grain for the slow counters and
//! the gas wake test, and the support pass every [`SUPPORT_EVERY`] steps.
//!
//! When it takes hold depends on what holds the bed up:
//! - **under contact dynamics** ([`super::resting`]) a grain at rest moves at `½ g Δt` after
//!   the solve (its flight velocity is zero), whatever the depth: the rest speed is relative,
//!   `10 g Δt` ([`REST_SPEED`]), held for [`WINDOW`] = 0.1 τ, and sleeping holds at any dt —
//!   settled 2D/3D beds are > 99 % asleep within 6 τ of the settler, a gas bed at dt = 8e-4
//!   entirely (`tests/resting_contacts.rs`, `tests/toc_sleep.rs`; `paper/dense_bed.md`);
//! - **under the elastic rule alone** a resting bed "boils" at speeds of order `g Δt` per
//!   layer, so the rest speed is absolute, 0.1 over 20 steps ([`SleepConfig::elastic_rule`]).
//!   At the dry scenes' recommended dt (≈ 2.3e-4) a 35-layer 2D bed is 65–75 % asleep within
//!   1–3 τ; at dt = 1e-3 under 3 % (`paper/time_vs_error.md`).
//!
//! The floor load stays the weight: the bed is rigid while it sleeps, so a sleeper's weight,
//! the impulses awake grains hand it and the impulse that stops a grain falling asleep go to
//! the floor at once ([`Sleep::carried_weight`], [`Sleep::update`]); the momentum balance
//! closes to round-off. What it costs in accuracy: the bed freezes where it stands (a
//! frictionless bed would go on compacting slowly, 3D: −0.5 % in height over 6 τ), and grains
//! slower than the rest speed are stopped. Sleeping is off by default (`collisions.sleep`; the
//! shipped contact-dynamics scenes set it); `paper/skip.md` and `paper/dense_bed.md` measure
//! speed and error.

use crate::domain::Domain;
use crate::grains::{Grains, permute_into};
use crate::neighbors::VerletList;

/// Touching, for the support test: centre distance below `(1 + TOUCH) (r_i + r_j)`.
const TOUCH: f64 = 1e-3;

/// A touching sleeper supports a grain if its centre lies below the grain's by more than this
/// fraction of `r_i + r_j` (0: anywhere below its centre). The rest-speed test has already
/// established that the grain is at rest; the support only makes sleep spread from the floor
/// up (a grain momentarily slow at the apex of a flight touches nothing), and a stricter cone
/// (½, 60° from the vertical) left grains in wide gaps — and every grain above them — awake.
const SUPPORT_BELOW: f64 = 0.0;

/// Reflections off sleepers one awake grain may take in one step before the sleeper it meets
/// is woken: a grain wedged between two immovable sleepers would otherwise be reflected back and
/// forth for ever (elastic by the recency rule), where two movable grains share the momentum.
pub const MAX_SLEEPER_HITS: u32 = 8;

/// The support test (a pass over the neighbour pairs) and the falling-asleep decisions run every
/// this many steps; the gas wake test and the slow-step counters run every step. A sleeper that
/// lost its support therefore hangs for at most this many steps.
pub const SUPPORT_EVERY: u32 = 8;

/// When grains sleep and wake (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SleepConfig {
    /// Speed below which a grain counts as at rest: `rest_speed · g Δt` (the speed a resting
    /// grain gains in one step, so the test means the same at any dt), unless `speed` is set.
    pub rest_speed: f64,
    /// An absolute rest speed instead (`collisions.sleep_speed`).
    pub speed: Option<f64>,
    /// Consecutive slow steps before it may fall asleep (at least `window / Δt` of them).
    pub steps: u32,
    /// Time a grain must have stayed slow before it may fall asleep.
    pub window: f64,
    /// Approach speed above which a struck sleeper wakes.
    pub wake_speed: f64,
    /// Pressure acceleration, in units of g, above which a sleeper wakes (and no grain sleeps).
    pub wake_accel: f64,
}

impl Default for SleepConfig {
    fn default() -> Self {
        Self { rest_speed: REST_SPEED, speed: None, steps: 20, window: WINDOW, wake_speed: 0.5, wake_accel: 0.5 }
    }
}

/// Default rest speed, in units of `g Δt`. A grain held by resting contacts moves at `½ g Δt`
/// after the solve, plus the solver's tolerance (3 `g Δt`, [`super::RestingConfig`]); ten
/// times `g Δt` is above that noise and far below any flow.
pub const REST_SPEED: f64 = 10.0;

/// Default slow window (in τ): a bed under contact dynamics still compacts — slowly and
/// intermittently — after it has come down; a grain slow for 20 steps only would freeze it
/// looser than it settles.
pub const WINDOW: f64 = 0.1;

impl SleepConfig {
    /// For a bed under the elastic rule alone (no resting-contact solver): such a bed "boils"
    /// at speeds of order `g Δt` per layer, so the rest speed is absolute, 0.1 (`paper/skip.md`).
    pub fn elastic_rule() -> Self {
        Self { speed: Some(0.1), window: 0.0, ..Self::default() }
    }

    /// Slow steps required at step length `dt`.
    pub fn slow_steps(&self, dt: f64) -> u32 {
        self.steps.max((self.window / dt).ceil().min(u32::MAX as f64) as u32)
    }

    /// The rest speed at step length `dt` under gravity `gravity`.
    pub fn rest_speed_at(&self, gravity: f64, dt: f64) -> f64 {
        self.speed.unwrap_or(self.rest_speed * gravity * dt)
    }
}

/// Per-grain sleep state, in the grains' storage order.
#[derive(Clone, Debug)]
pub struct Sleep {
    /// Rest and wake speeds, the slow window.
    pub cfg: SleepConfig,
    /// 1 for a sleeping grain, per slot.
    pub asleep: Vec<u8>,
    slow: Vec<u32>,
    supported: Vec<u8>,
    /// Reflections off sleepers in the current step, per awake grain.
    pub hits: Vec<u32>,
    /// Steps since the last support pass.
    since_support: u32,
    scratch8: Vec<u8>,
    scratch32: Vec<u32>,
    /// Awake grains and sleepers (indices). Between two full refreshes a grain that wakes is
    /// appended to `awake` and stays in `sleepers` (the flags decide).
    awake: Vec<u32>,
    sleepers: Vec<u32>,
    /// Candidate contacts (indices into the Verlet pairs): the pairs with an awake grain at the last full refresh, plus
    /// those of grains woken since (a superset: a pair of sleepers in it is skipped).
    active_pairs: Vec<u32>,
    /// Verlet build the pair lists belong to.
    pairs_build: u64,
    /// Per grain, its Verlet pairs (CSR into the list's pairs), for the woken grains; made for
    /// Verlet build `csr_build`.
    csr_build: u64,
    pair_start: Vec<u32>,
    pair_of: Vec<u32>,
    /// Grains woken since the last refresh.
    woken: Vec<u32>,
    /// Some grain fell asleep (or the grains were permuted, or resized) since the last full
    /// refresh.
    dirty: bool,
}

impl Sleep {
    /// Every grain awake.
    pub fn new(cfg: SleepConfig) -> Self {
        Self {
            cfg,
            asleep: Vec::new(),
            slow: Vec::new(),
            supported: Vec::new(),
            hits: Vec::new(),
            since_support: 0,
            scratch8: Vec::new(),
            scratch32: Vec::new(),
            awake: Vec::new(),
            sleepers: Vec::new(),
            active_pairs: Vec::new(),
            pairs_build: u64::MAX,
            csr_build: u64::MAX,
            pair_start: Vec::new(),
            pair_of: Vec::new(),
            woken: Vec::new(),
            dirty: true,
        }
    }

    /// Size the state for `n` grains (new grains awake).
    pub fn fit(&mut self, n: usize) {
        if self.asleep.len() != n {
            self.dirty = true;
        }
        self.asleep.resize(n, 0);
        self.slow.resize(n, 0);
        self.supported.resize(n, 0);
        self.hits.resize(n, 0);
    }

    /// Grain `i` sleeps.
    #[inline]
    pub fn is_asleep(&self, i: usize) -> bool {
        self.asleep[i] != 0
    }

    /// Wake grain `i`.
    #[inline]
    pub fn wake(&mut self, i: usize) {
        if self.asleep[i] != 0 {
            self.woken.push(i as u32);
        }
        self.asleep[i] = 0;
        self.slow[i] = 0;
    }

    /// The flags the contact sweeps read and write, as raw pointers (see [`Sleepers`]).
    pub(super) fn sleepers(&mut self) -> Sleepers {
        Sleepers {
            asleep: self.asleep.as_mut_ptr(),
            slow: self.slow.as_mut_ptr(),
            hits: self.hits.as_mut_ptr(),
            wake_speed: self.cfg.wake_speed,
            dirty: None,
        }
    }

    /// Append grains woken during the sweeps (each slab's list, in slab order).
    pub(super) fn woken_in_sweeps(&mut self, woken: &[u32]) {
        self.woken.extend_from_slice(woken);
    }

    /// Bring the awake list and the candidate pairs up to date with the flags and `verlet`:
    /// in full after a rebuild of the list, a permutation or a support pass that put grains to
    /// sleep (O(grains + pairs)); otherwise only the grains woken since are added, with their
    /// pairs to sleepers (O(woken · neighbours)). A pair of sleepers is no contact, so the
    /// contact search never looks at the bed's interior.
    pub fn refresh<const D: usize>(&mut self, verlet: &VerletList<D>) {
        let pairs = verlet.pairs();
        if self.csr_build != verlet.builds() {
            // per-grain pair lists of the new Verlet list
            crate::neighbors::incidence(
                self.asleep.len(),
                pairs.len(),
                |p| pairs[p],
                &mut self.pair_start,
                &mut self.pair_of,
                &mut self.scratch32,
            );
            self.csr_build = verlet.builds();
        }
        if self.dirty || self.pairs_build != verlet.builds() {
            self.pairs_build = verlet.builds();
            self.awake.clear();
            self.sleepers.clear();
            for (i, &a) in self.asleep.iter().enumerate() {
                if a != 0 { &mut self.sleepers } else { &mut self.awake }.push(i as u32);
            }
            self.active_pairs.clear();
            let asleep = &self.asleep;
            self.active_pairs.extend((0..pairs.len() as u32).filter(|&p| {
                let [i, j] = pairs[p as usize];
                asleep[i as usize] == 0 || asleep[j as usize] == 0
            }));
            self.woken.clear();
            self.dirty = false;
            return;
        }
        // the grains woken since, marked: a pair of two of them was listed by neither
        self.scratch8.clear();
        self.scratch8.resize(self.asleep.len(), 0);
        for &w in &self.woken {
            self.scratch8[w as usize] = 1;
        }
        for k in 0..self.woken.len() {
            let w = self.woken[k] as usize;
            self.awake.push(w as u32);
            for &p in &self.pair_of[self.pair_start[w] as usize..self.pair_start[w + 1] as usize] {
                let [i, j] = pairs[p as usize];
                let partner = if i as usize == w { j } else { i } as usize;
                // a partner awake before already had this pair listed; a pair of two woken
                // grains is listed once, from the lower
                let woken_too = self.scratch8[partner] != 0;
                if (self.asleep[partner] != 0 && !woken_too) || (woken_too && w < partner) {
                    self.active_pairs.push(p);
                }
            }
        }
        self.woken.clear();
    }

    /// Each grain's slow steps so far.
    pub fn slow_steps_done(&self) -> &[u32] {
        &self.slow
    }

    /// Steps since the last support pass.
    pub fn since_support(&self) -> u32 {
        self.since_support
    }

    /// Number of sleeping grains.
    pub fn sleeping(&self) -> usize {
        self.asleep.iter().filter(|&&a| a != 0).count()
    }

    /// The awake grains (after [`Self::refresh`]).
    pub fn awake(&self) -> &[u32] {
        &self.awake
    }

    /// The candidate contact pairs, as indices into the Verlet list's pairs (after
    /// [`Self::refresh`]).
    pub fn active_pairs(&self) -> &[u32] {
        &self.active_pairs
    }

    /// The impulse the floor gives the sleepers in a step of length `dt`: the bed is rigid
    /// while it sleeps, so each sleeper's weight less its pressure force,
    /// `Σ_sleepers m_i (g − a_i·ẑ) Δt`, goes to the floor at once (with the impulses awake grains
    /// hand to sleepers, counted where they are given), and the floor load stays the weight of
    /// a bed at rest.
    ///
    /// Called after the contact sweeps: the grains that sat out this step's free flight are the
    /// sleepers now and those woken during the sweeps (`woken`, emptied at each refresh).
    pub fn carried_weight<const D: usize>(&self, grains: &Grains<D>, gravity: f64, dt: f64) -> f64 {
        let weight = |i: usize| grains.mass[i] * (gravity - grains.accel[i][D - 1]);
        let asleep = self.sleepers.iter().map(|&i| i as usize).filter(|&i| self.asleep[i] != 0);
        let woken = self.woken.iter().map(|&i| i as usize);
        asleep.chain(woken).map(weight).sum::<f64>() * dt
    }

    /// The end of a step, after the contact sweeps: the floor impulse the sleepers add
    /// ([`Self::carried_weight`], then the grains stopped by [`Self::update`]).
    pub fn end_step<const D: usize>(
        &mut self,
        grains: &mut Grains<D>,
        domain: &Domain<D>,
        verlet: &VerletList<D>,
        gravity: f64,
        dt: f64,
    ) -> f64 {
        let carried = self.carried_weight(grains, gravity, dt);
        carried + self.update(grains, domain, verlet, gravity, dt)
    }

    /// Follow the grains' permutation.
    pub fn permute(&mut self, perm: &[u32]) {
        permute_into(&mut self.asleep, perm, &mut self.scratch8);
        permute_into(&mut self.slow, perm, &mut self.scratch32);
        self.dirty = true;
    }

    /// End of a step: wake sleepers that lost their support or feel the gas, put slow
    /// supported grains to sleep (velocity set to zero). Returns the vertical impulse that
    /// stopped them, which the floor gives (the support they rest on is the bed's).
    pub fn update<const D: usize>(
        &mut self,
        grains: &mut Grains<D>,
        domain: &Domain<D>,
        verlet: &VerletList<D>,
        gravity: f64,
        dt: f64,
    ) -> f64 {
        let up = D - 1;
        let rest = self.cfg.rest_speed_at(gravity, dt);
        let slow_steps = self.cfg.slow_steps(dt);
        let mut stopped = 0.0;
        self.hits.fill(0);
        self.since_support += 1;
        if self.since_support < SUPPORT_EVERY {
            // between support passes: count slow steps, wake sleepers the gas lifts
            let (speed2, wake_a2) = (rest * rest, (self.cfg.wake_accel * gravity).powi(2));
            for &i in &self.awake {
                let i = i as usize;
                if grains.vel[i].norm_squared() < speed2 {
                    self.slow[i] = self.slow[i].saturating_add(1);
                } else {
                    self.slow[i] = 0;
                }
            }
            for k in 0..self.sleepers.len() {
                let i = self.sleepers[k] as usize;
                if self.asleep[i] != 0 && grains.accel[i].norm_squared() > wake_a2 {
                    self.wake(i);
                }
            }
            return stopped;
        }
        self.since_support = 0;
        mark_supported(verlet.pairs(), &self.asleep, grains, domain, &mut self.supported);
        let (speed2, wake_a2) = (rest * rest, (self.cfg.wake_accel * gravity).powi(2));
        for i in 0..grains.len() {
            let lifted = grains.accel[i].norm_squared() > wake_a2;
            if self.asleep[i] != 0 {
                if lifted || self.supported[i] == 0 {
                    self.wake(i);
                }
                continue;
            }
            if grains.vel[i].norm_squared() < speed2 {
                self.slow[i] = self.slow[i].saturating_add(1);
            } else {
                self.slow[i] = 0;
            }
            if self.slow[i] >= slow_steps && self.supported[i] != 0 && !lifted {
                self.asleep[i] = 1;
                self.dirty = true;
                // stopped by its support, hence by the floor: the momentum goes there
                stopped -= grains.mass[i] * grains.vel[i][up];
                grains.vel[i].fill(0.0);
            }
        }
        stopped
    }
}

/// The support test (§10): `supported[i]` is 1 for a grain on the floor (a non-periodic
/// vertical axis) or touching, among the neighbour `pairs`, a sleeper whose centre lies below
/// its own; `asleep` the flags.
pub(super) fn mark_supported<const D: usize>(
    pairs: &[[u32; 2]],
    asleep: &[u8],
    grains: &Grains<D>,
    domain: &Domain<D>,
    supported: &mut [u8],
) {
    let up = D - 1;
    let floor = !domain.periodic[up];
    let (pos, rad) = (&grains.pos, &grains.radius);
    for (s, (x, &r)) in supported.iter_mut().zip(pos.iter().zip(rad)) {
        *s = (floor && x[up] < r * (1.0 + TOUCH)) as u8;
    }
    for &[i, j] in pairs {
        let (i, j) = (i as usize, j as usize);
        let (ai, aj) = (asleep[i] != 0, asleep[j] != 0);
        if !(ai || aj) {
            continue;
        }
        let d = domain.delta(&pos[i], &pos[j]);
        let s = rad[i] + rad[j];
        let reach = s * (1.0 + TOUCH);
        if d.norm_squared() >= reach * reach {
            continue;
        }
        // d points from i to j
        if aj && d[up] < -SUPPORT_BELOW * s {
            supported[i] = 1;
        }
        if ai && d[up] > SUPPORT_BELOW * s {
            supported[j] = 1;
        }
    }
}

impl Sleep {
    crate::persist::persisted!(asleep, slow, since_support, awake, sleepers, active_pairs, pairs_build, woken, dirty);

    /// Checkpoint: the sleep flags and slow-step counters.
    /// The lists are saved as they are (their order, which grows by appending between full
    /// refreshes, is the order of the contact sweeps, so a resumed run stays bit-identical).
    pub(crate) fn save_state(&self, e: &mut crate::persist::Encoder) {
        self.save_fields(e);
    }
    /// Restore, checked against the scene: per-grain arrays of the grain count, grain lists below
    /// it, candidate pairs below the Verlet list's `pairs`.
    pub(crate) fn load_state(
        &mut self,
        d: &mut crate::persist::Decoder<'_>,
        pairs: usize,
    ) -> Result<(), crate::persist::DecodeError> {
        use crate::persist::{check_indices, check_len};
        let n = d.grains("the sleep state")?;
        self.load_fields_checked(d, |s, _| {
            check_len("the sleep flags", s.asleep.len(), n)?;
            check_len("the slow-step counters", s.slow.len(), n)?;
            check_indices("the awake grains", &s.awake, n)?;
            check_indices("the sleeping grains", &s.sleepers, n)?;
            check_indices("the woken grains", &s.woken, n)?;
            check_indices("the sleepers' candidate pairs", &s.active_pairs, pairs)
        })?;
        self.csr_build = u64::MAX;
        self.supported.resize(self.asleep.len(), 0);
        self.hits.resize(self.asleep.len(), 0);
        Ok(())
    }
}

/// The per-grain sleep flags the contact sweeps touch, as raw pointers: the coloured phases
/// ([`super::colour`]) run slabs that share no grain at once, and each slab lists the grains it
/// woke itself (appended in slab order by [`Sleep::woken_in_sweeps`]).
#[derive(Clone, Copy)]
pub(super) struct Sleepers {
    pub(super) asleep: *mut u8,
    pub(super) slow: *mut u32,
    pub(super) hits: *mut u32,
    pub(super) wake_speed: f64,
    /// Across ranks: per grain, set when a sleeper wakes (a neighbour holding it learns of it
    /// even when no collision follows; [`super::ranked`]).
    pub(super) dirty: Option<*mut u8>,
}

impl Sleepers {
    /// # Safety
    /// `i` is a grain of the calling slab (or of the slab above, for a contact it owns).
    #[inline(always)]
    pub(super) unsafe fn is_asleep(&self, i: usize) -> bool {
        unsafe { *self.asleep.add(i) != 0 }
    }

    /// # Safety
    /// As [`Self::is_asleep`].
    #[inline(always)]
    pub(super) unsafe fn hits(&self, i: usize) -> u32 {
        unsafe { *self.hits.add(i) }
    }

    /// # Safety
    /// As [`Self::is_asleep`].
    #[inline(always)]
    pub(super) unsafe fn hit(&self, i: usize) {
        unsafe { *self.hits.add(i) += 1 }
    }

    /// Wake grain `i`, listing it in `woken` if it slept ([`Sleep::wake`]).
    ///
    /// # Safety
    /// As [`Self::is_asleep`].
    #[inline(always)]
    pub(super) unsafe fn wake(&self, i: usize, woken: &mut Vec<u32>) {
        unsafe {
            if *self.asleep.add(i) != 0 {
                woken.push(i as u32);
                if let Some(d) = self.dirty {
                    *d.add(i) = 1;
                }
            }
            *self.asleep.add(i) = 0;
            *self.slow.add(i) = 0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::space::Vector;

    /// Three touching discs in a row, asleep; the two upper ones wake in the same step: their
    /// pair is a candidate again after the incremental refresh (it was listed by neither, both
    /// having slept at the full one), and no pair is listed twice.
    #[test]
    fn a_pair_woken_together_is_searched_again() {
        let domain = Domain::<2>::new(Vector::<2>::new(10.0, 10.0), [false, false]);
        let pos = [Vector::<2>::new(5.0, 0.5), Vector::<2>::new(5.0, 1.5), Vector::<2>::new(5.0, 2.5)];
        let radius = [0.5; 3];
        let mut verlet = VerletList::<2>::new(0.1);
        verlet.update(&domain, &pos, &radius, 0.5);
        let pair = |a: u32, b: u32| verlet.pairs().iter().position(|p| *p == [a.min(b), a.max(b)]).unwrap() as u32;
        let (p01, p12) = (pair(0, 1), pair(1, 2));
        let mut s = Sleep::new(SleepConfig::default());
        s.fit(3);
        s.asleep.fill(1);
        s.refresh(&verlet);
        assert!(s.active_pairs().is_empty() && s.awake().is_empty());
        s.wake(1);
        s.wake(2);
        s.refresh(&verlet);
        let mut listed = s.active_pairs().to_vec();
        listed.sort_unstable();
        let mut want = vec![p01, p12];
        want.sort_unstable();
        assert_eq!(listed, want, "the pair of the two woken grains and the woken grain's pair with the sleeper");
    }
}
