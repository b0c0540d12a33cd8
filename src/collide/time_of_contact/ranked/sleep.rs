//! Sleeping across ranks (`docs/model.md` §16.7): the rules of [`super::super::sleep`] on each
//! rank's own grains, the same bits on any number of ranks.
//!
//! - The sleep flag and the slow steps travel with a grain: by id across each exchange
//!   ([`RankSleep::carry`], [`RankSleep::restore`]), and to the ranks that hold it as a ghost
//!   after each exchange and with each refresh (`comm::toc`).
//! - In the sweeps a sleeper struck awake, or an awake grain reflected off sleepers, changes
//!   state; the phase records carry the flag, the slow steps and the hits
//!   ([`super::face::Flags`]), and a sleeper woken without a collision goes as a write-only
//!   record.
//! - At the end of a step each rank decides for its own grains, as one process does: the
//!   weight of the grains that sat out the flight goes to the floor, slow counters, the gas
//!   wake test, and every [`SUPPORT_EVERY`] steps the support pass — after a refresh of the
//!   ghosts' flags, since the sweeps of another rank may have woken one — and the grains that
//!   fall asleep. The floor's share is summed slab by slab, in id order within a slab.

use super::super::sleep::{SUPPORT_EVERY, SleepConfig, Sleepers, mark_supported};
use super::face::Flags;
use super::{PhaseLink, RankSweeps};
use crate::domain::Domain;
use crate::grains::Grains;

/// Bytes of a grain's sleep state keyed by id: id, flag, slow steps.
pub const SLEEP_LEN: usize = 12;

/// One rank's sleep state, per slot (owned grains, then ghosts).
#[derive(Clone, Debug)]
pub(super) struct RankSleep {
    pub(super) cfg: SleepConfig,
    pub(super) asleep: Vec<u8>,
    pub(super) slow: Vec<u32>,
    hits: Vec<u32>,
    supported: Vec<u8>,
    /// Steps since the last support pass (the same on every rank).
    pub(super) since_support: u32,
    /// Per owned grain: asleep at this step's flight (it sat it out).
    sat_out: Vec<u8>,
    /// Sleep states by id to restore after an exchange (or from a checkpoint).
    carried: Vec<(u32, u8, u32)>,
    /// Per slab of this rank, the last step's floor impulse of the sleepers.
    pub(super) floor: Vec<f64>,
}

impl RankSleep {
    pub(super) fn new(cfg: SleepConfig) -> Self {
        Self {
            cfg,
            asleep: Vec::new(),
            slow: Vec::new(),
            hits: Vec::new(),
            supported: Vec::new(),
            since_support: 0,
            sat_out: Vec::new(),
            carried: Vec::new(),
            floor: Vec::new(),
        }
    }

    /// The per-slot arrays for `n` grains (new slots awake).
    pub(super) fn fit(&mut self, n: usize) {
        self.asleep.resize(n, 0);
        self.slow.resize(n, 0);
        self.hits.resize(n, 0);
        self.supported.resize(n, 0);
    }

    /// Before an exchange renumbers the grains (slots `id`): every grain's state by id (a
    /// migrant was a ghost here before it crossed).
    pub(super) fn carry(&mut self, id: &[u32]) {
        for (s, &g) in id.iter().enumerate().take(self.asleep.len()) {
            self.carried.push((g, self.asleep[s], self.slow[s]));
        }
    }

    /// After an exchange: the carried states by id (`slot_of`: each id's slot); the ghosts
    /// take their owners' next (the flag exchange of `comm::toc`).
    pub(super) fn restore(&mut self, n: usize, slot_of: &[u32]) {
        self.asleep.clear();
        self.slow.clear();
        self.fit(n);
        for (g, a, w) in self.carried.drain(..) {
            if let Some(&s) = slot_of.get(g as usize).filter(|&&s| (s as usize) < n) {
                self.asleep[s as usize] = a;
                self.slow[s as usize] = w;
            }
        }
    }

    /// The flags the sweeps' kernel reads and writes, marking woken sleepers in `dirty`.
    pub(super) fn sleepers(&mut self, dirty: *mut u8) -> Sleepers {
        Sleepers {
            asleep: self.asleep.as_mut_ptr(),
            slow: self.slow.as_mut_ptr(),
            hits: self.hits.as_mut_ptr(),
            wake_speed: self.cfg.wake_speed,
            dirty: Some(dirty),
        }
    }

    /// The state the phase records carry.
    pub(super) fn flags(&mut self) -> Flags {
        Flags { asleep: self.asleep.as_mut_ptr(), slow: self.slow.as_mut_ptr(), hits: self.hits.as_mut_ptr() }
    }

    /// At the flight: which of the `owned` grains sit it out.
    pub(super) fn mark_flight(&mut self, owned: usize) {
        self.sat_out.clear();
        self.sat_out.extend_from_slice(&self.asleep[..owned]);
    }

    /// The owned grains' states by id ([`SLEEP_LEN`] bytes each).
    pub(super) fn records(&self, id: &[u32], owned: usize, out: &mut Vec<u8>) {
        for s in 0..owned {
            out.extend_from_slice(&id[s].to_le_bytes());
            out.extend_from_slice(&u32::from(self.asleep[s]).to_le_bytes());
            out.extend_from_slice(&self.slow[s].to_le_bytes());
        }
    }

    /// A checkpoint's state of grain `g` (restored at the first exchange).
    pub(super) fn resume(&mut self, g: u32, asleep: u8, slow: u32, since_support: u32) {
        self.carried.push((g, asleep, slow));
        self.since_support = since_support;
    }
}

impl<const D: usize> RankSweeps<D> {
    /// The `owned` grains' sleep states by id ([`SLEEP_LEN`] bytes each) into `out`; returns
    /// the steps since the last support pass (0 without sleeping).
    pub fn sleep_records(&self, grains: &Grains<D>, owned: usize, out: &mut Vec<u8>) -> u32 {
        let Some(s) = self.sleep.as_ref() else { return 0 };
        s.records(&grains.id, owned, out);
        s.since_support
    }

    /// A grain's sleep state by id, held from the first exchange on (the settler's, or a
    /// checkpoint's), and the steps since the last support pass.
    pub fn resume_sleep(&mut self, id: u32, asleep: u8, slow: u32, since_support: u32) {
        if let Some(s) = self.sleep.as_mut() {
            s.resume(id, asleep.min(1), slow, since_support);
        }
    }

    /// The end of a step with sleeping (after the sweeps): the floor's share of the sleepers,
    /// the slow counters and wakes, and every [`SUPPORT_EVERY`] steps the support pass and the
    /// grains that fall asleep ([`super::super::sleep::Sleep::update`], on the owned grains).
    pub(super) fn end_sleep<L: PhaseLink>(
        &mut self,
        grains: &mut Grains<D>,
        domain: &Domain<D>,
        gravity: f64,
        dt: f64,
        link: &mut L,
    ) -> Result<(), L::Error> {
        let Some(s) = self.sleep.as_mut() else { return Ok(()) };
        let owned = self.up_sent.len();
        let (lo, hi) = (self.mine.start as usize, self.mine.end as usize);
        let up = D - 1;
        let slab_of = |i: usize| self.slab[i] as usize - lo;
        // the weight of the grains that sat out the flight, as the bed rigid: to the floor
        s.floor.clear();
        s.floor.resize(hi - lo, 0.0);
        for i in (0..owned).filter(|&i| s.sat_out[i] != 0) {
            s.floor[slab_of(i)] += grains.mass[i] * (gravity - grains.accel[i][up]) * dt;
        }
        let rest = s.cfg.rest_speed_at(gravity, dt);
        let slow_steps = s.cfg.slow_steps(dt);
        let (speed2, wake_a2) = (rest * rest, (s.cfg.wake_accel * gravity).powi(2));
        s.hits.fill(0);
        s.since_support += 1;
        if s.since_support < SUPPORT_EVERY {
            for i in 0..owned {
                if s.sat_out[i] == 0 {
                    s.slow[i] = if grains.vel[i].norm_squared() < speed2 { s.slow[i].saturating_add(1) } else { 0 };
                } else if s.asleep[i] != 0 && grains.accel[i].norm_squared() > wake_a2 {
                    s.asleep[i] = 0;
                    s.slow[i] = 0;
                }
            }
            return Ok(());
        }
        s.since_support = 0;
        // the ghosts' flags after every rank's sweeps
        let [down, up_buf, from_below, from_above] = &mut self.bufs;
        down.clear();
        up_buf.clear();
        down.extend(self.to_below.iter().map(|&g| s.asleep[g as usize]));
        for g in 0..owned {
            if self.up_sent[g] {
                up_buf.push(s.asleep[g]);
            }
        }
        link.shift(down, up_buf, from_below, from_above)?;
        let ghosts_below = self.above.start - owned;
        if from_below.len() != ghosts_below && !from_below.is_empty() || from_below.iter().any(|&a| a > 1) {
            return Err(link.malformed(false));
        }
        if from_above.len() != self.above.len() && !from_above.is_empty() || from_above.iter().any(|&a| a > 1) {
            return Err(link.malformed(true));
        }
        s.asleep[owned..owned + from_below.len()].copy_from_slice(from_below);
        s.asleep[self.above.start..self.above.start + from_above.len()].copy_from_slice(from_above);
        // support: the floor, or a touching sleeper below
        mark_supported(&self.pairs, &s.asleep, grains, domain, &mut s.supported);
        for i in 0..owned {
            let lifted = grains.accel[i].norm_squared() > wake_a2;
            if s.asleep[i] != 0 {
                if lifted || s.supported[i] == 0 {
                    s.asleep[i] = 0;
                    s.slow[i] = 0;
                }
                continue;
            }
            s.slow[i] = if grains.vel[i].norm_squared() < speed2 { s.slow[i].saturating_add(1) } else { 0 };
            if s.slow[i] >= slow_steps && s.supported[i] != 0 && !lifted {
                s.asleep[i] = 1;
                // stopped by its support, hence by the floor: the momentum goes there
                s.floor[slab_of(i)] -= grains.mass[i] * grains.vel[i][up];
                grains.vel[i].fill(0.0);
            }
        }
        Ok(())
    }
}
