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

/// The ranks along each axis from a `--rank-grid` text, `A×B` (2D) or `A×B×C` (3D) with `x`
/// or `×` between the numbers, each at least one; `None` if it is not one.
pub fn parse_dims(text: &str) -> Option<Vec<usize>> {
    let parts: Vec<usize> = text
        .split(['x', 'X', '×'])
        .map(|p| p.trim().parse::<usize>().ok().filter(|&n| n >= 1))
        .collect::<Option<_>>()?;
    (2..=3).contains(&parts.len()).then_some(parts)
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
        assert_eq!(parse_dims("2x1×3"), Some(vec![2, 1, 3]));
        assert_eq!(
            (parse_dims("2x0"), parse_dims("2x2x2x2"), parse_dims("4"), parse_dims("a")),
            (None, None, None, None)
        );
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
