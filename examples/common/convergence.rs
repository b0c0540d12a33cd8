//! Convergence harness shared by `tests/convergence.rs` (fast cases, asserted orders) and
//! `examples/convergence.rs` (the full study, `paper/convergence.md`).
//!
//! Two studies (issue 8, part 3):
//!
//! 1. **dt-convergence of the coupled model** at a fixed lattice: the same scene from the same
//!    initial state is run to the same time `T` with `dt, dt/2, dt/4, …`; the observable
//!    (pressure field at `T`, grain positions at `T`, mean grain velocity at `T`) is compared
//!    between successive steps (self-convergence), `order = log2(e_k / e_{k+1})`.
//! 2. **Lattice refinement of the pressure part with frozen grains**: one fixed grain
//!    configuration is deposited on lattices `h, h/2, h/4, …` over the same box; the steady
//!    pressure under a constant bottom injection (open top) is compared on the coarsest nodes
//!    (which every finer lattice contains) and through the pressure drop across the box.
#![allow(dead_code)]

use grainflow::domain::Domain;
use grainflow::gas::{Gas, GasConfig, NodeRegion, SolverConfig, Source, WallDeposit};
use grainflow::grains::Grains;
use grainflow::rng::Rng;
use grainflow::scene;
use grainflow::space::Vector;

/// State at the end of a coupled run.
#[derive(Clone, Debug)]
pub struct Snapshot {
    /// Pressure at every node.
    pub pressure: Vec<f64>,
    /// Grain positions, flattened, in grain-id order.
    pub pos: Vec<f64>,
    /// Mean vertical grain velocity (the settling speed of the whole load).
    pub mean_vz: f64,
    /// Collisions (time-of-contact) or contact-bearing steps counted by the backend.
    pub collisions: u64,
    pub steps: u64,
    pub grains: usize,
    pub seconds: f64,
}

/// Relative L2 distance `‖a − b‖ / ‖b‖`.
pub fn rel(a: &[f64], b: &[f64]) -> f64 {
    let d: f64 = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt();
    d / b.iter().map(|y| y * y).sum::<f64>().sqrt().max(1e-300)
}

/// RMS distance between two position vectors (length units).
pub fn rms(a: &[f64], b: &[f64]) -> f64 {
    (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a.len().max(1) as f64).sqrt()
}

/// Observed orders `log2(e_k / e_{k+1})` of a sequence of successive differences.
pub fn orders(errors: &[f64]) -> Vec<f64> {
    errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect()
}

/// Run `text` (scene TOML) with `collisions.dt = dt` for `t_end` and return the final state.
/// `lift` raises every grain by that height after the build (a lattice block fills from the
/// floor; lifted, it falls freely through the gas).
pub fn coupled_run<const D: usize>(text: &str, extra: &[String], dt: f64, t_end: f64, lift: f64) -> Snapshot {
    let mut set = extra.to_vec();
    set.push(format!("collisions.dt={dt:e}"));
    set.push(format!("run.duration={t_end:e}"));
    set.push(format!("run.output_every={t_end:e}"));
    let spec = scene::parse(text, &set).expect("scene parses");
    let mut b = scene::build::<D>(&spec, std::path::Path::new(".")).expect("scene builds");
    let sim = &mut b.sim;
    if lift != 0.0 {
        for x in sim.grains.pos.iter_mut() {
            x[D - 1] += lift;
        }
        grainflow::collide::CollisionBackend::invalidate(&mut sim.collider);
    }
    let steps = (t_end / dt).round() as u64;
    assert!(((steps as f64) * dt - t_end).abs() < 1e-9 * t_end, "dt must divide t_end");
    let start = std::time::Instant::now();
    let mut collisions = 0;
    for _ in 0..steps {
        collisions += sim.advance().expect("step").collisions;
    }
    let seconds = start.elapsed().as_secs_f64();
    let n = sim.grains.len();
    let mut pos = vec![0.0; D * n];
    for i in 0..n {
        let id = sim.grains.id[i] as usize;
        for d in 0..D {
            pos[D * id + d] = sim.grains.pos[i][d];
        }
    }
    let mean_vz = sim.grains.vel.iter().map(|v| v[D - 1]).sum::<f64>() / n as f64;
    let pressure = sim.gas.as_ref().expect("gas scene").pressure().to_vec();
    Snapshot { pressure, pos, mean_vz, collisions, steps, grains: n, seconds }
}

/// Result of a dt ladder.
#[derive(Clone, Debug)]
pub struct DtLadder {
    pub dts: Vec<f64>,
    pub runs: Vec<Snapshot>,
    /// Successive differences of the pressure field (relative L2), of the positions (RMS) and
    /// of the mean vertical velocity (absolute).
    pub e_pressure: Vec<f64>,
    pub e_pos: Vec<f64>,
    pub e_vz: Vec<f64>,
}

impl DtLadder {
    pub fn order_pressure(&self) -> Vec<f64> {
        orders(&self.e_pressure)
    }
    pub fn order_pos(&self) -> Vec<f64> {
        orders(&self.e_pos)
    }
    pub fn order_vz(&self) -> Vec<f64> {
        orders(&self.e_vz)
    }
}

/// Run the ladder `dt0, dt0/2, …` (`levels` runs) to `t_end`.
pub fn dt_ladder<const D: usize>(
    text: &str,
    extra: &[String],
    dt0: f64,
    levels: usize,
    t_end: f64,
    lift: f64,
) -> DtLadder {
    let dts: Vec<f64> = (0..levels).map(|k| dt0 / 2f64.powi(k as i32)).collect();
    let runs: Vec<Snapshot> = dts.iter().map(|&dt| coupled_run::<D>(text, extra, dt, t_end, lift)).collect();
    let e_pressure = runs.windows(2).map(|w| rel(&w[0].pressure, &w[1].pressure)).collect();
    let e_pos = runs.windows(2).map(|w| rms(&w[0].pos, &w[1].pos)).collect();
    let e_vz = runs.windows(2).map(|w| (w[0].mean_vz - w[1].mean_vz).abs()).collect();
    DtLadder { dts, runs, e_pressure, e_pos, e_vz }
}

/// A deterministic, smooth coupled scene: a block of equal grains on a square lattice
/// (spacing 0.5 l, diameter 0.45 l, φs = (2/3)·0.636 = 0.424) released from rest in the gas
/// (Pe = 2e-4, Fr = 1, open top, closed bottom), plain wall deposit so that the lattice deposits
/// an exactly uniform φs (see `tests/coupling.rs`). Direct pressure backend (no solver
/// tolerance in the error). Lifted off the floor (see [`coupled_run`]), the block accelerates, the gas pressure builds up below it and
/// the block approaches its Darcy settling speed; grains stay apart (no contacts), so the
/// trajectories are smooth functions of time.
pub fn lattice_block(dim: usize, backend: &str) -> String {
    let (size, fill, count) =
        if dim == 2 { ("[10.0, 24.0]", 12.0, 20 * 24) } else { ("[4.0, 4.0, 20.0]", 8.0, 8 * 8 * 16) };
    format!(
        "dim = {dim}\nseed = 3\n[domain]\nsize = {size}\n[grains]\ninit = \"lattice\"\ncount = {count}\n\
         diameter = [0.45, 0.45]\nspacing = 0.5\nfill_height = {fill}\n[collisions]\nbackend = \"{backend}\"\n\
         restitution = 0.8\n[gas]\npeclet = 2e-4\nsolver = \"direct\"\ntop = \"open\"\nwall_deposit = \"plain\"\n\
         [run]\nduration = 1.0\noutput_every = 1.0\n[output]\nframes = false\n"
    )
}

/// A random suspension (the paper's polydisperse grains, d ∈ [0.35, 0.5] l) sedimenting in the
/// gas; with soft spheres the contact forces are smooth functions of time.
pub fn random_suspension(dim: usize, backend: &str, count: usize, solver: &str) -> String {
    let size = if dim == 2 { "[10.0, \"auto\"]" } else { "[4.0, 4.0, \"auto\"]" };
    let fraction = if dim == 2 { 0.47 } else { 0.31 };
    // soft-sphere: initial thermal speeds, so that contacts occur within the short window (the
    // packing leaves every pair apart); time-of-contact stays at rest (its dt response is not
    // smooth once collisions start)
    let speed = if backend == "soft_sphere" { "speed = 0.3\n" } else { "" };
    format!(
        "dim = {dim}\nseed = 5\n[domain]\nsize = {size}\n[grains]\ninit = \"random\"\ncount = {count}\n\
         diameter = [0.35, 0.5]\nfraction = {fraction}\n{speed}[collisions]\nbackend = \"{backend}\"\n\
         restitution = 0.8\n[gas]\npeclet = 2e-4\nsolver = \"{solver}\"\ntolerance = 1e-12\ntop = \"open\"\n\
         [run]\nduration = 1.0\noutput_every = 1.0\n[output]\nframes = false\n"
    )
}

/// `substeps_per_contact` that makes the soft-sphere sub-step exactly `h` for this scene (so
/// that every coupled dt of a ladder that is a multiple of `h` integrates the contacts with the
/// same sub-step, and only the coupling interval changes).
pub fn substeps_for<const D: usize>(text: &str, h: f64) -> f64 {
    let spec = scene::parse(text, &[]).expect("scene parses");
    let b = scene::build::<D>(&spec, std::path::Path::new(".")).expect("scene builds");
    match &b.sim.collider {
        grainflow::collide::Collider::SoftSphere(s) => {
            let h0 = s.recommended_substep(&b.sim.grains);
            s.config().substeps_per_contact * h0 / h
        }
        #[allow(unreachable_patterns)]
        _ => panic!("not a soft-sphere scene"),
    }
}

// ------------------------------------------------------------------------------------------
// Lattice refinement with frozen grains

/// A frozen grain configuration in a box.
pub struct Frozen<const D: usize> {
    pub domain: Domain<D>,
    pub grains: Grains<D>,
    /// Wall deposit to use (plain for the commensurate fine lattice, accessible otherwise).
    pub wall_deposit: WallDeposit,
    pub label: String,
}

/// Smooth configuration: grains much smaller than the finest lattice (square lattice of
/// spacing `s`, aligned with every node lattice), radius varying smoothly so that the area
/// (volume) fraction maps to `φs(x) = 0.46 · b(z) · Π(1 + 0.1 cos(π x_k/L_k))` (the same field in
/// 2D and 3D), with a bed profile `b(z)` falling smoothly (tanh, width L_z/4) from 1 to 0.7
/// around mid-height. `φs` is then a smooth field in [0.26, 0.56] that stays above the cutoff
/// φmin = 0.25 (the cutoff would put a kink into κ(φs)), and the
/// deposit on a lattice h reproduces it to O(h²).
pub fn smooth_bed<const D: usize>(width: f64, height: f64, s: f64) -> Frozen<D> {
    let size = Vector::<D>::from_fn(|k, _| if k == D - 1 { height } else { width });
    let domain = Domain::new(size, [false; D]);
    let n: [usize; D] = std::array::from_fn(|k| (size[k] / s).round() as usize);
    let total: usize = n.iter().product();
    let mut grains = Grains::<D>::with_capacity(total);
    let cell = s.powi(D as i32);
    // the target φs (after the 2D area→volume map): the same field in 2D and 3D
    let phi_bed = 0.46;
    for lin in 0..total {
        let mut rem = lin;
        let x = Vector::<D>::from_fn(|k, _| {
            let i = rem % n[k];
            rem /= n[k];
            (i as f64 + 0.5) * s
        });
        let z = x[D - 1] / height;
        let b = 0.7 + 0.3 * 0.5 * (1.0 - ((z - 0.5) * 4.0).tanh());
        let mut lateral = 1.0;
        for k in 0..D - 1 {
            lateral *= 1.0 + 0.1 * (std::f64::consts::PI * x[k] / width).cos();
        }
        let a = phi_bed * b * lateral / grainflow::space::fraction_map::<D>();
        let measure = a * cell;
        let r = if D == 2 {
            (measure / std::f64::consts::PI).sqrt()
        } else {
            (3.0 * measure / (4.0 * std::f64::consts::PI)).cbrt()
        };
        grains.push(x, Vector::zeros(), r, 0);
    }
    Frozen { domain, grains, wall_deposit: WallDeposit::Plain, label: format!("smooth bed, {total} grains, s = {s}") }
}

/// The paper's grains: a dense random packing (area fraction 0.7 in 2D) of d ∈ [0.35, 0.5] in
/// the lower 60 % of a box, from the crate's random-mixture packer, in units of the coarsest
/// lattice l = 1.
pub fn paper_packing<const D: usize>(width: f64, height: f64, seed: u64) -> Frozen<D> {
    let size = Vector::<D>::from_fn(|k, _| if k == D - 1 { height } else { width });
    let domain = Domain::new(size, [false; D]);
    let mut rng = Rng::new(seed);
    let fill = 0.6 * height;
    let fraction = if D == 2 { 0.7 } else { 0.5 };
    let base: f64 = (0..D - 1).map(|_| width).product();
    // count from the mean grain measure
    let mean_r = 0.2125f64;
    let measure =
        if D == 2 { std::f64::consts::PI * mean_r * mean_r } else { 4.0 / 3.0 * std::f64::consts::PI * mean_r.powi(3) };
    let count = (fraction * base * fill / measure).round() as usize;
    let diam = scene::init::diameters(&mut rng, count, 0.35, 0.5);
    let grains = scene::init::random_mixture(&mut rng, &domain, &diam, fill).expect("packing");
    Frozen { domain, grains, wall_deposit: WallDeposit::Accessible, label: format!("random packing, {count} grains") }
}

/// Steady pressure on one lattice.
pub struct Steady<const D: usize> {
    pub lattice: f64,
    pub nodes: usize,
    /// Pressure sampled at the nodes of the coarsest lattice `coarse` (every finer lattice of
    /// the ladder contains them).
    pub coarse_samples: Vec<f64>,
    /// Pressure drop: control-volume-weighted mean of P on the bottom row (the top row is
    /// P = 0).
    pub drop: f64,
    /// Mean cut φs over the box (control-volume weighted).
    pub mean_phi: f64,
}

/// Deposit `f` on lattice `h`, inject `u` (superficial speed, volume per unit area and time)
/// across the bottom, open top, and solve for the steady pressure (one backward-Euler step of
/// length 1e9 with the direct solver: `(C/Δt + A) P = S`, `C/Δt` negligible).
pub fn steady<const D: usize>(f: &Frozen<D>, h: f64, coarse: f64, u: f64) -> Steady<D> {
    let base: f64 = (0..D - 1).map(|k| f.domain.size[k]).product();
    let cfg = GasConfig {
        lattice: h,
        solver: SolverConfig::Direct { theta: 1.0 },
        injection: vec![Source::constant(NodeRegion::BottomRow, u * base)],
        wall_deposit: f.wall_deposit,
        ..Default::default()
    };
    let mut gas = Gas::<D>::try_new(&f.domain, &cfg).expect("gas");
    gas.deposit(&f.grains);
    gas.try_step(0.0, 1e9).expect("steady solve");
    let grid = gas.grid();
    let p = gas.pressure();
    let ratio = (coarse / h).round() as usize;
    let mut coarse_samples = Vec::new();
    let (mut bottom, mut wsum) = (0.0, 0.0);
    let (mut phi, mut vsum) = (0.0, 0.0);
    let cut = &gas.fields().solid_fraction;
    for k in 0..grid.len() {
        let c = grid.coords(k);
        if c.iter().all(|&i| i % ratio == 0) {
            coarse_samples.push(p[k]);
        }
        let v = grid.control_volume(k);
        if c[D - 1] == 0 {
            bottom += v * p[k];
            wsum += v;
        }
        phi += v * cut[k];
        vsum += v;
    }
    Steady { lattice: h, nodes: grid.len(), coarse_samples, drop: bottom / wsum, mean_phi: phi / vsum }
}

/// Lattice ladder `h0, h0/2, …` (`levels` lattices) for one frozen configuration.
pub struct LatticeLadder {
    pub lattices: Vec<f64>,
    pub nodes: Vec<usize>,
    pub drops: Vec<f64>,
    pub mean_phi: Vec<f64>,
    /// Successive relative differences of the coarse-node pressure samples.
    pub e_field: Vec<f64>,
    /// Successive relative differences of the pressure drop.
    pub e_drop: Vec<f64>,
}

pub fn lattice_ladder<const D: usize>(f: &Frozen<D>, h0: f64, levels: usize, u: f64) -> LatticeLadder {
    let runs: Vec<Steady<D>> = (0..levels).map(|k| steady(f, h0 / 2f64.powi(k as i32), h0, u)).collect();
    let e_field = runs.windows(2).map(|w| rel(&w[0].coarse_samples, &w[1].coarse_samples)).collect();
    let e_drop = runs.windows(2).map(|w| ((w[0].drop - w[1].drop) / w[1].drop).abs()).collect();
    LatticeLadder {
        lattices: runs.iter().map(|r| r.lattice).collect(),
        nodes: runs.iter().map(|r| r.nodes).collect(),
        drops: runs.iter().map(|r| r.drop).collect(),
        mean_phi: runs.iter().map(|r| r.mean_phi).collect(),
        e_field,
        e_drop,
    }
}
