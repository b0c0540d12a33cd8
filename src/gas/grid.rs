//! `Grid<D>`: the pressure lattice (paper §II C, eq. 13).
//!
//! Nodes sit at `x_k = k l` along every axis, wall nodes included: a walled axis of length
//! `L = n l` has the `n + 1` nodes `0, l, …, n l`; a periodic axis has the `n` nodes
//! `0, …, (n-1) l` and node `n` is node `0`. The lattice constant `l` is the paper's length
//! unit (so `l = 1` in a nondimensional run) but is kept a parameter so that convergence
//! studies can refine it.
//!
//! Each node owns the control volume (dual cell) `ΔV_k = Π_d w_d(k_d) l` with `w_d = ½` on a
//! wall node and `1` otherwise: half a cell on a wall, a quarter (2D) or an eighth (3D) in a
//! corner, a full cell on a periodic axis. The control volumes tile the box exactly,
//! `Σ_k ΔV_k = Π_d L_d`.
//!
//! Linear node index: axis 0 varies fastest, `k = Σ_d k_d s_d` with strides `s_0 = 1`,
//! `s_{d+1} = s_d n_d`. The last axis is vertical.

use super::GasError;
use crate::domain::Domain;
use crate::space::Vector;

/// Tolerance, relative to `l`, for "the box length is a multiple of the lattice constant".
const LATTICE_FIT: f64 = 1e-9;

/// The pressure lattice (`docs/model.md` §2): nodes `x_k = k l`, wall nodes on walled axes,
/// control volumes `ΔV_k` (M3).
#[derive(Clone, Debug)]
pub struct Grid<const D: usize> {
    lattice: f64,
    /// Cells per axis `n_d = L_d / l`.
    cells: [usize; D],
    /// Nodes per axis: `n_d + 1` on a walled axis, `n_d` on a periodic one.
    nodes: [usize; D],
    periodic: [bool; D],
    stride: [usize; D],
    len: usize,
    volume: Vec<f64>,
    /// Neighbour table: entry `2 (k D + d) + up` is the neighbour of `k` along `d`, or `NONE`.
    neighbours: Vec<u32>,
    /// Face areas: entry `k D + d` is the area of the face between `k` and its upper neighbour
    /// along `d` (tabulated: the field updates read it per node and step).
    face_areas: Vec<f64>,
}

/// No neighbour (past a wall).
const NONE: u32 = u32::MAX;

impl<const D: usize> Grid<D> {
    /// Lattice of constant `lattice` on the box of `domain`.
    ///
    /// Errors: a non-positive lattice constant, a box length that is not a multiple of it, a
    /// walled axis with fewer than one cell, a periodic axis with fewer than three nodes (the
    /// two neighbours of a node must differ).
    pub fn try_new(domain: &Domain<D>, lattice: f64) -> Result<Self, GasError> {
        if !(lattice.is_finite() && lattice > 0.0) {
            return Err(GasError::InvalidParameter {
                name: "lattice",
                value: lattice,
                reason: "must be finite and positive",
            });
        }
        let mut cells = [0usize; D];
        let mut nodes = [0usize; D];
        let mut stride = [0usize; D];
        let mut len = 1usize;
        for d in 0..D {
            let n = domain.size[d] / lattice;
            let rounded = n.round();
            if !(n.is_finite() && (n - rounded).abs() <= LATTICE_FIT * n.max(1.0) && rounded >= 1.0) {
                return Err(GasError::LatticeMismatch { axis: d, length: domain.size[d], lattice });
            }
            cells[d] = rounded as usize;
            nodes[d] = if domain.periodic[d] { cells[d] } else { cells[d] + 1 };
            if domain.periodic[d] && nodes[d] < 3 {
                return Err(GasError::PeriodicTooShort { axis: d, nodes: nodes[d] });
            }
            stride[d] = len;
            len *= nodes[d];
        }
        if len >= NONE as usize {
            return Err(GasError::InvalidParameter {
                name: "lattice",
                value: lattice,
                reason: "too many nodes for 32-bit node indices",
            });
        }
        let mut grid = Self {
            lattice,
            cells,
            nodes,
            periodic: domain.periodic,
            stride,
            len,
            volume: Vec::new(),
            neighbours: Vec::new(),
            face_areas: Vec::new(),
        };
        grid.volume = (0..len).map(|k| grid.compute_volume(k)).collect();
        let mut table = vec![NONE; 2 * D * len];
        for k in 0..len {
            for d in 0..D {
                for up in [false, true] {
                    if let Some(m) = grid.compute_neighbour(k, d, up) {
                        table[2 * (k * D + d) + up as usize] = m as u32;
                    }
                }
            }
        }
        grid.neighbours = table;
        grid.face_areas = (0..len * D).map(|e| grid.compute_face_area(e / D, e % D)).collect();
        Ok(grid)
    }

    /// Number of nodes.
    #[inline]
    pub fn len(&self) -> usize {
        self.len
    }

    /// No nodes.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Lattice constant `l`.
    #[inline]
    pub fn lattice(&self) -> f64 {
        self.lattice
    }

    /// Nodes per axis.
    #[inline]
    pub fn nodes(&self) -> [usize; D] {
        self.nodes
    }

    /// Cells per axis, `L_d / l`.
    #[inline]
    pub fn cells(&self) -> [usize; D] {
        self.cells
    }

    /// Periodic axes.
    #[inline]
    pub fn periodic(&self) -> [bool; D] {
        self.periodic
    }

    /// Linear index stride of axis `d`.
    #[inline]
    pub fn stride(&self, d: usize) -> usize {
        self.stride[d]
    }

    /// Integer coordinates of node `k`.
    #[inline]
    pub fn coords(&self, k: usize) -> [usize; D] {
        let mut c = [0usize; D];
        let mut r = k;
        for d in 0..D {
            c[d] = r % self.nodes[d];
            r /= self.nodes[d];
        }
        c
    }

    /// Linear index of the node with integer coordinates `c`.
    #[inline]
    pub fn index(&self, c: [usize; D]) -> usize {
        c.iter().zip(&self.stride).map(|(a, s)| a * s).sum()
    }

    /// Position `x_k = k l`.
    #[inline]
    pub fn position(&self, k: usize) -> Vector<D> {
        let c = self.coords(k);
        Vector::<D>::from_fn(|d, _| c[d] as f64 * self.lattice)
    }

    /// Coordinate `k_d` of node `k` along axis `d`.
    #[inline]
    pub fn coord(&self, k: usize, d: usize) -> usize {
        (k / self.stride[d]) % self.nodes[d]
    }

    /// True if integer coordinate `i` on axis `d` is a wall node (first or last node of a
    /// walled axis).
    #[inline]
    pub fn is_wall_coord(&self, d: usize, i: usize) -> bool {
        !self.periodic[d] && (i == 0 || i + 1 == self.nodes[d])
    }

    /// Width factor `w_d` of the control volume along axis `d`: ½ on a wall node, 1 otherwise.
    #[inline]
    pub fn width_factor(&self, d: usize, i: usize) -> f64 {
        if self.is_wall_coord(d, i) { 0.5 } else { 1.0 }
    }

    /// Neighbour of `k` one step up (`up = true`) or down along axis `d`, wrapping on a
    /// periodic axis; `None` past a wall.
    #[inline]
    pub fn neighbour(&self, k: usize, d: usize, up: bool) -> Option<usize> {
        let m = self.neighbours[2 * (k * D + d) + up as usize];
        (m != NONE).then_some(m as usize)
    }

    fn compute_neighbour(&self, k: usize, d: usize, up: bool) -> Option<usize> {
        let i = self.coord(k, d);
        let n = self.nodes[d];
        let s = self.stride[d];
        match (up, self.periodic[d]) {
            (true, _) if i + 1 < n => Some(k + s),
            (true, true) => Some(k + s - n * s),
            (false, _) if i > 0 => Some(k - s),
            (false, true) => Some(k + (n - 1) * s),
            _ => None,
        }
    }

    /// Control volume `ΔV_k = Π_d w_d l` (half a cell on a wall, a quarter/eighth in a corner).
    #[inline]
    pub fn control_volume(&self, k: usize) -> f64 {
        self.volume[k]
    }

    /// All control volumes.
    #[inline]
    pub fn control_volumes(&self) -> &[f64] {
        &self.volume
    }

    /// Area of the face between `k` and its upper neighbour along `d`: the cross-section of
    /// the control volume transverse to `d`, `Π_{d' ≠ d} w_{d'} l`.
    #[inline]
    pub fn face_area(&self, k: usize, d: usize) -> f64 {
        self.face_areas[k * D + d]
    }

    fn compute_face_area(&self, k: usize, d: usize) -> f64 {
        let mut a = 1.0;
        for e in 0..D {
            if e != d {
                a *= self.width_factor(e, self.coord(k, e)) * self.lattice;
            }
        }
        a
    }

    /// True if `k` is in the top row of nodes (last node of the vertical axis).
    #[inline]
    pub fn is_top(&self, k: usize) -> bool {
        self.coord(k, D - 1) + 1 == self.nodes[D - 1]
    }

    fn compute_volume(&self, k: usize) -> f64 {
        (0..D).map(|d| self.width_factor(d, self.coord(k, d)) * self.lattice).product()
    }
}
