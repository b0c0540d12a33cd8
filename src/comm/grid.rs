//! The rank grid: the box cut along each axis at lattice cell faces, one box per rank
//! (`docs/model.md` §16, "Boxes").
//!
//! Each axis is cut by a [`RankSlabs`] (one piece on an axis the ranks do not cut); rank `r`
//! owns the box of its coordinates `c_a` along each axis, `r = Σ c_a s_a` with the last
//! (vertical) axis fastest, `s_{D−1} = 1`. Slabs are the grid `1 × … × 1 × K`, with the ranks
//! in the order of their slabs. A shift along axis `a` ([`RankGrid::line`]) talks to the ranks
//! `± s_a` away; the exchanges run the axes in turn, so that what a rank received along one
//! axis travels on along the next, and a corner's grains reach the diagonal neighbour through
//! the face neighbours.

use super::{CommError, Line, RankSlabs};
use crate::space::Vector;

/// The boxes of the ranks (see the module).
#[derive(Clone, Debug, PartialEq)]
pub struct RankGrid<const D: usize> {
    /// The cuts along each axis.
    axes: [RankSlabs; D],
    /// Ranks between two neighbours along each axis.
    strides: [usize; D],
}

impl<const D: usize> From<RankSlabs> for RankGrid<D> {
    /// The slabs as a grid: the vertical axis cut by them, the others whole.
    fn from(vertical: RankSlabs) -> Self {
        Self::from_axes(std::array::from_fn(|a| if a == D - 1 { vertical.clone() } else { RankSlabs::whole() }))
    }
}

impl<const D: usize> RankGrid<D> {
    /// The grid of the cuts along each axis.
    pub fn from_axes(axes: [RankSlabs; D]) -> Self {
        let mut strides = [1; D];
        for a in (0..D.saturating_sub(1)).rev() {
            strides[a] = strides[a + 1] * axes[a + 1].ranks();
        }
        Self { axes, strides }
    }

    /// `dims[a]` ranks along each axis `a` of a box of `size`, on lattice cells of `cell`, each
    /// axis cut at about equal grain counts of `points` ([`RankSlabs::try_balanced`] on that
    /// axis's cell layers). The counts are integers: every rank places the same cuts.
    pub fn try_balanced(
        points: &[Vector<D>],
        size: &Vector<D>,
        cell: f64,
        dims: [usize; D],
    ) -> Result<Self, CommError> {
        let mut axes = Vec::with_capacity(D);
        for a in 0..D {
            axes.push(if dims[a] == 1 {
                RankSlabs::whole()
            } else {
                let counts = RankSlabs::layer_counts(points.iter().map(|p| p[a]), size[a], cell);
                RankSlabs::try_balanced(&counts, cell, dims[a])?
            });
        }
        Ok(Self::from_axes(axes.try_into().expect("one cut per axis")))
    }

    /// Ranks along each axis.
    pub fn dims(&self) -> [usize; D] {
        std::array::from_fn(|a| self.axes[a].ranks())
    }

    /// Number of ranks.
    pub fn ranks(&self) -> usize {
        self.axes.iter().map(RankSlabs::ranks).product()
    }

    /// Whether only the vertical axis is cut (the slabs the gas and the time-of-contact
    /// sweeps run on).
    pub fn is_slabs(&self) -> bool {
        self.axes[..D - 1].iter().all(|s| s.ranks() == 1)
    }

    /// The cuts of the vertical axis.
    pub fn vertical(&self) -> &RankSlabs {
        &self.axes[D - 1]
    }

    /// Rank `rank`'s place along each axis.
    pub fn coords(&self, rank: usize) -> [usize; D] {
        std::array::from_fn(|a| rank / self.strides[a] % self.axes[a].ranks())
    }

    /// The rank owning point `p` (below the first cut of an axis is the first rank's, past the
    /// last the last rank's: every point is owned).
    #[inline]
    pub fn owner(&self, p: &Vector<D>) -> usize {
        (0..D).map(|a| self.axes[a].owner(p[a]) * self.strides[a]).sum()
    }

    /// Rank `rank`'s line along axis `a`: the ranks that differ from it in that coordinate.
    pub fn line(&self, axis: usize, rank: usize) -> Line {
        Line { stride: self.strides[axis], coord: self.coords(rank)[axis], len: self.axes[axis].ranks() }
    }

    /// Rank `rank`'s box along axis `a`, `[lo, hi)` (infinite for the outer faces of an axis
    /// the ranks do not cut, the box's walls for the cut axes' outer faces).
    pub fn bounds(&self, rank: usize, axis: usize) -> (f64, f64) {
        self.axes[axis].bounds(self.coords(rank)[axis])
    }

    /// The thinnest box along a cut axis: its rank's place on that axis, the axis and the
    /// thickness (`None` when no axis is cut).
    pub fn thinnest(&self) -> Option<(usize, usize, f64)> {
        (0..D).filter_map(|a| self.axes[a].thinnest().map(|(c, t)| (c, a, t))).min_by(|x, y| x.2.total_cmp(&y.2))
    }
}

/// What `--rank-grid` asks for.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum GridSpec {
    /// The ranks along each axis.
    Dims(Vec<usize>),
    /// The grid whose boxes have the least face area around the grains ([`least_surface`]).
    Auto,
}

impl GridSpec {
    /// `auto`, or `A×B` (2D) / `A×B×C` (3D) with `x` or `×` between the numbers, each at least
    /// one; `None` if it is neither.
    pub fn parse(text: &str) -> Option<Self> {
        if text.trim() == "auto" {
            return Some(Self::Auto);
        }
        let parts: Vec<usize> = text
            .split(['x', 'X', '×'])
            .map(|p| p.trim().parse::<usize>().ok().filter(|&n| n >= 1))
            .collect::<Option<_>>()?;
        (2..=3).contains(&parts.len()).then_some(Self::Dims(parts))
    }
}

/// The grid of `ranks` ranks whose boxes have the least face area, for grains spanning
/// `extent` (the lengths they occupy along each axis): among the ways to write `ranks` as
/// `n_0 ⋯ n_{D−1}` with each `n_a` at most `most[a]` (the axis's cell layers; 1 on an axis that
/// may not be cut) and each `extent_a / n_a` at least `thinnest`, the one that minimises the
/// faces a box has on average,
///
/// ```text
///     Σ_a  2 (n_a − 1)/n_a · Π_{b ≠ a} extent_b / n_b ,
/// ```
///
/// which the ghosts per rank follow. A tie keeps the grid found first, slabs before any other;
/// `None` if no grid fits. Every rank computes it from the same numbers: the same grid.
pub fn least_surface<const D: usize>(
    ranks: usize,
    extent: &Vector<D>,
    most: [usize; D],
    thinnest: f64,
) -> Option<[usize; D]> {
    fn each<const D: usize>(a: usize, left: usize, n: &mut [usize; D], f: &mut impl FnMut(&[usize; D])) {
        if a == 0 {
            n[0] = left;
            f(n);
            return;
        }
        for k in (1..=left).rev().filter(|&k| left.is_multiple_of(k)) {
            n[a] = k;
            each(a - 1, left / k, n, f);
        }
    }
    let cost = |n: &[usize; D]| -> f64 {
        (0..D)
            .map(|a| {
                let face: f64 = (0..D).filter(|&b| b != a).map(|b| extent[b] / n[b] as f64).product();
                2.0 * (n[a] - 1) as f64 / n[a] as f64 * face
            })
            .sum()
    };
    let fits = |n: &[usize; D]| (0..D).all(|a| n[a] <= most[a] && (n[a] == 1 || extent[a] / n[a] as f64 >= thinnest));
    // the factorisations, the vertical's count first from the largest (slabs first)
    let mut best: Option<([usize; D], f64)> = None;
    each(D - 1, ranks, &mut [1usize; D], &mut |n| {
        if fits(n) {
            let c = cost(n);
            if best.is_none_or(|(_, b)| c < b * (1.0 - 1e-12)) {
                best = Some((*n, c));
            }
        }
    });
    best.map(|(n, _)| n)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 2 × 3 grid: the ranks in the order of their coordinates, the last axis fastest, each
    /// point owned by the box that holds it, the lines a stride apart.
    #[test]
    fn the_ranks_follow_their_coordinates_last_axis_fastest() {
        let x = RankSlabs::from_planes(vec![0.0, 4.0, 10.0]);
        let z = RankSlabs::from_planes(vec![0.0, 2.0, 3.0, 8.0]);
        let g = RankGrid::<2>::from_axes([x, z]);
        assert_eq!((g.dims(), g.ranks(), g.is_slabs()), ([2, 3], 6, false));
        assert_eq!(g.coords(4), [1, 1]);
        assert_eq!(g.owner(&Vector::<2>::new(5.0, 2.5)), 4);
        assert_eq!(g.owner(&Vector::<2>::new(-1.0, 9.0)), 2);
        assert_eq!(g.line(0, 4), Line { stride: 3, coord: 1, len: 2 });
        assert_eq!(g.line(1, 4), Line { stride: 1, coord: 1, len: 3 });
        assert_eq!(g.line(0, 4).neighbours(4), (Some(1), None));
        assert_eq!(g.bounds(4, 0), (4.0, 10.0));
        assert_eq!(g.thinnest(), Some((1, 1, 1.0)));
        // slabs are the grid 1 × K, the ranks in their order
        let s = RankGrid::<2>::from(RankSlabs::from_planes(vec![0.0, 2.0, 5.0]));
        assert_eq!((s.dims(), s.is_slabs(), s.owner(&Vector::<2>::new(100.0, 3.0))), ([1, 2], true, 1));
        assert_eq!(s.line(1, 1), Line::all(1, 2));
        assert_eq!(GridSpec::parse("2x1×3"), Some(GridSpec::Dims(vec![2, 1, 3])));
        assert_eq!(GridSpec::parse("auto"), Some(GridSpec::Auto));
        for bad in ["2x0", "2x2x2x2", "4", "a", ""] {
            assert_eq!(GridSpec::parse(bad), None, "{bad}");
        }
    }

    /// The least face area: a flat bed is cut through its sides, a tall column across, slabs
    /// where they are as good; the axes' limits are kept.
    #[test]
    fn the_grid_of_least_surface_follows_the_grains_shape() {
        let flat = Vector::<3>::new(50.0, 50.0, 10.0);
        let all = [50, 50, 20];
        assert_eq!(least_surface(2, &flat, all, 1.0), Some([1, 2, 1]), "a tie to the first found");
        assert_eq!(least_surface(4, &flat, all, 1.0), Some([2, 2, 1]));
        assert_eq!(least_surface(4, &flat, [1, 1, 20], 1.0), Some([1, 1, 4]), "slabs only");
        assert_eq!(least_surface(3, &Vector::<3>::new(10.0, 10.0, 80.0), all, 1.0), Some([1, 1, 3]));
        // a square: slabs and a vertical cut tie, and the slabs come first
        assert_eq!(least_surface(2, &Vector::<2>::new(20.0, 20.0), [20, 20], 1.0), Some([1, 2]));
        assert_eq!(least_surface(2, &Vector::<2>::new(150.0, 167.0), [150, 334], 1.0), Some([1, 2]));
        // too thin boxes are not taken; none fits: None
        assert_eq!(least_surface(4, &flat, all, 20.0), Some([2, 2, 1]));
        assert_eq!(least_surface(4, &flat, all, 30.0), None);
        assert_eq!(least_surface(7, &flat, [5, 5, 5], 1.0), None);
    }

    /// Balanced cuts on each axis by its own cell layers' counts.
    #[test]
    fn each_axis_is_cut_at_its_own_equal_counts() {
        // x over the first 4 of 8 cell layers, z over all 8
        let pts: Vec<Vector<2>> =
            (0..40).map(|k| Vector::<2>::new((k % 4) as f64 + 0.5, (k % 8) as f64 + 0.5)).collect();
        let g = RankGrid::try_balanced(&pts, &Vector::<2>::new(8.0, 8.0), 1.0, [2, 2]).unwrap();
        assert_eq!((g.bounds(0, 0), g.bounds(0, 1), g.bounds(3, 1)), ((0.0, 2.0), (0.0, 4.0), (4.0, 8.0)));
        assert_eq!(g.bounds(3, 0), (2.0, 8.0));
        let err = RankGrid::try_balanced(&pts, &Vector::<2>::new(8.0, 8.0), 1.0, [9, 1]).unwrap_err();
        assert!(err.to_string().contains("9 ranks cannot split 8"), "{err}");
    }
}
