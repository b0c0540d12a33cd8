//! The assembled pressure system of a gas scene, written for inspection: the θ-scheme matrix
//! `M = C/Δt + θ A` of eq. 8 (`docs/model.md` (M14)) after a few steps of the scene, in the
//! Matrix Market coordinate format (read it with `scipy.io.mmread`, Octave's `mmread`, …). The
//! matrix is the one the implicit and direct backends solve, in its sparse (sprs CSR) form.
//!
//! ```text
//! cargo run --release --example pressure_matrix -- SCENE.toml OUT.mtx [STEPS] [KEY=VALUE ...]
//! cargo run --release --example pressure_matrix -- scenes/rayleigh_taylor_2d.toml m.mtx 10
//! ```
//!
//! `KEY=VALUE` are the program's `--set` overrides. θ is the scene's (`gas.theta`; 1 under the
//! explicit backend), `Δt` the grain step.

use grainflow::gas::SolverConfig;
use grainflow::gas::pressure::SystemMatrix;
use grainflow::scene::{self, AnyBuilt};
use grainflow::sim::Simulation;
use std::error::Error;

fn write<const D: usize>(mut sim: Simulation<D>, steps: u64, out: &str) -> Result<(), Box<dyn Error>> {
    sim.advance_steps(steps)?;
    let gas = sim.gas.as_ref().ok_or("the scene has no [gas]: no pressure system")?;
    let theta = match gas.config().solver {
        SolverConfig::Implicit { theta, .. } | SolverConfig::Direct { theta } => theta,
        SolverConfig::Explicit { .. } => 1.0,
    };
    let m = SystemMatrix::assembled(gas.system(), sim.dt, theta);
    m.write_matrix_market(out)?;
    let unknowns = m.dirichlet.iter().filter(|&&d| !d).count();
    println!(
        "{out}: {D}D, {} rows ({unknowns} unknowns), {} stored entries; θ = {theta}, Δt = {} τ, after {steps} steps",
        m.n,
        m.csr().nnz(),
        sim.dt
    );
    Ok(())
}

fn main() -> Result<(), Box<dyn Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (Some(scene_path), Some(out)) = (args.first(), args.get(1)) else {
        return Err("usage: pressure_matrix SCENE.toml OUT.mtx [STEPS] [KEY=VALUE ...]".into());
    };
    let (steps, overrides) = match args.get(2).map(|s| s.parse::<u64>()) {
        Some(Ok(n)) => (n, &args[3..]),
        _ => (10, &args[2.min(args.len())..]),
    };
    let spec = scene::load(scene_path, overrides)?;
    let base = std::path::Path::new(scene_path).parent().unwrap_or(std::path::Path::new("."));
    match scene::build_any(&spec, base)? {
        AnyBuilt::Two(b) => write(b.sim, steps, out),
        AnyBuilt::Three(b) => write(b.sim, steps, out),
    }
}
