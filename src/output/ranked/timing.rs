//! The summary's `"rank_timing"`: each rank's times and traffic, gathered at rank 0.

use crate::comm::collider::RankCollider;
use crate::comm::{Comm, CommError};
use crate::output::run::RunError;

/// Every rank's times and traffic in the grain steps so far, gathered at rank 0 as the
/// summary's `"rank_timing"` (`None` elsewhere): per rank the grid and its place on it, the
/// grains it owns now, the seconds
/// in the steps and the computing in them (the rest is exchanges and waits), the builds,
/// migrants, and the bytes of the builds, ghost refreshes and sweep phases; with the gas the
/// seconds of its stage's parts (`gas`: the exchange before the deposit, the deposit, the
/// pressure step); and the seconds in the outputs and checkpoints (`output`: the gathers at
/// rank 0 and its writing, which the other ranks wait for).
pub(super) fn rank_timing<const D: usize>(
    comm: &impl Comm,
    dem: &RankCollider<D>,
    gas: [f64; 3],
    output: f64,
) -> Result<Option<serde_json::Value>, RunError> {
    let (t, x) = (dem.times(), dem.traffic());
    let mine = [
        dem.local().owned as f64,
        t.steps,
        t.compute,
        x.builds as f64,
        x.migrants as f64,
        x.build_bytes as f64,
        x.refresh_bytes as f64,
        x.phases as f64,
        x.phase_bytes as f64,
        x.relinks as f64,
        gas[0],
        gas[1],
        gas[2],
        output,
    ];
    let mut bytes = Vec::new();
    crate::comm::put_f64s(&mine, &mut bytes);
    let Some(parts) = comm.gather(&bytes)? else { return Ok(None) };
    let grid = dem.grid().dims().to_vec();
    let mut ranks = Vec::new();
    for (from, p) in parts.iter().enumerate() {
        let mut v = [0.0; 14];
        if !crate::comm::get_f64s(p, &mut v) {
            return Err(CommError::Malformed { from, what: "rank timing" }.into());
        }
        ranks.push(serde_json::json!({
            "owned": v[0], "step_seconds": v[1], "compute_seconds": v[2], "exchange_seconds": v[1] - v[2],
            "builds": v[3], "migrants": v[4], "build_bytes": v[5], "refresh_bytes": v[6],
            "phases": v[7], "phase_bytes": v[8], "relinks": v[9],
            "gas_exchange_seconds": v[10], "deposit_seconds": v[11], "pressure_seconds": v[12],
            "output_seconds": v[13], "grid": grid, "coords": dem.grid().coords(from).to_vec(),
        }));
    }
    Ok(Some(serde_json::Value::Array(ranks)))
}
