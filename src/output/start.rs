//! `grainflow run SCENE --from DIR`: start a new run, in its own output directory, from the
//! state in another run's `DIR/checkpoint.bin` (periodic, interrupted or final).
//!
//! The scene must be the checkpoint's but for `run.duration` (checked key by key on the
//! resolved scenes, as `resume` does): the whole state — grains, collision lists, gas, tallies,
//! bubble tracker — is restored, and the run continues from the checkpoint's step, so its
//! records after the checkpoint are bit-identical to `resume`'s (`tests/start_from_state.rs`).
//! To change any other parameter, start from the grains alone: `output.grains_csv = true` in
//! the first run and `init = "csv"` on its `grains/grains_NNNN.csv` in the next.

use super::checkpoint::{self, CheckpointError};
use super::resume::{ResumeError, restore};
use super::run::{RunControl, RunOptions, RunOutcome, drive, open_outputs};
use crate::persist::Decoder;
use crate::scene::Built;

/// Run `built` (a scene equal to the checkpoint's but for `run.duration`) from the state in
/// `loaded`, writing into `opts.out` from scratch.
pub fn from_checkpoint<const D: usize>(
    built: &mut Built<D>,
    loaded: &checkpoint::Loaded,
    opts: &RunOptions,
    ctl: &RunControl,
) -> Result<RunOutcome, ResumeError> {
    let now = toml::to_string_pretty(&built.spec).map_err(|e| CheckpointError::Mismatch(e.to_string()))?;
    let scene = format!("the scene given with --from {}", loaded.path.display());
    let a = toml::from_str::<toml::Table>(&loaded.header.scene)
        .map_err(|e| CheckpointError::Mismatch(format!("the checkpoint's scene is not valid: {e}")))?;
    let b = toml::from_str::<toml::Table>(&now).map_err(|e| CheckpointError::Mismatch(e.to_string()))?;
    let keys: Vec<String> =
        checkpoint::scene_differences(&a, &b).into_iter().filter(|k| !k.starts_with("run.duration ")).collect();
    if !keys.is_empty() {
        return Err(CheckpointError::Mismatch(format!(
            "{scene} differs from the checkpoint's in {}: --from continues the same physics (only run.duration \
             may change); to change parameters, start from the grains: output.grains_csv = true in the first run, \
             init = \"csv\" on its grains/grains_NNNN.csv in the next",
            keys.join(", ")
        ))
        .into());
    }
    if built.derived.steps < loaded.header.step {
        return Err(CheckpointError::Mismatch(format!(
            "run.duration = {} ends before the checkpoint's t = {}",
            built.spec.run.duration, loaded.header.time
        ))
        .into());
    }
    let restored = restore(built, loaded)?;
    let (mut w, book) = open_outputs(built, opts, ctl)?;
    if let (Some(log), Some(state)) = (w.bubbles.as_mut(), restored.tracker) {
        let mut d = Decoder::new(&state);
        d.set_bounds(built.sim.bounds());
        log.load_state(&mut d)
            .map_err(|e| CheckpointError::Decode { path: loaded.path.display().to_string(), reason: e.to_string() })?;
    }
    Ok(crate::decomp::exec::install(|| drive(built, opts, ctl, w, book))?)
}
