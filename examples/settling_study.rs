//! Where does the settling speed's deviation from `(1 − φs)³/φs` come from? (issue #4's 5 %
//! point; `paper/README.md`, "Sedimentation").
//!
//! `cargo run --release --example settling_study -- [--dim 2|3] [--phi φs] [--duration T]
//!  [--every E] [--set key=value]...`
//!
//! Runs `scenes/sedimentation_{2d,3d}.toml` at the initial `φs` (2D: area fraction × 2/3) and at
//! each record (and at t = 0) prints, for the rows the paper's procedure keeps:
//!
//! - `paper`: the procedure's point (row means of φs and v) and its deviation from the law;
//! - `trim`: the same rows without the two lowest and two highest (front and bed edges);
//! - `inner`/`wall`: grains more than 2 l from every side wall / within 1 l of one;
//! - `flux`: the node means of the grain velocity `u_z` and of the Darcy flux `κ ∂zP / Pe`
//!   (zero volume flux: the lab-frame grain speed *is* the Darcy flux relative to the grains);
//! - `lattice`: the node φs in those rows (mean, standard deviation, share cut to φmin) and
//!   `⟨κ(φs,k)⟩ / κ(⟨φs⟩)`;
//! - `frozen`: the grains frozen as they are, every grain above the bed given `v = −1`, the
//!   pressure solved to steady state, and the speed `u*` at which the mean pressure force on
//!   the kept rows' grains would carry their weight; `u*/law − 1` is the excess of the
//!   configuration's lattice permeability over Carman–Kozeny at its mean φs, no dynamics in it.
//!
//! The last lines combine the records (t > 0) as the paper does (mean over records).
use grainflow::diagnostics::sedimentation::{self, model_consistent};
use grainflow::gas::Gas;
use grainflow::gas::fields::carman_kozeny;
use grainflow::scene;
use grainflow::sim::Simulation;
use grainflow::space::fraction_map;
use std::path::Path;

#[derive(Default, Clone, Copy)]
struct Est {
    phi: f64,
    v: f64,
}

impl Est {
    fn dev(&self) -> f64 {
        self.v / model_consistent(self.phi) - 1.0
    }
}

#[derive(Default, Clone)]
struct Record {
    t: f64,
    rows: usize,
    paper: Est,
    trim: Est,
    inner: Est,
    wall: Est,
    u_nodes: f64,
    u_nodes_mass: f64,
    darcy: f64,
    node_mean: f64,
    node_std: f64,
    node_cut: f64,
    kappa_ratio: f64,
    frozen_u: f64,
    frozen_phi: f64,
    accel_ratio: f64,
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let get = |name: &str| args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).cloned();
    let dim: usize = get("--dim").map(|s| s.parse().unwrap()).unwrap_or(2);
    let phi: f64 = get("--phi").map(|s| s.parse().unwrap()).unwrap_or(0.3133);
    let duration: f64 = get("--duration").map(|s| s.parse().unwrap()).unwrap_or(20.0);
    let every: f64 = get("--every").map(|s| s.parse().unwrap()).unwrap_or(duration / 5.0);
    let sets: Vec<String> =
        args.iter().enumerate().filter(|(_, a)| *a == "--set").filter_map(|(i, _)| args.get(i + 1).cloned()).collect();
    match dim {
        2 => study::<2>(phi, duration, every, &sets),
        3 => study::<3>(phi, duration, every, &sets),
        _ => panic!("--dim 2 or 3"),
    }
}

fn study<const D: usize>(phi: f64, duration: f64, every: f64, sets: &[String]) {
    let path = if D == 2 { "scenes/sedimentation_2d.toml" } else { "scenes/sedimentation_3d.toml" };
    let mut set = vec![format!("grains.fraction={}", phi / fraction_map::<D>()), format!("run.duration={duration}")];
    set.extend(sets.iter().cloned());
    let spec = scene::load(path, &set).expect("scene");
    let mut built = scene::build::<D>(&spec, Path::new(".")).expect("scene builds");
    let sim = &mut built.sim;
    eprintln!(
        "{D}D φs {phi}: {} grains, box {:?}, periodic {:?}, dt {:.3e}",
        sim.grains.len(),
        sim.domain.size.as_slice(),
        sim.domain.periodic,
        sim.dt
    );
    let per = (every / sim.dt).round() as u64;
    let n = (duration / every).round() as usize;
    let mut recs = Vec::new();
    println!(
        "t rows | paper phi v dev | trim phi v dev | inner phi v dev | wall phi v dev | u_nodes u_nodes_mass darcy | node mean std cut kratio | frozen u* dev | accel/g"
    );
    for r in 0..=n {
        if r > 0 {
            sim.advance_steps(per).expect("advance");
        }
        let Some(rec) = analyse(sim) else { continue };
        println!(
            "{:5.1} {:3} | {:.4} {:.4} {:+.3} | {:.4} {:.4} {:+.3} | {:.4} {:.4} {:+.3} | {:.4} {:.4} {:+.3} | {:.4} {:.4} {:.4} | {:.4} {:.4} {:.3} {:.4} | {:.4} {:+.3} | {:.4}",
            rec.t,
            rec.rows,
            rec.paper.phi,
            rec.paper.v,
            rec.paper.dev(),
            rec.trim.phi,
            rec.trim.v,
            rec.trim.dev(),
            rec.inner.phi,
            rec.inner.v,
            rec.inner.dev(),
            rec.wall.phi,
            rec.wall.v,
            rec.wall.dev(),
            rec.u_nodes,
            rec.u_nodes_mass,
            rec.darcy,
            rec.node_mean,
            rec.node_std,
            rec.node_cut,
            rec.kappa_ratio,
            rec.frozen_u,
            rec.frozen_u / model_consistent(rec.frozen_phi) - 1.0,
            rec.accel_ratio
        );
        if r > 0 {
            recs.push(rec);
        }
    }
    let m = recs.len() as f64;
    let mean = |f: &dyn Fn(&Record) -> Est| {
        let e = recs.iter().map(f).fold(Est::default(), |a, b| Est { phi: a.phi + b.phi / m, v: a.v + b.v / m });
        format!("φs {:.4} u {:.4} law {:.4} dev {:+.2} %", e.phi, e.v, model_consistent(e.phi), 100.0 * e.dev())
    };
    println!("combined paper : {}", mean(&|r| r.paper));
    println!("combined trim  : {}", mean(&|r| r.trim));
    println!("combined inner : {}", mean(&|r| r.inner));
    println!("combined wall  : {}", mean(&|r| r.wall));
    println!("combined frozen: {}", mean(&|r| Est { phi: r.frozen_phi, v: r.frozen_u }));
    let un = recs.iter().map(|r| r.u_nodes).sum::<f64>() / m;
    let um = recs.iter().map(|r| r.u_nodes_mass).sum::<f64>() / m;
    println!("combined nodes : u_k mean {un:.4}, φs-weighted {um:.4}");
    let kr = recs.iter().map(|r| r.kappa_ratio).sum::<f64>() / m;
    let sd = recs.iter().map(|r| r.node_std).sum::<f64>() / m;
    println!("combined lattice: <κ(φs,k)>/κ(<φs>) {kr:.4}, node φs std {sd:.4}");
}

/// The kept rows of the paper's procedure (see `sedimentation::settling_point`).
fn kept_rows(p: &sedimentation::Profile) -> (Vec<usize>, f64) {
    let vmax = p.velocity.iter().map(|v| v.abs()).fold(0.0, f64::max);
    if vmax == 0.0 {
        return (Vec::new(), 0.0);
    }
    let moving: Vec<usize> = (0..p.velocity.len()).filter(|&k| p.velocity[k].abs() >= 0.5 * vmax).collect();
    let dmax = moving.iter().map(|&k| p.solid_fraction[k]).fold(0.0, f64::max);
    (moving.into_iter().filter(|&k| p.solid_fraction[k] >= 2.0 / 3.0 * dmax).collect(), vmax)
}

fn row_mean(p: &sedimentation::Profile, rows: &[usize]) -> Est {
    let n = rows.len().max(1) as f64;
    Est {
        phi: rows.iter().map(|&k| p.solid_fraction[k]).sum::<f64>() / n,
        v: rows.iter().map(|&k| p.velocity[k]).sum::<f64>() / n,
    }
}

/// Mean φs and v over the kept rows counting only grains whose horizontal position passes
/// `keep` (the area per row is `area`).
fn strip<const D: usize>(sim: &Simulation<D>, l: f64, rows: &[usize], area: f64, keep: &dyn Fn(&[f64]) -> bool) -> Est {
    let z = D - 1;
    let nrows = rows.iter().max().map(|k| k + 1).unwrap_or(0);
    let mut m = vec![0.0; nrows];
    let mut mv = vec![0.0; nrows];
    let g = &sim.grains;
    for i in 0..g.len() {
        let k = (g.pos[i][z] / l).floor().max(0.0) as usize;
        if k < nrows && keep(&g.pos[i].as_slice()[..z]) {
            m[k] += g.mass[i];
            mv[k] += g.mass[i] * g.vel[i][z];
        }
    }
    let p = sedimentation::Profile {
        dz: l,
        solid_fraction: m.iter().map(|&x| fraction_map::<D>() * x / (area * l)).collect(),
        velocity: m.iter().zip(&mv).map(|(&a, &b)| if a > 0.0 { b / a } else { 0.0 }).collect(),
    };
    row_mean(&p, rows)
}

fn analyse<const D: usize>(sim: &Simulation<D>) -> Option<Record> {
    let gas = sim.gas.as_ref()?;
    let z = D - 1;
    let l = gas.grid().lattice();
    let size = sim.domain.size;
    let area: f64 = (0..z).map(|k| size[k]).product();
    let prof = sedimentation::profile(&sim.grains, size[z], area, l);
    let mut rec = Record { t: sim.time(), ..Default::default() };
    let (rows, vmax) = if sim.time() == 0.0 {
        // t = 0: no motion yet; take the rows 3 l away from the bottom and the top.
        let nr = prof.solid_fraction.len();
        ((3..nr.saturating_sub(3)).collect::<Vec<_>>(), 0.0)
    } else {
        kept_rows(&prof)
    };
    if rows.is_empty() {
        return None;
    }
    rec.rows = rows.len();
    rec.paper = row_mean(&prof, &rows);
    let (lo, hi) = (*rows.iter().min().unwrap(), *rows.iter().max().unwrap());
    let trimmed: Vec<usize> = rows.iter().copied().filter(|&k| k >= lo + 2 && k + 2 <= hi).collect();
    rec.trim = if trimmed.len() >= 2 { row_mean(&prof, &trimmed) } else { rec.paper };
    // side-wall strips
    let walled: Vec<usize> = (0..z).filter(|&d| !sim.domain.periodic[d]).collect();
    let dist = |x: &[f64]| walled.iter().map(|&d| x[d].min(size[d] - x[d])).fold(f64::INFINITY, f64::min);
    let inner_area: f64 = (0..z).map(|d| if sim.domain.periodic[d] { size[d] } else { size[d] - 4.0 * l }).product();
    rec.inner = strip(sim, l, &rows, inner_area, &|x| dist(x) > 2.0 * l);
    if walled.is_empty() {
        rec.wall = rec.inner;
    } else {
        let wall_area =
            area - (0..z).map(|d| if sim.domain.periodic[d] { size[d] } else { size[d] - 2.0 * l }).product::<f64>();
        rec.wall = strip(sim, l, &rows, wall_area, &|x| dist(x) <= l);
    }
    // frozen configuration: every grain above the bed at v = −1, steady pressure
    let bed_top = if vmax == 0.0 {
        0
    } else {
        (0..lo).rev().find(|&k| prof.velocity[k].abs() < 0.5 * vmax).map(|k| k + 1).unwrap_or(0)
    };
    let mut g = sim.grains.clone();
    for i in 0..g.len() {
        let k = (g.pos[i][z] / l).floor() as usize;
        g.vel[i] = grainflow::space::Vector::<D>::zeros();
        if k >= bed_top {
            g.vel[i][z] = -1.0;
        }
    }
    let mut frozen = Gas::try_new(&sim.domain, gas.config()).expect("gas");
    frozen.deposit(&g);
    for _ in 0..3 {
        frozen.try_step(0.0, 1e4).expect("steady pressure");
    }
    // node fields in the kept rows: node j sits at z = j l, between rows j-1 and j
    let grid = gas.grid();
    let f = gas.fields();
    let ff = frozen.fields();
    let pe = gas.config().peclet;
    let phi_min = gas.config().phi_min;
    let nodes: Vec<usize> = (0..grid.len())
        .filter(|&k| {
            let j = grid.coord(k, z);
            j > lo && j <= hi && (0..z).all(|d| !grid.is_wall_coord(d, grid.coord(k, d)))
        })
        .collect();
    let nn = nodes.len() as f64;
    rec.node_mean = nodes.iter().map(|&k| ff.solid_fraction_raw[k]).sum::<f64>() / nn;
    rec.node_std = (nodes.iter().map(|&k| (ff.solid_fraction_raw[k] - rec.node_mean).powi(2)).sum::<f64>() / nn).sqrt();
    rec.node_cut = nodes.iter().filter(|&&k| ff.solid_fraction_raw[k] < phi_min).count() as f64 / nn;
    rec.kappa_ratio = nodes.iter().map(|&k| ff.permeability[k]).sum::<f64>() / nn / carman_kozeny(rec.node_mean);
    rec.u_nodes = nodes.iter().map(|&k| f.velocity[k][z]).sum::<f64>() / nn;
    rec.u_nodes_mass = nodes.iter().map(|&k| f.velocity[k][z] * f.solid_fraction[k]).sum::<f64>()
        / nodes.iter().map(|&k| f.solid_fraction[k]).sum::<f64>();
    rec.darcy = nodes.iter().map(|&k| f.permeability[k] * f.pressure_gradient[k][z] / pe).sum::<f64>() / nn;
    frozen.grain_acceleration(&mut g, sim.froude);
    let in_rows = |i: usize| {
        let k = (g.pos[i][z] / l).floor() as usize;
        rows.binary_search(&k).is_ok()
    };
    let (mut mass, mut force, mut force_live) = (0.0, 0.0, 0.0);
    for i in (0..g.len()).filter(|&i| in_rows(i)) {
        mass += g.mass[i];
        force += g.mass[i] * g.accel[i][z];
        force_live += g.mass[i] * sim.grains.accel[i][z];
    }
    // a_z(U) = −U a_z(−1) balances gravity at U* = −g / a_z(−1)
    rec.frozen_u = -sim.gravity / (force / mass);
    rec.frozen_phi = rec.paper.phi;
    rec.accel_ratio = force_live / mass / sim.gravity;
    Some(rec)
}
