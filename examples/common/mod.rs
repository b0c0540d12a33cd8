//! Measurement code the studies share (`mod common;` in an example): the pressure drop across
//! a gas-fluidized bed and the bed's solid fraction, the median of a sample, a strip of a
//! run's frames; the stability stress harness ([`stability`]) and the convergence harness
//! ([`convergence`]), which the fast cases of `tests/stability.rs` and `tests/convergence.rs`
//! share.
#![allow(dead_code)]

pub mod convergence;
pub mod stability;

use grainflow::diagnostics::sedimentation::profile;
use grainflow::sim::Simulation;

/// One sample of a bed under gas (the minimum-fluidization measurement): the bed surface, the
/// highest layer of thickness l whose φs is at least half the mean of the lowest five; the
/// pressure drop ΔP between the bottom node row and the node row nearest the surface (the
/// mean pressure of each row); the bed's mean φs over its layers, the lowest and the top one
/// left out.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BedSample {
    /// ΔP = ⟨P⟩(bottom row) − ⟨P⟩(surface row), in P0 units.
    pub dp: f64,
    /// Mean φs of the bed's inner layers.
    pub phi_bed: f64,
    /// Height of the bed surface (l).
    pub bed_top: f64,
}

/// Measure [`BedSample`] on a gas scene; `area` is the box's horizontal measure (width in 2D,
/// area in 3D).
pub fn bed_sample<const D: usize>(sim: &Simulation<D>, area: f64) -> BedSample {
    let gas = sim.gas.as_ref().expect("a gas scene");
    let grid = gas.grid();
    let nodes = grid.nodes();
    let prof = profile(&sim.grains, sim.domain.size[D - 1], area, grid.lattice());
    let mean_bed = prof.solid_fraction.iter().take(5).sum::<f64>() / 5.0;
    let top_row = prof.solid_fraction.iter().rposition(|&p| p > 0.5 * mean_bed).unwrap_or(0);
    let bed_top = (top_row + 1) as f64 * grid.lattice();
    let row_mean = |row: usize| {
        let (mut s, mut c) = (0.0, 0);
        for k in 0..grid.len() {
            if grid.coords(k)[D - 1] == row {
                s += gas.pressure()[k];
                c += 1;
            }
        }
        s / c as f64
    };
    let surface = ((bed_top / grid.lattice()).round() as usize).min(nodes[D - 1] - 1);
    BedSample {
        dp: row_mean(0) - row_mean(surface),
        phi_bed: prof.solid_fraction[1..top_row.max(2) - 1].iter().sum::<f64>() / (top_row.max(3) - 2) as f64,
        bed_top,
    }
}

/// The median of a sample: the middle value after sorting; for an even count the upper of the
/// two middle ones.
pub fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The frames `frames/frame_KKKK.png` of the run in `dir` for the outputs `records`, side by
/// side 8 pixels apart on white, written to `out` (a missing frame is left out).
pub fn montage(dir: &std::path::Path, records: &[usize], out: &std::path::Path) {
    use grainflow::output::frames::Image;
    let imgs: Vec<Image> =
        records.iter().filter_map(|k| Image::read_png(&dir.join(format!("frames/frame_{k:04}.png"))).ok()).collect();
    if imgs.is_empty() {
        return;
    }
    let gap = 8;
    let w = imgs.iter().map(|i| i.width + gap).sum::<usize>() - gap;
    let h = imgs.iter().map(|i| i.height).max().unwrap();
    let mut m = Image::new(w, h, [255, 255, 255]);
    let mut x = 0;
    for i in &imgs {
        m.blit(i, x, 0);
        x += i.width + gap;
    }
    m.write_png(out).unwrap();
}

/// A pool of `threads` workers (the scaling studies run one simulation on it).
#[cfg(feature = "parallel")]
pub fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap()
}

/// `steps` steps of `Simulation::advance`, stage by stage: the time of each stage (deposit =
/// halo + fields + coefficients, pressure, acceleration = eq. 17, collisions; the gas stages
/// zero in a dry scene) and the PCG iterations summed.
pub fn timed_stages<const D: usize>(sim: &mut Simulation<D>, steps: u64) -> ([std::time::Duration; 4], usize) {
    use grainflow::collide::CollisionBackend;
    use std::time::{Duration, Instant};
    let mut t = [Duration::ZERO; 4];
    let mut iterations = 0;
    for _ in 0..steps {
        let (time, dt, gravity, froude, step) = (sim.time(), sim.dt, sim.gravity, sim.froude, sim.step);
        let s = Instant::now();
        let (mut s1, mut s2, mut s3) = (s, s, s);
        if let Some(gas) = sim.gas.as_mut() {
            gas.deposit(&sim.grains);
            s1 = Instant::now();
            iterations += gas.try_step(time, dt).unwrap().iterations;
            s2 = Instant::now();
            gas.grain_acceleration_deposited(&mut sim.grains, froude);
            s3 = Instant::now();
        }
        let stats = sim.collider.step(&mut sim.grains, &sim.domain, gravity, dt, step).unwrap();
        let s4 = Instant::now();
        sim.step += 1;
        sim.tally.collisions += stats.collisions;
        for (k, (a, b)) in [(s, s1), (s1, s2), (s2, s3), (s3, s4)].into_iter().enumerate() {
            t[k] += b - a;
        }
    }
    (t, iterations)
}
