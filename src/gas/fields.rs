//! Node fields derived from the grains (paper §II C, eqs. 1, 13–17).
//!
//! - Solid fraction `φs,k = c_D Σ_i s(x_i - x_k) V_i / ΔV_k` (c_2 = 2/3 maps a 2D area fraction
//!   to a volume fraction, c_3 = 1). Kept both *uncut* ([`Fields::solid_fraction_raw`]) and
//!   *cut* `max(φs, φmin)` ([`Fields::solid_fraction`], paper §II C, `φmin = 0.25`). As a guard
//!   against a halo overshoot the cut value is also capped at `φs,max` (default 0.9; a physical
//!   packing stays below 0.6 in 2D after the 2/3 map and 0.74 in 3D, so the cap never acts on
//!   one; [`Fields::capped_nodes`] counts the nodes where it did).
//! - Porosity `φ = 1 - φs`, the storage coefficient of eq. 8. **Decision**: by default the
//!   storage uses the *uncut* solid fraction ([`StoragePorosity::Uncut`]): `φ` in eq. 8 is the
//!   gas volume per unit volume (it comes from the gas mass balance, eqs. 2–7), and clear gas
//!   must store like clear gas (`φ = 1`), whereas the cutoff is a regularisation of the drag and
//!   the permeability. [`StoragePorosity::Cut`] (`φ = 1 - max(φs, φmin)`) is offered to test the
//!   other reading.
//! - Permeability (Carman–Kozeny, eq. 1): `κ/κ0 = (1 - φs)³ / φs²` with the *cut* `φs`;
//!   under the paper's eq. 18 reading ([`GasFlux::Eq18`]) divided by `1 + φs`.
//! - Face permeability `κ_f` between neighbours `k, m`: **harmonic** mean `2 κ_k κ_m / (κ_k + κ_m)`
//!   by default ([`FaceMean::Harmonic`]): the face conductance of two half-cells in series, the
//!   standard two-point flux choice; it makes a dense layer next to a void limit the flow as it
//!   should. [`FaceMean::Arithmetic`] is offered; both are second-order for smooth `κ`.
//! - Grain velocity (eqs. 15–16): `u_k = c_D Σ_i s V_i v_i / ΔV_k / φs,k` with the cut `φs`
//!   (the model's choice: in a dilute node the mean velocity is scaled down by `φs/φmin`).
//! - Discrete `∇·u` in flux form: the grain volume flux through the face between `k` and `m`
//!   along axis `d` is `A_f (u_{k,d} + u_{m,d}) / 2`; `ΔV_k (∇·u)_k` is the net outflow of node
//!   `k`. No face crosses a wall, so `Σ_k ΔV_k (∇·u)_k = 0` exactly (telescoping) in a walled
//!   box; in the interior it is the central difference `(u_{k+1} - u_{k-1}) / 2l`.
//! - Pressure gradient at nodes: central differences `(P_{k+e} - P_{k-e}) / 2l` inside and along
//!   periodic axes; at the open top the one-sided `(P_k - P_{k-e}) / l`. At a wall node the
//!   normal component is, by default, the one-sided difference into the box
//!   ([`WallGradient::OneSided`], the face gradient at `l/2`). The alternative
//!   [`WallGradient::Zero`] imposes the boundary condition `n·∇P = 0` on the node value; the
//!   force on grains in the wall half-cell is then interpolated from zero and they are barely
//!   lifted — the "stationary layer at the very bottom" that the paper attributes to its
//!   pressure discretisation. Tangential components at walls are central.

use std::ops::Range;

use super::grid::Grid;
use crate::decomp::Slabs;
use crate::decomp::exec;
use crate::space::{Vector, fraction_map};

/// Which solid fraction the storage term `φ ∂P/∂t` of eq. 8 uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum StoragePorosity {
    /// `φ = 1 - φs` with the uncut deposit (default).
    #[default]
    Uncut,
    /// `φ = 1 - max(φs, φmin)`.
    Cut,
}

/// Mean of node permeabilities on a face.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum FaceMean {
    /// `2 κ_k κ_m / (κ_k + κ_m)` (default).
    #[default]
    Harmonic,
    /// `(κ_k + κ_m) / 2`.
    Arithmetic,
}

impl FaceMean {
    /// The face value of two node values `a`, `b`.
    #[inline]
    pub fn apply(self, a: f64, b: f64) -> f64 {
        match self {
            FaceMean::Harmonic => 2.0 * a * b / (a + b),
            FaceMean::Arithmetic => 0.5 * (a + b),
        }
    }
}

/// Normal component of `∇P` at a wall node.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum WallGradient {
    /// One-sided difference into the box (default).
    #[default]
    OneSided,
    /// Zero (the boundary condition imposed on the node value).
    Zero,
}

/// Which gas flux the Darcy term carries.
///
/// The model as written (eqs. 2–8) takes the gas flux relative to the grains, `φ(v - u) =
/// -κ∇P/μ`, and a suspension sedimenting against a closed bottom then falls at
/// `u = (1 - φs)³/φs` (the model-consistent law). The paper's eq. 18 writes the flux as
/// `u - κ∇P/μ`, the porosity dropped, and its eq. 20, `u = (1 - φs)³/(φs(1 + φs))`, which its
/// measurements follow, is that reading's settling speed. [`GasFlux::Eq18`] carries that factor
/// in the one place that reproduces eq. 20 for a settling suspension *and* lowers the minimum
/// fluidization speed by the same factor, the Darcy coefficient: `κ/κ0 = (1 - φs)³ /
/// (φs² (1 + φs))` (the issue-15 reading of how the paper's code may have carried it; eq. 18's
/// flux put literally into the mass balance would give eq. 20 for settling but leave U_mf as
/// written, since a fixed bed has `u = 0`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum GasFlux {
    /// The model as written: `κ/κ0 = (1 - φs)³ / φs²` (default).
    #[default]
    Model,
    /// The paper's eq. 18 reading: `κ/κ0 = (1 - φs)³ / (φs² (1 + φs))`, settling at eq. 20.
    Eq18,
}

impl GasFlux {
    /// `κ/κ0` at the cut solid fraction `phi_s`.
    #[inline]
    pub fn permeability(self, phi_s: f64) -> f64 {
        match self {
            GasFlux::Model => carman_kozeny(phi_s),
            GasFlux::Eq18 => carman_kozeny(phi_s) / (1.0 + phi_s),
        }
    }
}

/// Carman–Kozeny permeability in units of `κ0` (paper eq. 1, `docs/model.md` (M10)):
/// `κ/κ0 = (1 - φs)³ / φs²`.
///
/// ```
/// use grainflow::gas::fields::carman_kozeny;
/// assert_eq!(carman_kozeny(0.5), 0.5);
/// // the cutoff φmin = 0.25 bounds the permeability of clear gas
/// assert_eq!(carman_kozeny(0.25), 6.75);
/// ```
#[inline]
pub fn carman_kozeny(phi_s: f64) -> f64 {
    let phi = 1.0 - phi_s;
    phi * phi * phi / (phi_s * phi_s)
}

/// Parameters of the field construction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FieldConfig {
    /// The cut `φmin` of (M8).
    pub phi_min: f64,
    /// The cap `φs,max` of (M8).
    pub phi_s_max: f64,
    /// Which `φ` stores gas in (M12).
    pub storage: StoragePorosity,
    /// `∇P` on wall nodes.
    pub wall_gradient: WallGradient,
    /// The gas flux law (`docs/model.md` §14).
    pub flux: GasFlux,
}

/// The node fields. All arrays have one entry per node.
#[derive(Clone, Debug)]
pub struct Fields<const D: usize> {
    /// `Σ_i s V_i` (grain measure on the node).
    pub deposit_volume: Vec<f64>,
    /// `Σ_i s V_i v_i`.
    pub deposit_momentum: Vec<Vector<D>>,
    /// Uncut `φs`.
    pub solid_fraction_raw: Vec<f64>,
    /// Cut `φs = min(max(φs, φmin), φs,max)`: permeability, grain velocity, drag (eq. 10).
    pub solid_fraction: Vec<f64>,
    /// Storage porosity `φ` of eq. 8 (see [`StoragePorosity`]).
    pub porosity: Vec<f64>,
    /// `κ/κ0` (eq. 1) from the cut `φs`.
    pub permeability: Vec<f64>,
    /// Grain velocity field `u_k` (eqs. 15–16).
    pub velocity: Vec<Vector<D>>,
    /// `ΔV_k (∇·u)_k`: net grain volume outflow of the control volume (flux form).
    pub divergence: Vec<f64>,
    /// `(∇P)_k`.
    pub pressure_gradient: Vec<Vector<D>>,
    /// `(∇P)_k / φs,k` with the cut `φs`: the node field that eq. 17 interpolates to the grains,
    /// kept current by both [`Self::update_gradient`] and [`Self::update_from_solid_fraction`].
    pub gradient_over_solid: Vec<Vector<D>>,
    /// Nodes where the cap `φs,max` acted at the last update.
    pub capped_nodes: usize,
}

impl<const D: usize> Fields<D> {
    /// Zero fields on `n` nodes.
    pub fn new(n: usize) -> Self {
        Self {
            deposit_volume: vec![0.0; n],
            deposit_momentum: vec![Vector::zeros(); n],
            solid_fraction_raw: vec![0.0; n],
            solid_fraction: vec![0.0; n],
            porosity: vec![1.0; n],
            permeability: vec![0.0; n],
            velocity: vec![Vector::zeros(); n],
            divergence: vec![0.0; n],
            pressure_gradient: vec![Vector::zeros(); n],
            gradient_over_solid: vec![Vector::zeros(); n],
            capped_nodes: 0,
        }
    }

    /// Fill every derived field from [`Self::deposit_volume`] and [`Self::deposit_momentum`],
    /// block by block, on the blocks `active` (all of them in one process; a rank's and one
    /// either side across ranks, `docs/model.md` §16).
    pub fn update_from_deposit(&mut self, grid: &Grid<D>, cfg: &FieldConfig, slabs: &Slabs, active: &Range<usize>) {
        self.node_pass(grid, cfg, slabs, true, active);
        self.neighbour_pass(grid, slabs, active);
    }

    /// Fill the cut `φs`, `φ`, `κ`, `u` and `∇·u` from [`Self::solid_fraction_raw`] and
    /// [`Self::deposit_momentum`].
    pub fn update_from_solid_fraction(&mut self, grid: &Grid<D>, cfg: &FieldConfig, slabs: &Slabs) {
        let all = 0..slabs.len();
        self.node_pass(grid, cfg, slabs, false, &all);
        self.neighbour_pass(grid, slabs, &all);
    }

    /// The node-local fields (uncut `φs` from the deposit if `from_deposit`, cut `φs`, `φ`,
    /// `κ` (eq. 1), `u` (eqs. 15–16)), block by block.
    fn node_pass(
        &mut self,
        grid: &Grid<D>,
        cfg: &FieldConfig,
        slabs: &Slabs,
        from_deposit: bool,
        active: &Range<usize>,
    ) {
        let c = fraction_map::<D>();
        let starts = slabs.node_starts();
        let (volume, momentum) = (&self.deposit_volume, &self.deposit_momentum);
        let data = (
            &mut self.solid_fraction_raw[..],
            &mut self.solid_fraction[..],
            &mut self.porosity[..],
            &mut self.permeability[..],
            &mut self.velocity[..],
        );
        type Piece<'a, const D: usize> =
            (&'a mut [f64], &'a mut [f64], &'a mut [f64], &'a mut [f64], &'a mut [Vector<D>]);
        let pass = |b: usize, (raw, solid, porosity, kappa, velocity): Piece<'_, D>| {
            let mut capped = 0;
            if !active.contains(&b) {
                return capped;
            }
            for i in 0..raw.len() {
                let k = starts[b] + i;
                if from_deposit {
                    raw[i] = c * volume[k] / grid.control_volume(k);
                }
                let r = raw[i];
                if r > cfg.phi_s_max {
                    capped += 1;
                }
                let cut = r.max(cfg.phi_min).min(cfg.phi_s_max);
                solid[i] = cut;
                porosity[i] = match cfg.storage {
                    StoragePorosity::Uncut => 1.0 - r.min(cfg.phi_s_max),
                    StoragePorosity::Cut => 1.0 - cut,
                };
                kappa[i] = cfg.flux.permeability(cut);
                velocity[i] = momentum[k] * (c / (grid.control_volume(k) * cut));
            }
            capped
        };
        self.capped_nodes = exec::over(starts, data, &pass, &|a, b| a + b);
    }

    /// The fields that read the ghost layers: `ΔV (∇·u)` and `∇P/φs`.
    fn neighbour_pass(&mut self, grid: &Grid<D>, slabs: &Slabs, active: &Range<usize>) {
        let starts = slabs.node_starts();
        let (velocity, gradient, solid) = (&self.velocity, &self.pressure_gradient, &self.solid_fraction);
        let data = (&mut self.divergence[..], &mut self.gradient_over_solid[..]);
        exec::for_each(starts, data, &|b, (div, over): (&mut [f64], &mut [Vector<D>])| {
            if !active.contains(&b) {
                return;
            }
            for i in 0..div.len() {
                let k = starts[b] + i;
                div[i] = divergence_at(grid, velocity, k);
                over[i] = gradient[k] / solid[k];
            }
        });
    }

    /// `(∇P)_k` at every node (see the module docs for walls and the open top), and `∇P/φs`,
    /// block by block.
    pub fn update_gradient(
        &mut self,
        grid: &Grid<D>,
        p: &[f64],
        dirichlet: &[bool],
        wall: WallGradient,
        slabs: &Slabs,
        active: &Range<usize>,
    ) {
        let inv_l = 1.0 / grid.lattice();
        let starts = slabs.node_starts();
        let solid = &self.solid_fraction;
        let data = (&mut self.pressure_gradient[..], &mut self.gradient_over_solid[..]);
        exec::for_each(starts, data, &|b, (grad, over): (&mut [Vector<D>], &mut [Vector<D>])| {
            if !active.contains(&b) {
                return;
            }
            for i in 0..grad.len() {
                let k = starts[b] + i;
                let mut g = Vector::<D>::zeros();
                for d in 0..D {
                    let lo = grid.neighbour(k, d, false);
                    let hi = grid.neighbour(k, d, true);
                    // The open top is not a wall: its normal gradient is always one-sided.
                    let one_sided = wall == WallGradient::OneSided || (d == D - 1 && dirichlet[k]);
                    g[d] = match (lo, hi) {
                        (Some(a), Some(b)) => 0.5 * (p[b] - p[a]) * inv_l,
                        (Some(a), None) if one_sided => (p[k] - p[a]) * inv_l,
                        (None, Some(b)) if one_sided => (p[b] - p[k]) * inv_l,
                        _ => 0.0,
                    };
                }
                grad[i] = g;
                over[i] = g / solid[k];
            }
        });
    }
}

/// `ΔV_k (∇·u)_k`: the net grain volume outflow of node `k` through its faces, each face's
/// flux `A_f (u_{k,d} + u_{m,d}) / 2` computed from its lower node as the owner does (so the
/// two nodes of a face see the same bits and the sum telescopes).
#[inline]
fn divergence_at<const D: usize>(grid: &Grid<D>, velocity: &[Vector<D>], k: usize) -> f64 {
    let mut div = 0.0;
    for d in 0..D {
        if let Some(m) = grid.neighbour(k, d, false) {
            div -= grid.face_area(m, d) * 0.5 * (velocity[m][d] + velocity[k][d]);
        }
        if let Some(m) = grid.neighbour(k, d, true) {
            div += grid.face_area(k, d) * 0.5 * (velocity[k][d] + velocity[m][d]);
        }
    }
    div
}
