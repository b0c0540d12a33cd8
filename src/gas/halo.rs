//! The halo: the tensor-product hat that carries grain quantities to nodes and node fields back
//! to grains (paper eqs. 13, 14, 17).
//!
//! `s(x - x_k) = Π_d max(0, 1 - |x_d - x_{k,d}| / l)` (eq. 13): bilinear over the 4 nodes of the
//! enclosing cell in 2D, trilinear over 8 in 3D. Its weights sum to one at every point of the
//! box, `Σ_k s(x - x_k) = 1` (eq. 14), so depositing a grain moves its whole volume onto the
//! lattice, and interpolating a constant field returns the constant.
//!
//! The stencil is one generic loop over the `2^D` corners of the enclosing cell
//! ([`crate::space::corners`]): bit `d` of the corner selects the upper node along axis `d`.
//! A point on a walled axis is clamped into `[0, L]` (a grain centre a rounding error outside
//! the wall still deposits on the wall node); on a periodic axis it is wrapped.
//!
//! ## Walls: the accessible-region map ([`WallDeposit`])
//! A grain of radius `r` cannot bring its centre closer than `r` to a wall, so with the plain
//! hat the wall node (control volume `[0, l/2]`) receives from centres in `[r, l]` only: a
//! uniform packing of grains with `r ≈ 0.2 l` (the paper's `d_max = 0.5 l`) shows wall nodes
//! at 65–75 % of the interior `φs` and corner nodes at ~45 % (measured; see `tests/gas_halo.rs`),
//! which would open a permeable channel along every wall. **Decision**: by default
//! ([`WallDeposit::Accessible`]) the halo reads a grain's position on each walled axis through
//! the affine map of its accessible interval onto the box, `x' = (x - r) L / (L - 2r)`, which
//! takes uniformly distributed centres to uniformly distributed points: a uniform packing then
//! deposits a uniform `φs` on wall, corner and interior nodes alike, the weights still sum to one
//! (eq. 14) and the deposit still conserves grain volume exactly. The price is a displacement of
//! the deposit by at most `r` next to a wall, falling linearly to zero mid-box
//! (`|x' - x| ≤ r |1 - 2x/L| L/(L - 2r)`). Interpolation back to the grains (eq. 17) uses the
//! same weights, so deposit and interpolation stay adjoint. [`WallDeposit::Plain`] is eq. 13
//! as written.

use super::grid::Grid;
use crate::space::{Vector, corners};

/// The enclosing cell of a point along each axis: lower node, upper node and the weight of the
/// upper node (`1 -` that for the lower node).
#[derive(Clone, Copy, Debug)]
pub struct Cell<const D: usize> {
    lower: [usize; D],
    upper: [usize; D],
    frac: [f64; D],
}

/// How the halo treats walls (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum WallDeposit {
    /// Map each grain's accessible interval `[r, L - r]` onto `[0, L]` on walled axes (default).
    #[default]
    Accessible,
    /// The hat at the grain centre, eq. 13 as written.
    Plain,
}

/// The point at which the halo reads a grain of radius `radius` at `x` (see [`WallDeposit`]).
#[inline]
pub fn halo_point<const D: usize>(grid: &Grid<D>, x: &Vector<D>, radius: f64, wall: WallDeposit) -> Vector<D> {
    let mut y = *x;
    if wall == WallDeposit::Accessible {
        let periodic = grid.periodic();
        let cells = grid.cells();
        for d in 0..D {
            let length = cells[d] as f64 * grid.lattice();
            if !periodic[d] && length > 2.0 * radius {
                y[d] = (x[d] - radius) * (length / (length - 2.0 * radius));
            }
        }
    }
    y
}

impl<const D: usize> Cell<D> {
    /// The cell of `grid` that holds `x`.
    #[inline]
    pub fn locate(grid: &Grid<D>, x: &Vector<D>) -> Self {
        let mut lower = [0usize; D];
        let mut upper = [0usize; D];
        let mut frac = [0.0; D];
        let cells = grid.cells();
        let periodic = grid.periodic();
        let inv_l = 1.0 / grid.lattice();
        for d in 0..D {
            let n = cells[d];
            let u = x[d] * inv_l;
            if periodic[d] {
                let u = u.rem_euclid(n as f64);
                let i = (u.floor() as usize).min(n - 1);
                lower[d] = i;
                upper[d] = if i + 1 == n { 0 } else { i + 1 };
                frac[d] = (u - i as f64).clamp(0.0, 1.0);
            } else {
                let u = u.clamp(0.0, n as f64);
                let i = (u.floor() as usize).min(n - 1);
                lower[d] = i;
                upper[d] = i + 1;
                frac[d] = u - i as f64;
            }
        }
        Self { lower, upper, frac }
    }

    /// Call `f(node, s(x - x_node))` for the `2^D` corners of the cell (eq. 13).
    #[inline]
    pub fn for_each(&self, grid: &Grid<D>, mut f: impl FnMut(usize, f64)) {
        for c in 0..corners::<D>() {
            let mut k = 0usize;
            let mut w = 1.0;
            for d in 0..D {
                if c >> d & 1 == 1 {
                    k += self.upper[d] * grid.stride(d);
                    w *= self.frac[d];
                } else {
                    k += self.lower[d] * grid.stride(d);
                    w *= 1.0 - self.frac[d];
                }
            }
            f(k, w);
        }
    }
}

/// The hat weights of `x` on its nodes: `f(node, weight)` for each of the `2^D` corners.
#[inline]
pub fn for_each_weight<const D: usize>(grid: &Grid<D>, x: &Vector<D>, f: impl FnMut(usize, f64)) {
    Cell::locate(grid, x).for_each(grid, f);
}

/// Deposit: `volume[k] += Σ_i s(x_i - x_k) V_i` and `momentum[k] += Σ_i s(x_i - x_k) V_i v_i`
/// (the sums of eqs. 15–16 before division by `ΔV_k`), reading grain `i` at
/// [`halo_point`]. The output arrays are zeroed first.
#[allow(clippy::too_many_arguments)]
pub fn deposit<const D: usize>(
    grid: &Grid<D>,
    wall: WallDeposit,
    pos: &[Vector<D>],
    vel: &[Vector<D>],
    radius: &[f64],
    measure: &[f64],
    volume: &mut [f64],
    momentum: &mut [Vector<D>],
) {
    volume.fill(0.0);
    momentum.fill(Vector::zeros());
    for (((x, v), &r), &m) in pos.iter().zip(vel).zip(radius).zip(measure) {
        for_each_weight(grid, &halo_point(grid, x, r, wall), |k, w| {
            volume[k] += w * m;
            momentum[k] += v * (w * m);
        });
    }
}

/// Interpolate a node field to a point: `Σ_k s(x - x_k) field_k` (eq. 17).
#[inline]
pub fn interpolate<const D: usize, T>(grid: &Grid<D>, x: &Vector<D>, field: &[T]) -> T
where
    T: Copy + Default + std::ops::Add<Output = T> + std::ops::Mul<f64, Output = T>,
{
    let mut acc = T::default();
    for_each_weight(grid, x, |k, w| acc = acc + field[k] * w);
    acc
}
