//! What a run writes besides its checkpoints: the `series.csv` record (and `front.csv`) of
//! each output, the frames, grains CSVs and VTK files of an output, the resolved `scene.toml`
//! and the final `summary.json`.

use super::outcome::{RunError, RunOutcome, io_err};
use super::{frames, vtk};
use crate::collide::CollisionBackend;
use crate::diagnostics::sedimentation;
use crate::scene::{Built, SceneSpec};
use crate::sim::Simulation;
use std::io::Write;
use std::path::Path;

/// Columns of `series.csv`; a scene with gas adds the sedimentation and gas-balance columns.
pub(crate) fn series_header(with_gas: bool) -> String {
    let mut h = String::from("t,kinetic_energy,potential_energy,max_overlap,collisions,floor_load,dt,steps");
    if with_gas {
        h.push_str(
            ",phi_s,settling_velocity,front_height,front_width,pressure_max,gas_stored,gas_injected,gas_removed,gas_left,gas_displaced,gas_balance_residual,pressure_iterations",
        );
    }
    h
}

/// One record: the row of `series.csv` and the record's settling point `(φs, v)`.
pub(crate) fn series_row<const D: usize>(
    sim: &Simulation<D>,
    tally: &crate::sim::Tally,
) -> (String, Option<(f64, f64)>) {
    // the floor load over the interval, in units of the grains' weight
    let weight = sim.grains.total_measure() * sim.gravity;
    let floor_load = if tally.steps > 0 && weight > 0.0 {
        format!("{:.9e}", tally.floor_impulse / sim.tally_duration(tally) / weight)
    } else {
        String::new()
    };
    // the dt column: the fixed dt, or the adaptive controller's (the last step before an
    // output may be shorter, to land on it)
    let dt = sim.clock.as_ref().map_or(sim.dt, |c| if c.dt() > 0.0 { c.dt() } else { sim.dt });
    let mut row = format!(
        "{:.9e},{:.12e},{:.12e},{:.6e},{},{},{:.9e},{}",
        sim.time(),
        sim.grains.kinetic_energy(),
        sim.grains.potential_energy(sim.gravity),
        tally.max_overlap,
        tally.collisions,
        floor_load,
        dt,
        tally.steps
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

pub(super) fn front_on<const D: usize>(built: &Built<D>) -> bool {
    built.spec.output.front && built.sim.gas.is_some()
}

/// With `output.front`: append this record's front to `front.csv` (header first) and return
/// its `series.csv` fields; otherwise nothing. A resumed run appends after the checkpoint's
/// time again; the summary keeps the last rows of a time written twice.
pub(super) fn front_record<const D: usize>(out: &Path, built: &Built<D>) -> Result<String, RunError> {
    let (sim, spec) = (&built.sim, &built.spec);
    let (Some(gas), true) = (&sim.gas, spec.output.front) else { return Ok(String::new()) };
    use crate::diagnostics::front;
    let phi_star = spec.output.front_threshold.unwrap_or(0.3);
    // before the first step the lattice holds no deposit yet: deposit the initial grains on a
    // lattice of their own
    let fresh_gas;
    let gas = if sim.step == 0 {
        let mut g = crate::gas::Gas::<D>::gas_only(&sim.domain, gas.config()).expect("the scene's lattice");
        g.deposit(&sim.grains);
        fresh_gas = g;
        &fresh_gas
    } else {
        gas
    };
    let (fields, h, rho) = front::series_fields(gas, &sim.grains, phi_star);
    let p = out.join("front.csv");
    let fresh = !p.exists();
    let mut f = std::fs::OpenOptions::new().create(true).append(true).open(&p).map_err(|e| io_err(&p, e))?;
    if fresh {
        writeln!(f, "{}", front::CSV_HEADER).map_err(|e| io_err(&p, e))?;
    }
    f.write_all(front::csv_rows(sim.time(), &h, &rho, gas.grid().lattice()).as_bytes()).map_err(|e| io_err(&p, e))?;
    Ok(fields)
}

/// Frames, grains CSV and VTK files of output `k` (time `k · output_every`); the VTK files are
/// listed in the `.pvd` time series `pvd` (grains, grid), rewritten after each.
pub(super) fn write_outputs<const D: usize>(
    out: &Path,
    built: &Built<D>,
    pvd: [&mut vtk::Collection; 2],
    k: u64,
) -> Result<(), RunError> {
    let [grains_pvd, grid_pvd] = pvd;
    let (sim, spec) = (&built.sim, &built.spec);
    if spec.output.frames {
        let p = out.join("frames").join(format!("frame_{k:04}.png"));
        let style = frames::FrameStyle {
            pixels_per_length: spec.output.pixels_per_length,
            time: Some(sim.time()),
            overlay: frames::Overlay::of(spec.output.frame_overlay),
        };
        frames::frame(&sim.grains, &sim.domain, sim.gas.as_ref(), &style).write_png(&p).map_err(|e| io_err(&p, e))?;
    }
    if spec.output.grains_csv {
        let p = out.join("grains").join(format!("grains_{k:04}.csv"));
        std::fs::write(&p, crate::scene::csv::write(&sim.grains)).map_err(|e| io_err(&p, e))?;
    }
    if spec.output.vtk {
        let every = spec.output.vtk_every.map(|t| ((t / spec.run.output_every).round() as u64).max(1)).unwrap_or(1);
        if k.is_multiple_of(every) {
            let t = sim.time();
            let piece = out.join(vtk::piece_name("grains", k, 0, "vtp"));
            let name = vtk::write_grains_output(out, k, &sim.grains, t, vtk::Format::of(spec))
                .map_err(|e| io_err(&piece, e))?;
            grains_pvd.entries.push((t, name));
            let pvd = out.join("grains.pvd");
            grains_pvd.write(&pvd).map_err(|e| io_err(&pvd, e))?;
            if let Some(gas) = &sim.gas {
                let piece = out.join(vtk::piece_name("grid", k, 0, "vti"));
                let name =
                    vtk::write_grid_output(out, k, gas, t, vtk::Format::of(spec)).map_err(|e| io_err(&piece, e))?;
                grid_pvd.entries.push((t, name));
                let pvd = out.join("grid.pvd");
                grid_pvd.write(&pvd).map_err(|e| io_err(&pvd, e))?;
            }
        }
    }
    Ok(())
}

/// Write the resolved scene to `out/scene.toml` (it reproduces the run).
pub fn write_scene(out: &Path, spec: &SceneSpec) -> Result<(), RunError> {
    let p = out.join("scene.toml");
    let text = toml::to_string_pretty(spec)
        .map_err(|e| RunError::Io { path: p.display().to_string(), reason: e.to_string() })?;
    std::fs::write(&p, text).map_err(|e| io_err(&p, e))
}

pub(super) fn write_summary<const D: usize>(
    out: &Path,
    built: &Built<D>,
    o: &RunOutcome,
    bubbles: Option<serde_json::Value>,
) -> Result<(), RunError> {
    let n = built.sim.grains.len();
    let ns = if o.steps > 0 && n > 0 { o.wall_seconds * 1e9 / (o.steps as f64 * n as f64) } else { 0.0 };
    let v = serde_json::json!({
        "grainflow_version": env!("CARGO_PKG_VERSION"),
        "git_revision": env!("GRAINFLOW_GIT_REVISION"),
        "seed": built.spec.seed,
        "scene": built.spec.name,
        "dim": D,
        "particles": n,
        "steps": o.steps,
        "dt": match &built.sim.clock {
            // the mean step
            Some(_) if o.steps > 0 => o.t_end / o.steps as f64,
            _ => built.derived.dt,
        },
        "dt_mode": if built.sim.clock.is_some() { "adaptive" } else { "fixed" },
        "t_end": o.t_end,
        "wall_seconds": o.wall_seconds,
        "ns_per_grain_step": ns,
        "collision_backend": built.sim.collider.name(),
        "threads": crate::decomp::exec::threads(),
        "ranks": o.ranks,
        "rank_timing": o.rank_timing,
        "status": o.status,
        "message": o.message,
    });
    let mut v = v;
    if let Some(bed) = &built.derived.bed {
        v["bed"] = serde_json::json!(bed);
    }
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
    if front_on(built) {
        let p = out.join("front.csv");
        let text = std::fs::read_to_string(&p).map_err(|e| io_err(&p, e))?;
        v["front"] = crate::diagnostics::front::summary(&text);
    }
    let p = out.join("summary.json");
    std::fs::write(&p, serde_json::to_string_pretty(&v).expect("json") + "\n").map_err(|e| io_err(&p, e))
}
