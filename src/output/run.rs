//! The run driver: advances a [`Simulation`](crate::sim::Simulation) output interval by output interval and writes
//! `series.csv`, frames, VTK files and `summary.json` into the output directory; writes
//! checkpoints, resumes from them, and stops cleanly on an interrupt.
//!
//! The loop is step-driven: after every step it checks the interrupt flag (one relaxed atomic
//! load); at output steps it writes the record; at checkpoint steps it flushes the files and
//! writes `checkpoint.bin` with the file lengths, so a resume cuts them back to exactly what the
//! checkpoint saw and the continuation is byte-identical to an uninterrupted run.

use super::bubble_log::BubbleLog;
use super::interrupt;
use crate::checkpoint::{self, Book};
use crate::diagnostics::sedimentation;
use crate::persist::{Codec, Encoder};
use crate::scene::Built;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

pub use super::guard::RUN_FILES;
pub(super) use super::outcome::io_err;
pub use super::outcome::{RunControl, RunError, RunOptions, RunOutcome, RunStatus};
pub use super::progress::PROGRESS_TEMPLATE;
use super::progress::{progress_bar, report_progress};
pub use super::records::write_scene;
use super::records::{front_on, front_record, series_header, series_row, write_outputs, write_summary};

/// Refuse to overwrite an earlier run unless `force`; with `force`, remove it (see
/// [`super::guard`]).
pub fn prepare_dir(out: &Path, force: bool) -> Result<(), RunError> {
    Ok(super::guard::claim(out, force)?)
}

/// Open output files of a run.
pub(super) struct Writers {
    pub(super) series_path: PathBuf,
    pub(super) series: std::io::BufWriter<std::fs::File>,
    pub(super) bubbles: Option<BubbleLog>,
}

pub(super) fn checkpoint_steps(every: Option<f64>, dt: f64) -> u64 {
    every.map(|t| ((t / dt).round() as u64).max(1)).unwrap_or(0)
}

/// The checkpoint cadence of a run: steps under a fixed dt; under the adaptive dt outputs
/// (checkpoints land on output times, every `every / output_every` of them, rounded, at least
/// one).
pub(super) fn checkpoint_cadence<const D: usize>(every: Option<f64>, built: &Built<D>) -> u64 {
    match built.sim.clock {
        Some(_) => checkpoint_steps(every, built.spec.run.output_every),
        None => checkpoint_steps(every, built.sim.dt),
    }
}

/// The index of the output the simulation stands on (the last one reached).
pub(super) fn output_index<const D: usize>(built: &Built<D>) -> u64 {
    match &built.sim.clock {
        Some(c) => c.outputs_landed(),
        None => built.sim.step / built.derived.steps_per_output,
    }
}

/// The output the last step ended on, if it ended on one.
pub(super) fn landed_output<const D: usize>(built: &Built<D>) -> Option<u64> {
    match &built.sim.clock {
        Some(c) => c.on_output().then(|| c.outputs_landed()),
        None => {
            let spo = built.derived.steps_per_output;
            built.sim.step.is_multiple_of(spo).then(|| built.sim.step / spo)
        }
    }
}

/// The run has reached its end.
pub(super) fn finished<const D: usize>(built: &Built<D>) -> bool {
    built.derived.at_end(built.sim.step, built.sim.time(), built.spec.run.output_every)
}

/// Progress as `(position, length)` of the bar: steps under a fixed dt, outputs under the
/// adaptive one (whose step count is not known in advance).
fn progress_of<const D: usize>(built: &Built<D>) -> (u64, u64) {
    match &built.sim.clock {
        Some(c) => (c.outputs_landed(), built.derived.outputs),
        None => (built.sim.step, built.derived.steps),
    }
}

/// Run a built scene to its end, writing outputs. Returns the outcome (an unstable run is an
/// outcome with status `"unstable"`, not an `Err`: its outputs up to the failure are kept).
pub fn run<const D: usize>(built: &mut Built<D>, opts: &RunOptions) -> Result<RunOutcome, RunError> {
    run_controlled(built, opts, &RunControl::default())
}

/// [`run`] with checkpoints (and the scene's base directory recorded in them).
pub fn run_controlled<const D: usize>(
    built: &mut Built<D>,
    opts: &RunOptions,
    ctl: &RunControl,
) -> Result<RunOutcome, RunError> {
    let (w, book) = open_outputs(built, opts, ctl)?;
    crate::decomp::exec::install(|| drive(built, opts, ctl, w, book))
}

/// Claim the output directory and write what a run writes before its first step: the
/// resolved scene, the headers, the record of the state as it stands (output
/// `step / steps_per_output`: 0 for a new run).
pub(super) fn open_outputs<const D: usize>(
    built: &Built<D>,
    opts: &RunOptions,
    ctl: &RunControl,
) -> Result<(Writers, Book), RunError> {
    let out = &opts.out;
    // refuses an earlier run without `force`, removes every file of it with `force`
    super::guard::claim(out, opts.force)?;
    // from here on a Ctrl-C stops the run cleanly (with a checkpoint) instead of exiting
    interrupt::arm();
    write_scene(out, &built.spec)?;
    let series_path = out.join("series.csv");
    let series = std::io::BufWriter::new(std::fs::File::create(&series_path).map_err(|e| io_err(&series_path, e))?);
    let sim = &built.sim;
    let spec = &built.spec;
    let bubbles = match (&sim.gas, spec.output.bubbles) {
        (Some(_), true) => {
            let p = out.join("bubbles.csv");
            Some(
                BubbleLog::create(&p, D, spec.output.bubble_threshold, spec.output.bubble_min_nodes)
                    .map_err(|e| io_err(&p, e))?,
            )
        }
        _ => None,
    };
    let mut w = Writers { series_path, series, bubbles };
    let bubble_cols = w.bubbles.is_some();
    let extra = if bubble_cols { ",bubbles,bubble_mean_measure,coalescences" } else { "" };
    let fronts = if front_on(built) { crate::diagnostics::front::SERIES_COLUMNS } else { "" };
    w.line(&(series_header(sim.gas.is_some()) + extra + fronts))?;
    let row = series_row(sim, &crate::sim::Tally::default()).0 + if bubble_cols { ",0,0,0" } else { "" };
    w.line(&(row + &front_record(out, built)?))?;
    // the flag overrides the scene's output.checkpoint_every
    let every = ctl.checkpoint_every.or(spec.output.checkpoint_every);
    let mut book = Book { checkpoint_every_steps: checkpoint_cadence(every, built), ..Book::default() };
    if spec.output.frames {
        std::fs::create_dir_all(out.join("frames")).map_err(|e| io_err(out, e))?;
    }
    if spec.output.vtk {
        std::fs::create_dir_all(out.join("vtk")).map_err(|e| io_err(out, e))?;
    }
    if spec.output.grains_csv {
        std::fs::create_dir_all(out.join("grains")).map_err(|e| io_err(out, e))?;
    }
    write_outputs(out, built, [&mut book.grains_pvd, &mut book.grid_pvd], output_index(built))?;
    Ok((w, book))
}

impl Writers {
    fn line(&mut self, text: &str) -> Result<(), RunError> {
        writeln!(self.series, "{text}").map_err(|e| io_err(&self.series_path, e))
    }

    pub(super) fn flush(&mut self) -> Result<(), RunError> {
        self.series.flush().map_err(|e| io_err(&self.series_path, e))
    }
}

impl RunError {
    pub(super) fn from_io(path: &Path, e: std::io::Error) -> Self {
        io_err(path, e)
    }
}

/// Write `out/checkpoint.bin` of the state in `built` (and the driver's `book`): in a run
/// across ranks, `ranked` holds the ranks and their contact records, which follow the
/// simulation's state (`checkpoint::Header::ranks`).
#[allow(clippy::too_many_arguments)]
pub(super) fn save_checkpoint<const D: usize>(
    out: &Path,
    built: &Built<D>,
    ctl: &RunControl,
    book: &mut Book,
    w: &mut Writers,
    wall: f64,
    reason: &str,
    ranked: Option<(usize, &Vec<u8>)>,
) -> Result<u64, RunError> {
    w.flush()?;
    book.series_len = w.series.get_ref().metadata().map_err(|e| io_err(&w.series_path, e))?.len();
    if let Some(log) = w.bubbles.as_mut() {
        book.bubbles_len = log.flushed_len().map_err(|e| io_err(out, e))?;
    }
    if front_on(built) {
        // front.csv is written and closed at each record: its length is what the records hold
        let p = out.join("front.csv");
        book.front_len = std::fs::metadata(&p).map_err(|e| io_err(&p, e))?.len();
    }
    book.wall_before = wall;
    let mut e = Encoder::new();
    book.encode(&mut e);
    if let Some(log) = &w.bubbles {
        log.save_state(&mut e);
    }
    built.sim.save_state(&mut e);
    if let Some((_, records)) = ranked {
        e.put(records);
    }
    let scene = toml::to_string_pretty(&built.spec)
        .map_err(|e| RunError::Io { path: out.display().to_string(), reason: e.to_string() })?;
    let base = std::fs::canonicalize(&ctl.base_dir).unwrap_or_else(|_| ctl.base_dir.clone());
    let header = checkpoint::Header {
        dim: D,
        scene_hash: checkpoint::fnv1a(scene.as_bytes()),
        scene,
        base_dir: base.display().to_string(),
        time: built.sim.time(),
        step: built.sim.step,
        total_steps: built.derived.steps,
        grains: built.sim.grains.len() as u64,
        reason: reason.into(),
        ranks: ranked.map_or(0, |r| r.0 as u64),
    };
    checkpoint::write(out, &header, &e.buf).map_err(|e| io_err(&out.join(checkpoint::FILE), e))
}

/// Output `k`'s record of the state as it stands: its `series.csv` row (the tally since the
/// last record; bubbles and fronts where the scene logs them) and its frames and VTK files.
pub(super) fn write_record<const D: usize>(
    out: &Path,
    built: &mut Built<D>,
    w: &mut Writers,
    book: &mut Book,
    k: u64,
) -> Result<(), RunError> {
    let sim = &mut built.sim;
    let tally = sim.take_tally();
    let (mut row, point) = series_row(sim, &tally);
    book.points.extend(point);
    if let Some(log) = w.bubbles.as_mut() {
        let (n, mean, coal) = log.record(sim).map_err(|e| io_err(out, e))?;
        row.push_str(&format!(",{n},{mean:.5},{coal}"));
    }
    row.push_str(&front_record(out, built)?);
    w.line(&row)?;
    write_outputs(out, built, [&mut book.grains_pvd, &mut book.grid_pvd], k)
}

/// The time loop from wherever the simulation stands to the end of the run.
pub(super) fn drive<const D: usize>(
    built: &mut Built<D>,
    opts: &RunOptions,
    ctl: &RunControl,
    mut w: Writers,
    mut book: Book,
) -> Result<RunOutcome, RunError> {
    // the interrupt request is this run's alone: cleared when the loop ends, however it ends
    let _scope = interrupt::RunScope::enter();
    let out = &opts.out;
    let outputs = built.derived.outputs;
    let every = book.checkpoint_every_steps;
    let bar = progress_bar(opts.progress, progress_of(built).1);
    if let Some(b) = &bar {
        b.set_position(progress_of(built).0);
    }
    let start = Instant::now();
    let wall0 = book.wall_before;
    let wall = || wall0 + start.elapsed().as_secs_f64();
    let mut status = RunStatus::Completed;
    let mut message = None;
    while !finished(built) {
        if interrupt::requested() {
            status = RunStatus::Interrupted;
            break;
        }
        if let Err(e) = built.sim.advance() {
            status = RunStatus::Unstable;
            message = Some(e.to_string());
            break;
        }
        // the bar ticks every step (indicatif redraws at most 20 times a second)
        if let Some(b) = &bar {
            b.set_position(progress_of(built).0);
            if built.sim.step.is_multiple_of(64) {
                b.set_message(format!("{:.3}", built.sim.time()));
            }
        }
        let landed = landed_output(built);
        let sim = &mut built.sim;
        if let Some(k) = landed {
            if let Err(e) = sim.check_state() {
                status = RunStatus::Unstable;
                message = Some(e.to_string());
                break;
            }
            write_record(out, built, &mut w, &mut book, k)?;
            report_progress(&bar, opts.progress, k, outputs, built.sim.time(), start.elapsed().as_secs_f64());
        }
        let due = match (&built.sim.clock, landed) {
            (Some(_), Some(k)) => k.is_multiple_of(every.max(1)),
            (Some(_), None) => false,
            (None, _) => built.sim.step.is_multiple_of(every.max(1)),
        };
        if every > 0 && due && !finished(built) {
            save_checkpoint(out, built, ctl, &mut book, &mut w, wall(), "periodic", None)?;
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    if status == RunStatus::Interrupted {
        message = Some(format!(
            "interrupted at t = {:.6} (step {}); continue with `grainflow resume {}`",
            built.sim.time(),
            built.sim.step,
            out.display()
        ));
    }
    // a completed run leaves a final checkpoint whenever it has one at all: an earlier
    // (interrupted or periodic) checkpoint must not outlive the run it belongs to
    let had_checkpoint = out.join(checkpoint::FILE).exists();
    if status == RunStatus::Interrupted || (status == RunStatus::Completed && (every > 0 || had_checkpoint)) {
        let reason = if status == RunStatus::Interrupted { "interrupted" } else { "final" };
        save_checkpoint(out, built, ctl, &mut book, &mut w, wall(), reason, None)?;
    }
    let mut outcome = RunOutcome {
        status,
        message,
        steps: built.sim.step,
        t_end: built.sim.time(),
        wall_seconds: wall(),
        settling: None,
        ranks: 1,
        rank_timing: None,
    };
    close_outputs(out, built, w, &book, &mut outcome)?;
    Ok(outcome)
}

/// What a run writes after its last step: the series flushed, the bubble log closed, the
/// settling speed of the records (into `outcome`) and `summary.json`.
pub(super) fn close_outputs<const D: usize>(
    out: &Path,
    built: &Built<D>,
    mut w: Writers,
    book: &Book,
    outcome: &mut RunOutcome,
) -> Result<(), RunError> {
    w.flush()?;
    let bubble_summary = match w.bubbles.as_mut() {
        Some(log) => {
            log.finish().map_err(|e| io_err(out, e))?;
            Some(log.summary(built.sim.domain.size[D - 1]))
        }
        None => None,
    };
    outcome.settling = sedimentation::combine(&book.points);
    write_summary(out, built, outcome, bubble_summary)
}
