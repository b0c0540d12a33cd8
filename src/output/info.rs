//! `grainflow info DIR`: what a run directory holds.

use crate::checkpoint;
use std::fmt::Write as _;
use std::path::Path;

/// A problem with the directory itself (exit status 2).
#[derive(Debug, thiserror::Error)]
pub enum InfoError {
    /// Not a run directory.
    #[error("{dir} is not a grainflow run directory: {reason}")]
    NotARun {
        /// The directory.
        dir: String,
        /// Why.
        reason: String,
    },
}

fn count(dir: &Path, ext: &str) -> usize {
    std::fs::read_dir(dir)
        .map(|it| it.filter_map(Result::ok).filter(|e| e.path().extension().is_some_and(|x| x == ext)).count())
        .unwrap_or(0)
}

/// A human-readable report on the run in `dir`.
pub fn describe(dir: &Path) -> Result<String, InfoError> {
    let not_run = |reason: String| InfoError::NotARun { dir: dir.display().to_string(), reason };
    let scene_text =
        std::fs::read_to_string(dir.join("scene.toml")).map_err(|e| not_run(format!("scene.toml: {e}")))?;
    let scene: toml::Table = toml::from_str(&scene_text).map_err(|e| not_run(format!("scene.toml: {e}")))?;
    let name = scene.get("name").and_then(|v| v.as_str()).unwrap_or("?");
    let dim = scene.get("dim").and_then(|v| v.as_integer()).unwrap_or(0);
    let run = scene.get("run").and_then(|v| v.as_table());
    let num = |v: Option<&toml::Value>| v.and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)));
    let duration = num(run.and_then(|r| r.get("duration")));
    let dt = num(scene.get("collisions").and_then(|c| c.get("dt")));
    let mut s = String::new();
    let _ = writeln!(s, "run directory  {}", dir.display());
    let _ = writeln!(s, "scene          {name} ({dim}D)");

    let series = std::fs::read_to_string(dir.join("series.csv")).unwrap_or_default();
    let rows = series.lines().count().saturating_sub(1);
    let last_t = series.lines().skip(1).last().and_then(|l| l.split(',').next()).and_then(|t| t.parse::<f64>().ok());

    let summary: Option<serde_json::Value> =
        std::fs::read_to_string(dir.join("summary.json")).ok().and_then(|t| serde_json::from_str(&t).ok());
    let ckpt = checkpoint::read(dir);
    let (mut t, mut steps) = (last_t, None);
    if let Ok(c) = &ckpt {
        t = Some(t.unwrap_or(0.0).max(c.header.time));
        steps = Some(c.header.step);
    }
    let status = match &summary {
        Some(v) => {
            if let Some(te) = v["t_end"].as_f64() {
                t = Some(t.unwrap_or(0.0).max(te));
            }
            steps = v["steps"].as_u64().or(steps);
            v["status"].as_str().unwrap_or("?").to_string()
        }
        None => "no summary.json: running, or killed before it finished".into(),
    };
    let total_steps = match (&ckpt, duration, dt) {
        // 0: an adaptive dt, whose step count follows from the state
        (Ok(c), _, _) => Some(c.header.total_steps).filter(|&n| n > 0),
        (_, Some(d), Some(dt)) if dt > 0.0 => Some((d / dt).round() as u64),
        _ => None,
    };
    let show = |v: Option<f64>| v.map(|x| format!("{x:.6}")).unwrap_or_else(|| "?".into());
    let _ = writeln!(
        s,
        "progress       t = {} of {}  ({} of {} steps)",
        show(t),
        show(duration),
        steps.map(|x| x.to_string()).unwrap_or_else(|| "?".into()),
        total_steps.map(|x| x.to_string()).unwrap_or_else(|| "?".into())
    );
    let _ = writeln!(s, "status         {status}");
    match &ckpt {
        Ok(c) => {
            let _ = writeln!(
                s,
                "checkpoint     {FILE}: t = {:.6}, step {}, {} bytes ({})",
                c.header.time,
                c.header.step,
                c.size,
                c.header.reason,
                FILE = checkpoint::FILE
            );
        }
        Err(checkpoint::CheckpointError::Missing { .. }) => {
            let _ = writeln!(s, "checkpoint     none");
        }
        Err(e) => {
            let _ = writeln!(s, "checkpoint     unusable: {e}");
        }
    }
    let frames = count(&dir.join("frames"), "png");
    let v = dir.join("vtk");
    let (vtp, vti, pvtp, pvti) = (count(&v, "vtp"), count(&v, "vti"), count(&v, "pvtp"), count(&v, "pvti"));
    let _ = writeln!(
        s,
        "outputs        series.csv {rows} rows; frames {frames}; vtk {} outputs ({pvtp} .pvtp, {pvti} .pvti; pieces \
         {vtp} .vtp, {vti} .vti){}",
        pvtp.max(vtp),
        if dir.join("bubbles.csv").exists() { "; bubbles.csv" } else { "" }
    );
    Ok(s)
}
