//! Error against wall time for the pressure backends.
//!
//! Problem: the 2D fluidized-bed box (61 × 85 nodes, 60 l × 84 l), a frozen settled bed
//! (φs ≈ 0.5 ± 0.05 below mid-height, 0.1 above, cut to 0.25), injection over the bottom row at the
//! paper's rate (12 l²/τ), `Pe = 2e-4`, open top, from `P = 0` to `T = 0.05 τ` (about the
//! time the pressure front needs to cross the bed). Error: `‖P(T) - P_ref(T)‖₂ / ‖P_ref(T)‖₂`
//! against the direct solver at tight step — Richardson-extrapolated backward Euler,
//! `2 P_{Δt/2} - P_{Δt}` with `Δt = 1e-5` (second order; the Crank–Nicolson points keep their clean
//! Δt² decay down to 1.6e-7, so the reference error is well below that). Wall time: the whole run
//! (factorisations included; the fields are frozen so each backend factors once per run; the
//! coupled cost per step, with fields changing every step, is in `benches/pressure_step.rs`).
//!
//! Writes `paper/pressure_time_vs_error.csv` and `paper/pressure_time_vs_error.png` (log-log,
//! one curve per backend); `-- --plot-only` redraws the figure from the CSV (no physics).

use grainflow::domain::Domain;
use grainflow::gas::{Gas, GasConfig, NodeRegion, SolverConfig, Source};
use grainflow::output::plot::Plot;
use grainflow::output::table::Table;
use grainflow::rng::Rng;
use grainflow::space::Vector;
use std::path::Path;
use std::time::Instant;

const HORIZON: f64 = 0.05;

struct Run {
    pressure: Vec<f64>,
    seconds: f64,
    iterations: usize,
    substeps: usize,
}

fn run(solver: SolverConfig, steps: usize) -> Run {
    let size = Vector::<2>::new(60.0, 84.0);
    let domain = Domain::new(size, [false, false]);
    let cfg =
        GasConfig { solver, injection: vec![Source::constant(NodeRegion::BottomRow, 12.0)], ..Default::default() };
    let mut gas = Gas::<2>::try_new(&domain, &cfg).unwrap();
    let mut rng = Rng::new(7);
    gas.set_solid_fraction(|x| if x[1] < 42.0 { 0.5 + 0.05 * (2.0 * rng.uniform() - 1.0) } else { 0.1 });
    let dt = HORIZON / steps as f64;
    let (mut iterations, mut substeps) = (0, 0);
    let start = Instant::now();
    for n in 0..steps {
        let s = gas.try_step(n as f64 * dt, dt).unwrap();
        iterations += s.iterations;
        substeps += s.substeps;
    }
    let seconds = start.elapsed().as_secs_f64();
    Run { pressure: gas.pressure().to_vec(), seconds, iterations, substeps }
}

fn rel(a: &[f64], b: &[f64]) -> f64 {
    let d: f64 = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt();
    d / b.iter().map(|y| y * y).sum::<f64>().sqrt()
}

fn main() -> std::io::Result<()> {
    if std::env::args().any(|a| a == "--plot-only") {
        return figure(&Table::parse(&std::fs::read_to_string("paper/pressure_time_vs_error.csv")?));
    }
    eprintln!("reference (direct BE, Richardson 1e-5 / 5e-6)…");
    let coarse = run(SolverConfig::Direct { theta: 1.0 }, 5000);
    let fine = run(SolverConfig::Direct { theta: 1.0 }, 10000);
    let reference: Vec<f64> = fine.pressure.iter().zip(&coarse.pressure).map(|(f, c)| 2.0 * f - c).collect();
    eprintln!("reference self-check: ‖P_Δt/2 - P_ref‖/‖P_ref‖ = {:.2e}", rel(&fine.pressure, &reference));

    let steps_list = [5usize, 10, 20, 50, 100, 200, 500];
    let mut csv = String::from("backend,theta,dt,steps,wall_time_s,rel_error,pcg_iterations,explicit_substeps\n");
    let mut record = |name: &'static str, theta: f64, steps: usize, r: &Run, out: &mut Vec<(f64, f64)>| {
        let e = rel(&r.pressure, &reference);
        let dt = HORIZON / steps as f64;
        csv.push_str(&format!("{name},{theta},{dt:e},{steps},{:e},{e:e},{},{}\n", r.seconds, r.iterations, r.substeps));
        eprintln!(
            "{name:>12} θ={theta} dt={dt:.1e}: {:.3e} s, error {e:.3e}, iterations {}, substeps {}",
            r.seconds, r.iterations, r.substeps
        );
        out.push((r.seconds, e));
    };
    let mut explicit = Vec::new();
    for steps in [50usize, 500] {
        let r = run(SolverConfig::Explicit { max_substeps: 1_000_000 }, steps);
        record("explicit", 0.0, steps, &r, &mut explicit);
    }
    for (name, _label, theta, direct) in [
        ("implicit-BE", "IMPLICIT BE", 1.0, false),
        ("implicit-CN", "IMPLICIT CN", 0.5, false),
        ("direct-BE", "DIRECT BE", 1.0, true),
        ("direct-CN", "DIRECT CN", 0.5, true),
    ] {
        let mut pts = Vec::new();
        for &steps in &steps_list {
            let solver = if direct { SolverConfig::Direct { theta } } else { SolverConfig::implicit(theta, 1e-8) };
            let r = run(solver, steps);
            record(name, theta, steps, &r, &mut pts);
        }
    }
    std::fs::create_dir_all("paper")?;
    std::fs::write("paper/pressure_time_vs_error.csv", csv)?;
    figure(&Table::parse(&std::fs::read_to_string("paper/pressure_time_vs_error.csv")?))?;
    eprintln!("wrote paper/pressure_time_vs_error.csv and .png");
    Ok(())
}

/// `paper/pressure_time_vs_error.png` from `paper/pressure_time_vs_error.csv`: one curve per
/// backend and θ, wall time against error, log-log.
fn figure(t: &Table) -> std::io::Result<()> {
    let backend = t.text("backend").map_err(other)?;
    let (wall, err) = (t.column("wall_time_s").map_err(other)?, t.column("rel_error").map_err(other)?);
    let mut p = Plot::new("Pressure backends: run time against error", "wall time (s)", "relative error of P(T)");
    p.xlog = true;
    p.ylog = true;
    for (name, label) in [
        ("explicit", "explicit"),
        ("implicit-BE", "implicit, backward Euler"),
        ("implicit-CN", "implicit, Crank–Nicolson"),
        ("direct-BE", "direct, backward Euler"),
        ("direct-CN", "direct, Crank–Nicolson"),
    ] {
        let pts = (0..t.rows.len()).filter(|&i| backend[i] == name).map(|i| (wall[i], err[i])).collect();
        p.add(label, pts, true, true);
    }
    p.write(Path::new("paper/pressure_time_vs_error.png"), 900, 640)
}

fn other(e: impl std::fmt::Display) -> std::io::Error {
    std::io::Error::other(e.to_string())
}
