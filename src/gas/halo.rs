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
//! ## Walls ([`WallDeposit`])
//! A grain of radius `r` cannot bring its centre closer than `r` to a wall, so the wall node
//! (control volume `[0, l/2]`) receives from centres in `[r, l]` only, while a settled bed
//! also orders its first layer against the wall (a contact layer at `x = r`, then a depleted
//! one). Measured on beds made by grainflow's packer and settler (`grains.settle =
//! "converged"`, `cargo run --release --example wall_deposit`, `paper/pressure.md`):
//!
//! - **plain** (eq. 13 as written): wall nodes 8 % below the interior (2D, floor and side
//!   walls), 11–13 % in 3D — the excluded strip `[0, r)` is not made up by the contact layer.
//! - **accessible** (the affine map `x' = (x - r) L/(L - 2r)` of each grain's accessible
//!   interval onto the box, the default before issue 15): exact for centres uniform where
//!   they fit, but it puts the whole contact layer on the wall node at full weight: +39–41 %
//!   (2D), and it dilutes the interior by `Π (1 - 2r/L)` (−1.2 % in the 60 l box, −8 % in a
//!   12 l 3D box).
//! - **pooled** (default): each wall node pooled with its inner neighbour ([`pool_walls`]):
//!   both carry the mean `φs` of the `3l/2` next to the wall, which spans the contact and the
//!   depleted layer. With the plain hat what remains is the packing's own centre deficit at
//!   the wall — 0.20–0.22 r (2D), 0.27–0.34 r (3D) on settled beds, i.e. −2.9…−3.1 % (2D) and
//!   −3.8…−4.9 % (3D) on the pooled pair — so the grain positions are read through the
//!   accessible map with a quarter of the radius, `x' = (x - r/4) L/(L - r/2)`
//!   ([`POOLED_SHIFT`]): the pooled pair then reads +0.5…+0.7 % (2D) and −0.2…−0.4 % (3D) of
//!   the interior. Each grain's weights still sum to one (eq. 14), the deposit conserves grain
//!   volume exactly, and interpolation (eq. 17) reads the node field through the adjoint of
//!   the pooling ([`pool_walls_adjoint`]), so deposit and interpolation stay adjoint. The
//!   price: the map dilutes the interior by `Π_d (1 - r/(2 L_d))` (0.3 % in the 60 l × 84 l
//!   fluidized bed, 3 % in the 8 l 3D box of the test) and a dilute suspension (centres uniform,
//!   deficit r) reads ≈ 10 % low on the pooled pair.

use super::grid::Grid;
use crate::decomp::exec;
use crate::decomp::{GRAIN_CHUNK, GrainBins, Slabs, chunk_starts};
use crate::space::{Vector, corners};

/// The enclosing cell of a point: on each axis the node offsets (`index × stride`) of its lower
/// and upper node and the weight of the upper node (`1 -` that for the lower node).
///
/// The deposit computes one per grain and keeps them ([`deposit`]'s `cells`); the pressure
/// acceleration of the same step reads the grains through them again
/// ([`super::Gas::grain_acceleration_deposited`]), since the grains do not move in between.
#[derive(Clone, Copy, Debug)]
pub struct Cell<const D: usize> {
    lower: [u32; D],
    upper: [u32; D],
    frac: [f64; D],
}

/// The shift of the pooled wall deposit, as a fraction of the grain radius: the map
/// `x' = (x - s) L/(L - 2s)` with `s = r/4` makes up the centre deficit of a settled bed at a
/// hard wall, measured 0.20–0.22 r (2D) and 0.27–0.34 r (3D) on beds settled to rest by
/// grainflow (`tests/wall_deposit.rs`: with `s = 0` the pooled wall pair reads 2.9–3.1 % (2D)
/// and 3.8–4.9 % (3D) below the interior, with `s = r/4` +0.5…+0.7 % and −0.2…−0.4 %).
pub const POOLED_SHIFT: f64 = 0.25;

/// How the halo treats walls (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum WallDeposit {
    /// The hat of eq. 13 at the grain position shifted by a quarter radius off each wall
    /// ([`POOLED_SHIFT`]), then each wall node pooled with its inner neighbour ([`pool_walls`];
    /// default).
    #[default]
    Pooled,
    /// Map each grain's accessible interval `[r, L - r]` onto `[0, L]` on walled axes (exact
    /// for centres uniform where they fit; the default before issue 15).
    Accessible,
    /// The hat at the grain centre, eq. 13 as written.
    Plain,
}

impl WallDeposit {
    /// True if grain positions are read through a map of their accessible interval.
    #[inline]
    pub fn maps(self) -> bool {
        self != Self::Plain
    }

    /// True if wall nodes are pooled with their inner neighbours after the deposit.
    #[inline]
    pub fn pools(self) -> bool {
        self == Self::Pooled
    }
}

/// The pairs `[wall node, inner neighbour]` of every walled axis with at least 4 nodes, axis by
/// axis (axis 0 first), for [`pool_walls`] and [`pool_walls_adjoint`].
pub fn wall_pairs<const D: usize>(grid: &Grid<D>) -> Vec<[u32; 2]> {
    let nodes = grid.nodes();
    let mut pairs = Vec::new();
    for d in 0..D {
        if grid.periodic()[d] || nodes[d] < 4 {
            continue;
        }
        let s = grid.stride(d);
        for k in 0..grid.len() {
            let i = grid.coord(k, d);
            if i == 0 {
                pairs.push([k as u32, (k + s) as u32]);
            } else if i + 1 == nodes[d] {
                pairs.push([k as u32, (k - s) as u32]);
            }
        }
    }
    pairs
}

/// Pool each wall node with its inner neighbour: their deposits are summed and shared by
/// control volume, `V'_w = (V_w + V_1)/3`, `V'_1 = 2 (V_w + V_1)/3` (the wall node's control
/// volume is half its neighbour's along the axis; both have the same extent across it), so the
/// two nodes carry the same `φs`, the mean over the `3l/2` next to the wall. The weights of
/// each grain still sum to one (eq. 14) and the grain volume is conserved exactly. Axes are
/// pooled in turn, so a corner node is pooled along each of its walls.
pub fn pool_walls<T>(pairs: &[[u32; 2]], values: &mut [T])
where
    T: Copy + std::ops::Add<Output = T> + std::ops::Mul<f64, Output = T>,
{
    for &[w, n] in pairs {
        let (w, n) = (w as usize, n as usize);
        let s = values[w] + values[n];
        values[w] = s * (1.0 / 3.0);
        values[n] = s * (2.0 / 3.0);
    }
}

/// The adjoint of [`pool_walls`], for a node field read back by interpolation (eq. 17): both
/// nodes of a pair take `(f_w + 2 f_1)/3`, the control-volume mean, axes in reverse order. With
/// it `Σ_i V_i f(x_i) = Σ_k V_k f_k` holds for the pooled deposit `V_k` as for the hat.
pub fn pool_walls_adjoint<T>(pairs: &[[u32; 2]], values: &mut [T])
where
    T: Copy + std::ops::Add<Output = T> + std::ops::Mul<f64, Output = T>,
{
    for &[w, n] in pairs.iter().rev() {
        let (w, n) = (w as usize, n as usize);
        let m = values[w] * (1.0 / 3.0) + values[n] * (2.0 / 3.0);
        values[w] = m;
        values[n] = m;
    }
}

/// The point at which the halo reads a grain of radius `radius` at `x` (see [`WallDeposit`]).
#[inline]
pub fn halo_point<const D: usize>(grid: &Grid<D>, x: &Vector<D>, radius: f64, wall: WallDeposit) -> Vector<D> {
    Locator::new(grid, wall).halo_point(x, radius)
}

/// The per-axis constants of [`halo_point`] and [`Cell::locate`], hoisted out of the grain loop.
#[derive(Clone, Copy, Debug)]
pub struct Locator<const D: usize> {
    cells: [usize; D],
    stride: [u32; D],
    periodic: [bool; D],
    length: [f64; D],
    inv_l: f64,
    accessible: bool,
    shift: f64,
}

impl<const D: usize> Locator<D> {
    /// The locator of `grid` under the wall deposit `wall`.
    pub fn new(grid: &Grid<D>, wall: WallDeposit) -> Self {
        let cells = grid.cells();
        Self {
            cells,
            stride: std::array::from_fn(|d| grid.stride(d) as u32),
            periodic: grid.periodic(),
            length: std::array::from_fn(|d| cells[d] as f64 * grid.lattice()),
            inv_l: 1.0 / grid.lattice(),
            accessible: wall != WallDeposit::Plain,
            shift: if wall == WallDeposit::Pooled { POOLED_SHIFT } else { 1.0 },
        }
    }

    /// The halo point of a grain of radius `radius` at `x`: on each walled axis the affine map
    /// `x' = (x - s) L / (L - 2s)` with `s = r` (accessible) or `s = r/4` (pooled, see
    /// [`POOLED_SHIFT`]), or `x` (plain).
    #[inline]
    pub fn halo_point(&self, x: &Vector<D>, radius: f64) -> Vector<D> {
        let mut y = *x;
        if self.accessible {
            let radius = radius * self.shift;
            for d in 0..D {
                let length = self.length[d];
                if !self.periodic[d] && length > 2.0 * radius {
                    y[d] = (x[d] - radius) * (length / (length - 2.0 * radius));
                }
            }
        }
        y
    }

    /// The cell that holds point `x` (a walled axis clamps into `[0, L]`, a periodic one wraps).
    #[inline]
    pub fn cell(&self, x: &Vector<D>) -> Cell<D> {
        self.cell_and_layer(x).0
    }

    /// [`Self::cell`] and the node layer of its lower corner along the last axis.
    #[inline]
    pub fn cell_and_layer(&self, x: &Vector<D>) -> (Cell<D>, usize) {
        let mut layer = 0;
        let mut lower = [0u32; D];
        let mut upper = [0u32; D];
        let mut frac = [0.0; D];
        for d in 0..D {
            let n = self.cells[d] as u32;
            let u = x[d] * self.inv_l;
            // `u ≥ 0` after the wrap or the clamp, so truncation is the floor (one conversion,
            // no rounding instruction on the latency path).
            let (i, j, f) = if self.periodic[d] {
                let u = u.rem_euclid(n as f64);
                let i = (u as u32).min(n - 1);
                (i, if i + 1 == n { 0 } else { i + 1 }, (u - i as f64).clamp(0.0, 1.0))
            } else {
                let u = u.clamp(0.0, n as f64);
                let i = (u as u32).min(n - 1);
                (i, i + 1, u - i as f64)
            };
            layer = i as usize;
            lower[d] = i * self.stride[d];
            upper[d] = j * self.stride[d];
            frac[d] = f;
        }
        (Cell { lower, upper, frac }, layer)
    }

    /// The cell of a grain of radius `radius` at `x`, read at its halo point.
    #[inline]
    pub fn grain_cell(&self, x: &Vector<D>, radius: f64) -> Cell<D> {
        self.cell(&self.halo_point(x, radius))
    }

    /// [`Self::grain_cell`] and the node layer of the cell's lower corner.
    #[inline]
    pub fn grain_cell_and_layer(&self, x: &Vector<D>, radius: f64) -> (Cell<D>, usize) {
        self.cell_and_layer(&self.halo_point(x, radius))
    }
}

impl<const D: usize> Cell<D> {
    /// The cell of `grid` that holds `x`.
    #[inline]
    pub fn locate(grid: &Grid<D>, x: &Vector<D>) -> Self {
        Locator::new(grid, WallDeposit::Plain).cell(x)
    }

    /// Call `f(node, s(x - x_node))` for the `2^D` corners of the cell (eq. 13).
    #[inline]
    pub fn for_each(&self, mut f: impl FnMut(usize, f64)) {
        for c in 0..corners::<D>() {
            let mut k = 0u32;
            let mut w = 1.0;
            for d in 0..D {
                if c >> d & 1 == 1 {
                    k += self.upper[d];
                    w *= self.frac[d];
                } else {
                    k += self.lower[d];
                    w *= 1.0 - self.frac[d];
                }
            }
            f(k as usize, w);
        }
    }

    /// As [`Self::for_each`], restricted to the `2^(D-1)` lower (`upper = false`) or upper
    /// corners along the last axis, in the same corner order.
    #[inline]
    pub fn for_each_half(&self, upper: bool, mut f: impl FnMut(usize, f64)) {
        let z = D - 1;
        let (kz, wz) = if upper { (self.upper[z], self.frac[z]) } else { (self.lower[z], 1.0 - self.frac[z]) };
        for c in 0..corners::<D>() / 2 {
            let mut k = 0u32;
            let mut w = 1.0;
            for d in 0..z {
                if c >> d & 1 == 1 {
                    k += self.upper[d];
                    w *= self.frac[d];
                } else {
                    k += self.lower[d];
                    w *= 1.0 - self.frac[d];
                }
            }
            f((k + kz) as usize, w * wz);
        }
    }

    /// `Σ_k s(x - x_k) field_k` over the cell's corners (eq. 17).
    #[inline]
    pub fn interpolate<T>(&self, field: &[T]) -> T
    where
        T: Copy + num_traits::Zero + std::ops::Mul<f64, Output = T>,
    {
        let mut acc = T::zero();
        self.for_each(|k, w| acc = acc + field[k] * w);
        acc
    }
}

/// The hat weights of `x` on its nodes: `f(node, weight)` for each of the `2^D` corners
/// (paper eq. 13, `docs/model.md` (M4)); they sum to one (eq. 14, (M5)).
///
/// ```
/// use grainflow::{domain::Domain, gas::grid::Grid, gas::halo::for_each_weight, space::Vector};
/// let grid = Grid::try_new(&Domain::<3>::new(Vector::<3>::new(4.0, 4.0, 4.0), [false; 3]), 1.0)?;
/// let (mut n, mut sum) = (0, 0.0);
/// for_each_weight(&grid, &Vector::<3>::new(1.3, 2.9, 0.25), |_, w| {
///     n += 1;
///     sum += w;
/// });
/// assert_eq!(n, 8); // trilinear in 3D
/// assert!((sum - 1.0).abs() < 1e-15);
/// # Ok::<(), grainflow::gas::GasError>(())
/// ```
#[inline]
pub fn for_each_weight<const D: usize>(grid: &Grid<D>, x: &Vector<D>, f: impl FnMut(usize, f64)) {
    Cell::locate(grid, x).for_each(f);
}

/// The deposit's workspace: each grain's cell and block, the grains sorted into blocks.
/// Capacities persist between steps, so a step allocates nothing.
#[derive(Clone, Debug, Default)]
pub struct DepositWork<const D: usize> {
    /// Each grain's halo cell (read again by the pressure acceleration of the same step).
    pub cells: Vec<Cell<D>>,
    /// Per grain `2 b + top`: its block `b`, and whether its cell lies in the block's top
    /// cell row (its upper corners are then in the ghost layer, owned by block `b + 1`).
    key: Vec<u32>,
    bins: GrainBins,
    chunks: Vec<usize>,
    /// The grains in a top cell row, in grain order (the serial path's second pass).
    top: Vec<u32>,
}

impl<const D: usize> DepositWork<D> {
    /// True if the cells are those of `n` grains.
    #[inline]
    pub fn holds(&self, n: usize) -> bool {
        self.cells.len() == n
    }

    /// The grain chunks of the grain-parallel passes.
    #[inline]
    pub fn chunks(&self) -> &[usize] {
        &self.chunks
    }
}

/// Deposit: `volume[k] = Σ_i s(x_i - x_k) V_i` and `momentum[k] = Σ_i s(x_i - x_k) V_i v_i`
/// (the sums of eqs. 15–16 before division by `ΔV_k`), reading grain `i` at [`halo_point`],
/// block by block ([`crate::decomp`]).
///
/// Each grain belongs to the block of its cell. Block `b` writes only its own nodes: the sums
/// over the corners in its layers of its grains below its top cell row, then of those in that
/// row, then the upper corners of the grains in the top cell row of block `b - 1` (the ghost
/// grains of the face between them), each group in grain order. The order of the terms of every node sum is thus
/// fixed by the lattice and the blocks, whatever the number of threads.
#[allow(clippy::too_many_arguments)]
pub fn deposit<const D: usize>(
    grid: &Grid<D>,
    slabs: &Slabs,
    wall: WallDeposit,
    pos: &[Vector<D>],
    vel: &[Vector<D>],
    radius: &[f64],
    measure: &[f64],
    volume: &mut [f64],
    momentum: &mut [Vector<D>],
    work: &mut DepositWork<D>,
) {
    let n = pos.len();
    let locator = Locator::new(grid, wall);
    let blocks = slabs.len();
    chunk_starts(n, GRAIN_CHUNK, &mut work.chunks);
    work.cells.resize(n, Cell { lower: [0; D], upper: [0; D], frac: [0.0; D] });
    if !exec::in_pool() {
        return deposit_serial(&locator, slabs, pos, vel, radius, measure, volume, momentum, work);
    }
    work.key.resize(n, 0);
    let chunks = &work.chunks;
    exec::for_each(
        chunks,
        (&mut work.cells[..], &mut work.key[..]),
        &|c, (cells, key): (&mut [Cell<D>], &mut [u32])| {
            for (j, i) in (chunks[c]..chunks[c + 1]).enumerate() {
                let (cell, j_layer) = locator.grain_cell_and_layer(&pos[i], radius[i]);
                let b = slabs.block_of_layer(j_layer);
                let top = b + 1 < blocks && j_layer + 1 == slabs.layers(b).end;
                cells[j] = cell;
                key[j] = 2 * b as u32 + top as u32;
            }
        },
    );
    work.bins.sort(&work.key, 2 * blocks);
    let (cells, bins) = (&work.cells, &work.bins);
    let starts = slabs.node_starts();
    exec::for_each(starts, (volume, momentum), &|b, (vol, mom): (&mut [f64], &mut [Vector<D>])| {
        vol.fill(0.0);
        mom.fill(Vector::zeros());
        let k0 = starts[b];
        let mut add = |i: u32, k: usize, w: f64| {
            let m = measure[i as usize];
            vol[k - k0] += w * m;
            mom[k - k0] += vel[i as usize] * (w * m);
        };
        for &i in bins.block(2 * b) {
            cells[i as usize].for_each(|k, w| add(i, k, w));
        }
        for &i in bins.block(2 * b + 1) {
            cells[i as usize].for_each_half(false, |k, w| add(i, k, w));
        }
        if b > 0 {
            for &i in bins.block(2 * b - 1) {
                cells[i as usize].for_each_half(true, |k, w| add(i, k, w));
            }
        }
    });
}

/// [`deposit`] on one thread, with the same bits and no binning. A node of block `b` receives
/// first from the grains of block `b` outside its top cell row (all in grain order), then the
/// lower corners of block `b`'s top-row grains, then the upper corners of block `b - 1`'s
/// (a node receives from both only when its block is one layer thick). So one pass in grain
/// order over the grains outside every top cell row (locating each grain, keeping its cell),
/// then the lower and then the upper corners of those inside, adds every node's terms in the
/// blocked deposit's order.
#[allow(clippy::too_many_arguments)]
fn deposit_serial<const D: usize>(
    locator: &Locator<D>,
    slabs: &Slabs,
    pos: &[Vector<D>],
    vel: &[Vector<D>],
    radius: &[f64],
    measure: &[f64],
    volume: &mut [f64],
    momentum: &mut [Vector<D>],
    work: &mut DepositWork<D>,
) {
    let blocks = slabs.len();
    volume.fill(0.0);
    momentum.fill(Vector::zeros());
    let mut add = |i: usize, k: usize, w: f64| {
        let m = measure[i];
        volume[k] += w * m;
        momentum[k] += vel[i] * (w * m);
    };
    // the cells first, then the corners: the locating pass has no stores to the node sums to
    // wait on, and the scattering passes have nothing else to do (measured faster than one
    // pass doing both)
    work.top.clear();
    for (i, cell) in work.cells.iter_mut().enumerate() {
        let (c, j_layer) = locator.grain_cell_and_layer(&pos[i], radius[i]);
        *cell = c;
        let b = slabs.block_of_layer(j_layer);
        if b + 1 < blocks && j_layer + 1 == slabs.layers(b).end {
            work.top.push(i as u32);
        }
    }
    let mut top = work.top.iter().peekable();
    for (i, cell) in work.cells.iter().enumerate() {
        if top.peek().is_some_and(|&&t| t as usize == i) {
            top.next();
        } else {
            cell.for_each(|k, w| add(i, k, w));
        }
    }
    // a block of one layer has both neighbours' top rows on its nodes: lower corners first
    for upper in [false, true] {
        for &i in &work.top {
            work.cells[i as usize].for_each_half(upper, |k, w| add(i as usize, k, w));
        }
    }
}

/// Interpolate a node field to a point: `Σ_k s(x - x_k) field_k` (eq. 17).
#[inline]
pub fn interpolate<const D: usize, T>(grid: &Grid<D>, x: &Vector<D>, field: &[T]) -> T
where
    T: Copy + num_traits::Zero + std::ops::Mul<f64, Output = T>,
{
    Cell::locate(grid, x).interpolate(field)
}
