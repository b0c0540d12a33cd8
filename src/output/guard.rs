//! The output directory's guard: which files belong to a run, refusing to overwrite an earlier
//! run without `--force`, and clearing one with it.
//!
//! Everything a run writes is listed in [`RUN_FILES`]; the guard looks for each of them, so no
//! output of an earlier run is overwritten or deleted without `--force`, and `--force` removes
//! all of them before the new run writes, so nothing of the earlier run (frames, bubbles, VTK
//! files, a checkpoint) mixes into the new one. Files the user put there are left alone.

use crate::checkpoint;
use std::path::Path;

/// Files and directories a run writes into its output directory.
pub const RUN_FILES: [&str; 12] = [
    "scene.toml",
    "front.csv",
    "series.csv",
    "summary.json",
    "bubbles.csv",
    "grains.pvd",
    "grid.pvd",
    "frames",
    "vtk",
    "grains",
    checkpoint::FILE,
    checkpoint::TEMP,
];

/// What stops a run from claiming its output directory.
#[derive(Debug, thiserror::Error)]
pub enum GuardError {
    /// An earlier run is there (input error: exit status 2).
    #[error("output directory {dir} already holds a run ({file}); pass --force to overwrite it")]
    Exists {
        /// The directory.
        dir: String,
        /// The run's file found there.
        file: String,
    },
    /// The directory cannot be made or cleared (I/O failure: exit status 1).
    #[error("cannot use the output directory {path}: {source}")]
    Io {
        /// The path that failed.
        path: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
}

fn io(path: &Path, source: std::io::Error) -> GuardError {
    GuardError::Io { path: path.display().to_string(), source }
}

/// The first file of [`RUN_FILES`] present in `out`, if any.
pub fn occupied(out: &Path) -> Option<&'static str> {
    RUN_FILES.into_iter().find(|f| out.join(f).symlink_metadata().is_ok())
}

/// Make `out` ready for a new run: refuse an earlier run unless `force`, create the directory,
/// and (with `force`) remove every file of the earlier run. Nothing else is created here (no
/// `frames/`), so a scene refused after this leaves no trace that blocks the corrected rerun.
pub fn claim(out: &Path, force: bool) -> Result<(), GuardError> {
    if !force {
        if let Some(file) = occupied(out) {
            return Err(GuardError::Exists { dir: out.display().to_string(), file: file.into() });
        }
    }
    std::fs::create_dir_all(out).map_err(|e| io(out, e))?;
    if !out.is_dir() {
        return Err(io(out, std::io::Error::new(std::io::ErrorKind::NotADirectory, "not a directory")));
    }
    // can we write here at all? (a read-only directory fails now, not after building the scene)
    let probe = out.join(".grainflow-write-test");
    std::fs::write(&probe, b"").map_err(|e| io(out, e))?;
    std::fs::remove_file(&probe).map_err(|e| io(&probe, e))?;
    if force {
        clear(out)?;
    }
    Ok(())
}

/// Remove every file of [`RUN_FILES`] from `out`.
pub fn clear(out: &Path) -> Result<(), GuardError> {
    for f in RUN_FILES {
        let p = out.join(f);
        let res = match p.symlink_metadata() {
            Ok(m) if m.is_dir() => std::fs::remove_dir_all(&p),
            Ok(_) => std::fs::remove_file(&p),
            Err(_) => continue,
        };
        res.map_err(|e| io(&p, e))?;
    }
    Ok(())
}
