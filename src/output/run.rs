//! The run driver: advances a [`Simulation`] output interval by output interval and writes
//! `series.csv`, frames and `summary.json` into the output directory.

use super::frames;
use crate::collide::CollisionBackend;
use crate::scene::{Built, SceneSpec};
use crate::sim::Simulation;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Files a run writes; an existing directory holding any of them is not overwritten without
/// `force`.
pub const RUN_FILES: [&str; 4] = ["scene.toml", "series.csv", "summary.json", "frames"];

#[derive(Clone, Debug)]
pub struct RunOptions {
    pub out: PathBuf,
    pub force: bool,
    /// Show a progress bar (terminal) or progress lines (otherwise); `None`: silent.
    pub progress: Option<bool>,
}

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("output directory {dir} already holds a run ({file}); pass --force to overwrite it")]
    Exists { dir: String, file: String },
    #[error("cannot write {path}: {reason}")]
    Io { path: String, reason: String },
}

/// How a run ended.
#[derive(Clone, Debug, PartialEq)]
pub struct RunOutcome {
    pub status: String,
    pub message: Option<String>,
    pub steps: u64,
    pub t_end: f64,
    pub wall_seconds: f64,
}

fn io_err(path: &Path, e: std::io::Error) -> RunError {
    RunError::Io {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}

/// Refuse to overwrite an earlier run unless `force`.
pub fn prepare_dir(out: &Path, force: bool) -> Result<(), RunError> {
    if !force {
        for f in RUN_FILES {
            if out.join(f).exists() {
                return Err(RunError::Exists {
                    dir: out.display().to_string(),
                    file: f.into(),
                });
            }
        }
    }
    std::fs::create_dir_all(out.join("frames")).map_err(|e| io_err(out, e))?;
    Ok(())
}

/// A row of `series.csv`.
pub fn series_header() -> &'static str {
    "t,kinetic_energy,potential_energy,max_overlap,collisions"
}

fn series_row<const D: usize>(sim: &Simulation<D>, max_overlap: f64, collisions: u64) -> String {
    format!(
        "{:.9e},{:.12e},{:.12e},{:.6e},{}",
        sim.time(),
        sim.grains.kinetic_energy(),
        sim.grains.potential_energy(sim.gravity),
        max_overlap,
        collisions
    )
}

/// Run a built scene to its end, writing outputs. Returns the outcome (an unstable run is an
/// outcome with status `"unstable"`, not an `Err`: its outputs up to the failure are kept).
pub fn run<const D: usize>(
    built: &mut Built<D>,
    opts: &RunOptions,
) -> Result<RunOutcome, RunError> {
    let out = &opts.out;
    prepare_dir(out, opts.force)?;
    write_scene(out, &built.spec)?;
    let series_path = out.join("series.csv");
    let mut series = std::io::BufWriter::new(
        std::fs::File::create(&series_path).map_err(|e| io_err(&series_path, e))?,
    );
    writeln!(series, "{}", series_header()).map_err(|e| io_err(&series_path, e))?;
    let sim = &mut built.sim;
    let spec = &built.spec;
    let d = &built.derived;
    let outputs = d.steps / d.steps_per_output;
    writeln!(series, "{}", series_row(sim, 0.0, 0)).map_err(|e| io_err(&series_path, e))?;
    let frame = |sim: &Simulation<D>, k: u64| -> Result<(), RunError> {
        if spec.output.frames {
            let p = out.join("frames").join(format!("frame_{k:04}.png"));
            frames::render(&sim.grains, &sim.domain, spec.output.pixels_per_length)
                .write_png(&p)
                .map_err(|e| io_err(&p, e))?;
        }
        Ok(())
    };
    frame(sim, 0)?;
    let bar = progress_bar(opts.progress, outputs);
    let start = Instant::now();
    let mut status = "completed".to_string();
    let mut message = None;
    'outer: for k in 1..=outputs {
        for _ in 0..d.steps_per_output {
            if let Err(e) = sim.advance() {
                status = "unstable".into();
                message = Some(e.to_string());
                break 'outer;
            }
        }
        if let Err(e) = sim.check_state() {
            status = "unstable".into();
            message = Some(e.to_string());
            break;
        }
        let tally = sim.take_tally();
        writeln!(
            series,
            "{}",
            series_row(sim, tally.max_overlap, tally.collisions)
        )
        .map_err(|e| io_err(&series_path, e))?;
        frame(sim, k)?;
        report_progress(
            &bar,
            opts.progress,
            k,
            outputs,
            sim.time(),
            start.elapsed().as_secs_f64(),
        );
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    series.flush().map_err(|e| io_err(&series_path, e))?;
    let wall = start.elapsed().as_secs_f64();
    let outcome = RunOutcome {
        status,
        message,
        steps: sim.step,
        t_end: sim.time(),
        wall_seconds: wall,
    };
    write_summary(out, built, &outcome)?;
    Ok(outcome)
}

fn progress_bar(progress: Option<bool>, outputs: u64) -> Option<indicatif::ProgressBar> {
    match progress {
        Some(true) => {
            let b = indicatif::ProgressBar::new(outputs);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:40} {pos}/{len} outputs  {msg}  elapsed {elapsed}  ETA {eta}",
                )
                .expect("static template"),
            );
            Some(b)
        }
        _ => None,
    }
}

fn report_progress(
    bar: &Option<indicatif::ProgressBar>,
    progress: Option<bool>,
    k: u64,
    n: u64,
    t: f64,
    wall: f64,
) {
    match (bar, progress) {
        (Some(b), _) => {
            b.set_message(format!("t = {t:.3}"));
            b.set_position(k);
        }
        (None, Some(false)) => {
            let eta = wall / k as f64 * (n - k) as f64;
            eprintln!("output {k}/{n}  t = {t:.4}  elapsed {wall:.1} s  ETA {eta:.1} s");
        }
        _ => {}
    }
}

pub fn write_scene(out: &Path, spec: &SceneSpec) -> Result<(), RunError> {
    let p = out.join("scene.toml");
    let text = toml::to_string_pretty(spec).map_err(|e| RunError::Io {
        path: p.display().to_string(),
        reason: e.to_string(),
    })?;
    std::fs::write(&p, text).map_err(|e| io_err(&p, e))
}

fn write_summary<const D: usize>(
    out: &Path,
    built: &Built<D>,
    o: &RunOutcome,
) -> Result<(), RunError> {
    let n = built.sim.grains.len();
    let ns = if o.steps > 0 && n > 0 {
        o.wall_seconds * 1e9 / (o.steps as f64 * n as f64)
    } else {
        0.0
    };
    let v = serde_json::json!({
        "scene": built.spec.name,
        "dim": D,
        "particles": n,
        "steps": o.steps,
        "dt": built.derived.dt,
        "t_end": o.t_end,
        "wall_seconds": o.wall_seconds,
        "ns_per_grain_step": ns,
        "collision_backend": built.sim.collider.name(),
        "status": o.status,
        "message": o.message,
    });
    let p = out.join("summary.json");
    std::fs::write(&p, serde_json::to_string_pretty(&v).expect("json") + "\n")
        .map_err(|e| io_err(&p, e))
}
