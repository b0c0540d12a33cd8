//! The force pass of [`TwoSided`]: each owned grain's row in ascending partner id, each pair
//! in its canonical orientation (lower id to higher id), then the grain's walls. The contact
//! law, its edges and the Hertz dashpot set at a contact's start are those of the
//! shared-memory kernel (`super::super::kernel`, `docs/model.md` §11), term for term.

use super::super::law::NormalLaw;
use super::{PassOut, TwoSided};
use crate::domain::Domain;
use crate::grains::Grains;
use crate::space::Vector;

impl<const D: usize> TwoSided<D> {
    pub(super) fn pass<L: NormalLaw, const P: bool>(
        &mut self,
        g: &Grains<D>,
        owned: usize,
        domain: &Domain<D>,
        h: f64,
    ) -> PassOut {
        let edge = h > 0.0;
        let k = self.base.cfg.stiffness;
        let mut out = PassOut::default();
        let mut max_ov = 0.0f64;
        for i in 0..owned {
            let id_i = g.id[i];
            let (xi, ri) = (g.pos[i], g.radius[i]);
            let mut f_i = Vector::<D>::zeros();
            // 1. the candidate test, branch-free over the row: keep the entries that overlap or
            // touched at the last pass (the distance does not depend on the orientation)
            let (e0, e1) = (self.start[i] as usize, self.start[i + 1] as usize);
            let mut kept = 0usize;
            for e in e0..e1 {
                let j = self.nbr[e] as usize;
                let d = if P { domain.delta(&xi, &g.pos[j]) } else { g.pos[j] - xi };
                let s = ri + g.radius[j];
                let on = (d.norm_squared() < s * s) as u8 | self.touch[e];
                self.keep[kept] = e as u32;
                kept += on as usize;
            }
            // 2. the kept entries, in row order (ascending partner id)
            for q in 0..kept {
                let e = self.keep[q] as usize;
                let j = self.nbr[e] as usize;
                // the canonical orientation: a the lower id, b the higher; `f` is the force on b
                let lower = id_i < g.id[j];
                let (a, b) = if lower { (i, j) } else { (j, i) };
                let d = if P { domain.delta(&g.pos[a], &g.pos[b]) } else { g.pos[b] - g.pos[a] };
                let (ra, rb) = (g.radius[a], g.radius[b]);
                let s = ra + rb;
                let d2 = d.norm_squared();
                let was = self.touch[e] != 0;
                let f = if d2 >= s * s {
                    self.touch[e] = 0;
                    if !(was && edge) {
                        continue;
                    }
                    // the contact ended during the drift: the edge correction
                    let dv = g.vel[b] - g.vel[a];
                    let dist = d2.sqrt();
                    let n = d / dist;
                    let u = -dv.dot(&n);
                    let before = (s - (d - dv * h).norm()).max(0.0);
                    n * L::end_force(k, self.damp[e], s - dist, before, u, h)
                } else {
                    self.touch[e] = 1;
                    let dist = d2.sqrt();
                    let n = if d2 > 0.0 { d * (dist * (1.0 / d2)) } else { last_axis::<D>() };
                    let ov = s - dist;
                    let dmin = 2.0 * if ra < rb { ra } else { rb };
                    if ov > max_ov * dmin {
                        max_ov = ov / dmin;
                    }
                    if lower {
                        out.contacts += 1;
                    }
                    let u = -(self.vpred[b] - self.vpred[a]).dot(&n);
                    let mut c = self.damp[e];
                    let force = if edge && !was {
                        // the contact's first evaluation stands for [t0, t + h/2]
                        let prev = (s - (d - (g.vel[b] - g.vel[a]) * h).norm()).min(0.0);
                        if L::PER_CONTACT {
                            c = self.contact_damp::<L>(self.inv_mass[a] + self.inv_mass[b], ov, prev, h);
                            self.damp[e] = c;
                        }
                        L::start_force(k, c, ov, prev, u, h)
                    } else {
                        L::eval(k, c, ov, u).force
                    };
                    n * force
                };
                if lower {
                    f_i -= f;
                } else {
                    f_i += f;
                }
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
                        let u = g.vel[i].dot(&n);
                        n * L::end_force(k, self.wall_damp[i][ax], ov, (ov - h * u).max(0.0), u, h)
                    } else {
                        max_ov = max_ov.max(ov / (2.0 * r));
                        out.contacts += 1;
                        now |= bit;
                        let u = self.vpred[i].dot(&n);
                        let mut c = self.wall_damp[i][ax];
                        let force = if old & bit == 0 && edge {
                            let prev = (ov - h * g.vel[i].dot(&n)).min(0.0);
                            if L::PER_CONTACT {
                                c = self.contact_damp::<L>(self.inv_mass[i], ov, prev, h);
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
                        out.floor_force += f[D - 1];
                    }
                }
            }
            self.wall_touch[i] = now;
            self.force[i] = f_i;
        }
        out.max_overlap = max_ov;
        out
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

/// The normal of two coincident centres (an arbitrary one: the last axis).
fn last_axis<const D: usize>() -> Vector<D> {
    let mut e = Vector::<D>::zeros();
    e[D - 1] = 1.0;
    e
}
