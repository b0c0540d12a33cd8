//! The run driver: advances a [`Simulation`] output interval by output interval and writes
//! `series.csv`, frames and `summary.json` into the output directory.

use super::bubble_log::BubbleLog;
use super::frames;
use crate::collide::CollisionBackend;
use crate::diagnostics::sedimentation;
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
    /// The run's settling point `(φs, v)`: the records' points combined (gas scenes).
    pub settling: Option<(f64, f64)>,
}

fn io_err(path: &Path, e: std::io::Error) -> RunError {
    RunError::Io { path: path.display().to_string(), reason: e.to_string() }
}

/// Refuse to overwrite an earlier run unless `force`.
pub fn prepare_dir(out: &Path, force: bool) -> Result<(), RunError> {
    if !force {
        for f in RUN_FILES {
            if out.join(f).exists() {
                return Err(RunError::Exists { dir: out.display().to_string(), file: f.into() });
            }
        }
    }
    std::fs::create_dir_all(out.join("frames")).map_err(|e| io_err(out, e))?;
    Ok(())
}

/// Columns of `series.csv`; a scene with gas adds the sedimentation and gas-balance columns.
pub fn series_header(with_gas: bool) -> String {
    let mut h = String::from("t,kinetic_energy,potential_energy,max_overlap,collisions");
    if with_gas {
        h.push_str(
            ",phi_s,settling_velocity,front_height,front_width,pressure_max,gas_stored,gas_injected,gas_removed,gas_left,gas_displaced,gas_balance_residual,pressure_iterations",
        );
    }
    h
}

/// One record: the row of `series.csv` and the record's settling point `(φs, v)`.
pub fn series_row<const D: usize>(
    sim: &Simulation<D>,
    max_overlap: f64,
    collisions: u64,
) -> (String, Option<(f64, f64)>) {
    let mut row = format!(
        "{:.9e},{:.12e},{:.12e},{:.6e},{}",
        sim.time(),
        sim.grains.kinetic_energy(),
        sim.grains.potential_energy(sim.gravity),
        max_overlap,
        collisions
    );
    let mut point = None;
    if let Some(gas) = &sim.gas {
        let z = D - 1;
        let area: f64 = (0..z).map(|k| sim.domain.size[k]).product();
        let prof = sedimentation::profile(&sim.grains, sim.domain.size[z], area, gas.grid().lattice());
        point = sedimentation::settling_point(&prof);
        let reference = point.map(|p| p.0).unwrap_or_else(|| prof.solid_fraction.iter().copied().fold(0.0, f64::max));
        let front = sedimentation::front_height(&prof, reference);
        let width = sedimentation::front_width(&prof, reference);
        let b = gas.balance();
        let pmax = gas.pressure().iter().map(|p| p.abs()).fold(0.0, f64::max);
        let opt = |v: Option<f64>| v.map(|x| format!("{x:.6e}")).unwrap_or_default();
        row.push_str(&format!(
            ",{},{},{},{},{:.6e},{:.12e},{:.12e},{:.12e},{:.12e},{:.12e},{:.3e},{}",
            opt(point.map(|p| p.0)),
            opt(point.map(|p| p.1)),
            opt(front),
            opt(width),
            pmax,
            b.stored,
            b.injected,
            b.removed,
            b.left,
            b.displaced,
            b.relative_residual(),
            gas.last_stats().iterations
        ));
    }
    (row, point)
}

/// Run a built scene to its end, writing outputs. Returns the outcome (an unstable run is an
/// outcome with status `"unstable"`, not an `Err`: its outputs up to the failure are kept).
pub fn run<const D: usize>(built: &mut Built<D>, opts: &RunOptions) -> Result<RunOutcome, RunError> {
    let out = &opts.out;
    prepare_dir(out, opts.force)?;
    write_scene(out, &built.spec)?;
    let series_path = out.join("series.csv");
    let mut series = std::io::BufWriter::new(std::fs::File::create(&series_path).map_err(|e| io_err(&series_path, e))?);
    let line = |series: &mut std::io::BufWriter<std::fs::File>, text: &str| -> Result<(), RunError> {
        writeln!(series, "{text}").map_err(|e| io_err(&series_path, e))
    };
    let sim = &mut built.sim;
    let spec = &built.spec;
    let d = &built.derived;
    let outputs = d.steps / d.steps_per_output;
    let bubble_cols = sim.gas.is_some() && spec.output.bubbles;
    let extra = if bubble_cols { ",bubbles,bubble_mean_measure,coalescences" } else { "" };
    line(&mut series, &(series_header(sim.gas.is_some()) + extra))?;
    line(&mut series, &(series_row(sim, 0.0, 0).0 + if bubble_cols { ",0,0,0" } else { "" }))?;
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
    let mut points = Vec::new();
    let mut bubbles = match (&sim.gas, spec.output.bubbles) {
        (Some(_), true) => {
            let p = out.join("bubbles.csv");
            Some(
                BubbleLog::create(&p, spec.output.bubble_threshold, spec.output.bubble_min_nodes)
                    .map_err(|e| io_err(&p, e))?,
            )
        }
        _ => None,
    };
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
        let (row, point) = series_row(sim, tally.max_overlap, tally.collisions);
        points.extend(point);
        let mut row = row;
        if let Some(log) = bubbles.as_mut() {
            let (n, mean, coal) = log.record(sim).map_err(|e| io_err(out, e))?;
            row.push_str(&format!(",{n},{mean:.5},{coal}"));
        }
        line(&mut series, &row)?;
        frame(sim, k)?;
        report_progress(&bar, opts.progress, k, outputs, sim.time(), start.elapsed().as_secs_f64());
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    series.flush().map_err(|e| io_err(&series_path, e))?;
    let bubble_summary = match bubbles.as_mut() {
        Some(log) => {
            log.finish().map_err(|e| io_err(out, e))?;
            Some(log.summary(sim.domain.size[D - 1]))
        }
        None => None,
    };
    let wall = start.elapsed().as_secs_f64();
    let outcome = RunOutcome {
        status,
        message,
        steps: sim.step,
        t_end: sim.time(),
        wall_seconds: wall,
        settling: sedimentation::combine(&points),
    };
    write_summary(out, built, &outcome, bubble_summary)?;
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

fn report_progress(bar: &Option<indicatif::ProgressBar>, progress: Option<bool>, k: u64, n: u64, t: f64, wall: f64) {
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
    let text = toml::to_string_pretty(spec)
        .map_err(|e| RunError::Io { path: p.display().to_string(), reason: e.to_string() })?;
    std::fs::write(&p, text).map_err(|e| io_err(&p, e))
}

fn write_summary<const D: usize>(
    out: &Path,
    built: &Built<D>,
    o: &RunOutcome,
    bubbles: Option<serde_json::Value>,
) -> Result<(), RunError> {
    let n = built.sim.grains.len();
    let ns = if o.steps > 0 && n > 0 { o.wall_seconds * 1e9 / (o.steps as f64 * n as f64) } else { 0.0 };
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
    let mut v = v;
    if let Some(gas) = &built.sim.gas {
        let b = gas.balance();
        v["phi_s"] = serde_json::json!(o.settling.map(|p| p.0));
        v["settling_velocity"] = serde_json::json!(o.settling.map(|p| p.1));
        v["gas_balance"] = serde_json::json!({
            "stored": b.stored, "injected": b.injected, "removed": b.removed, "left": b.left,
            "displaced": b.displaced, "relative_residual": b.relative_residual(),
        });
        v["pressure_backend"] = serde_json::json!(gas.last_stats().backend);
    }
    if let Some(b) = bubbles {
        v["bubbles"] = b;
    }
    let p = out.join("summary.json");
    std::fs::write(&p, serde_json::to_string_pretty(&v).expect("json") + "\n").map_err(|e| io_err(&p, e))
}
