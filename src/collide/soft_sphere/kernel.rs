//! The soft-sphere force and motion kernels (`docs/model.md` §11): the pair and wall contact
//! forces of one block of grains, and the velocity-Verlet kick and drift.
//!
//! The kernels read and write the grain arrays through [`Shared`], the one type that holds raw
//! pointers: blocks running at the same time write disjoint grains (the even/odd block colouring
//! of [`super::pairs`]), which is what makes its `Sync` sound.

use super::WallForces;
use super::law::{self, NormalLaw};
use super::spin::{Spin, moment, spin_cross};
use crate::domain::Domain;
use crate::space::Vector;

pub(super) use super::blocks::{BlockOut, for_blocks};

/// Raw views of everything the kernels read and write. The kernels are `unsafe`: the caller
/// guarantees that concurrently running blocks touch disjoint grains (see [`pairs`]).
pub(super) struct Shared<'a, const D: usize> {
    pub(super) domain: &'a Domain<D>,
    pub(super) pos: *mut Vector<D>,
    pub(super) vel: *mut Vector<D>,
    pub(super) vpred: *mut Vector<D>,
    pub(super) wpred: *mut Spin,
    pub(super) radius: *const f64,
    pub(super) accel: *const Vector<D>,
    pub(super) inv_mass: *const f64,
    pub(super) inv_inertia: *const f64,
    pub(super) ref_pos: *const Vector<D>,
    pub(super) start: *const u32,
    pub(super) nbr: *const u32,
    /// Per pair: its first grain `i` (the CSR row), for the flat candidate loop.
    pub(super) owner: *const u32,
    /// Per pair: scratch for the pairs kept by the candidate test (block `b` uses its own
    /// pairs' range).
    pub(super) keep: *mut u32,
    pub(super) damp: *mut f64,
    /// Per pair: in contact at the last force pass (read only: the pass writes `touch_new`).
    pub(super) touch: *const u8,
    /// Per pair: in contact at this force pass (swapped with `touch` once the pass is complete,
    /// so that a pass run on a stale list can be run again from the same flags).
    pub(super) touch_new: *mut u8,
    /// Per grain: bit `2 axis + side` set if touching that wall at the last force pass (read
    /// only; this pass writes `wall_touch_new`, swapped with it like `touch`).
    pub(super) wall_touch: *const u8,
    pub(super) wall_touch_new: *mut u8,
    /// Per grain and axis: the wall dashpot prefactor `c(θ_i) √(m_i k)` (Hertz: written at a
    /// contact's start).
    pub(super) wall_damp: *mut [f64; D],
    /// The law's calibrated `c(θ)` (read at a contact's start when the law is `PER_CONTACT`).
    pub(super) calib: &'a law::Calibration,
    pub(super) force: *mut Vector<D>,
    pub(super) torque: *mut Spin,
    pub(super) omega: *mut Spin,
    pub(super) hist: *mut Vector<D>,
    pub(super) wall_hist: *mut [Vector<D>; D],
    pub(super) blocks: &'a [u32],
    pub(super) walls: &'a [u32],
    pub(super) wall_start: &'a [u32],
    pub(super) k: f64,
    pub(super) kappa: f64,
    pub(super) mu: f64,
    pub(super) gravity: Vector<D>,
    /// `(skin/2)²`.
    pub(super) lim2: f64,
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
    /// The dashpot uses the predicted velocities `vpred`. The first evaluation of a contact
    /// applies [`NormalLaw::start_force`] and the first evaluation after its end adds
    /// [`NormalLaw::end_force`]. The edges are recognised by the touch flags, and the edge time
    /// within the drift comes from the overlaps before and after it
    /// (`τ/h = δ_in/(δ_in − δ_out)`). With a `PER_CONTACT` law (Hertz) the contact's dashpot
    /// prefactor is set at its start from the approach speed over the drift,
    /// `w = (δ − δ_prev)/h` ([`Self::contact_damp`]).
    #[inline(always)]
    pub(super) unsafe fn pair_forces<L: NormalLaw, const FR: bool, const P: bool>(
        &self,
        b: usize,
        h: f64,
        out: &mut BlockOut<D>,
    ) {
        let (lo, hi) = (self.blocks[b] as usize, self.blocks[b + 1] as usize);
        let mut contacts = 0u64;
        let mut max_ov = 0.0f64;
        let mut wall: WallForces<D> = [[Vector::zeros(); 2]; D];
        let dom = self.domain;
        // The arrays as locals: the kernels write through raw pointers, which could alias the
        // fields of `self` as far as the compiler knows (it would reload them after every store).
        let pos_ = self.pos;
        let vel_ = self.vel;
        let vpred_ = self.vpred;
        let radius_ = self.radius;
        let owner_ = self.owner;
        let nbr_ = self.nbr;
        let keep_ = self.keep;
        let touch_ = self.touch;
        let touch_new_ = self.touch_new;
        let damp_ = self.damp;
        let force_ = self.force;
        let hist_ = self.hist;
        let inv_mass_ = self.inv_mass;
        let omega_ = self.omega;
        let wpred_ = self.wpred;
        let torque_ = self.torque;
        let wall_touch_ = self.wall_touch;
        let wall_touch_new_ = self.wall_touch_new;
        let wall_damp_ = self.wall_damp;
        let wall_hist_ = self.wall_hist;
        // Edge treatment: the touch flags record which contacts were active at the previous
        // force pass, so the first and the first-after-last evaluation of a contact are
        // recognised exactly (not from round-off-prone back-drifted positions).
        let edge = h > 0.0;
        unsafe {
            // 1. The candidate test, branch-free over the block's pairs in list order: keep
            // the pairs that overlap or were in contact (their end is due). About half the
            // candidates touch, so a branch here mispredicts at random.
            let (q0, q1) = (*self.start.add(lo) as usize, *self.start.add(hi) as usize);
            let keep = keep_.add(q0);
            let mut m = 0usize;
            for p in q0..q1 {
                let i = *owner_.add(p) as usize;
                let j = *nbr_.add(p) as usize;
                let (xi, xj) = (*pos_.add(i), *pos_.add(j));
                let d = if P { dom.delta(&xi, &xj) } else { xj - xi };
                let s = *radius_.add(i) + *radius_.add(j);
                let now = (d.norm_squared() < s * s) as u8;
                *touch_new_.add(p) = now;
                // the flags are 0 or 1 (checked when a checkpoint is loaded)
                let on = now | *touch_.add(p);
                *keep.add(m) = p as u32;
                m += on as usize;
                if FR && on == 0 {
                    *hist_.add(p) = Vector::zeros();
                }
            }
            // 2. The contacts under way, in list order. A contact's first evaluation (its start
            // edge) and the contacts that ended during the drift need the velocities over the
            // drift and (Hertz) set their own dashpot: they are set aside in `keep[..ns]` (the
            // entries already read) for step 3, so that this loop makes no call (a call would
            // make every live register be saved around it).
            let mut ns = 0usize;
            for k in 0..m {
                let p = *keep.add(k) as usize;
                let i = *owner_.add(p) as usize;
                let j = *nbr_.add(p) as usize;
                let xi = *pos_.add(i);
                let xj = *pos_.add(j);
                let d = if P { dom.delta(&xi, &xj) } else { xj - xi };
                let (ri, rj) = (*radius_.add(i), *radius_.add(j));
                let s = ri + rj;
                let d2 = d.norm_squared();
                if d2 >= s * s || (edge && *touch_.add(p) == 0) {
                    *keep.add(ns) = p as u32;
                    ns += 1;
                    continue;
                }
                // 1/|d| = |d| · (1/|d|²): the division runs beside the square root, not after it
                let dist = d2.sqrt();
                // (coincident centres: a branch that is never taken, not a select on every contact)
                let n = if d2 > 0.0 { d * (dist * (1.0 / d2)) } else { coincident::<D>() };
                let ov = s - dist;
                // max of δ / (2 min(r_i, r_j)), with the division only for a new maximum (the
                // radii are finite: a plain comparison, not `f64::min`'s NaN handling)
                let dmin = 2.0 * if ri < rj { ri } else { rj };
                if ov > max_ov * dmin {
                    max_ov = ov / dmin;
                }
                let vi = *vpred_.add(i);
                let vr = *vpred_.add(j) - vi;
                let u = -vr.dot(&n);
                let damp = *damp_.add(p);
                let nf = L::eval(self.k, damp, ov, u);
                let mut f = n * nf.force; // on j
                if FR {
                    f -= self.pair_friction(p, i, j, ri, rj, ov, &n, &vr, &nf, damp, h);
                }
                *force_.add(i) -= f;
                *force_.add(j) += f;
            }
            contacts += (m - ns) as u64;
            // 3. The contacts set aside, in list order.
            for k in 0..ns {
                let p = *keep.add(k) as usize;
                contacts += self.pair_edge::<L, FR, P>(p, h, &mut max_ov) as u64;
            }
            // Walls: smooth (or frictional) planes of infinite mass; only the (grain, wall)
            // entries of the grains that were within a skin of that wall at the list build can
            // touch (entry `8 i + 2 axis + side`).
            let (w0, w1) = (self.wall_start[b] as usize, self.wall_start[b + 1] as usize);
            // a grain without a wall entry touches no wall
            std::ptr::write_bytes(wall_touch_new_.add(lo), 0, hi - lo);
            for &e in &self.walls[w0..w1] {
                let i = (e >> 3) as usize;
                let (ax, side) = ((e as usize & 7) >> 1, e as usize & 1);
                let xi = *pos_.add(i);
                let ri = *radius_.add(i);
                let ov = if side == 0 { ri - xi[ax] } else { xi[ax] + ri - dom.size[ax] };
                let sign = if side == 0 { -1.0 } else { 1.0 };
                let bit = 1u8 << (2 * ax + side);
                if ov <= 0.0 {
                    // One history per axis: forget it when neither wall of the axis touches (a
                    // grain is smaller than the box).
                    let other = if side == 0 { xi[ax] + ri - dom.size[ax] } else { ri - xi[ax] };
                    if FR && other <= 0.0 {
                        (*wall_hist_.add(i))[ax] = Vector::zeros();
                    }
                    if *wall_touch_.add(i) & bit != 0 {
                        if edge {
                            let n = unit::<D>(ax) * sign;
                            let u = (*vel_.add(i)).dot(&n);
                            let f = n * self.end::<L>((*wall_damp_.add(i))[ax], ov, ov - h * u, u, h);
                            *force_.add(i) -= f;
                            wall[ax][side] += f;
                        }
                    }
                    continue;
                }
                let vi = *vpred_.add(i);
                let n = unit::<D>(ax) * sign; // towards the wall
                max_ov = max_ov.max(ov / (2.0 * ri));
                contacts += 1;
                let u = vi.dot(&n);
                *wall_touch_new_.add(i) |= bit;
                let (nf, damp) = self.normal::<L>(
                    &raw mut (*wall_damp_.add(i))[ax],
                    *wall_touch_.add(i) & bit == 0 && edge,
                    ov,
                    u,
                    h,
                    || ov - h * (*vel_.add(i)).dot(&n),
                    || *inv_mass_.add(i),
                );
                let mut f = n * nf.force; // on the wall
                if FR {
                    let slip = -*vel_.add(i) - spin_cross::<D>(&(*omega_.add(i) * ri), &n);
                    let slip_pred = -vi - spin_cross::<D>(&(*wpred_.add(i) * ri), &n);
                    let ft = self.friction(&mut (*wall_hist_.add(i))[ax], &n, &slip, &slip_pred, &nf, damp, h);
                    f -= ft;
                    *torque_.add(i) += moment::<D>(&(n * ri), &ft);
                }
                *force_.add(i) -= f;
                wall[ax][side] += f;
            }
        }
        out.contacts = contacts;
        out.max_overlap = max_ov;
        out.wall = wall;
    }

    /// The normal force of a contact (pair or wall) at overlap `ov` and approach speed `u`
    /// (from the predicted velocities), and its dashpot prefactor `*damp`:
    /// [`NormalLaw::eval`], or at its first evaluation (`start`) [`NormalLaw::start_force`]
    /// with the overlap at the start of the drift `δ_prev = min(ov_before(), 0)`; a
    /// `PER_CONTACT` law (Hertz) then first sets `*damp` from the impact speed
    /// ([`Self::contact_damp`], `1/m* = m_inv()`).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    unsafe fn normal<L: NormalLaw>(
        &self,
        damp: *mut f64,
        start: bool,
        ov: f64,
        u: f64,
        h: f64,
        ov_before: impl FnOnce() -> f64,
        m_inv: impl FnOnce() -> f64,
    ) -> (law::NormalForce, f64) {
        unsafe {
            let mut c = *damp;
            let mut nf = L::eval(self.k, c, ov, u);
            if start {
                // First evaluation of a contact: it stands for [t0, t + h/2].
                let ov_prev = ov_before().min(0.0);
                if L::PER_CONTACT {
                    c = self.contact_damp::<L>(m_inv(), ov, ov_prev, h);
                    *damp = c;
                    nf = L::eval(self.k, c, ov, u);
                }
                nf.force = L::start_force(self.k, c, ov, ov_prev, u, h);
            }
            (nf, c)
        }
    }

    /// The first evaluation after a contact's end (pair or wall; `ov ≤ 0`): the edge
    /// correction [`NormalLaw::end_force`] with the overlap at the start of the drift
    /// `δ_prev = max(ov_before, 0)` and the approach speed over the drift `u`.
    #[inline(always)]
    fn end<L: NormalLaw>(&self, damp: f64, ov: f64, ov_before: f64, u: f64, h: f64) -> f64 {
        L::end_force(self.k, damp, ov, ov_before.max(0.0), u, h)
    }

    /// The tangential force of a contact (pair or wall) on its first grain ([`tangential`]):
    /// `k_t = κ k s(δ)`, `γ_t = κ γ s_γ(δ)`, the cone `μ F_n`.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn friction(
        &self,
        hist: &mut Vector<D>,
        n: &Vector<D>,
        slip: &Vector<D>,
        slip_pred: &Vector<D>,
        nf: &law::NormalForce,
        damp: f64,
        h: f64,
    ) -> Vector<D> {
        let (kt, gt) = (self.kappa * self.k * nf.stiff, self.kappa * damp * nf.damp);
        tangential(hist, n, slip, slip_pred, nf.force, kt, gt, self.mu, h)
    }

    /// Pair `p` at an edge of its contact (step 3 of [`Self::pair_forces`]): ended during the
    /// drift (the end correction), or evaluated for the first time (the start force; Hertz: its
    /// dashpot set from the impact speed). Returns whether it is in contact.
    #[inline(never)]
    #[cold]
    unsafe fn pair_edge<L: NormalLaw, const FR: bool, const P: bool>(
        &self,
        p: usize,
        h: f64,
        max_ov: &mut f64,
    ) -> bool {
        unsafe {
            let edge = h > 0.0;
            let i = *self.owner.add(p) as usize;
            let j = *self.nbr.add(p) as usize;
            let (xi, xj) = (*self.pos.add(i), *self.pos.add(j));
            let d = if P { self.domain.delta(&xi, &xj) } else { xj - xi };
            let (ri, rj) = (*self.radius.add(i), *self.radius.add(j));
            let s = ri + rj;
            let d2 = d.norm_squared();
            let (force, vel, inv_mass) = (self.force, self.vel, self.inv_mass);
            if d2 >= s * s {
                // The contact ended during the drift: add the edge impulses of
                // [t − 3h/2, t*] the last kicks got wrong.
                if FR {
                    *self.hist.add(p) = Vector::zeros();
                }
                if edge {
                    let f = self.pair_end::<L>(p, i, j, &d, d2, s, h);
                    *force.add(i) -= f;
                    *force.add(j) += f;
                }
                return false;
            }
            let dist = d2.sqrt();
            let n = if d2 > 0.0 { d * (dist * (1.0 / d2)) } else { coincident::<D>() };
            let ov = s - dist;
            let dmin = 2.0 * if ri < rj { ri } else { rj };
            if ov > *max_ov * dmin {
                *max_ov = ov / dmin;
            }
            let vi = *self.vpred.add(i);
            let vr = *self.vpred.add(j) - vi;
            let u = -vr.dot(&n);
            let (nf, damp) = self.normal::<L>(
                self.damp.add(p),
                *self.touch.add(p) == 0 && edge,
                ov,
                u,
                h,
                || s - (d - (*vel.add(j) - *vel.add(i)) * h).norm(),
                || *inv_mass.add(i) + *inv_mass.add(j),
            );
            let mut f = n * nf.force; // on j
            if FR {
                f -= self.pair_friction(p, i, j, ri, rj, ov, &n, &vr, &nf, damp, h);
            }
            *force.add(i) -= f;
            *force.add(j) += f;
            true
        }
    }

    /// The tangential force of pair `p`'s contact on `j` (normal `n`, overlap `ov`, relative
    /// predicted velocity `vr`), with its torques applied to both grains.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    unsafe fn pair_friction(
        &self,
        p: usize,
        i: usize,
        j: usize,
        ri: f64,
        rj: f64,
        ov: f64,
        n: &Vector<D>,
        vr: &Vector<D>,
        nf: &law::NormalForce,
        damp: f64,
        h: f64,
    ) -> Vector<D> {
        unsafe {
            // Lever arms to the contact point, r − δ/2 (they add up to |x_j − x_i|, so the
            // pair's torques conserve angular momentum exactly).
            let (ai, aj) = (ri - 0.5 * ov, rj - 0.5 * ov);
            let arm = |w: &Spin, v: &Spin| w * ai + v * aj;
            let (wi, wj) = (*self.omega.add(i), *self.omega.add(j));
            let slip = *self.vel.add(j) - *self.vel.add(i) - spin_cross::<D>(&arm(&wi, &wj), n);
            let (qi, qj) = (*self.wpred.add(i), *self.wpred.add(j));
            let slip_pred = vr - spin_cross::<D>(&arm(&qi, &qj), n);
            let ft = self.friction(&mut *self.hist.add(p), n, &slip, &slip_pred, nf, damp, h);
            *self.torque.add(i) += moment::<D>(&(n * ai), &ft);
            *self.torque.add(j) += moment::<D>(&(n * aj), &ft);
            ft
        }
    }

    /// The end-of-contact correction of pair `p` (`d = x_j − x_i`, `|d|² = d2 ≥ s²`), on `j`.
    #[inline(never)]
    #[cold]
    #[allow(clippy::too_many_arguments)]
    unsafe fn pair_end<L: NormalLaw>(
        &self,
        p: usize,
        i: usize,
        j: usize,
        d: &Vector<D>,
        d2: f64,
        s: f64,
        h: f64,
    ) -> Vector<D> {
        unsafe {
            let dv = *self.vel.add(j) - *self.vel.add(i);
            let dist = d2.sqrt();
            let n = d / dist;
            let u = -dv.dot(&n);
            n * self.end::<L>(*self.damp.add(p), s - dist, s - (d - dv * h).norm(), u, h)
        }
    }

    /// The dashpot prefactor `c(θ) √(m* k)` of a contact that began during the last drift,
    /// `1/m* = m_inv`, at its impact speed `w = (δ − δ_prev)/h` (the approach speed over the
    /// drift, before the contact's force acted).
    #[inline(never)]
    #[cold]
    fn contact_damp<L: NormalLaw>(&self, m_inv: f64, ov: f64, ov_prev: f64, h: f64) -> f64 {
        let me = 1.0 / m_inv;
        let w = (ov - ov_prev) / h;
        self.calib.coefficient(L::theta(self.k, me, h, w)) * (me * self.k).sqrt()
    }

    #[inline(always)]
    pub(super) unsafe fn motion_any<const FR: bool, const P: bool>(&self, b: usize, kick: f64, h: f64) -> BlockOut<D> {
        unsafe {
            if h > 0.0 { self.motion::<FR, P, true>(b, kick, h) } else { self.motion::<FR, P, false>(b, kick, h) }
        }
    }

    /// Kick the grains of block `b` by `kick`; with `DRIFT` also predict the end-of-sub-step
    /// velocity `v + ½h a`, drift by `h`, zero their forces and flag a grain that has moved
    /// half a skin since the list build. Without `DRIFT` (the end of a step) `probe` = the sum
    /// of the velocity components, the finiteness probe of the whole step (a NaN or infinity
    /// anywhere in it reaches the velocities by then).
    #[inline(always)]
    pub(super) unsafe fn motion<const FR: bool, const P: bool, const DRIFT: bool>(
        &self,
        b: usize,
        kick: f64,
        h: f64,
    ) -> BlockOut<D> {
        let (lo, hi) = (self.blocks[b] as usize, self.blocks[b + 1] as usize);
        let mut far = false;
        let mut sv = Vector::<D>::zeros();
        let dom = self.domain;
        let half = 0.5 * h;
        let lim2 = self.lim2;
        let g = self.gravity;
        let force_ = self.force;
        let vel_ = self.vel;
        let inv_mass_ = self.inv_mass;
        let accel_ = self.accel;
        let torque_ = self.torque;
        let inv_inertia_ = self.inv_inertia;
        let omega_ = self.omega;
        let wpred_ = self.wpred;
        let vpred_ = self.vpred;
        let pos_ = self.pos;
        let ref_pos_ = self.ref_pos;
        unsafe {
            for i in lo..hi {
                let f = &mut *force_.add(i);
                let v = &mut *vel_.add(i);
                let a = *f * *inv_mass_.add(i) + *accel_.add(i) + g;
                *v += a * kick;
                if !DRIFT {
                    sv += *v;
                }
                if FR {
                    let t = &mut *torque_.add(i);
                    let alpha = *t * *inv_inertia_.add(i);
                    let w = &mut *omega_.add(i);
                    *w += alpha * kick;
                    if DRIFT {
                        *wpred_.add(i) = *w + alpha * half;
                        *t = Spin::zeros();
                    }
                }
                if DRIFT {
                    *vpred_.add(i) = *v + a * half;
                    let x = &mut *pos_.add(i);
                    *x += *v * h;
                    let r = &*ref_pos_.add(i);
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
        BlockOut { far, probe: sv.sum(), ..BlockOut::default() }
    }
}

/// The normal of two coincident centres (an arbitrary one: the last axis).
#[inline(never)]
#[cold]
fn coincident<const D: usize>() -> Vector<D> {
    unit::<D>(D - 1)
}

#[inline(always)]
fn unit<const D: usize>(k: usize) -> Vector<D> {
    let mut e = Vector::<D>::zeros();
    e[k] = 1.0;
    e
}
