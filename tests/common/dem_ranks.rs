//! The soft-sphere step across ranks (`grainflow::comm::dem`), shared by `tests/ranks.rs`
//! (ranks as threads) and `tests/mpi_ranks.rs` (ranks as MPI processes).
#![allow(dead_code)]

use grainflow::collide::{Collider, SoftSphereConfig};
use grainflow::comm::dem::{DemTraffic, RankDem, RankDemError};
use grainflow::comm::{Comm, RankGrid, RankSlabs};
use grainflow::domain::Domain;
use grainflow::grains::Grains;

/// A dry soft-sphere scene's initial state, as every rank builds it.
pub struct DemCase<const D: usize> {
    pub all: Grains<D>,
    pub domain: Domain<D>,
    pub cfg: SoftSphereConfig,
    pub gravity: f64,
    pub dt: f64,
}

/// Build `text` (a dry soft-sphere scene): its grains after the packer (and the settler).
pub fn dem_case<const D: usize>(text: &str) -> DemCase<D> {
    let built = super::build::<D>(text);
    let sim = built.sim;
    let cfg = match &sim.collider {
        Collider::SoftSphere(s) => *s.config(),
        #[allow(unreachable_patterns)]
        _ => panic!("the scene is a soft-sphere one"),
    };
    DemCase { all: sim.grains, domain: sim.domain, cfg, gravity: sim.gravity, dt: sim.dt }
}

/// The slabs of `ranks` ranks over `case`, balanced by grain counts on cells of 1 l.
pub fn dem_slabs<const D: usize>(case: &DemCase<D>, ranks: usize) -> RankSlabs {
    let height = case.domain.size[D - 1];
    let counts = RankSlabs::layer_counts(case.all.pos.iter().map(|x| x[D - 1]), height, 1.0);
    RankSlabs::try_balanced(&counts, 1.0, ranks).expect("the box splits")
}

/// What a run across ranks gave, at rank 0: every step's statistics as bits (contacts,
/// largest overlap, floor impulse, sub-steps) and the final state gathered by id.
pub struct DemRun<const D: usize> {
    pub stats: Vec<[u64; 4]>,
    pub last: Grains<D>,
    pub traffic: DemTraffic,
}

/// Run `steps` steps of `case` as rank `comm.rank()`; `Some` at rank 0.
pub fn dem_on_rank<const D: usize>(
    comm: &impl Comm,
    case: &DemCase<D>,
    steps: u64,
) -> Result<Option<DemRun<D>>, RankDemError> {
    dem_on_grid(comm, case, steps, RankGrid::from(dem_slabs(case, comm.size())))
}

/// The rank grid of `dims[a]` ranks along each axis `a` over `case`, each axis cut at about
/// equal grain counts on cells of 1 l.
pub fn dem_grid<const D: usize>(case: &DemCase<D>, dims: [usize; D]) -> RankGrid<D> {
    RankGrid::try_balanced(&case.all.pos, &case.domain.size, 1.0, dims).expect("the box splits")
}

/// [`dem_on_rank`] on the boxes of `grid`.
pub fn dem_on_grid<const D: usize>(
    comm: &impl Comm,
    case: &DemCase<D>,
    steps: u64,
    grid: RankGrid<D>,
) -> Result<Option<DemRun<D>>, RankDemError> {
    let mut dem = RankDem::try_new(comm, &case.all, grid, case.cfg, &case.domain)?;
    let mut stats = Vec::new();
    for step in 0..steps {
        let s = dem.step(comm, &case.domain, case.gravity, case.dt, step)?;
        stats.push([s.collisions, s.max_overlap.to_bits(), s.floor_impulse.to_bits(), s.iterations]);
    }
    let traffic = dem.traffic();
    Ok(dem.gather(comm)?.map(|last| DemRun { stats, last, traffic }))
}

/// `k` (a run across ranks, named `what`) against `one` (the same on one rank): every step's
/// statistics (contacts, largest overlap, floor impulse, sub-steps) and the final state, bit for
/// bit, every grain of `count` gathered.
pub fn assert_same_run<const D: usize>(one: &DemRun<D>, k: &DemRun<D>, count: usize, what: &str) {
    for (s, (a, b)) in one.stats.iter().zip(&k.stats).enumerate() {
        assert_eq!(a, b, "{what}, step {s}: (contacts, overlap, floor impulse, sub-steps) as bits");
    }
    assert_eq!(k.last.len(), count, "{what}: every grain gathered");
    let (a, b) = (state_bits(&one.last), state_bits(&k.last));
    let first = a.iter().zip(&b).position(|(x, y)| x != y);
    assert!(first.is_none(), "{what}: the final state differs from one rank's at word {first:?}");
}

/// The bits of every grain's position and velocity, in id order.
pub fn state_bits<const D: usize>(g: &Grains<D>) -> Vec<u64> {
    let mut b = Vec::with_capacity(g.len() * 2 * D + g.len());
    for i in 0..g.len() {
        b.push(g.id[i] as u64);
        b.extend(g.pos[i].iter().chain(g.vel[i].iter()).map(|x| x.to_bits()));
    }
    b
}

/// A dry pour of 400 discs from the packer through the slab faces (soft spheres, `law`): the
/// pour of the exchange checks ([`super::ranks::POUR_2D`]) with its contact law named.
pub fn pour_2d(law: &str) -> String {
    super::ranks::POUR_2D.replace("restitution = 0.8", &format!("restitution = 0.8\nlaw = \"{law}\""))
}

/// The settler's bed of 600 spheres (soft spheres, `law`), at rest on the floor across the
/// slab faces: every grain in contact, the contact state carried through every build.
pub fn bed_3d(law: &str) -> String {
    format!(
        r#"
dim = 3
seed = 2
[domain]
size = [3.0, 3.0, 8.0]
[grains]
init = "settled"
count = 600
diameter = [0.4, 0.5]
[collisions]
backend = "soft_sphere"
restitution = 0.5
law = "{law}"
[physics]
froude = 1.0
[run]
duration = 1.0
output_every = 1.0
"#
    )
}

/// A suspension of soft spheres settling under gas (the sedimenting scene of the gas-step
/// checks, open top, with soft spheres): `block_nodes` nodes per lattice block.
pub fn dem_gas(dim: usize, block_nodes: usize) -> String {
    super::ranks::sedimenting(dim, block_nodes).replace("backend = \"time_of_contact\"", "backend = \"soft_sphere\"")
}

/// The settler's 900 soft spheres under the gas injected at the bottom row and removed at the
/// top row, 150 l² in 1 τ (closed top, blocks of 64 nodes): the bed lifts, grains cross the
/// ranks' faces and a bubble forms by 0.3 τ.
pub fn dem_gas_bed() -> String {
    super::ranks::gas_bed(2, 64)
        .replace("backend = \"time_of_contact\"", "backend = \"soft_sphere\"")
        .replace("volume = 20.0", "volume = 150.0")
        .replace("[run]", "[[gas.removal]]\nregion = \"top\"\nvolume = 150.0\nstart = 0.0\nend = 1.0\n[run]")
}

/// `steps` coupled steps of `text` (soft spheres under gas) as rank `comm.rank()`: each step
/// the exchange for the deposit (grains owned by their halo cell), the deposit, the pressure
/// step and the accelerations on the rank team of the gas blocks, then the soft-sphere step;
/// `Some` at rank 0, with every step's statistics and pressure-step iterations.
pub fn dem_gas_on_rank<const D: usize>(comm: &impl Comm, text: &str, steps: u64) -> Option<(DemRun<D>, Vec<u64>)> {
    use grainflow::comm::RankTeam;
    use grainflow::comm::dem::RankKey;
    let built = super::build::<D>(text);
    let mut sim = built.sim;
    let cfg = match &sim.collider {
        Collider::SoftSphere(s) => *s.config(),
        #[allow(unreachable_patterns)]
        _ => panic!("a soft-sphere scene"),
    };
    let mut gas = sim.gas.take().expect("a scene with gas");
    let (cell, height, dt) = (gas.grid().lattice(), sim.domain.size[D - 1], sim.dt);
    let key = RankKey::Halo(grainflow::gas::halo::Locator::new(gas.grid(), gas.config().wall_deposit));
    // the blocks' runs balanced by their grains (a count per block, the same on every rank)
    let weights = grainflow::comm::dem::block_weights(&gas, &sim.grains, &key);
    let team = RankTeam::try_balanced(comm, &weights).expect("a block per rank");
    let slabs = team.slabs(gas.slabs(), cell, height);
    let mut dem = RankDem::try_new_keyed(comm, &sim.grains, slabs, cfg, &sim.domain, key, cell + cfg.skin)
        .expect("a rank's share");
    let (mut stats, mut iterations) = (Vec::new(), Vec::new());
    for step in 0..steps {
        dem.exchange_for_gas(comm, &sim.domain, dt).expect("the exchange");
        gas.deposit_on(&team, &dem.local().grains);
        let g = &dem.local().grains;
        let vmax = g.vel.iter().map(|v| v.amax()).fold(0.0, f64::max);
        let amax = g.accel.iter().map(|v| v.amax()).fold(0.0, f64::max);
        let p = gas.try_step_on(&team, step as f64 * dt, dt).unwrap_or_else(|e| {
            panic!("the pressure step {step}: {e} (|v| ≤ {vmax}, |a| ≤ {amax}, {} grains)", g.len())
        });
        iterations.push(p.iterations as u64);
        dem.gas_accelerations(&gas, sim.froude);
        let s = dem.step(comm, &sim.domain, sim.gravity, dt, step).expect("the step");
        stats.push([s.collisions, s.max_overlap.to_bits(), s.floor_impulse.to_bits(), s.iterations]);
    }
    let traffic = dem.traffic();
    dem.gather(comm).expect("gather").map(|last| (DemRun { stats, last, traffic }, iterations))
}
