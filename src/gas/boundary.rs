//! Boundaries and sources of eq. 8.
//!
//! - Walls are impermeable: no face crosses them, so the discrete normal flux is zero
//!   (`n·∇P = 0`); the wall node owns half a cell.
//! - The top row of nodes is either open, `P = 0` (Dirichlet; these nodes are not unknowns,
//!   and the discrete flux into them is the gas that leaves the box), or closed (a wall).
//! - Periodic axes have no boundary: the last node couples to the first.
//! - Gas injection `q` (volume at `P0` per unit time) over a region of nodes: a total rate `R`
//!   is shared by control volume, so the source density `q_k = R / Σ_{region} ΔV` is uniform
//!   over the region and node `k` receives `R ΔV_k / Σ ΔV`. Dirichlet nodes are excluded from
//!   every region (gas injected there would leave at once). A removal region (sink) works the
//!   same way with the opposite sign. Sources act during `[t_start, t_end)`; a step
//!   `[t, t + dt]` receives exactly `R · |[t, t + dt] ∩ [t_start, t_end]|`, so the gas ledger
//!   is exact for any step size.

use super::GasError;
use super::grid::Grid;

/// The top of the box (last axis, upper end).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum TopBoundary {
    /// `P = 0` on the top row of nodes (paper default).
    #[default]
    Open,
    /// An impermeable wall like the others.
    Closed,
}

/// A set of nodes, in integer node coordinates.
#[derive(Clone, Debug, PartialEq)]
pub enum NodeRegion {
    /// The bottom row of nodes (vertical index 0).
    BottomRow,
    /// The top row of nodes.
    TopRow,
    /// Rows `from..to` (vertical node index, end exclusive).
    Rows {
        /// First row.
        from: usize,
        /// One past the last row.
        to: usize,
    },
    /// The box `lo[d] <= k_d < hi[d]` (one entry per axis).
    Box {
        /// Lower node index per axis (inclusive).
        lo: Vec<usize>,
        /// Upper node index per axis (exclusive).
        hi: Vec<usize>,
    },
    /// An explicit list of linear node indices.
    Nodes(Vec<usize>),
}

/// A gas source (or sink): `rate` volume at `P0` per unit time, spread over `region` by control
/// volume, active during `[t_start, t_end)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Source {
    /// The nodes it is spread over.
    pub region: NodeRegion,
    /// Volume at `P0` per unit time (negative: a sink).
    pub rate: f64,
    /// Start of the active interval.
    pub t_start: f64,
    /// End of the active interval (exclusive).
    pub t_end: f64,
}

impl Source {
    /// A source active from `0` for ever.
    pub fn constant(region: NodeRegion, rate: f64) -> Self {
        Self { region, rate, t_start: 0.0, t_end: f64::INFINITY }
    }

    /// Volume delivered during `[t, t + dt]`: `rate · |[t, t + dt] ∩ [t_start, t_end]|`.
    #[inline]
    pub fn amount(&self, t: f64, dt: f64) -> f64 {
        let a = t.max(self.t_start);
        let b = (t + dt).min(self.t_end);
        if b > a { self.rate * (b - a) } else { 0.0 }
    }
}

/// A source resolved on the grid: node indices and their shares (summing to one).
#[derive(Clone, Debug)]
pub(crate) struct ResolvedSource {
    pub source: Source,
    pub nodes: Vec<usize>,
    pub share: Vec<f64>,
}

impl NodeRegion {
    /// The linear indices of the region, sorted and without duplicates.
    pub fn try_nodes<const D: usize>(&self, grid: &Grid<D>) -> Result<Vec<usize>, GasError> {
        let nz = grid.nodes()[D - 1];
        let rows = |from: usize, to: usize| -> Vec<usize> {
            (0..grid.len()).filter(|&k| (from..to).contains(&grid.coord(k, D - 1))).collect()
        };
        let mut nodes = match self {
            NodeRegion::BottomRow => rows(0, 1),
            NodeRegion::TopRow => rows(nz - 1, nz),
            NodeRegion::Rows { from, to } => {
                if *to > nz || from >= to {
                    return Err(GasError::BadRegion(format!("rows {from}..{to} outside 0..{nz}")));
                }
                rows(*from, *to)
            }
            NodeRegion::Box { lo, hi } => {
                if lo.len() != D || hi.len() != D {
                    return Err(GasError::BadRegion(format!("box corners need {D} entries")));
                }
                let n = grid.nodes();
                if (0..D).any(|d| hi[d] > n[d] || lo[d] >= hi[d]) {
                    return Err(GasError::BadRegion(format!("box {lo:?}..{hi:?} outside the nodes {n:?}")));
                }
                (0..grid.len())
                    .filter(|&k| {
                        let c = grid.coords(k);
                        (0..D).all(|d| lo[d] <= c[d] && c[d] < hi[d])
                    })
                    .collect()
            }
            NodeRegion::Nodes(list) => {
                if let Some(&k) = list.iter().find(|&&k| k >= grid.len()) {
                    return Err(GasError::BadRegion(format!("node {k} outside 0..{}", grid.len())));
                }
                list.clone()
            }
        };
        nodes.sort_unstable();
        nodes.dedup();
        Ok(nodes)
    }
}

impl ResolvedSource {
    /// Resolve `source` on `grid`, dropping Dirichlet nodes; shares by control volume.
    pub fn try_new<const D: usize>(
        grid: &Grid<D>,
        source: &Source,
        dirichlet: &[bool],
        what: &'static str,
        index: usize,
    ) -> Result<Self, GasError> {
        if !source.rate.is_finite() || source.t_end < source.t_start || source.t_start.is_nan() {
            return Err(GasError::BadSource { what, index, reason: "rate must be finite and t_start <= t_end" });
        }
        let nodes: Vec<usize> = source.region.try_nodes(grid)?.into_iter().filter(|&k| !dirichlet[k]).collect();
        if nodes.is_empty() {
            return Err(GasError::BadSource {
                what,
                index,
                reason: "the region holds no node that is not on the open top",
            });
        }
        let total: f64 = nodes.iter().map(|&k| grid.control_volume(k)).sum();
        let share = nodes.iter().map(|&k| grid.control_volume(k) / total).collect();
        Ok(Self { source: source.clone(), nodes, share })
    }
}

/// The Dirichlet mask: the top row if the top is open, nothing otherwise.
pub fn dirichlet_mask<const D: usize>(grid: &Grid<D>, top: TopBoundary) -> Vec<bool> {
    (0..grid.len()).map(|k| top == TopBoundary::Open && grid.is_top(k)).collect()
}
