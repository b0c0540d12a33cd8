//! Outputs of a run: the resolved `scene.toml`, `series.csv`, `summary.json`, PNG frames, VTK
//! files for ParaView ([`vtk`]), checkpoints ([`checkpoint`]) and interrupt handling
//! ([`interrupt`]); `grainflow info` ([`info`]).

pub mod bubble_log;
pub mod checkpoint;
pub mod frames;
pub mod info;
pub mod interrupt;
pub mod plot;
pub mod run;
pub mod vtk;

pub use run::{RunControl, RunOptions, RunOutcome, run, run_controlled};
