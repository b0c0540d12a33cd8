//! What is legal in a scene but likely a mistake: warned about (on stderr, by `grainflow run`
//! and `grainflow check`), never refused.

use super::spec::SceneSpec;

/// A dt far above the recommended one: warned above this ratio.
pub const DT_RATIO_WARN: f64 = 10.0;

/// A legal scene setting that is likely a mistake (printed, never refused).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SceneWarning {
    /// `collisions.dt` more than [`DT_RATIO_WARN`] times the recommended dt.
    #[error(
        "collisions.dt = {dt:.3e} is {ratio:.0}× the recommended {recommended:.3e}: grains may overlap deeply or \
         tunnel through each other (leave collisions.dt out to use the recommended one)"
    )]
    DtAboveRecommended {
        /// The scene's dt (τ).
        dt: f64,
        /// The recommended dt ([`recommended_dt`](super::recommended_dt), τ).
        recommended: f64,
        /// `dt / recommended`.
        ratio: f64,
    },
    /// A gas source that starts after the run ends.
    #[error("`{key}` = {start}: the source starts after the run ends (run.duration = {duration}) and never acts")]
    SourceAfterEnd {
        /// The source's `start` key, e.g. `gas.injection[0].start`.
        key: String,
        /// Its start time (τ).
        start: f64,
        /// `run.duration` (τ).
        duration: f64,
    },
    /// An output every step.
    #[error(
        "run.output_every = {output_every} is a single step (dt = {dt:.3e}): every step writes a row{frames}, \
         which costs more than the step"
    )]
    OutputEveryStep {
        /// `run.output_every` (τ).
        output_every: f64,
        /// The dt (τ).
        dt: f64,
        /// What else each output writes (`" and a frame"`, `", a frame and VTK files"`, …).
        frames: &'static str,
    },
    /// More than [`MANY_STEPS`](super::limits::MANY_STEPS) steps.
    #[error(
        "the run takes {steps:.3e} steps (dt = {dt:.3e} over run.duration = {duration}); dt follows from the \
         characteristic speed {speed:.4e}, set by {cause}"
    )]
    ManySteps {
        /// Steps of the run.
        steps: f64,
        /// The dt (τ).
        dt: f64,
        /// `run.duration` (τ).
        duration: f64,
        /// The characteristic speed (U0) the dt follows from.
        speed: f64,
        /// What sets that speed (a key and its value).
        cause: String,
    },
}

/// The warnings of a scene resolved to `dt` (given in the scene if `user_dt`; recommended
/// `recommended`), `steps` in all, `steps_per_output`, with characteristic speed `speed` set by
/// `cause`.
#[allow(clippy::too_many_arguments)]
pub fn collect(
    spec: &SceneSpec,
    user_dt: bool,
    dt: f64,
    recommended: f64,
    steps: f64,
    steps_per_output: u64,
    speed: f64,
    cause: &str,
) -> Vec<SceneWarning> {
    let mut w = Vec::new();
    if user_dt && dt > DT_RATIO_WARN * recommended {
        w.push(SceneWarning::DtAboveRecommended { dt, recommended, ratio: dt / recommended });
    }
    if let Some(g) = &spec.gas {
        for (what, list) in [("injection", &g.injection), ("removal", &g.removal)] {
            for (i, s) in list.iter().enumerate() {
                if s.start >= spec.run.duration {
                    w.push(SceneWarning::SourceAfterEnd {
                        key: format!("gas.{what}[{i}].start"),
                        start: s.start,
                        duration: spec.run.duration,
                    });
                }
            }
        }
    }
    if steps_per_output == 1 && steps > 1.0 {
        let frames = match (spec.output.frames, spec.output.vtk) {
            (true, true) => ", a frame and VTK files",
            (true, false) => " and a frame",
            (false, true) => " and VTK files",
            (false, false) => "",
        };
        w.push(SceneWarning::OutputEveryStep { output_every: spec.run.output_every, dt, frames });
    }
    if steps > super::limits::MANY_STEPS {
        w.push(SceneWarning::ManySteps { steps, dt, duration: spec.run.duration, speed, cause: cause.into() });
    }
    w
}
