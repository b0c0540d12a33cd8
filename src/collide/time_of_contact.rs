//! Time-of-contact collisions (paper §II B, after Luding & McNamara's TC model, ref. 21).
//!
//! One step of length Δt:
//! 1. free flight of every grain on its parabola in the constant acceleration
//!    `a_i = -g ẑ + accel_i`: `x ← x + v Δt + ½ a Δt²`, `v ← v + a Δt`;
//! 2. list the overlapping grain pairs (from a Verlet list) and grain–wall overlaps;
//! 3. collide each approaching pair (`v_rel·n̂ < 0`): the normal relative velocity becomes
//!    `−r v_rel·n̂`, tangential parts unchanged, momentum conserved. If either grain already
//!    collided in the current or the preceding step the collision is elastic (`r = 1`), which
//!    prevents inelastic collapse. Repeat until no pair approaches.
//!
//! The repeated sweeps are run on a worklist: after the first full sweep only the contacts
//! of grains whose velocity changed in the previous sweep are revisited, so a step costs
//! O(contacts + collisions) rather than O(sweeps × contacts).

pub mod colour;
mod impact;
pub mod ranked;
pub mod resting;
pub mod search;
pub mod sleep;
pub use colour::SweepSlabs;
pub use resting::{Resting, RestingConfig, RestingStats};
pub use sleep::{Sleep, SleepConfig};

use super::{CollisionBackend, CollisionError, StepStats};
use crate::decomp::{GRAIN_CHUNK, exec};
use crate::domain::Domain;
use crate::grains::{Grains, PermuteWork};
use crate::neighbors::VerletList;
use crate::space::Vector;
use impact::{Impacts, Motion};

/// The free flight's piece of a grain chunk: positions and velocities.
type Flight<'a, const D: usize> = (&'a mut [Vector<D>], &'a mut [Vector<D>]);

/// Grains are re-sorted by cell every this many Verlet-list builds (and at the first).
const REORDER_EVERY_BUILDS: u64 = 16;

/// Wall contacts are encoded in the partner slot as `WALL_BASE + 2·axis + side`.
const WALL_BASE: u32 = u32::MAX - 16;

/// The partner code of the wall at `side` (0: at 0, 1: at `L`) of `axis`.
#[inline(always)]
const fn wall(axis: usize, side: usize) -> u32 {
    WALL_BASE + (2 * axis + side) as u32
}

/// The partner code of the floor.
#[inline(always)]
const fn floor<const D: usize>() -> u32 {
    wall(D - 1, 0)
}

/// A pair approaches only if `v_rel·n̂ < -APPROACH_EPS (|v_i| + |v_j|)` (squared form below).
/// A collision at `r = 0` leaves `v_rel·n̂` at round-off, of either sign; without this floor the
/// sweeps keep colliding round-off approach speeds (elastically, by the recency rule), each
/// collision nudging the neighbours by round-off again, and never stop at any dt (stress suite,
/// `paper/stability.md`). Skipping approaches of 1e-12 of the speeds changes nothing physical.
const APPROACH_EPS: f64 = 1e-12;

#[derive(Clone, Debug)]
struct Contact<const D: usize> {
    i: u32,
    /// Partner grain, or `WALL_BASE + 2·axis + side` for a wall.
    j: u32,
    /// Unit normal from `i` towards the partner.
    n: Vector<D>,
    /// Index of the Verlet pair (unused for a wall).
    p: u32,
    /// Overlap (a length).
    overlap: f64,
}

/// The time-of-contact backend (`docs/model.md` §8): free flight (M18), then the impacts of the
/// step in time order with the paper's restitution rule (M19); optionally resting contacts by
/// contact dynamics (§9) and sleeping (§10).
#[derive(Clone, Debug)]
pub struct TimeOfContact<const D: usize> {
    /// Coefficient of normal restitution `r ∈ [0, 1]`.
    pub restitution: f64,
    verlet: VerletList<D>,
    contacts: Vec<Contact<D>>,
    /// CSR adjacency grain → contacts, rebuilt each step.
    adj_start: Vec<u32>,
    adj: Vec<u32>,
    cursor: Vec<u32>,
    /// The contacts in search order, while they are sorted by slab.
    unsorted: Vec<Contact<D>>,
    /// The slabs of the coloured sweeps and their workspaces ([`colour`]).
    slabs: SweepSlabs,
    perm: Vec<u32>,
    permute_work: PermuteWork<D>,
    /// Overlap (fraction of the smaller diameter) above which a step is refused.
    pub overlap_limit: f64,
    /// Sleeping grains (off unless [`Self::with_sleep`]).
    sleep: Option<Sleep>,
    /// Resting contacts by contact dynamics (off unless [`Self::with_resting`]).
    resting: Option<Resting>,
    /// The contact search's per-chunk lists ([`search`]).
    search: search::ChunkLists<Contact<D>>,
    /// Collisions per contact a step may make before it is refused
    /// ([`collision_cap_per_contact`]; 0: not yet computed for these grains).
    cap_per_contact: u64,
    /// The overlap relief's depth (a length; `None`: off, the paper's rule alone): after the
    /// impacts, a contact overlapping deeper is pushed back to it, positions only
    /// ([`Self::set_overlap_relief`]; `docs/model.md` §15, (M29)).
    relief: Option<f64>,
    /// Contacts relieved so far (a diagnostic; not in checkpoints).
    relieved: u64,
}

/// Collisions per contact a step may make before it is refused as not converging (the grains
/// moved too far): at least 200, and 4 per layer of smallest grains the box can stack — under the
/// elastic rule a resting bed of `L` layers hands its weight to the floor by O(L) collisions per
/// contact and step (`docs/model.md` §8, §9), so a fixed cap refuses a deep enough bed at rest:
/// the 2D fluidized bed (240 layers of its smallest grains in its box), settled at a larger
/// settling step, crossed 200 per contact at its 52nd step over 16 slabs.
pub(crate) fn collision_cap_per_contact<const D: usize>(grains: &Grains<D>, domain: &Domain<D>) -> u64 {
    let d_min = 2.0 * grains.radius.iter().copied().fold(f64::INFINITY, f64::min);
    let layers = if d_min > 0.0 && d_min.is_finite() { (domain.size[D - 1] / d_min).ceil() } else { 0.0 };
    (4.0 * layers).clamp(200.0, 1e6) as u64
}

/// The free flight (M18) of one grain on its parabola: `x ← x + v Δt + ½ (a − g ẑ) Δt²`,
/// `v ← v + (a − g ẑ) Δt`, the position wrapped on the periodic axes.
pub(crate) fn flight<const D: usize>(
    domain: &Domain<D>,
    gravity: f64,
    dt: f64,
) -> impl Fn(&mut Vector<D>, &mut Vector<D>, &Vector<D>) + Sync + '_ {
    let mut g = Vector::<D>::zeros();
    g[D - 1] = -gravity;
    let h = 0.5 * dt * dt;
    move |x: &mut Vector<D>, v: &mut Vector<D>, a: &Vector<D>| {
        let acc = a + g;
        *x += *v * dt + acc * h;
        *v += acc * dt;
        domain.wrap(x);
    }
}

/// The free flight (M18) of the first `n` grains, over the fixed grain chunks (each grain's
/// flight is its own): every grain in one process, the owned ones across ranks.
pub(crate) fn fly_first<const D: usize>(grains: &mut Grains<D>, n: usize, domain: &Domain<D>, gravity: f64, dt: f64) {
    let fly = flight(domain, gravity, dt);
    let accel = &grains.accel[..n];
    let data = (&mut grains.pos[..n], &mut grains.vel[..n]);
    exec::for_each_chunk(n, GRAIN_CHUNK, data, &|c, (pos, vel): Flight<'_, D>| {
        for ((x, v), a) in pos.iter_mut().zip(vel.iter_mut()).zip(&accel[c * GRAIN_CHUNK..]) {
            fly(x, v, a);
        }
    });
}

impl<const D: usize> TimeOfContact<D> {
    /// `skin` is the Verlet-list skin (a length; about a fifth of a diameter works well).
    pub fn new(restitution: f64, skin: f64) -> Self {
        Self {
            restitution,
            verlet: VerletList::new(skin),
            contacts: Vec::new(),
            adj_start: Vec::new(),
            adj: Vec::new(),
            cursor: Vec::new(),
            unsorted: Vec::new(),
            slabs: SweepSlabs::new(1),
            perm: Vec::new(),
            permute_work: PermuteWork::default(),
            overlap_limit: 0.25,
            sleep: None,
            resting: None,
            search: search::ChunkLists::default(),
            cap_per_contact: 0,
            relief: None,
            relieved: 0,
        }
    }

    /// Sweep the contacts over `slabs` horizontal slabs in colour order (see [`colour`]): the
    /// slabs of one colour run at once on a thread pool. One slab (the default here) is the
    /// serial sweep order.
    pub fn with_sweep_slabs(mut self, slabs: usize) -> Self {
        self.slabs = SweepSlabs::new(slabs);
        self
    }

    /// Slabs of the coloured sweeps wanted.
    pub fn sweep_slabs(&self) -> usize {
        self.slabs.wanted()
    }

    /// Carry resting contacts by contact impulses (see [`resting`]).
    pub fn with_resting(mut self, cfg: RestingConfig) -> Self {
        self.resting = Some(Resting::new(cfg));
        self
    }

    /// The resting-contact solver, if on.
    pub fn resting(&self) -> Option<&Resting> {
        self.resting.as_ref()
    }

    /// The resting-contact solver, if on (to switch on its diagnostics).
    pub fn resting_mut(&mut self) -> Option<&mut Resting> {
        self.resting.as_mut()
    }

    /// Relieve overlaps deeper than `depth` (a length) after each step's impacts, positions
    /// only (`docs/model.md` §15, (M29)); `None` (the default): the paper's rule alone. Without
    /// the resting solver only (its position correction holds the load-bearing contacts).
    ///
    /// The paper's rule keeps an overlap a step made until the grains part; under a load held
    /// against a wall or a bed (a packing at rest on the floor, or pressed against the lid by
    /// the gas) the collisions that carry it turn inelastic whenever a grain passes a step
    /// without one, each dissipating at the overlapped positions, and the overlap grows by
    /// O(a Δt²) per step for as long as the load stays: at a rate proportional to Δt per unit
    /// time, under any dt. The adaptive dt, whose steps are long where nothing approaches,
    /// switches it on (at half the closing δ one step of (M25) may make,
    /// [`crate::timestep::RELIEF_FRACTION`]).
    pub fn set_overlap_relief(&mut self, depth: Option<f64>) {
        self.relief = depth.filter(|d| d.is_finite() && *d >= 0.0);
    }

    /// The overlap relief's depth, if on ([`Self::set_overlap_relief`]).
    pub fn overlap_relief(&self) -> Option<f64> {
        self.relief
    }

    /// Contacts relieved so far ([`Self::set_overlap_relief`]; counted since this collider was
    /// made or restored, not kept in checkpoints).
    pub fn relieved(&self) -> u64 {
        self.relieved
    }

    /// Let grains at rest in a supported bed sleep (see [`sleep`]).
    pub fn with_sleep(mut self, cfg: SleepConfig) -> Self {
        self.sleep = Some(Sleep::new(cfg));
        self
    }

    /// Make sleeping's rest speed the absolute `speed` where its configuration left it
    /// relative to the step ([`SleepConfig::speed`] unset); nothing without sleeping. The
    /// adaptive dt's scene sets it after the settling, which runs at the settler's own fixed
    /// step as under a fixed dt (`docs/model.md` §15).
    pub fn fill_rest_speed(&mut self, speed: f64) {
        if let Some(s) = self.sleep.as_mut() {
            s.cfg.speed.get_or_insert(speed);
        }
    }

    /// Sleeping's settings, if grains may sleep ([`Self::with_sleep`]).
    pub fn sleep_config(&self) -> Option<SleepConfig> {
        self.sleep.as_ref().map(|s| s.cfg)
    }

    /// The sleep state, if grains may sleep: each grain's flag and slow steps (storage order)
    /// and the steps since the last support pass.
    pub fn sleep_state(&self) -> Option<(&[u8], &[u32], u32)> {
        self.sleep.as_ref().map(|s| (&s.asleep[..], s.slow_steps_done(), s.since_support()))
    }

    /// Whether grains may sleep ([`Self::with_sleep`]).
    pub fn sleeps(&self) -> bool {
        self.sleep.is_some()
    }

    /// True if grain `i` (storage order) sleeps.
    pub fn is_asleep(&self, i: usize) -> bool {
        self.sleep.as_ref().is_some_and(|s| i < s.asleep.len() && s.is_asleep(i))
    }

    /// Number of sleeping grains (0 without sleeping).
    pub fn sleeping(&self) -> usize {
        self.sleep.as_ref().map_or(0, Sleep::sleeping)
    }

    /// The Verlet list (the adaptive dt reads the approach speeds of its pairs,
    /// [`crate::timestep`]).
    pub fn verlet(&self) -> &VerletList<D> {
        &self.verlet
    }

    /// Number of Verlet-list builds so far.
    pub fn neighbor_builds(&self) -> u64 {
        self.verlet.builds()
    }

    fn free_flight(grains: &mut Grains<D>, domain: &Domain<D>, gravity: f64, dt: f64, sleep: Option<&Sleep>) {
        match sleep {
            // sleepers do not move: only the awake grains fly
            Some(s) => {
                let fly = flight(domain, gravity, dt);
                for &i in s.awake() {
                    let i = i as usize;
                    fly(&mut grains.pos[i], &mut grains.vel[i], &grains.accel[i]);
                }
            }
            None => fly_first(grains, grains.len(), domain, gravity, dt),
        }
    }

    /// Fill `self.contacts`; returns the largest overlap (fraction of the smaller diameter).
    fn find_contacts(&mut self, grains: &Grains<D>, domain: &Domain<D>) -> f64 {
        self.contacts.clear();
        let pos = &grains.pos;
        let rad = &grains.radius;
        // with sleeping, only the pairs with an awake grain and the awake grains' walls
        if let Some(s) = self.sleep.as_mut() {
            s.refresh(&self.verlet);
        }
        let sleep = self.sleep.as_ref();
        // with the resting solver, contacts that persist from the last step stay contacts
        // while their gap is below the margin (they do not flicker)
        let rest = self.resting.as_ref();
        let margin = 1.0 + rest.map_or(0.0, |r| r.cfg.margin);
        let all = self.verlet.pairs();
        let (active, awake) = match sleep {
            Some(s) => (Some(s.active_pairs()), Some(s.awake())),
            None => (None, None),
        };
        // the pairs, then the walls, each over fixed chunks joined in order ([`search`])
        let pair_scan = |lo: usize, hi: usize, contacts: &mut Vec<Contact<D>>| {
            let mut max_ov = 0.0f64;
            for idx in lo..hi {
                let p = active.map_or(idx as u32, |a| a[idx]);
                let [i, j] = all[p as usize];
                let (iu, ju) = (i as usize, j as usize);
                if let Some(s) = sleep
                    && s.is_asleep(iu)
                    && s.is_asleep(ju)
                {
                    continue;
                }
                let d = domain.delta(&pos[iu], &pos[ju]);
                let s = rad[iu] + rad[ju];
                let d2 = d.norm_squared();
                let reach = s * margin;
                if d2 < reach * reach && (d2 < s * s || rest.is_some_and(|r| r.held_pair(p))) {
                    let dist = d2.sqrt();
                    let ov = (s - dist) / (2.0 * rad[iu].min(rad[ju]));
                    max_ov = max_ov.max(ov);
                    let n = if dist > 0.0 {
                        d / dist
                    } else {
                        Vector::<D>::from_fn(|k, _| if k == D - 1 { 1.0 } else { 0.0 })
                    };
                    contacts.push(Contact { i, j, n, p, overlap: s - dist });
                }
            }
            max_ov
        };
        let pairs = active.map_or(all.len(), <[u32]>::len);
        let mut max_ov = self.search.gather(pairs, search::PAIR_CHUNK, &mut self.contacts, &pair_scan);
        let n = pos.len();
        let wall_scan = |lo: usize, hi: usize, contacts: &mut Vec<Contact<D>>| {
            let mut max_ov = 0.0f64;
            for idx in lo..hi {
                let i = awake.map_or(idx, |a| a[idx] as usize);
                let (x, r) = (&pos[i], rad[i]);
                for k in 0..D {
                    if domain.periodic[k] {
                        continue;
                    }
                    let near = |side: usize| rest.is_some_and(|rs| rs.held_wall::<D>(i, 2 * k + side));
                    if x[k] < r || (x[k] < r * margin && near(0)) {
                        max_ov = max_ov.max((r - x[k]) / (2.0 * r));
                        let mut n = Vector::<D>::zeros();
                        n[k] = -1.0;
                        contacts.push(Contact { i: i as u32, j: wall(k, 0), n, p: 0, overlap: r - x[k] });
                    }
                    if x[k] > domain.size[k] - r || (x[k] > domain.size[k] - r * margin && near(1)) {
                        max_ov = max_ov.max((x[k] + r - domain.size[k]) / (2.0 * r));
                        let mut n = Vector::<D>::zeros();
                        n[k] = 1.0;
                        contacts.push(Contact {
                            i: i as u32,
                            j: wall(k, 1),
                            n,
                            p: 0,
                            overlap: x[k] + r - domain.size[k],
                        });
                    }
                }
            }
            max_ov
        };
        let grains_scanned = awake.map_or(n, <[u32]>::len);
        max_ov = max_ov.max(self.search.gather(grains_scanned, GRAIN_CHUNK, &mut self.contacts, &wall_scan));
        max_ov
    }

    /// The overlap relief (M29): every contact of the step, in the sweeps' (geometric, thread
    /// independent) order, its overlap read from the positions now, pushed back to `depth` if
    /// deeper — a pair by the excess shared in inverse proportion to the masses (the centre of
    /// mass kept), a grain at a wall or at a sleeper (immovable) by all of it. Velocities are
    /// not touched. Returns the contacts relieved.
    fn relieve(&self, depth: f64, grains: &mut Grains<D>, domain: &Domain<D>) -> u64 {
        let sleep = self.sleep.as_ref();
        let asleep = |i: usize| sleep.is_some_and(|s| s.is_asleep(i));
        let mut relieved = 0;
        for k in &self.contacts {
            let i = k.i as usize;
            if k.j >= WALL_BASE {
                let axis = ((k.j - WALL_BASE) / 2) as usize;
                let high = (k.j - WALL_BASE) % 2 == 1;
                let (x, r) = (grains.pos[i][axis], grains.radius[i]);
                let overlap = if high { x + r - domain.size[axis] } else { r - x };
                if overlap > depth && !asleep(i) {
                    grains.pos[i] -= k.n * (overlap - depth);
                    relieved += 1;
                }
                continue;
            }
            let j = k.j as usize;
            let d = domain.delta(&grains.pos[i], &grains.pos[j]);
            let dist = d.norm();
            let overlap = grains.radius[i] + grains.radius[j] - dist;
            if overlap <= depth || dist == 0.0 {
                continue;
            }
            let n = d / dist;
            let excess = overlap - depth;
            let (mi, mj) = (grains.mass[i], grains.mass[j]);
            let (si, sj) = match (asleep(i), asleep(j)) {
                (false, false) => (excess * mj / (mi + mj), excess * mi / (mi + mj)),
                (false, true) => (excess, 0.0),
                (true, false) => (0.0, excess),
                (true, true) => continue,
            };
            grains.pos[i] -= n * si;
            domain.wrap(&mut grains.pos[i]);
            grains.pos[j] += n * sj;
            domain.wrap(&mut grains.pos[j]);
            relieved += 1;
        }
        relieved
    }

    /// Sort the contacts by owner slab ([`colour`]) and build the grain → contact adjacency.
    fn order_and_index(&mut self, grains: &Grains<D>, domain: &Domain<D>) {
        let n = grains.len();
        if self.slabs.wanted() > 1 {
            // the planes from this step's heights; a contact joins grains ≤ 2 r_max (1 + margin) apart
            let margin = 1.0 + self.resting.as_ref().map_or(0.0, |r| r.cfg.margin);
            let reach = 2.0 * grains.max_radius() * margin * (1.0 + 1e-9);
            let z = grains.pos.iter().map(|x| x[D - 1]);
            self.slabs.place(z, n, domain.size[D - 1], reach);
        }
        let pos = &grains.pos;
        self.slabs.order(n, |i| pos[i][D - 1], &mut self.contacts, &mut self.unsorted, |c| [c.i, c.j]);
        // walls (`j >= WALL_BASE`) are no grain: `incidence` skips ends `>= n`
        let contacts = &self.contacts;
        crate::neighbors::incidence(
            n,
            contacts.len(),
            |k| [contacts[k].i, contacts[k].j],
            &mut self.adj_start,
            &mut self.adj,
            &mut self.cursor,
        );
        self.slabs.reset(n, self.contacts.len());
    }
}

impl<const D: usize> CollisionBackend<D> for TimeOfContact<D> {
    fn name(&self) -> &'static str {
        "time_of_contact"
    }

    fn invalidate(&mut self) {
        self.verlet.invalidate();
        // the grains may have been replaced: their smallest diameter with them
        self.cap_per_contact = 0;
        // the impulses are keyed by storage slot: grains moved or reordered outside start cold
        if let Some(r) = self.resting.as_mut() {
            r.reset();
        }
    }

    fn dt_changed(&mut self, old: f64, new: f64) {
        if let Some(r) = self.resting.as_mut() {
            r.rescale(new / old);
        }
    }

    fn step(
        &mut self,
        grains: &mut Grains<D>,
        domain: &Domain<D>,
        gravity: f64,
        dt: f64,
        step: u64,
    ) -> Result<StepStats, CollisionError> {
        let n = grains.len();
        if let Some(s) = self.sleep.as_mut() {
            s.fit(n);
            s.refresh(&self.verlet);
        }
        Self::free_flight(grains, domain, gravity, dt, self.sleep.as_ref());
        let mut permuted = false;
        // sleepers do not move: only the awake grains can have left the skin
        let rebuilt = match self.sleep.as_ref() {
            Some(s) => self.verlet.update_movers(domain, &grains.pos, &grains.radius, s.awake()),
            None => self.verlet.update(domain, &grains.pos, &grains.radius, grains.max_radius()),
        };
        if rebuilt && self.verlet.builds() % REORDER_EVERY_BUILDS == 1 {
            // cell-sorted storage: grains close in space sit close in memory
            self.perm.clear();
            self.perm.extend_from_slice(self.verlet.cells().order());
            grains.permute(&self.perm, &mut self.permute_work);
            if let Some(s) = self.sleep.as_mut() {
                s.permute(&self.perm);
            }
            self.verlet.invalidate();
            self.verlet.update(domain, &grains.pos, &grains.radius, grains.max_radius());
            permuted = true;
        }
        if let Some(rest) = self.resting.as_mut() {
            rest.sync(&self.verlet, n, permuted.then_some(&self.perm[..]));
        }
        let max_overlap = self.find_contacts(grains, domain);
        self.order_and_index(grains, domain);
        let safe_dt = |f: f64| dt * f;
        if max_overlap > self.overlap_limit {
            return Err(CollisionError::OverlapTooLarge {
                step,
                overlap: max_overlap,
                limit: self.overlap_limit,
                safe_dt: safe_dt(0.5 * self.overlap_limit / max_overlap),
            });
        }
        if self.contacts.is_empty() {
            if let Some(rest) = self.resting.as_mut() {
                rest.finish(&self.contacts, grains, domain);
            }
            let mut floor_impulse = self.resting.as_ref().map_or(0.0, |r| r.floor_impulse);
            if let Some(s) = self.sleep.as_mut() {
                floor_impulse += s.end_step(grains, domain, &self.verlet, gravity, dt);
            }
            return Ok(StepStats { collisions: 0, max_overlap, iterations: 0, floor_impulse });
        }
        if let Some(rest) = self.resting.as_mut() {
            // 1. warm start (the resting module's step 1)
            let sleep = self.sleep.as_ref();
            rest.begin(&self.contacts, grains, gravity, dt, |i| sleep.is_some_and(|s| s.is_asleep(i)), true);
        }
        if self.cap_per_contact == 0 {
            self.cap_per_contact = collision_cap_per_contact(grains, domain);
        }
        let limit = self.cap_per_contact * (self.contacts.len() as u64) + 10_000;
        // 2. impacts by the paper's rules; with the resting solver only those faster than
        // its impact speed and not load-bearing (a load-bearing contact never collides: the
        // sweeps skip it)
        let impacts = Impacts {
            contacts: &self.contacts,
            motion: Motion {
                vel: grains.vel.as_mut_ptr(),
                last: grains.last_collision.as_mut_ptr(),
                count: grains.collisions.as_mut_ptr(),
                mass: grains.mass.as_ptr(),
            },
            restitution: self.restitution,
            step,
            impact_speed: self.resting.as_ref().map(|rest| &rest.impact_speed[..]),
            sleep: self.sleep.as_mut().map(Sleep::sleepers),
            floor: floor::<D>(),
        };
        let out = self.slabs.run(&impacts, n, &self.adj_start, &self.adj, 1, u64::MAX, limit);
        if let Some(s) = self.sleep.as_mut() {
            for woken in self.slabs.woken() {
                s.woken_in_sweeps(woken);
            }
        }
        let (collisions, mut sweeps) = (out.tally.collisions, out.sweeps);
        let mut floor_impulse = out.tally.floor_impulse;
        if out.exceeded {
            return Err(CollisionError::SweepsDidNotConverge {
                step,
                sweeps,
                collisions,
                limit,
                safe_dt: safe_dt(0.5),
            });
        }
        if let Some(rest) = self.resting.as_mut() {
            // 3. the resting solve, 4. position correction and the impulses kept
            rest.solve(&self.contacts, &mut grains.vel, &mut self.slabs, n, &self.adj_start, &self.adj, gravity * dt);
            rest.finish(&self.contacts, grains, domain);
            sweeps += rest.stats.sweeps;
            floor_impulse += rest.floor_impulse;
        } else if let Some(depth) = self.relief {
            // the overlap relief (M29), after the impacts, before sleeping reads the state
            self.relieved += self.relieve(depth, grains, domain);
        }
        if let Some(s) = self.sleep.as_mut() {
            floor_impulse += s.end_step(grains, domain, &self.verlet, gravity, dt);
        }
        Ok(StepStats { collisions, max_overlap, iterations: sweeps, floor_impulse })
    }
}

impl<const D: usize> TimeOfContact<D> {
    /// Checkpoint: the Verlet list is the only state carried between steps (contacts,
    /// adjacency, worklists and marks are rebuilt or reset every step).
    pub(crate) fn save_state(&self, e: &mut crate::persist::Encoder) {
        self.verlet.save_state(e);
        if let Some(s) = &self.sleep {
            s.save_state(e);
        }
        if let Some(r) = &self.resting {
            r.save_state(e);
        }
    }
    pub(crate) fn load_state(
        &mut self,
        d: &mut crate::persist::Decoder<'_>,
    ) -> Result<(), crate::persist::DecodeError> {
        self.verlet.load_state(d)?;
        if let Some(s) = self.sleep.as_mut() {
            s.load_state(d, self.verlet.pairs().len())?;
        }
        if let Some(r) = self.resting.as_mut() {
            r.load_state::<D>(d)?;
        }
        Ok(())
    }
}
