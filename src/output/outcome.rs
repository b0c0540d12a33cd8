//! How a run is asked for and how it ends: [`RunOptions`], [`RunControl`], [`RunError`],
//! [`RunStatus`], [`RunOutcome`] (re-exported by [`super::run`]).

use super::guard::GuardError;
use std::path::{Path, PathBuf};

/// Where a run writes and how it reports.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// The output directory.
    pub out: PathBuf,
    /// Remove an earlier run's files in `out` first (without it an occupied directory is
    /// refused, [`GuardError::Exists`]).
    pub force: bool,
    /// Show a progress bar (terminal; with the `cli` feature) or progress lines (otherwise, or
    /// without `cli`); `None`: silent.
    pub progress: Option<bool>,
}

impl RunOptions {
    /// These options as rank `rank` of a run across ranks takes them: rank 0 reports the
    /// run's progress, the others are silent.
    pub fn for_rank(&self, rank: usize) -> Self {
        Self { progress: if rank == 0 { self.progress } else { None }, ..self.clone() }
    }
}

/// A run that cannot write its outputs.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The output directory is occupied (exit status 2) or unusable (exit status 1).
    #[error(transparent)]
    Guard(#[from] GuardError),
    /// A file cannot be written (exit status 1).
    #[error("cannot write {path}: {reason}")]
    Io {
        /// The file or directory.
        path: String,
        /// The I/O error.
        reason: String,
    },
    /// The scene is not one that runs across ranks (exit status 2).
    #[error("ranks: {0}")]
    NotAcrossRanks(String),
    /// The ranks could not exchange (exit status 1).
    #[error(transparent)]
    Comm(#[from] crate::comm::CommError),
}

impl RunError {
    /// Bad input (an occupied output directory) rather than an I/O failure.
    pub fn is_input(&self) -> bool {
        matches!(self, RunError::Guard(GuardError::Exists { .. }) | RunError::NotAcrossRanks(_))
    }
}

/// How a run ended (`summary.json`'s `status`: `completed`, `interrupted`, `unstable`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunStatus {
    /// The run reached `run.duration`.
    Completed,
    /// Stopped on request (Ctrl-C or [`super::interrupt::request`]) with a checkpoint.
    Interrupted,
    /// The simulation went unstable; the message names the limit and a safe value.
    Unstable,
}

impl RunStatus {
    /// The word `summary.json` and the messages use.
    pub fn as_str(self) -> &'static str {
        match self {
            RunStatus::Completed => "completed",
            RunStatus::Interrupted => "interrupted",
            RunStatus::Unstable => "unstable",
        }
    }
}

impl std::fmt::Display for RunStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// How a run ended.
#[derive(Clone, Debug, PartialEq)]
pub struct RunOutcome {
    /// Completed, interrupted or unstable.
    pub status: RunStatus,
    /// Why it stopped early (the limit crossed and a safe value; how to resume), if it did.
    pub message: Option<String>,
    /// Steps taken since t = 0.
    pub steps: u64,
    /// The time reached (τ).
    pub t_end: f64,
    /// Wall time of the run's time loop, over every resumed part (s).
    pub wall_seconds: f64,
    /// The run's settling point `(φs, v)`: the records' points combined (gas scenes).
    pub settling: Option<(f64, f64)>,
    /// Ranks the run was split over (1: one process).
    pub ranks: usize,
    /// A run across ranks: where each rank's time in the grain steps went and what it sent
    /// (`summary.json` `"rank_timing"`; wall times, so it differs between runs).
    pub rank_timing: Option<serde_json::Value>,
}

pub(super) fn io_err(path: &Path, e: std::io::Error) -> RunError {
    RunError::Io { path: path.display().to_string(), reason: e.to_string() }
}

/// Controls beyond [`RunOptions`]: checkpoints and where the scene lives.
#[derive(Clone, Debug, Default)]
pub struct RunControl {
    /// Write `checkpoint.bin` every this much simulated time (τ, rounded to whole steps, at
    /// least one step). Interrupts write a checkpoint whatever this is.
    pub checkpoint_every: Option<f64>,
    /// Directory the scene's relative paths resolve against (kept in checkpoints).
    pub base_dir: PathBuf,
    /// A run across ranks: the ranks along each axis, or the grid of least face area
    /// (`--rank-grid`; `None`: slabs, the vertical axis cut only).
    pub rank_grid: Option<crate::comm::grid::GridSpec>,
}
