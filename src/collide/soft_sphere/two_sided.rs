//! Soft-sphere contacts evaluated from both sides of every pair (`docs/model.md` §16.4): the
//! contact forces on the grains a rank owns, from its owned grains and its ghosts, with the
//! same law, edges and sub-step as [`SoftSphere`], in an order that does not
//! depend on how the grains are split between ranks.
//!
//! Each owned grain `i` has a row: every grain `j` (owned or ghost) within `r_i + r_j + skin`
//! at the last build, in ascending global id, with the pair's contact state (the touch flag
//! and the dashpot prefactor). A pair is computed in its **canonical orientation** — from the
//! grain of lower id `a` to the one of higher id `b`, `d = x_b − x_a` — on both sides (in the
//! row of `a` and in the row of `b`, on one rank or on two), so both sides get the same bits
//! and each applies its own sign (the pass computes it from the owner's side, which gives the
//! canonical bits exactly: `pass`'s docs); each grain sums its row in ascending partner id, then its
//! walls in axis and side order. The force on a grain is then a function of the grains within
//! its reach alone, never of which rank holds them or in which slot: the same bits on any
//! number of ranks. The cost is every pair evaluated twice; the shared-memory backend's half
//! list sums in block order and cannot be split across ranks reproducibly.
//!
//! A grain's force is final once its own row and walls are summed, so the pass moves it there
//! ([`Then`]: the step's closing half-kick, and between two sub-steps the next kick and drift)
//! into second buffers swapped in after the pass; only a step's first half-kick and drift are a
//! pass of their own ([`TwoSided::motion`]).
//!
//! The contact state is keyed by global ids, so it follows a grain that migrates: the rank it
//! leaves packs the grain's row, wall state and predicted velocity ([`TwoSided::pack`]) and
//! the rank it joins reads them ([`TwoSided::arrive`]) before the next build.

use super::law::{Hertz, Linear};
use super::{ContactLaw, SoftSphere, SoftSphereConfig, SoftSphereConfigError, damping_of, substeps_of};
use crate::collide::CollisionError;
use crate::comm::exact::ExactSum;
use crate::domain::Domain;
use crate::grains::Grains;
use crate::neighbors::CellList;
use crate::space::Vector;

/// What a force pass measured on this rank's owned grains.
#[derive(Clone, Copy, Debug, Default)]
pub struct PassOut {
    /// Pairs in contact whose lower-id grain is owned here (each pair counted once over the
    /// ranks), plus wall contacts.
    pub contacts: u64,
    /// Largest overlap over the owned grains' contacts, as a fraction of the smaller diameter.
    pub max_overlap: f64,
}

/// What a motion pass found.
#[derive(Clone, Copy, Debug, Default)]
pub struct Motion {
    /// Some owned grain moved more than half a skin since the last build.
    pub far: bool,
    /// Sum of the owned velocities' components (the finiteness probe; only without drift).
    pub probe: f64,
}

/// The motion fused into a force pass after each owned grain's row (`docs/model.md` §11): the
/// kick `v += kick · a`, `a = F/m + a_gas + g`, then with `drift > 0` the prediction
/// `v̂ = v + ½ drift · a` and the drift `x += drift · v`; without a drift the velocities are
/// probed (their sum's finiteness). A grain's force is final once its own row and walls are
/// summed (no other row adds to it), so it moves there; the pass reads every grain's old
/// numbers, and the moved ones go to a second buffer.
#[derive(Clone, Copy, Debug)]
pub struct Then {
    /// The kick's length: `½h` closing a step, `h` between two sub-steps.
    pub kick: f64,
    /// The drift's length (0: none, the step's last sub-step).
    pub drift: f64,
    /// Gravity (along `−e_{D−1}`).
    pub gravity: f64,
}

/// One entry of a row: the partner's global id, whether the pair touched at the last pass, its
/// dashpot prefactor.
#[derive(Clone, Copy, Debug)]
struct Entry {
    id: u32,
    touch: u8,
    damp: f64,
}

/// A grain's state between builds, keyed by its id: its wall contacts and its row.
#[derive(Clone, Copy, Debug)]
struct Held<const D: usize> {
    id: u32,
    vpred: Vector<D>,
    /// The contact force of the last force pass: between two steps the next step's first
    /// half-kick reads it; between a drift and a force pass it is the spent one, which the
    /// pass replaces.
    force: Vector<D>,
    wall_touch: u8,
    wall_damp: [f64; D],
    entries: (u32, u32),
}

/// The soft-sphere contacts of a rank's owned grains, each pair evaluated from both sides.
#[derive(Clone, Debug)]
pub struct TwoSided<const D: usize> {
    base: SoftSphere<D>,
    min_mass: f64,
    max_radius: f64,
    /// The sub-step the dashpot prefactors are for (NaN: none yet).
    h: f64,
    built: bool,
    /// The floor's impulse on the owned grains, `−F_z h` of each floor contact of each pass,
    /// summed exactly (the grains' split among the ranks must not show in its bits).
    floor: ExactSum,
    /// Rows of the owned grains (slot order, which is ascending id), each ascending in id.
    start: Vec<u32>,
    nbr: Vec<u32>,
    touch: Vec<u8>,
    damp: Vec<f64>,
    /// Per owned grain: the first entry of its row whose partner's id is above its own (it is
    /// the pair's lower id there, and counts the contact).
    upper: Vec<u32>,
    /// The grain numbers a force pass with its motion fused in writes ([`Then`]): the
    /// velocities, and with a drift the positions and predicted velocities, swapped with the
    /// grains' after the pass (which reads the old ones of every grain).
    vel_next: Vec<Vector<D>>,
    pos_next: Vec<Vector<D>>,
    vpred_next: Vec<Vector<D>>,
    /// Per owned grain: bit `2 axis + side` if it touched that wall at the last pass.
    wall_touch: Vec<u8>,
    wall_damp: Vec<[f64; D]>,
    ref_pos: Vec<Vector<D>>,
    force: Vec<Vector<D>>,
    /// Per local grain (owned, then ghosts).
    vpred: Vec<Vector<D>>,
    inv_mass: Vec<f64>,
    /// The state of the owned grains at the last build and of the grains that arrived since,
    /// each ascending in id.
    held: Vec<Held<D>>,
    arrived: Vec<Held<D>>,
    pool: Vec<Entry>,
    arrived_pool: Vec<Entry>,
    cells: CellList<D>,
    pairs: Vec<[u32; 2]>,
    next: Vec<u32>,
    /// Per owned grain (CSR over `wall_start`): the walls `2 axis + side` it was within a skin
    /// of at the build, the only ones it can touch before the next.
    walls: Vec<u8>,
    wall_start: Vec<u32>,
    /// The entries of a row kept by the candidate test (scratch of the force pass).
    keep: Vec<u32>,
}

impl<const D: usize> TwoSided<D> {
    /// Validate `cfg` for grains of smallest mass `min_mass` and largest radius `max_radius`
    /// (over every rank: they set the sub-step and the ghost range). Friction is refused: its
    /// spins and springs are not carried across ranks yet.
    pub fn try_new(cfg: SoftSphereConfig, min_mass: f64, max_radius: f64) -> Result<Self, SoftSphereConfigError> {
        if cfg.friction.is_some() {
            return Err(SoftSphereConfigError::NotAcrossRanks { what: "friction" });
        }
        if !(min_mass > 0.0 && max_radius > 0.0 && min_mass.is_finite() && max_radius.is_finite()) {
            return Err(SoftSphereConfigError::Invalid {
                field: "grains",
                value: min_mass.min(max_radius),
                expected: "a positive, finite smallest mass and largest radius",
            });
        }
        Ok(Self {
            base: SoftSphere::try_new(cfg)?,
            min_mass,
            max_radius,
            h: f64::NAN,
            built: false,
            floor: ExactSum::new(),
            start: vec![0],
            nbr: Vec::new(),
            touch: Vec::new(),
            damp: Vec::new(),
            upper: Vec::new(),
            vel_next: Vec::new(),
            pos_next: Vec::new(),
            vpred_next: Vec::new(),
            wall_touch: Vec::new(),
            wall_damp: Vec::new(),
            ref_pos: Vec::new(),
            force: Vec::new(),
            vpred: Vec::new(),
            inv_mass: Vec::new(),
            held: Vec::new(),
            arrived: Vec::new(),
            pool: Vec::new(),
            arrived_pool: Vec::new(),
            cells: CellList::new(),
            pairs: Vec::new(),
            next: Vec::new(),
            walls: Vec::new(),
            wall_start: vec![0],
            keep: Vec::new(),
        })
    }

    /// The reach of a row: `2 r_max + skin`, the range the ghosts must cover.
    pub fn range(&self) -> f64 {
        2.0 * self.max_radius + self.base.cfg.skin
    }

    /// The floor's impulse on the owned grains over the passes since it was last cleared: each
    /// floor contact's `−F_z h`, summed exactly (`docs/model.md` §16, "Boxes").
    pub fn floor_impulse(&mut self) -> &mut ExactSum {
        &mut self.floor
    }

    /// Whether the rows have been built (the first step builds them).
    pub fn is_built(&self) -> bool {
        self.built
    }

    /// Sub-steps of a step `dt` and their length (as [`SoftSphere`]).
    pub fn substeps(&self, dt: f64) -> (u64, f64) {
        let n = substeps_of(dt, self.base.substep_for(self.min_mass));
        (n, dt / n as f64)
    }

    /// The predicted velocities of the local grains (the ghosts' are received from their owners
    /// before each pass).
    pub fn vpred_mut(&mut self) -> &mut [Vector<D>] {
        &mut self.vpred
    }

    /// The overlap limit of the configuration.
    pub fn overlap_limit(&self) -> f64 {
        self.base.cfg.overlap_limit
    }

    /// The refusal of a step whose largest overlap `overlap` crossed the limit (as the
    /// shared-memory backend words it).
    pub fn overlap_error(&self, step: u64, overlap: f64) -> CollisionError {
        let cfg = &self.base.cfg;
        let ratio = overlap / (0.5 * cfg.overlap_limit);
        let power = if matches!(cfg.law, ContactLaw::Hertz { .. }) { 2.5 } else { 2.0 };
        CollisionError::SoftOverlap {
            step,
            overlap,
            limit: cfg.overlap_limit,
            stiffness: cfg.stiffness,
            safe_stiffness: cfg.stiffness * ratio.powf(power),
        }
    }

    /// Set the sub-step `h`: the dashpot prefactors of the pairs and walls not in contact
    /// follow it (all of them with the linear law, whose prefactor depends on `h` alone).
    pub fn set_substep(&mut self, g: &Grains<D>, h: f64) {
        if h == self.h {
            return;
        }
        self.h = h;
        let hertz = matches!(self.base.cfg.law, ContactLaw::Hertz { .. });
        let owned = self.wall_touch.len();
        for i in 0..owned {
            for e in self.start[i] as usize..self.start[i + 1] as usize {
                if !(hertz && self.touch[e] != 0) {
                    let j = self.nbr[e] as usize;
                    self.damp[e] = self.pair_damp(g.mass[i], g.mass[j]);
                }
            }
            let w = self.prefactor(g.mass[i]);
            for (ax, d) in self.wall_damp[i].iter_mut().enumerate() {
                if !(hertz && self.wall_touch[i] & (3 << (2 * ax)) != 0) {
                    *d = w;
                }
            }
        }
    }

    /// The pair's prefactor: [`Self::prefactor`] at `m* = m_i m_j/(m_i + m_j)`.
    fn pair_damp(&self, mi: f64, mj: f64) -> f64 {
        self.prefactor(mi * mj / (mi + mj))
    }

    /// `c(θ) √(m* k)` at the current sub-step (a wall: `m* = m_i`).
    fn prefactor(&self, me: f64) -> f64 {
        let b = &self.base;
        let k = b.cfg.stiffness;
        damping_of(&b.calib, b.cfg.law, b.damp_coef, k, self.h, me) * (k * me).sqrt()
    }

    /// Append the state of owned grain `i` (about to migrate): its id, predicted velocity,
    /// contact force, wall state and row, little-endian.
    pub fn pack(&self, g: &Grains<D>, i: usize, out: &mut Vec<u8>) {
        out.extend_from_slice(&g.id[i].to_le_bytes());
        for x in self.vpred[i].iter().chain(self.force[i].iter()) {
            out.extend_from_slice(&x.to_le_bytes());
        }
        out.push(self.wall_touch[i]);
        for x in &self.wall_damp[i] {
            out.extend_from_slice(&x.to_le_bytes());
        }
        let (e0, e1) = (self.start[i] as usize, self.start[i + 1] as usize);
        out.extend_from_slice(&((e1 - e0) as u32).to_le_bytes());
        for e in e0..e1 {
            out.extend_from_slice(&g.id[self.nbr[e] as usize].to_le_bytes());
            out.push(self.touch[e]);
            out.extend_from_slice(&self.damp[e].to_le_bytes());
        }
    }

    /// Keep the state of the owned grains (before a migration permutes them), and forget the
    /// arrivals of the last build.
    pub fn hold(&mut self, g: &Grains<D>) {
        let owned = self.wall_touch.len();
        self.held.clear();
        self.pool.clear();
        self.arrived.clear();
        self.arrived_pool.clear();
        for i in 0..owned {
            let e0 = self.pool.len() as u32;
            for e in self.start[i] as usize..self.start[i + 1] as usize {
                let id = g.id[self.nbr[e] as usize];
                self.pool.push(Entry { id, touch: self.touch[e], damp: self.damp[e] });
            }
            self.held.push(Held {
                id: g.id[i],
                vpred: self.vpred[i],
                force: self.force[i],
                wall_touch: self.wall_touch[i],
                wall_damp: self.wall_damp[i],
                entries: (e0, self.pool.len() as u32),
            });
        }
    }

    /// Read the states packed by [`Self::pack`] on a neighbour rank; false if `bytes` is not
    /// a whole number of them.
    pub fn arrive(&mut self, bytes: &[u8]) -> bool {
        let mut c = Cursor(bytes);
        let f64_of = |s: &[u8]| f64::from_le_bytes(s.try_into().expect("8 bytes"));
        let u32_of = |s: &[u8]| u32::from_le_bytes(s.try_into().expect("4 bytes"));
        while !c.0.is_empty() {
            let Some(id) = c.take(4).map(u32_of) else { return false };
            let (mut vpred, mut force) = (Vector::<D>::zeros(), Vector::<D>::zeros());
            for x in vpred.iter_mut().chain(force.iter_mut()) {
                let Some(s) = c.take(8) else { return false };
                *x = f64_of(s);
            }
            let Some(&[wall_touch]) = c.take(1) else { return false };
            let mut wall_damp = [0.0; D];
            for w in &mut wall_damp {
                let Some(s) = c.take(8) else { return false };
                *w = f64_of(s);
            }
            let Some(n) = c.take(4).map(u32_of) else { return false };
            let e0 = self.arrived_pool.len() as u32;
            for _ in 0..n {
                let (Some(pid), Some(&[touch]), Some(d)) = (c.take(4).map(u32_of), c.take(1), c.take(8).map(f64_of))
                else {
                    return false;
                };
                self.arrived_pool.push(Entry { id: pid, touch, damp: d });
            }
            self.arrived.push(Held {
                id,
                vpred,
                force,
                wall_touch,
                wall_damp,
                entries: (e0, self.arrived_pool.len() as u32),
            });
        }
        self.arrived.sort_unstable_by_key(|h| h.id);
        true
    }

    /// Build the rows of `g[..owned]` from the local grains (owned and ghosts), carrying each
    /// grain's, pair's and wall's state over by id from [`Self::hold`] and [`Self::arrive`] —
    /// its contact force too, for a build between two steps (before the gas step's deposit),
    /// where the next step's first half-kick reads it; reset the reference positions.
    pub fn build(&mut self, g: &Grains<D>, owned: usize, domain: &Domain<D>) {
        let n = g.len();
        let skin = self.base.cfg.skin;
        self.inv_mass.clear();
        self.inv_mass.extend(g.mass.iter().map(|m| 1.0 / m));
        self.vpred.resize(n, Vector::zeros());
        self.force.clear();
        self.force.resize(owned, Vector::zeros());
        self.ref_pos.clear();
        self.ref_pos.extend_from_slice(&g.pos[..owned]);
        // candidates within r_i + r_j + skin with at least one owned grain
        self.cells.build(domain, &g.pos, self.range());
        let pairs = &mut self.pairs;
        pairs.clear();
        self.cells.for_each_candidate(domain, |a, b| {
            let (ia, ib) = (a as usize, b as usize);
            if ia >= owned && ib >= owned {
                return;
            }
            let s = g.radius[ia] + g.radius[ib] + skin;
            if domain.delta(&g.pos[ia], &g.pos[ib]).norm_squared() < s * s {
                if ia < owned {
                    pairs.push([a, b]);
                }
                if ib < owned {
                    pairs.push([b, a]);
                }
            }
        });
        self.start.clear();
        self.start.resize(owned + 1, 0);
        for p in self.pairs.iter() {
            self.start[p[0] as usize + 1] += 1;
        }
        for i in 0..owned {
            self.start[i + 1] += self.start[i];
        }
        let m = self.pairs.len();
        self.nbr.clear();
        self.nbr.resize(m, 0);
        // counting sort by row, then each row by partner id
        self.next.clear();
        self.next.extend_from_slice(&self.start[..owned]);
        for p in &self.pairs {
            let r = p[0] as usize;
            self.nbr[self.next[r] as usize] = p[1];
            self.next[r] += 1;
        }
        self.upper.clear();
        for i in 0..owned {
            let row = &mut self.nbr[self.start[i] as usize..self.start[i + 1] as usize];
            row.sort_unstable_by_key(|&j| g.id[j as usize]);
            let up = row.partition_point(|&j| g.id[j as usize] < g.id[i]);
            self.upper.push(self.start[i] + up as u32);
        }
        assert!(self.nbr.iter().all(|&j| (j as usize) < n), "every partner a local grain");
        // the state, by id: the grains held at the last build, else the arrivals, else new
        self.touch.clear();
        self.touch.resize(m, 0);
        self.damp.clear();
        self.damp.resize(m, 0.0);
        self.wall_touch.clear();
        self.wall_touch.resize(owned, 0);
        self.wall_damp.clear();
        self.wall_damp.resize(owned, [0.0; D]);
        let hertz = matches!(self.base.cfg.law, ContactLaw::Hertz { .. });
        let (mut ph, mut pa) = (0usize, 0usize);
        for i in 0..owned {
            let id = g.id[i];
            while ph < self.held.len() && self.held[ph].id < id {
                ph += 1;
            }
            while pa < self.arrived.len() && self.arrived[pa].id < id {
                pa += 1;
            }
            let (src, pool) = if self.held.get(ph).is_some_and(|h| h.id == id) {
                (Some(self.held[ph]), &self.pool)
            } else if self.arrived.get(pa).is_some_and(|h| h.id == id) {
                (Some(self.arrived[pa]), &self.arrived_pool)
            } else {
                (None, &self.pool)
            };
            let w = self.prefactor(g.mass[i]);
            self.wall_damp[i] = [w; D];
            let mut old: &[Entry] = &[];
            if let Some(h) = src {
                self.vpred[i] = h.vpred;
                self.force[i] = h.force;
                self.wall_touch[i] = h.wall_touch;
                for ax in 0..D {
                    if hertz && h.wall_touch & (3 << (2 * ax)) != 0 {
                        self.wall_damp[i][ax] = h.wall_damp[ax];
                    }
                }
                old = &pool[h.entries.0 as usize..h.entries.1 as usize];
            }
            let mut k = 0usize;
            for e in self.start[i] as usize..self.start[i + 1] as usize {
                let j = self.nbr[e] as usize;
                let pid = g.id[j];
                while k < old.len() && old[k].id < pid {
                    k += 1;
                }
                let (touch, kept) = match old.get(k) {
                    Some(o) if o.id == pid => (o.touch, o.damp),
                    _ => (0, f64::NAN),
                };
                self.touch[e] = touch;
                self.damp[e] = if hertz && touch != 0 { kept } else { self.pair_damp(g.mass[i], g.mass[j]) };
            }
        }
        // the wall candidates
        self.walls.clear();
        self.wall_start.clear();
        self.wall_start.push(0);
        for i in 0..owned {
            let (x, r) = (g.pos[i], g.radius[i]);
            for ax in (0..D).filter(|&ax| !domain.periodic[ax]) {
                if x[ax] - r < skin {
                    self.walls.push((2 * ax) as u8);
                }
                if domain.size[ax] - x[ax] - r < skin {
                    self.walls.push((2 * ax + 1) as u8);
                }
            }
            self.wall_start.push(self.walls.len() as u32);
        }
        let longest = (0..owned).map(|i| self.start[i + 1] - self.start[i]).max().unwrap_or(0);
        self.keep.resize(longest as usize, 0);
        self.held.clear();
        self.arrived.clear();
        self.built = true;
    }

    /// Kick the owned grains by `kick` (`a = F/m + accel + g`); with `drift > 0` also predict
    /// the end-of-sub-step velocity `v + ½h a`, drift by `h` and flag a grain that moved half a
    /// skin; without, probe the velocities (`docs/model.md` §11, as [`SoftSphere`]'s motion
    /// kernel). A step's first half-kick and drift: the rest of its motion runs inside the
    /// force passes ([`Then`]).
    pub fn motion(
        &mut self,
        g: &mut Grains<D>,
        owned: usize,
        domain: &Domain<D>,
        gravity: f64,
        kick: f64,
        drift: f64,
    ) -> Motion {
        let mut gv = Vector::<D>::zeros();
        gv[D - 1] = -gravity;
        let half = 0.5 * drift;
        let lim2 = 0.25 * self.base.cfg.skin * self.base.cfg.skin;
        let periodic = domain.periodic.iter().any(|&p| p);
        let (mut far, mut sv) = (false, Vector::<D>::zeros());
        for i in 0..owned {
            let a = self.force[i] * self.inv_mass[i] + g.accel[i] + gv;
            let v = &mut g.vel[i];
            *v += a * kick;
            if drift > 0.0 {
                self.vpred[i] = *v + a * half;
                let x = &mut g.pos[i];
                *x += *v * drift;
                let d2 = if periodic {
                    domain.wrap(x);
                    domain.delta(&self.ref_pos[i], x).norm_squared()
                } else {
                    (*x - self.ref_pos[i]).norm_squared()
                };
                far |= d2 > lim2;
            } else {
                sv += *v;
            }
        }
        Motion { far, probe: sv.sum() }
    }

    /// Set the predicted velocities of the local grains to their velocities (before the force
    /// pass at the initial state).
    pub fn predict_at_rest(&mut self, g: &Grains<D>) {
        self.vpred.clear();
        self.vpred.extend_from_slice(&g.vel);
    }

    /// The contact forces on the owned grains at sub-step `h` (`h = 0`: the initial state,
    /// without edge corrections), from the positions and velocities of the local grains and the
    /// predicted velocities; with `then`, the sub-step's closing kick (and before another
    /// sub-step its first kick and drift) fused in, each grain moved once its row is summed.
    pub fn forces(
        &mut self,
        g: &mut Grains<D>,
        owned: usize,
        domain: &Domain<D>,
        h: f64,
        then: Option<Then>,
    ) -> (PassOut, Motion) {
        let periodic = domain.periodic.iter().any(|&p| p);
        match (self.base.cfg.law, periodic) {
            (ContactLaw::Linear, false) => self.pass::<Linear, false>(g, owned, domain, h, then),
            (ContactLaw::Linear, true) => self.pass::<Linear, true>(g, owned, domain, h, then),
            (ContactLaw::Hertz { .. }, false) => self.pass::<Hertz, false>(g, owned, domain, h, then),
            (ContactLaw::Hertz { .. }, true) => self.pass::<Hertz, true>(g, owned, domain, h, then),
        }
    }
}

mod pass;

/// Reads a message front to back.
struct Cursor<'a>(&'a [u8]);

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let (s, rest) = self.0.split_at_checked(n)?;
        self.0 = rest;
        Some(s)
    }
}
