//! `PressureSystem<D>`: eq. 8 integrated over the control volumes, the object every pressure
//! backend advances.
//!
//! Integrating `φ ∂P/∂t = Pe⁻¹ ∇·(κ ∇P) - ∇·u + q` (eq. 8) over the control volume of node `k`
//! and using two-point fluxes through its faces gives
//!
//! ```text
//!   c_k dP_k/dt = - Σ_{faces f = (k, m)} T_f (P_k - P_m) + S_k,
//!   c_k = ΔV_k φ_k,   T_f = A_f κ_f / (Pe l),   S_k = ΔV_k q_k - ΔV_k (∇·u)_k,
//! ```
//!
//! i.e. `C dP/dt = -A P + S` with `A` the symmetric, positive semi-definite weighted graph
//! Laplacian of the lattice (zero row sums; positive definite once the open top pins `P = 0`).
//! Multiplying each row by its control volume is what makes the operator symmetric.
//! Walls have no faces (zero normal flux). Dirichlet nodes (the open top) are not unknowns: they
//! hold `P = 0`, and `Σ_{faces (k, m), m Dirichlet} T_f (P_k - P_m)` is the rate at which gas
//! leaves the box ([`PressureSystem::outflow_rate`]).
//!
//! ## Blocks
//! The system carries the lattice's decomposition ([`Slabs`]). Faces are numbered node-major
//! (by lower node, then axis), so the faces a block owns (those whose lower node it owns) are
//! one contiguous range, and [`PressureSystem::update_coefficients`] runs block by block: each block
//! writes its own faces' `T_f` and its own nodes' `Σ T`, recomputing the `T_f` of the faces
//! to the ghost layer below from the same two node permeabilities (same bits as the owner's).

use super::fields::{FaceMean, Fields};
use super::grid::Grid;
use crate::decomp::Slabs;
use crate::decomp::exec::{self, Rows};

/// A face of the lattice: the two nodes it joins.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Face {
    /// The node below (lower index).
    pub lower: u32,
    /// The node above.
    pub upper: u32,
}

/// No face (past a wall).
const NO_FACE: u32 = u32::MAX;

/// Eq. 8 integrated over the control volumes, (M13): `C dP/dt = −A P + S`, with `C` the
/// storage `c_k`, `A` the face transmissibilities `T_f` and `S` the sources.
#[derive(Clone, Debug)]
pub struct PressureSystem<const D: usize> {
    shape: [usize; D],
    slabs: Slabs,
    faces: Vec<Face>,
    /// Faces whose lower node is `k`: `face_start[k]..face_start[k + 1]` (ascending axis).
    face_start: Vec<usize>,
    /// Per node and axis the faces below and above it: entry `2 (k D + d) + up`, or `NO_FACE`.
    node_faces: Vec<u32>,
    /// `A_f / l` per face (geometry only).
    face_geometry: Vec<f64>,
    /// `T_f = A_f κ_f / (Pe l)` per face.
    pub transmissibility: Vec<f64>,
    /// `Σ_{f ∋ k} T_f` per node (all faces, Dirichlet neighbours included).
    pub conductance_sum: Vec<f64>,
    /// `c_k = ΔV_k φ_k`.
    pub storage: Vec<f64>,
    /// `true` on Dirichlet (`P = 0`) nodes.
    pub dirichlet: Vec<bool>,
    /// Faces joining an unknown node to a Dirichlet node: `(unknown, dirichlet, face)`.
    boundary_faces: Vec<(u32, u32, u32)>,
    /// `S_k`: step-mean source rate of node `k` (volume per unit time).
    pub source: Vec<f64>,
    /// Incremented whenever `transmissibility` or `storage` change, so that backends know when
    /// to re-assemble and re-factor.
    pub version: u64,
}

impl<const D: usize> PressureSystem<D> {
    /// The system on `grid`, decomposed into the blocks `slabs` (of the same lattice).
    pub fn new(grid: &Grid<D>, dirichlet: Vec<bool>, slabs: Slabs) -> Self {
        let n = grid.len();
        assert!(n < u32::MAX as usize, "grid too large for 32-bit node indices");
        assert_eq!(slabs.node_starts().last(), Some(&n), "the blocks must tile the lattice");
        let mut faces = Vec::with_capacity(D * n);
        let mut face_geometry = Vec::with_capacity(D * n);
        let mut face_start = Vec::with_capacity(n + 1);
        let mut node_faces = vec![NO_FACE; 2 * D * n];
        for k in 0..n {
            face_start.push(faces.len());
            for d in 0..D {
                if let Some(m) = grid.neighbour(k, d, true) {
                    node_faces[2 * (k * D + d) + 1] = faces.len() as u32;
                    node_faces[2 * (m * D + d)] = faces.len() as u32;
                    faces.push(Face { lower: k as u32, upper: m as u32 });
                    face_geometry.push(grid.face_area(k, d) / grid.lattice());
                }
            }
        }
        face_start.push(faces.len());
        let mut boundary_faces = Vec::new();
        for (f, face) in faces.iter().enumerate() {
            let (a, b) = (face.lower as usize, face.upper as usize);
            match (dirichlet[a], dirichlet[b]) {
                (false, true) => boundary_faces.push((a as u32, b as u32, f as u32)),
                (true, false) => boundary_faces.push((b as u32, a as u32, f as u32)),
                _ => {}
            }
        }
        let nf = faces.len();
        Self {
            shape: grid.nodes(),
            slabs,
            faces,
            face_start,
            node_faces,
            face_geometry,
            transmissibility: vec![0.0; nf],
            conductance_sum: vec![0.0; n],
            storage: vec![0.0; n],
            dirichlet,
            boundary_faces,
            source: vec![0.0; n],
            version: 0,
        }
    }

    /// Number of nodes (unknowns and Dirichlet nodes).
    #[inline]
    pub fn len(&self) -> usize {
        self.storage.len()
    }

    /// No nodes.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.storage.is_empty()
    }

    /// Nodes per axis of the underlying grid.
    #[inline]
    pub fn shape(&self) -> [usize; D] {
        self.shape
    }

    /// The blocks of the lattice.
    #[inline]
    pub fn slabs(&self) -> &Slabs {
        &self.slabs
    }

    /// Faces, numbered node-major (by lower node, then axis).
    #[inline]
    pub fn faces(&self) -> &[Face] {
        &self.faces
    }

    /// Faces joining an unknown to a Dirichlet node, as `(unknown, dirichlet, face)`.
    #[inline]
    pub fn boundary_faces(&self) -> &[(u32, u32, u32)] {
        &self.boundary_faces
    }

    /// Set `T_f` and `c_k` from the fields: `T_f = A_f mean(κ_k, κ_m) / (Pe l)`, `c_k = ΔV_k φ_k`
    /// (block by block, see the module docs).
    pub fn update_coefficients(
        &mut self,
        grid: &Grid<D>,
        fields: &Fields<D>,
        (peclet, mean): (f64, FaceMean),
        active: &std::ops::Range<usize>,
    ) {
        let inv_pe = 1.0 / peclet;
        let (faces, geometry, face_start, node_faces) =
            (&self.faces, &self.face_geometry, &self.face_start, &self.node_faces);
        let kappa = &fields.permeability;
        let t_of = |f: usize| {
            let face = faces[f];
            geometry[f] * mean.apply(kappa[face.lower as usize], kappa[face.upper as usize]) * inv_pe
        };
        let starts = self.slabs.node_starts();
        let data = (
            Rows { ptr: face_start, val: &mut self.transmissibility[..] },
            &mut self.conductance_sum[..],
            &mut self.storage[..],
        );
        exec::for_each(starts, data, &|b, (t, sum, storage): (Rows<'_, f64>, &mut [f64], &mut [f64])| {
            if !active.contains(&b) {
                return;
            }
            let k0 = starts[b];
            let base = t.ptr[0];
            for f in base..base + t.val.len() {
                t.val[f - base] = t_of(f);
            }
            for (i, (s, c)) in sum.iter_mut().zip(storage.iter_mut()).enumerate() {
                let k = k0 + i;
                let mut acc = 0.0;
                for &f in &node_faces[2 * k * D..2 * (k + 1) * D] {
                    if f != NO_FACE {
                        let f = f as usize;
                        acc += if f >= base { t.val[f - base] } else { t_of(f) };
                    }
                }
                *s = acc;
                *c = grid.control_volume(k) * fields.porosity[k];
            }
        });
        self.version += 1;
    }
    /// `out = A p`: `out_k = Σ_{f ∋ k} T_f (p_k - p_m)` at every node.
    pub fn apply(&self, p: &[f64], out: &mut [f64]) {
        out.fill(0.0);
        for (face, &t) in self.faces.iter().zip(&self.transmissibility) {
            let (a, b) = (face.lower as usize, face.upper as usize);
            let flux = t * (p[a] - p[b]);
            out[a] += flux;
            out[b] -= flux;
        }
    }

    /// Rate at which gas leaves through the Dirichlet nodes: `Σ_{boundary faces} T_f (p_k - p_D)`.
    pub fn outflow_rate(&self, p: &[f64]) -> f64 {
        self.boundary_faces
            .iter()
            .map(|&(k, m, f)| self.transmissibility[f as usize] * (p[k as usize] - p[m as usize]))
            .sum()
    }

    /// `Σ_{boundary faces} T_f`: the outflow per unit uniform pressure.
    pub fn boundary_conductance(&self) -> f64 {
        self.boundary_faces.iter().map(|&(_, _, f)| self.transmissibility[f as usize]).sum()
    }

    /// Explicit (forward Euler) stability limit `min_k c_k / Σ_{f ∋ k} T_f` over unknowns: below
    /// it the update `P_k ← P_k (1 - h ΣT/c) + h Σ T P_m / c` is a convex combination
    /// (discrete maximum principle), and it is the Gershgorin bound `2 / λ_max(C⁻¹A)` too.
    pub fn explicit_limit(&self) -> f64 {
        self.explicit_limit_on(&crate::decomp::team::Threads)
    }

    /// [`Self::explicit_limit`] over the blocks `team` owns, the smallest on every member.
    pub fn explicit_limit_on<T: crate::decomp::team::Team>(&self, team: &T) -> f64 {
        let starts = self.slabs.node_starts();
        let block_min = |b: usize, (): ()| {
            { starts[b]..starts[b + 1] }
                .filter(|&k| !self.dirichlet[k])
                .map(|k| self.storage[k] / self.conductance_sum[k])
                .fold(f64::INFINITY, f64::min)
        };
        let owned = team.owned_blocks(starts.len() - 1);
        let mine = exec::over(
            starts,
            (),
            &|b, ()| if owned.contains(&b) { block_min(b, ()) } else { f64::INFINITY },
            &f64::min,
        );
        team.min(mine)
    }
}
