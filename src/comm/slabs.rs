//! The rank slabs: the vertical axis cut at lattice cell faces, one slab per rank (and any
//! axis of a [`super::RankGrid`], cut the same way).

use super::CommError;

/// One slab of whole lattice cell layers per rank along the last (vertical) axis: rank `r`
/// owns `z ∈ [planes[r], planes[r + 1])` (the first slab from −∞, the last to +∞, so that a
/// grain is always owned), the planes at cell faces `j l` with `j = ⌊r J / K⌋` for `J` cell
/// layers and `K` ranks — the split of [`crate::decomp::Slabs`] by layers.
#[derive(Clone, Debug, PartialEq)]
pub struct RankSlabs {
    /// `K + 1` planes; the first and last are the box's floor and lid.
    planes: Vec<f64>,
}

impl RankSlabs {
    /// `ranks` slabs of a box of height `height` on a lattice of spacing `cell`.
    pub fn try_new(height: f64, cell: f64, ranks: usize) -> Result<Self, CommError> {
        let layers = (height / cell).round().max(1.0) as usize;
        if ranks == 0 || ranks > layers {
            return Err(CommError::TooManyRanks { ranks, layers });
        }
        let planes = (0..=ranks).map(|r| (r * layers / ranks) as f64 * cell).collect();
        Ok(Self { planes })
    }

    /// `ranks` slabs of about equal grain counts: `layer_counts[j]` grains in cell layer `j`
    /// (of spacing `cell`), every slab at least one layer, each plane where the count below
    /// it is nearest to its share ([`balanced_cuts`]). The counts are integers summed over
    /// the ranks, so every rank places the same planes.
    pub fn try_balanced(layer_counts: &[u64], cell: f64, ranks: usize) -> Result<Self, CommError> {
        let layers = layer_counts.len();
        if ranks == 0 || ranks > layers {
            return Err(CommError::TooManyRanks { ranks, layers });
        }
        let planes = balanced_cuts(layer_counts, ranks).iter().map(|&j| j as f64 * cell).collect();
        Ok(Self { planes })
    }

    /// Slabs between the given planes (ascending; the first the floor, the last the lid).
    pub fn from_planes(planes: Vec<f64>) -> Self {
        debug_assert!(planes.len() >= 2 && planes.windows(2).all(|w| w[0] < w[1]));
        Self { planes }
    }

    /// One piece holding every height: an axis the ranks do not cut ([`super::RankGrid`]).
    pub fn whole() -> Self {
        Self { planes: vec![f64::NEG_INFINITY, f64::INFINITY] }
    }

    /// Grains per cell layer of spacing `cell` in a box of height `height`, from heights `z`.
    pub fn layer_counts(z: impl Iterator<Item = f64>, height: f64, cell: f64) -> Vec<u64> {
        let layers = (height / cell).round().max(1.0) as usize;
        let mut counts = vec![0u64; layers];
        for z in z {
            counts[((z / cell).max(0.0) as usize).min(layers - 1)] += 1;
        }
        counts
    }

    /// Number of ranks.
    pub fn ranks(&self) -> usize {
        self.planes.len() - 1
    }

    /// The rank owning height `z`.
    #[inline]
    pub fn owner(&self, z: f64) -> usize {
        // interior planes only: below the floor is rank 0's, above the lid the last rank's
        let interior = &self.planes[1..self.planes.len() - 1];
        interior.partition_point(|&p| p <= z)
    }

    /// The thinnest slab: its rank and thickness (`None` with one rank, whose slab is the box).
    pub fn thinnest(&self) -> Option<(usize, f64)> {
        (0..self.ranks())
            .map(|r| (r, self.planes[r + 1] - self.planes[r]))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .filter(|_| self.ranks() > 1)
    }

    /// Rank `r`'s slab `[lo, hi)` (the box's floor and lid for the outer faces).
    pub fn bounds(&self, r: usize) -> (f64, f64) {
        (self.planes[r], self.planes[r + 1])
    }
}

/// `ranks` runs of the `weights.len()` units, at least one unit each: `cuts[r]..cuts[r + 1]`
/// is run `r`'s, each cut the unit boundary whose weight below is nearest to `r/ranks` of
/// the total (a tie to the upper), given the cuts below it and room for the runs above.
/// Integer weights: every rank finds the same cuts.
pub fn balanced_cuts(weights: &[u64], ranks: usize) -> Vec<usize> {
    let units = weights.len();
    let total: u64 = weights.iter().sum();
    let below: Vec<u64> = std::iter::once(0)
        .chain(weights.iter().scan(0, |acc, &w| {
            *acc += w;
            Some(*acc)
        }))
        .collect();
    let mut cuts = vec![0];
    for r in 1..ranks {
        let (lo, hi) = (cuts[r - 1] + 1, units - (ranks - r));
        let miss = |b: usize| (u128::from(below[b]) * ranks as u128).abs_diff(u128::from(total) * r as u128);
        let best = (lo..=hi).rev().min_by_key(|&b| miss(b)).expect("room for every run");
        cuts.push(best);
    }
    cuts.push(units);
    cuts
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn planes_on_cell_faces_cover_the_box_once() {
        let s = RankSlabs::try_new(84.0, 1.0, 3).unwrap();
        assert_eq!(s.ranks(), 3);
        assert_eq!(s.bounds(0), (0.0, 28.0));
        assert_eq!(s.bounds(2), (56.0, 84.0));
        assert_eq!(s.owner(-1.0), 0);
        assert_eq!(s.owner(27.999), 0);
        assert_eq!(s.owner(28.0), 1);
        assert_eq!(s.owner(90.0), 2);
        let err = RankSlabs::try_new(4.0, 1.0, 5).unwrap_err();
        assert!(err.to_string().contains("5 ranks cannot split 4 lattice cell layers"), "{err}");
        // a bed in the bottom of a tall box: equal grain counts, one layer at least each
        let counts = [10, 10, 10, 10, 0, 0, 0, 0];
        let b = RankSlabs::try_balanced(&counts, 1.0, 2).unwrap();
        assert_eq!((b.bounds(0), b.bounds(1)), ((0.0, 2.0), (2.0, 8.0)));
        let b = RankSlabs::try_balanced(&counts, 0.5, 4).unwrap();
        assert_eq!(b.bounds(3), (1.5, 4.0));
        let b = RankSlabs::try_balanced(&[0, 0, 0, 40], 1.0, 3).unwrap();
        assert_eq!((b.bounds(0), b.bounds(1), b.bounds(2)), ((0.0, 2.0), (2.0, 3.0), (3.0, 4.0)));
        let err = RankSlabs::try_balanced(&counts, 1.0, 9).unwrap_err();
        assert!(err.to_string().contains("9 ranks cannot split 8 lattice cell layers"), "{err}");
    }

    /// Each cut lands where the weight below it is nearest to its share, not at the first
    /// unit boundary past it: [6, 6, 7, 8, 3] splits 12 | 18 (past it would give 19 | 11).
    #[test]
    fn a_cut_lands_nearest_to_its_share() {
        assert_eq!(super::balanced_cuts(&[6, 6, 7, 8, 3], 2), [0, 2, 5]);
        assert_eq!(super::balanced_cuts(&[1, 1, 1, 1, 1, 1], 3), [0, 2, 4, 6]);
        // room for the runs above: the last rank still gets a unit
        assert_eq!(super::balanced_cuts(&[0, 0, 0, 40], 3), [0, 2, 3, 4]);
    }
}
