//! Outputs of a run: the resolved `scene.toml`, `series.csv`, `summary.json`, PNG frames, VTK
//! files for ParaView ([`vtk`]), checkpoints ([`checkpoint`]) and interrupt handling
//! ([`interrupt`]), resume ([`resume`]) and the output directory's guard ([`guard`]);
//! `grainflow info` ([`info`]).

pub mod bubble_log;
pub mod checkpoint;
pub mod frames;
pub mod guard;
mod image;
pub mod info;
pub mod interrupt;
#[warn(missing_docs)]
mod outcome;
pub mod plot;
mod progress;
mod records;
pub mod resume;
#[warn(missing_docs)]
pub mod run;
pub mod start;
pub mod state;
pub mod table;
pub mod vtk;

pub use run::{RunControl, RunOptions, RunOutcome, RunStatus, run, run_controlled};
