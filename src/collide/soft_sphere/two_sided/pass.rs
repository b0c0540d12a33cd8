//! The force pass of [`TwoSided`]: each owned grain's row in ascending partner id, then the
//! grain's walls, then (with [`Then`]) its motion. The contact law, its edges and the Hertz
//! dashpot set at a contact's start are those of the shared-memory kernel
//! (`super::super::kernel`, `docs/model.md` §11), term for term.
//!
//! **Each pair from its owner's side.** A row's pair is evaluated from the owner `i` towards
//! the partner `j`: `d = x_j − x_i`, `n = d/|d|`, `u = −(v̂_j − v̂_i)·n`, and the owner takes
//! `F_i −= n F(δ, u)`. These are the bits of the canonical orientation of `docs/model.md` §16
//! (M28), lower id `a` to higher id `b`, on both sides: from `b`'s side `d`, `n` and the
//! velocity differences change sign exactly (IEEE negation: `x − y = −(y − x)`, and
//! `(−d)·(|d|/|d|²)` is `−(d·(|d|/|d|²))`), so `δ`, `u` (a dot product of two negated vectors)
//! and the edges' `|d − Δv h|` are the same numbers, and `F_b += n_ab F` is `F_b −= n_ba F`
//! exactly. No id is read per pair: only coincident centres (`d = 0`) need the orientation, for
//! the arbitrary normal `+e_{D−1}` from `a` to `b`, and the contact is counted in its lower
//! id's row; both come from the row's split at the owner's id (`upper`, set at the build).
//!
//! **The motion fused in** ([`Then`]): once a grain's row and walls are summed its force is
//! final, since no other row adds to it, and it is kicked (and drifted) there, into second
//! buffers of the velocities, positions and predicted velocities; every other row reads the
//! old ones. The buffers are swapped in after the pass.

use super::super::law::NormalLaw;
use super::{Motion, PassOut, Then, TwoSided};
use crate::domain::Domain;
use crate::grains::Grains;
use crate::space::Vector;

impl<const D: usize> TwoSided<D> {
    pub(super) fn pass<L: NormalLaw, const P: bool>(
        &mut self,
        g: &mut Grains<D>,
        owned: usize,
        domain: &Domain<D>,
        h: f64,
        then: Option<Then>,
    ) -> (PassOut, Motion) {
        let edge = h > 0.0;
        let k = self.base.cfg.stiffness;
        let mut out = PassOut::default();
        let mut max_ov = 0.0f64;
        // the motion's constants and buffers
        let (kick, drift, gravity) = then.map_or((0.0, 0.0, 0.0), |t| (t.kick, t.drift, t.gravity));
        let mut gv = Vector::<D>::zeros();
        gv[D - 1] = -gravity;
        let (half, lim2) = (0.5 * drift, 0.25 * self.base.cfg.skin * self.base.cfg.skin);
        let (mut far, mut sv) = (false, Vector::<D>::zeros());
        let n = g.len();
        if then.is_some() {
            self.vel_next.resize(n, Vector::zeros());
        }
        if drift > 0.0 {
            self.pos_next.resize(n, Vector::zeros());
            self.vpred_next.resize(n, Vector::zeros());
        }
        let (pos, vel, radius, id) = (&g.pos[..n], &g.vel[..n], &g.radius[..n], &g.id[..n]);
        let (vpred, inv_mass) = (&self.vpred[..n], &self.inv_mass[..n]);
        for i in 0..owned {
            let (xi, ri) = (pos[i], radius[i]);
            let mut f_i = Vector::<D>::zeros();
            // 1. the candidate test, branch-free over the row: keep the entries that overlap or
            // touched at the last pass (the distance is the same from either side)
            let (e0, e1) = (self.start[i] as usize, self.start[i + 1] as usize);
            let (nbr, touch) = (&self.nbr[e0..e1], &self.touch[e0..e1]);
            let keep = &mut self.keep[..e1 - e0];
            let mut kept = 0usize;
            for (q, (&j, &t)) in nbr.iter().zip(touch).enumerate() {
                let j = j as usize;
                // SAFETY: the build asserted every partner a local grain (`j < n`), and
                // `kept ≤ q < keep.len()`
                let (xj, rj) = unsafe { (*pos.get_unchecked(j), *radius.get_unchecked(j)) };
                let d = if P { domain.delta(&xi, &xj) } else { xj - xi };
                let s = ri + rj;
                let on = (d.norm_squared() < s * s) as u8 | t;
                unsafe { *keep.get_unchecked_mut(kept) = q as u32 };
                kept += on as usize;
            }
            // 2. the kept entries, in row order (ascending partner id), each from this grain's
            // side (module docs): d = x_j − x_i, F_i −= n F
            let up = self.upper[i] as usize;
            for &q in &self.keep[..kept] {
                let e = e0 + q as usize;
                let j = self.nbr[e] as usize;
                let d = if P { domain.delta(&xi, &pos[j]) } else { pos[j] - xi };
                let rj = radius[j];
                let s = ri + rj;
                let d2 = d.norm_squared();
                let was = self.touch[e] != 0;
                let f = if d2 >= s * s {
                    self.touch[e] = 0;
                    if !(was && edge) {
                        continue;
                    }
                    // the contact ended during the drift: the edge correction
                    let dv = vel[j] - vel[i];
                    let dist = d2.sqrt();
                    let n = d / dist;
                    let u = -dv.dot(&n);
                    let before = (s - (d - dv * h).norm()).max(0.0);
                    n * L::end_force(k, self.damp[e], s - dist, before, u, h)
                } else {
                    self.touch[e] = 1;
                    // this grain is the pair's lower id: it counts the contact
                    let lower = e >= up;
                    let dist = d2.sqrt();
                    let n = if d2 > 0.0 { d * (dist * (1.0 / d2)) } else { last_axis::<D>(lower, id[i], id[j]) };
                    let ov = s - dist;
                    let dmin = 2.0 * if ri < rj { ri } else { rj };
                    if ov > max_ov * dmin {
                        max_ov = ov / dmin;
                    }
                    out.contacts += lower as u64;
                    let u = -(vpred[j] - vpred[i]).dot(&n);
                    let mut c = self.damp[e];
                    let force = if edge && !was {
                        // the contact's first evaluation stands for [t0, t + h/2]
                        let prev = (s - (d - (vel[j] - vel[i]) * h).norm()).min(0.0);
                        if L::PER_CONTACT {
                            c = self.contact_damp::<L>(inv_mass[i] + inv_mass[j], ov, prev, h);
                            self.damp[e] = c;
                        }
                        L::start_force(k, c, ov, prev, u, h)
                    } else {
                        L::eval(k, c, ov, u).force
                    };
                    n * force
                };
                f_i -= f;
            }
            // the walls it was near at the build: smooth planes of infinite mass, in axis then
            // side order
            let old = self.wall_touch[i];
            let mut now = 0u8;
            for w in self.wall_start[i] as usize..self.wall_start[i + 1] as usize {
                let (ax, side) = ((self.walls[w] >> 1) as usize, (self.walls[w] & 1) as usize);
                let (x, r) = (xi, ri);
                {
                    let ov = if side == 0 { r - x[ax] } else { x[ax] + r - domain.size[ax] };
                    let bit = 1u8 << (2 * ax + side);
                    let mut n = Vector::<D>::zeros();
                    n[ax] = if side == 0 { -1.0 } else { 1.0 }; // towards the wall
                    let f = if ov <= 0.0 {
                        if !(old & bit != 0 && edge) {
                            continue;
                        }
                        let u = vel[i].dot(&n);
                        n * L::end_force(k, self.wall_damp[i][ax], ov, (ov - h * u).max(0.0), u, h)
                    } else {
                        max_ov = max_ov.max(ov / (2.0 * r));
                        out.contacts += 1;
                        now |= bit;
                        let u = vpred[i].dot(&n);
                        let mut c = self.wall_damp[i][ax];
                        let force = if old & bit == 0 && edge {
                            let prev = (ov - h * vel[i].dot(&n)).min(0.0);
                            if L::PER_CONTACT {
                                c = self.contact_damp::<L>(inv_mass[i], ov, prev, h);
                                self.wall_damp[i][ax] = c;
                            }
                            L::start_force(k, c, ov, prev, u, h)
                        } else {
                            L::eval(k, c, ov, u).force
                        };
                        n * force
                    };
                    // f is the force on the wall
                    f_i -= f;
                    if ax == D - 1 && side == 0 {
                        self.floor.add(-(f[D - 1] * h));
                    }
                }
            }
            self.wall_touch[i] = now;
            self.force[i] = f_i;
            if then.is_none() {
                continue;
            }
            // 3. the motion (`Then`): this grain's force is final
            let a = f_i * inv_mass[i] + g.accel[i] + gv;
            let v = vel[i] + a * kick;
            self.vel_next[i] = v;
            if drift > 0.0 {
                self.vpred_next[i] = v + a * half;
                let mut x = xi + v * drift;
                let d2 = if P {
                    domain.wrap(&mut x);
                    domain.delta(&self.ref_pos[i], &x).norm_squared()
                } else {
                    (x - self.ref_pos[i]).norm_squared()
                };
                far |= d2 > lim2;
                self.pos_next[i] = x;
            } else {
                sv += v;
            }
        }
        out.max_overlap = max_ov;
        // the moved grains in, the ghosts' numbers kept
        if then.is_some() {
            swap_owned(&mut g.vel, &mut self.vel_next, owned);
        }
        if drift > 0.0 {
            swap_owned(&mut g.pos, &mut self.pos_next, owned);
            swap_owned(&mut self.vpred, &mut self.vpred_next, owned);
        }
        (out, Motion { far, probe: sv.sum() })
    }

    /// The dashpot prefactor `c(θ) √(m* k)` of a contact that began during the last drift,
    /// `1/m* = m_inv`, at its impact speed `w = (δ − δ_prev)/h` (as the shared-memory kernel).
    fn contact_damp<L: NormalLaw>(&self, m_inv: f64, ov: f64, ov_prev: f64, h: f64) -> f64 {
        let k = self.base.cfg.stiffness;
        let me = 1.0 / m_inv;
        let w = (ov - ov_prev) / h;
        self.base.calib.coefficient(L::theta(k, me, h, w)) * (me * k).sqrt()
    }
}

/// The normal of two coincident centres, from the owner towards its partner: the arbitrary
/// `+e_{D−1}` from the lower id to the higher (`lower`: the owner is the lower). A branch
/// never taken; the ids are the debug check of `lower`.
fn last_axis<const D: usize>(lower: bool, id_i: u32, id_j: u32) -> Vector<D> {
    debug_assert_eq!(lower, id_i < id_j);
    let mut e = Vector::<D>::zeros();
    e[D - 1] = if lower { 1.0 } else { -1.0 };
    e
}

/// `next` holds the moved owned grains' numbers (`next[..owned]`): make them `now`'s, with the
/// ghosts' (`now[owned..]`) kept.
fn swap_owned<const D: usize>(now: &mut Vec<Vector<D>>, next: &mut Vec<Vector<D>>, owned: usize) {
    next[owned..].copy_from_slice(&now[owned..]);
    std::mem::swap(now, next);
}
