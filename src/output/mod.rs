//! Outputs of a run: the resolved `scene.toml`, `series.csv`, `summary.json` and PNG frames.

pub mod bubble_log;
pub mod frames;
pub mod plot;
pub mod run;

pub use run::{RunOptions, RunOutcome, run};
