//! The soft-sphere step across ranks (`comm::dem`, `docs/model.md` §16.4): a dry settle from a
//! lattice, split over K ranks, timed per rank (the steps, and the computation in them; the
//! rest is the exchanges and the waits), with the traffic and a checksum of the final state
//! (the same for any K).
//!
//! - 2D: N discs (diameters uniform in [0.35, 0.5], seed 1) on a square lattice of spacing 0.5,
//!   300 columns wide (a 150 l wide box), twice as high as the lattice;
//! - 3D: N spheres (the same diameters) on a cubic lattice of spacing 0.5, 100 × 100 columns
//!   (a 50 × 50 box), twice as high as the lattice.
//!
//! The contacts are those of `examples/dem_settle.rs` (stiffness 2·10⁴, r = 0.8, one sub-step
//! of dt = 2.5·10⁻⁴ per step).
//!
//! `cargo run --release --example rank_dem -- [dim=2] [grains=100000] [steps=2000] [ranks=1] [grid]`
//! runs the ranks as threads of one process (`LocalComm`), on slabs or on the boxes of `grid`
//! (`AxB` or `AxBxC`, `comm::RankGrid`: the ranks along each axis); with `--features mpi`, started by
//! `mpirun -n K`, each rank is a process (the `ranks` argument is then ignored). `ranks = 0`
//! runs the one-process backend (`SoftSphere`, the half list) on the same grains instead: the
//! reference a rank run is measured against.

use grainflow::collide::SoftSphereConfig;
use grainflow::comm::dem::RankDem;
use grainflow::comm::local::LocalComm;
use grainflow::comm::{Comm, RankGrid, RankSlabs};
use grainflow::domain::Domain;
use grainflow::rng::Rng;
use grainflow::scene::init::{diameters, lattice};
use grainflow::space::Vector;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |i: usize, default: u64| -> u64 {
        match args.get(i) {
            None => default,
            Some(s) => s.parse().unwrap_or_else(|_| {
                eprintln!(
                    "rank_dem: argument {i} = {s:?} is not a whole number (usage: [dim] [grains] [steps] [ranks])"
                );
                std::process::exit(2)
            }),
        }
    };
    let (dim, grains, steps, ranks) = (arg(1, 2), arg(2, 100_000) as usize, arg(3, 2000), arg(4, 1) as usize);
    if !(dim == 2 || dim == 3) || grains == 0 {
        eprintln!("rank_dem: dim = {dim} must be 2 or 3 and grains = {grains} ≥ 1");
        std::process::exit(2);
    }
    let grid = args.get(5).map(|text| {
        let dims = match grainflow::comm::grid::GridSpec::parse(text) {
            Some(grainflow::comm::grid::GridSpec::Dims(d)) => Some(d),
            _ => None,
        };
        dims.filter(|d| d.len() == dim as usize).unwrap_or_else(|| {
            eprintln!("rank_dem: grid = {text:?} must be the ranks along each of the {dim} axes, AxB or AxBxC");
            std::process::exit(2)
        })
    });
    let grid = grid.as_deref();
    if ranks == 0 {
        match dim {
            2 => shared::<2>(grains, steps),
            _ => shared::<3>(grains, steps),
        }
        return;
    }
    #[cfg(feature = "mpi")]
    if std::env::var_os("OMPI_COMM_WORLD_SIZE").is_some() || std::env::var_os("PMI_SIZE").is_some() {
        let universe = mpi::initialize().expect("MPI initialises");
        let comm = grainflow::comm::mpi::MpiComm::new(&universe);
        match dim {
            2 => run::<2>(&comm, grains, steps, grid),
            _ => run::<3>(&comm, grains, steps, grid),
        }
        return;
    }
    LocalComm::run(ranks, |comm| match dim {
        2 => run::<2>(&comm, grains, steps, grid),
        _ => run::<3>(&comm, grains, steps, grid),
    });
}

/// The settle's box, lattice and contacts.
fn setup<const D: usize>(count: usize) -> (Domain<D>, grainflow::grains::Grains<D>, SoftSphereConfig) {
    let columns = if D == 2 { 300.0 } else { 100.0 * 100.0 };
    let layers = (count as f64 / columns).ceil();
    let fill = layers * 0.5;
    let mut size = Vector::<D>::from_element(if D == 2 { 150.0 } else { 50.0 });
    size[D - 1] = 2.0 * fill;
    let domain = Domain::<D>::new(size, [false; D]);
    let diam = diameters(&mut Rng::new(1), count, 0.35, 0.5);
    let all = lattice(&domain, &diam, 0.5, fill);
    let cfg = SoftSphereConfig {
        stiffness: 2e4,
        restitution: 0.8,
        substeps_per_contact: [19.0, 9.0][D - 2],
        ..Default::default()
    };
    (domain, all, cfg)
}

/// The same settle in one process on the shared-memory backend.
fn shared<const D: usize>(count: usize, steps: u64) {
    use grainflow::collide::{CollisionBackend, SoftSphere};
    let (domain, mut g, cfg) = setup::<D>(count);
    let mut b = SoftSphere::<D>::try_new(cfg).unwrap();
    let t0 = Instant::now();
    let mut contacts = 0;
    for step in 0..steps {
        contacts = b.step(&mut g, &domain, 1.0, 2.5e-4, step).expect("the step").collisions;
    }
    let wall = t0.elapsed().as_secs_f64();
    let checksum: f64 = g.pos.iter().map(|x| x[0] * 1.3 + x[D - 1]).sum();
    println!(
        "{D}D, {} grains, one process (shared-memory backend), {steps} steps: {wall:.3} s wall ({:.2} ns per grain-step), contacts {contacts}, checksum {checksum:.12e}",
        g.len(),
        wall * 1e9 / (steps as f64 * g.len() as f64)
    );
}

fn run<const D: usize>(comm: &impl Comm, count: usize, steps: u64, grid: Option<&[usize]>) {
    let (domain, all, cfg) = setup::<D>(count);
    let size = domain.size;
    let grid = match grid {
        Some(dims) => {
            let dims: [usize; D] = dims.try_into().expect("one number per axis");
            if dims.iter().product::<usize>() != comm.size() {
                eprintln!("rank_dem: grid {dims:?} is not {} ranks", comm.size());
                std::process::exit(2);
            }
            RankGrid::try_balanced(&all.pos, &size, 1.0, dims).expect("the box splits")
        }
        None => {
            let counts = RankSlabs::layer_counts(all.pos.iter().map(|x| x[D - 1]), size[D - 1], 1.0);
            RankGrid::from(RankSlabs::try_balanced(&counts, 1.0, comm.size()).expect("the box splits"))
        }
    };
    let built = Instant::now();
    let mut dem = RankDem::try_new(comm, &all, grid, cfg, &domain).expect("a rank's share");
    drop(all);
    let dt = 2.5e-4;
    let (mut contacts, mut max_ov) = (0, 0.0f64);
    for step in 0..steps {
        let s = dem.step(comm, &domain, 1.0, dt, step).expect("the step");
        contacts = s.collisions;
        max_ov = max_ov.max(s.max_overlap);
    }
    let wall = built.elapsed().as_secs_f64();
    let (t, tr) = (dem.times(), dem.traffic());
    let owned = dem.local().owned;
    println!(
        "{D}D rank {} of {}: {owned} owned, {} ghosts; steps {:.3} s, compute {:.3} s ({:.1} %); builds {}, migrants {}, ghosts sent {:?}, refresh {:.1} MB, builds {:.1} MB",
        comm.rank(),
        comm.size(),
        dem.local().grains.len() - owned,
        t.steps,
        t.compute,
        100.0 * t.compute / t.steps,
        tr.builds,
        tr.migrants,
        tr.ghosts_sent,
        tr.refresh_bytes as f64 / 1e6,
        tr.build_bytes as f64 / 1e6
    );
    if let Some(g) = dem.gather(comm).expect("gather") {
        let checksum: f64 = g.pos.iter().map(|x| x[0] * 1.3 + x[D - 1]).sum();
        println!(
            "{D}D, {} grains, {} ranks, {steps} steps: {wall:.3} s wall ({:.2} ns per grain-step), contacts {contacts}, max overlap {max_ov:.4}, checksum {checksum:.12e}",
            g.len(),
            comm.size(),
            wall * 1e9 / (steps as f64 * g.len() as f64)
        );
    }
}
