//! Scenes: TOML files, validated into typed errors, resolved and built into simulations.
//!
//! [`load`] reads the text and [`parse`] applies `--set key=value` overrides (`parse.rs`);
//! [`validate()`] checks every key against what is allowed (`validate.rs`, typed
//! [`SceneError`]s naming key, value and what is allowed); [`build`] resolves the derived
//! values (an `"auto"` box height, the dt and step counts, [`Derived`]) so that the resolved
//! scene written to the output directory reproduces the run, and makes the
//! [`Simulation`](crate::sim::Simulation) (`build.rs`: box, initial grains, steps, gas;
//! `collider.rs`: the collision backend; `settle.rs`: an `init = "settled"` bed; [`state`]:
//! an `init = "state"` start from another run's checkpoint).

mod build;
mod collider;
pub mod csv;
mod derived;
pub mod error;
pub mod gas;
pub mod init;
mod keywords;
pub mod limits;
mod parse;
mod settle;
pub mod spec;
mod speed;
pub mod state;
pub mod units;
pub mod validate;
pub mod warnings;

pub use build::{AnyBuilt, Built, build, build_any, build_for_restart};
pub(crate) use collider::make_collider;
pub use derived::{AdaptiveReport, BedReport, Derived, froude, recommended_dt};
pub use error::SceneError;
pub use limits::MemoryEstimate;
pub use parse::{load, parse};
pub use settle::{SETTLE_HEIGHT, SETTLE_KINETIC, SETTLE_WINDOW};
pub use spec::*;
pub use validate::{compiled_collision_backends, validate};
pub use warnings::SceneWarning;
