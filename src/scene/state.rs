//! `init = "state"` (and `run --from DIR` with changed parameters): the grains — and, with
//! `grains.state_gas = true`, the pressure field — of another run's checkpoint, read without
//! rebuilding that run's scene.
//!
//! The checkpoint's body is decoded as far as needed: the run's bookkeeping and bubble tracker
//! are skipped, the grains taken as saved (positions, velocities, radii, tags and identities,
//! bit for bit); for the gas the old collision state is decoded (with a collider built from the
//! checkpoint's own scene) to reach the pressure field behind it. The new run starts at t = 0,
//! step 0, with fresh collision lists: everything but the grains (and the pressure) comes from
//! the new scene.

use super::{Extent, SceneError, SceneSpec};
use crate::checkpoint::{self, Book, Loaded};
use crate::diagnostics::bubbles::BubbleStats;
use crate::grains::Grains;
use crate::persist::{Bounds, DecodeError, Decoder};
use std::path::{Path, PathBuf};

/// What a start from a state takes from the checkpoint.
pub struct Saved<const D: usize> {
    /// The checkpoint file read.
    pub path: PathBuf,
    /// The saved grains, in storage order.
    pub grains: Grains<D>,
    /// The saved pressure per node, when asked for.
    pub pressure: Option<Vec<f64>>,
    /// The saved run's time.
    pub time: f64,
    /// The saved run's resolved scene.
    pub scene: SceneSpec,
}

/// `dir` (a run directory) or `dir` itself (a checkpoint file), read and verified; every
/// refusal names `grains.state` and its value.
pub fn read_checkpoint(key_value: &str, path: &Path) -> Result<Loaded, SceneError> {
    let bad = |why: String| SceneError::invalid("grains.state", format!("\"{key_value}\""), why);
    let loaded = if path.is_dir() {
        checkpoint::read(path)
    } else if path.is_file() {
        let bytes = std::fs::read(path).map_err(|e| bad(format!("cannot read {}: {e}", path.display())))?;
        checkpoint::parse(path, &bytes)
    } else {
        return Err(bad(format!(
            "{} does not exist; give a run directory holding checkpoint.bin (a run writes one with \
             output.checkpoint_every or --checkpoint-every) or the checkpoint file itself",
            path.display()
        )));
    };
    loaded.map_err(|e| bad(e.to_string()))
}

/// The saved state of `loaded` for a `D`-dimensional scene, the pressure only if `gas`.
pub fn saved<const D: usize>(key_value: &str, loaded: &Loaded, gas: bool) -> Result<Saved<D>, SceneError> {
    let h = &loaded.header;
    let bad = |why: String| SceneError::invalid("grains.state", format!("\"{key_value}\""), why);
    if h.dim != D {
        return Err(bad(format!("the checkpoint {} is {}D; the scene has dim = {D}", loaded.path.display(), h.dim)));
    }
    let scene = crate::scene::parse(&h.scene, &[]).map_err(|e| bad(format!("the checkpoint's scene: {e}")))?;
    let corrupt = |e: DecodeError| bad(format!("the checkpoint {} cannot be decoded: {e}", loaded.path.display()));
    let grains_n = usize::try_from(h.grains).map_err(|_| bad(format!("{} grains", h.grains)))?;
    // the old lattice's node count bounds the tracker's and the gas's arrays
    let old_gas = match &scene.gas {
        Some(gs) => {
            let domain = old_domain::<D>(&scene).map_err(&bad)?;
            let cfg = crate::scene::gas::config(&scene, gs).map_err(|e| bad(format!("the checkpoint's scene: {e}")))?;
            Some(crate::gas::Gas::<D>::try_new(&domain, &cfg).map_err(|e| bad(format!("the checkpoint's gas: {e}")))?)
        }
        None => None,
    };
    let mut d = Decoder::new(&loaded.body);
    d.set_bounds(Bounds { grains: Some(grains_n), nodes: old_gas.as_ref().map(|g| g.grid().len()) });
    let _: Book = d.get().map_err(corrupt)?;
    if scene.gas.is_some() && scene.output.bubbles {
        let _: BubbleStats = d.get().map_err(corrupt)?;
    }
    let _dt_gravity_froude: (f64, f64, f64) =
        (d.get().map_err(corrupt)?, d.get().map_err(corrupt)?, d.get().map_err(corrupt)?);
    let _step: u64 = d.get().map_err(corrupt)?;
    let _tally: crate::sim::Tally = d.get().map_err(corrupt)?;
    let grains: Grains<D> = d.get().map_err(corrupt)?;
    if grains.len() != grains_n {
        return Err(corrupt(DecodeError::Invalid(format!("{} grains, the header says {grains_n}", grains.len()))));
    }
    let pressure = if gas {
        let Some(old) = old_gas else {
            return Err(SceneError::invalid(
                "grains.state_gas",
                true,
                format!("the run in \"{key_value}\" had no gas (no [gas] table): set grains.state_gas = false"),
            ));
        };
        let skin = scene.collisions.skin.unwrap_or(0.3) * 2.0 * grains.max_radius().max(1e-12);
        let mut collider = crate::scene::make_collider::<D>(&scene, skin, 0.0, None)
            .map_err(|e| bad(format!("the checkpoint's scene: {e}")))?;
        collider.load_state(&mut d).map_err(corrupt)?;
        let has_gas: bool = d.get().map_err(corrupt)?;
        if !has_gas {
            return Err(corrupt(DecodeError::Invalid("no gas state behind the grains".into())));
        }
        let p: Vec<f64> = d.expect_len("the pressure field", old.grid().len()).map_err(corrupt)?;
        crate::persist::check_finite("the pressure field", p.iter()).map_err(corrupt)?;
        Some(p)
    } else {
        None
    };
    Ok(Saved { path: loaded.path.clone(), grains, pressure, time: h.time, scene })
}

/// `init = "state"`: the saved grains (checked like a grains CSV: inside the box, overlaps ≤
/// [`crate::scene::csv::CSV_OVERLAP`]), the saved pressure with its lattice and box when `state_gas`, and the
/// checkpoint's absolute path (the resolved scene names it so).
#[allow(clippy::type_complexity)]
pub(crate) fn grains_from_state<const D: usize>(
    g: &crate::scene::GrainsSpec,
    base_dir: &std::path::Path,
    domain: &crate::domain::Domain<D>,
) -> Result<(Grains<D>, Option<(Vec<f64>, f64, Vec<f64>)>, String), SceneError> {
    let rel = g.state.clone().expect("validated");
    let loaded = read_checkpoint(&rel, &base_dir.join(&rel))?;
    let saved = saved::<D>(&rel, &loaded, g.state_gas == Some(true))?;
    if let Some(n) = g.count.filter(|&n| n != saved.grains.len()) {
        return Err(SceneError::invalid(
            "grains.count",
            n,
            format!(
                "the state in \"{rel}\" holds {} grains: leave grains.count out or set it to {}",
                saved.grains.len(),
                saved.grains.len()
            ),
        ));
    }
    // the checks a grains CSV passes, on the saved grains written as one (a round trip that
    // keeps every bit: shortest round-trip numbers, id order, ids 0..n)
    let text = crate::scene::csv::write(&saved.grains);
    let what = format!("{} (t = {})", saved.path.display(), saved.time);
    let grains = match crate::scene::csv::read::<D>(&what, &text, domain) {
        Ok((grains, _)) => grains,
        Err(SceneError::Csv { line, reason, .. }) => {
            return Err(SceneError::invalid(
                "grains.state",
                format!("\"{rel}\""),
                format!("grain id {} of the state at t = {}: {reason}", line.saturating_sub(2), saved.time),
            ));
        }
        Err(e) => return Err(e),
    };
    let pressure = match (saved.pressure, &saved.scene.gas) {
        (Some(p), Some(gs)) => {
            let size = (0..D)
                .map(|k| match saved.scene.domain.size.get(k) {
                    Some(Extent::Length(v)) => *v,
                    _ => f64::NAN,
                })
                .collect();
            Some((p, gs.lattice, size))
        }
        _ => None,
    };
    let abs = std::fs::canonicalize(&saved.path).unwrap_or(saved.path);
    Ok((grains, pressure, abs.display().to_string()))
}

/// Before the output directory is claimed: with `init = "state"`, the checkpoint exists, is
/// sound, of the scene's dimension and (if `grains.count` is set) of its grain count.
pub fn precheck(spec: &SceneSpec, base_dir: &Path) -> Result<(), SceneError> {
    let Some(g) = spec.grains.as_ref().filter(|g| g.init == crate::scene::InitKind::State) else { return Ok(()) };
    let rel = g.state.clone().unwrap_or_default();
    let loaded = read_checkpoint(&rel, &base_dir.join(&rel))?;
    if loaded.header.dim != spec.dim {
        return Err(SceneError::invalid(
            "grains.state",
            format!("\"{rel}\""),
            format!(
                "the checkpoint {} is {}D; the scene has dim = {}",
                loaded.path.display(),
                loaded.header.dim,
                spec.dim
            ),
        ));
    }
    if let Some(n) = g.count.filter(|&n| n as u64 != loaded.header.grains) {
        return Err(SceneError::invalid(
            "grains.count",
            n,
            format!(
                "the state in \"{rel}\" holds {} grains: leave grains.count out or set it to {}",
                loaded.header.grains, loaded.header.grains
            ),
        ));
    }
    Ok(())
}

/// The box of a resolved scene.
pub(crate) fn old_domain<const D: usize>(scene: &SceneSpec) -> Result<crate::domain::Domain<D>, String> {
    let mut size = crate::space::Vector::<D>::zeros();
    for k in 0..D {
        size[k] = match scene.domain.size.get(k) {
            Some(Extent::Length(v)) => *v,
            _ => return Err("the checkpoint's scene has no resolved box size".into()),
        };
    }
    let periodic: [bool; D] = std::array::from_fn(|k| scene.domain.periodic.get(k).copied().unwrap_or(false));
    Ok(crate::domain::Domain::new(size, periodic))
}
