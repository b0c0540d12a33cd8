//! The ranks' grid of a run (`--rank-grid`, `docs/model.md` §16 "Boxes"): the ranks along each
//! axis as asked, or the grid of least face area around the grains.

use crate::output::run::RunError;

/// `--rank-grid auto` for a dry soft-sphere run: the grid of least face area around the grains
/// ([`crate::comm::grid::least_surface`]: their extent along each axis, at most one rank per
/// cell layer of 1 l, boxes at least a row's reach thick), or `None` (slabs) if none fits.
pub(super) fn least_surface_for<const D: usize>(sim: &crate::sim::Simulation<D>, ranks: usize) -> Option<[usize; D]> {
    let g = &sim.grains;
    let size = sim.domain.size;
    let extent = crate::space::Vector::<D>::from_fn(|a, _| {
        let lo = (0..g.len()).map(|i| g.pos[i][a] - g.radius[i]).fold(f64::INFINITY, f64::min).max(0.0);
        let hi = (0..g.len()).map(|i| g.pos[i][a] + g.radius[i]).fold(f64::NEG_INFINITY, f64::max).min(size[a]);
        (hi - lo).max(0.0)
    });
    let most = std::array::from_fn(|a| if sim.domain.periodic[a] { 1 } else { (size[a].round() as usize).max(1) });
    crate::comm::grid::least_surface(ranks, &extent, most, 4.0 * g.max_radius())
}

/// The ranks along each axis of `grid` (`--rank-grid`), or why it is not a grid of `ranks`
/// ranks in `D` dimensions.
pub(super) fn dims<const D: usize>(grid: &[usize], ranks: usize) -> Result<[usize; D], RunError> {
    let text = grid.iter().map(ToString::to_string).collect::<Vec<_>>().join("x");
    let dims: [usize; D] = grid.try_into().map_err(|_| {
        RunError::NotAcrossRanks(format!(
            "--rank-grid = {text}: a {D}D scene takes {D} numbers, the ranks along each axis"
        ))
    })?;
    if dims.iter().product::<usize>() != ranks {
        return Err(RunError::NotAcrossRanks(format!(
            "--rank-grid = {text}: its product must be the number of ranks, {ranks}"
        )));
    }
    Ok(dims)
}
