//! `grainflow run SCENE --from DIR`: start a new run, in its own output directory, from the
//! state in another run's `DIR/checkpoint.bin` (periodic, interrupted or final).
//!
//! The scene must be the checkpoint's but for `run.duration` (checked key by key on the
//! resolved scenes, as `resume` does): the whole state — grains, collision lists, gas, tallies,
//! bubble tracker — is restored, and the run continues from the checkpoint's step, so its
//! records after the checkpoint are bit-identical to `resume`'s (`tests/start_from_state.rs`).
//! With any other parameter changed, `grainflow run SCENE --from DIR` starts a new run at
//! t = 0 from the checkpoint's grains (and, with `grains.state_gas = true`, its pressure):
//! the scene's grains become `init = "state"` on DIR ([`changed_keys`] decides which case;
//! [`super::state`] reads the state).

use super::resume::{ResumeError, restore};
use super::run::{RunControl, RunOptions, RunOutcome, drive, open_outputs};
use crate::checkpoint::{self, CheckpointError};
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
            "{scene} differs from the checkpoint's in {}: a continuation keeps the same physics (only \
             run.duration may change); to change parameters, start from the state's grains: init = \"state\" \
             with grains.state = the run directory (what `grainflow run SCENE --from DIR` does), or \
             init = \"csv\" on a grains/grains_NNNN.csv (output.grains_csv)",
            keys.join(", ")
        ))
        .into());
    }
    if built.derived.past_end(loaded.header.step, loaded.header.time, built.spec.run.output_every) {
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

/// The keys `spec` sets to other values than the checkpoint's resolved `scene` (TOML), but for
/// `run.duration`: empty when `--from` continues the run. Keys `spec` leaves out (defaults and
/// derived values the resolution fills in) and an `"auto"` box height do not count; `grains.csv`
/// and `grains.state` are compared as paths resolved against `base`.
pub fn changed_keys(
    scene: &str,
    spec: &crate::scene::SceneSpec,
    base: &std::path::Path,
) -> Result<Vec<String>, String> {
    fn walk(prefix: &str, old: Option<&toml::Value>, new: &toml::Value, base: &std::path::Path, out: &mut Vec<String>) {
        let key = |k: &str| if prefix.is_empty() { k.to_string() } else { format!("{prefix}.{k}") };
        match (old, new) {
            (Some(toml::Value::Table(a)), toml::Value::Table(b)) => {
                for (k, v) in b {
                    walk(&key(k), a.get(k), v, base, out);
                }
            }
            (Some(toml::Value::Array(a)), toml::Value::Array(b)) if a.len() == b.len() => {
                for (i, (x, y)) in a.iter().zip(b).enumerate() {
                    walk(&key(&i.to_string()), Some(x), y, base, out);
                }
            }
            _ if prefix == "run.duration" => {}
            // no periodic axes given: the resolution writes them out as walls
            (_, toml::Value::Array(b)) if prefix == "domain.periodic" && b.is_empty() => {}
            (_, toml::Value::String(s)) if s == "auto" => {}
            (Some(toml::Value::String(a)), toml::Value::String(b))
                if prefix == "grains.csv" || prefix == "grains.state" =>
            {
                let p = std::fs::canonicalize(base.join(b)).unwrap_or_else(|_| base.join(b));
                if std::path::Path::new(a) != p {
                    out.push(prefix.to_string());
                }
            }
            (Some(a), b) if a == b => {}
            _ => out.push(prefix.to_string()),
        }
    }
    let old: toml::Table = toml::from_str(scene).map_err(|e| format!("the checkpoint's scene is not valid: {e}"))?;
    let new = toml::Value::try_from(spec).map_err(|e| e.to_string())?;
    let mut out = Vec::new();
    walk("", Some(&toml::Value::Table(old)), &new, base, &mut out);
    Ok(out)
}
