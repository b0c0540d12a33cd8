//! One coupled step of the soft-sphere backend: velocity-Verlet sub-steps (`docs/model.md`
//! §11) of `h = dt / ⌈dt / h_max⌉`, each a force pass over the blocks of grains (the kernels of
//! [`super::kernel`]) between two half-kicks, with the overlap and finiteness checks.

use super::kernel::{BlockOut, Shared, for_blocks};
use super::law::NormalLaw;
use super::spin::Spin;
use super::{ContactLaw, Friction, SoftSphere};
use crate::collide::{CollisionError, StepStats};
use crate::domain::Domain;
use crate::grains::Grains;
use crate::space::Vector;

impl<const D: usize> SoftSphere<D> {
    pub(super) fn shared<'a>(
        &'a mut self,
        grains: &'a mut Grains<D>,
        domain: &'a Domain<D>,
        gravity: f64,
    ) -> Shared<'a, D> {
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
            owner: self.list.owner.as_ptr(),
            keep: self.list.keep.as_mut_ptr(),
            damp: self.list.damp.as_mut_ptr(),
            wall_damp: self.wall_damp.as_mut_ptr(),
            calib: &self.calib,
            touch: self.list.touch.as_ptr(),
            touch_new: self.list.touch_new.as_mut_ptr(),
            wall_touch: self.wall_touch.as_ptr(),
            wall_touch_new: self.wall_touch_new.as_mut_ptr(),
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
            lim2: 0.25 * self.cfg.skin * self.cfg.skin,
        }
    }

    /// Force pass over all blocks: even blocks, then odd blocks.
    ///
    /// With `start = Some((kick, drift))` the sub-step's first half-kick and drift run inside
    /// the even pass: even block `b` moves blocks `b` and `b + 1` (every grain is moved by one
    /// even block) and then computes its forces, which read only those two blocks. Whether a
    /// grain moved half a skin is known only once every block has drifted, so if one has, the
    /// pass is run again on the rebuilt list from the same contact flags (the pass writes its
    /// flags beside the last pass's and they are swapped only when it is complete), with the
    /// forces zeroed and without the motion, which is done: the result is that of a separate
    /// motion pass, a rebuild and the force pass. `start` moves the grains, so the `Ok` value
    /// is the motion of `start` (if any) merged with that of `then`.
    ///
    /// With `then = Some((kick, drift))` the motion of the next half-kick (and drift) is fused
    /// into the odd pass: once odd block `b` is done, blocks `b` and `b + 1` (and block 0 for
    /// `b = 1`) have all their forces, and nothing else running reads them, so they are kicked
    /// while still in cache.
    pub(super) fn forces<L: NormalLaw, const FR: bool, const P: bool>(
        &mut self,
        grains: &mut Grains<D>,
        domain: &Domain<D>,
        gravity: f64,
        h: f64,
        mut start: Option<(f64, f64)>,
        then: Option<(f64, f64)>,
    ) -> BlockOut<D> {
        let mut moved = BlockOut::<D>::default();
        loop {
            self.list.size_touch_new();
            self.wall_touch_new.resize(grains.len(), 0);
            let mut outs = std::mem::take(&mut self.outs);
            let nb = outs.len();
            {
                let sh = self.shared(grains, domain, gravity);
                for_blocks(&mut outs, Some(0), |b, o| {
                    *o = BlockOut::default();
                    if let Some((kick, drift)) = start {
                        for k in b..(b + 2).min(nb) {
                            // SAFETY: even block b moves blocks b and b + 1, which no other even
                            // block reads or writes.
                            *o = o.merge_motion(unsafe { sh.motion_any::<FR, P>(k, kick, drift) });
                        }
                    }
                    // SAFETY: block b writes grains [blocks[b], blocks[b+2]) and its own pairs;
                    // blocks of one parity are two apart, so their write ranges are disjoint.
                    unsafe { sh.pair_forces::<L, FR, P>(b, h, o) };
                });
            }
            if start.is_some() {
                for o in &mut outs {
                    moved = moved.merge_motion(*o);
                    (o.far, o.probe) = (false, 0.0);
                }
            }
            self.outs = outs;
            if start.is_some() {
                if moved.far {
                    // the list was stale: forces from scratch on the rebuilt list
                    self.force.iter_mut().for_each(|f| *f = Vector::zeros());
                    self.torque.iter_mut().for_each(|t| *t = Spin::zeros());
                    self.rebuild(grains, domain, false);
                    moved.far = false;
                    start = None;
                    continue;
                }
            }
            break;
        }
        let mut outs = std::mem::take(&mut self.outs);
        let nb = outs.len();
        {
            let sh = self.shared(grains, domain, gravity);
            for_blocks(&mut outs, Some(1), |b, o| {
                *o = BlockOut::default();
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
            if nb == 1 {
                if let Some((kick, drift)) = then {
                    // SAFETY: the only block, on this thread.
                    outs[0] = outs[0].merge_motion(unsafe { sh.motion_any::<FR, P>(0, kick, drift) });
                }
            }
        }
        self.list.swap_touch();
        std::mem::swap(&mut self.wall_touch, &mut self.wall_touch_new);
        let mut total = moved;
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
        total
    }

    /// Kick by `kick`, then (if `drift > 0`) predict, drift and zero the forces, all blocks.
    pub(super) fn motion<const FR: bool, const P: bool>(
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
        total
    }

    pub(super) fn run<L: NormalLaw, const FR: bool, const P: bool>(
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
        // The first half-kick and drift: inside the first force pass, or (with friction, whose
        // tangential springs the pass updates in place, so that it could not be run again) a
        // pass of its own.
        let fused = !FR;
        let mut m = if fused { BlockOut::default() } else { self.motion::<FR, P>(grains, domain, gravity, 0.5 * h, h) };
        for s in 0..n_sub {
            let start = (fused && s == 0).then_some((0.5 * h, h));
            if start.is_none() && m.far {
                self.rebuild(grains, domain, false);
            }
            let then = if s + 1 == n_sub { (0.5 * h, 0.0) } else { (h, h) };
            let out = self.forces::<L, FR, P>(grains, domain, gravity, h, start, Some(then));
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
        // the step's last kick has no drift: its sum of the velocities probes the whole step
        if !m.probe.is_finite() {
            return Err(self.non_finite(grains, step));
        }
        Ok(StepStats { collisions: contacts, max_overlap, iterations: n_sub, floor_impulse })
    }

    pub(super) fn non_finite(&mut self, grains: &Grains<D>, step: u64) -> CollisionError {
        self.ready = false;
        let (grain, field) = grains.first_non_finite().unwrap_or((0, "velocity"));
        CollisionError::NonFinite { step, grain, field }
    }
}

/// `⌈dt / h⌉`, at least 1.
pub(super) fn substeps_of(dt: f64, h: f64) -> u64 {
    ((dt / h) * (1.0 - 1e-12)).ceil().max(1.0) as u64
}
