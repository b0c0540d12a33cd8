//! Outputs of a run: the resolved `scene.toml`, `series.csv`, `summary.json`, PNG frames, VTK
//! files for ParaView ([`vtk`]), checkpoints ([`checkpoint`]) and interrupt handling
//! ([`interrupt`]), resume ([`resume`]) and the output directory's guard ([`guard`]);
//! `grainflow info` ([`info`]).

pub mod bubble_log;
pub mod frames;
pub mod guard;
mod image;
pub mod info;
pub mod interrupt;
mod outcome;
pub mod plot;
mod progress;
#[cfg(any(feature = "soft-sphere", feature = "time-of-contact"))]
pub mod ranked;
mod records;
pub mod resume;
pub mod run;
pub mod start;
pub mod vtk;

pub use run::{RunControl, RunOptions, RunOutcome, RunStatus, run, run_controlled};
// the checkpoint format and the start from a state live below `scene` (which reads them);
// their paths under `output` are kept
pub use crate::checkpoint;
pub use crate::scene::state;
// the CSV reader sits at the bottom (diagnostics reads front.csv back with it)
pub use crate::table;
