//! The rank-exchange checks shared by `tests/ranks.rs` (ranks as threads) and
//! `tests/mpi_ranks.rs` (ranks as MPI processes).
#![allow(dead_code)]

use grainflow::comm::exchange::{self, Exchange, Local, centre};
use grainflow::comm::{Comm, RankGrid, RankSlabs};
use grainflow::grains::{Grains, PermuteWork};

/// The states of a run every `every` τ for `duration` τ, each sorted by id.
pub fn trajectory<const D: usize>(text: &str, every: f64, duration: f64) -> (Vec<Grains<D>>, f64, f64) {
    let mut built = super::build::<D>(text);
    let by_id = |g: &Grains<D>| {
        let mut g = g.clone();
        g.sort_by_id(&mut Vec::new(), &mut PermuteWork::default());
        g
    };
    let mut states = vec![by_id(&built.sim.grains)];
    let samples = (duration / every).round() as usize;
    for k in 1..=samples {
        while built.sim.time() < k as f64 * every {
            built.sim.advance().expect("the one-process run steps");
        }
        states.push(by_id(&built.sim.grains));
    }
    let range = 2.0 * states[0].max_radius() * 1.1;
    (states, built.sim.domain.size[D - 1], range)
}

pub fn bits<const D: usize>(g: &Grains<D>, i: usize) -> Vec<u64> {
    let mut b: Vec<u64> = [g.pos[i], g.vel[i], g.accel[i]]
        .iter()
        .flat_map(|v| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
        .collect();
    b.extend([g.radius[i].to_bits(), g.mass[i].to_bits(), g.tag[i] as u64, g.id[i] as u64, g.collisions[i]]);
    b
}

/// The rank slabs of `states[0]`: `ranks` slabs of about equal grain counts on cells of 1 l.
pub fn slabs<const D: usize>(states: &[Grains<D>], height: f64, ranks: usize) -> RankSlabs {
    let counts = RankSlabs::layer_counts(states[0].pos.iter().map(|x| x[D - 1]), height, 1.0);
    RankSlabs::try_balanced(&counts, 1.0, ranks).expect("the box splits")
}

/// The rank grid of `states[0]`: `dims[a]` ranks along each axis `a` of a box of `size`, each
/// axis cut at about equal grain counts on cells of 1 l.
pub fn grid<const D: usize>(states: &[Grains<D>], size: &grainflow::space::Vector<D>, dims: [usize; D]) -> RankGrid<D> {
    RankGrid::try_balanced(&states[0].pos, size, 1.0, dims).expect("the box splits")
}

/// Run the exchanges along `states` as rank `comm.rank()` of the boxes of `grid` (slabs, or a
/// grid cut along several axes) and check every invariant; returns the grains this rank sent
/// by migration (down, up) and the bytes of its ghosts, all steps.
pub fn check_exchanges_on<const D: usize>(
    comm: &impl Comm,
    states: &[Grains<D>],
    grid: &RankGrid<D>,
    range: f64,
) -> ([usize; 2], usize) {
    {
        let (ranks, rank) = (comm.size(), comm.rank());
        let bounds: Vec<(f64, f64)> = (0..D).map(|a| grid.bounds(rank, a)).collect();
        let (lo, hi) = bounds[D - 1];
        let mut local = Local::scatter(&states[0], grid, rank, &centre);
        let mut x = Exchange::default();
        let (mut migrated, mut ghost_bytes) = ([0, 0], 0);
        for (step, state) in states.iter().enumerate() {
            if step > 0 {
                // the step: the owned grains take the one-process run's new state
                let g = &mut local.grains;
                for i in 0..local.owned {
                    let k = g.id[i] as usize;
                    (g.pos[i], g.vel[i], g.accel[i]) = (state.pos[k], state.vel[k], state.accel[k]);
                    g.collisions[i] = state.collisions[k];
                }
                let t = exchange::migrate(comm, grid, &mut local, &centre, &mut x, |_, _, _| {}).expect("migration");
                migrated[0] += t.grains[0];
                migrated[1] += t.grains[1];
            }
            let t = exchange::ghosts(comm, grid, &mut local, range, &centre, &mut x).expect("ghosts");
            ghost_bytes += t.bytes[0] + t.bytes[1];
            let g = &local.grains;
            let z = |k: usize| state.pos[k][D - 1];
            let owner = |k: usize| grid.owner(&state.pos[k]);
            // owned: exactly the box's grains, ascending id, the run's bits
            let mine: Vec<u32> = (0..state.len()).filter(|&k| owner(k) == rank).map(|k| k as u32).collect();
            assert_eq!(&g.id[..local.owned], &mine[..], "rank {rank} of {ranks}, step {step}: owned set");
            for i in 0..local.owned {
                assert_eq!(
                    bits(g, i),
                    bits(state, g.id[i] as usize),
                    "rank {rank}, step {step}: grain {} bits",
                    g.id[i]
                );
            }
            // ghosts: exactly the others' grains within range of the box along each cut axis
            // (the corners' too); on slabs those below, then those above, each ascending in id
            let near = |k: usize| {
                (0..D).all(|a| {
                    grid.dims()[a] == 1
                        || (state.pos[k][a] >= bounds[a].0 - range && state.pos[k][a] < bounds[a].1 + range)
                })
            };
            if grid.is_slabs() {
                let below: Vec<u32> = (0..state.len())
                    .filter(|&k| owner(k) + 1 == rank && z(k) >= lo - range)
                    .map(|k| k as u32)
                    .collect();
                let above: Vec<u32> =
                    (0..state.len()).filter(|&k| owner(k) == rank + 1 && z(k) < hi + range).map(|k| k as u32).collect();
                let ghosts: Vec<u32> = below.iter().chain(&above).copied().collect();
                assert_eq!(&g.id[local.owned..], &ghosts[..], "rank {rank} of {ranks}, step {step}: ghosts");
            }
            let ghosts: Vec<u32> =
                (0..state.len()).filter(|&k| owner(k) != rank && near(k)).map(|k| k as u32).collect();
            let mut held = g.id[local.owned..].to_vec();
            held.sort_unstable();
            assert_eq!(
                held, ghosts,
                "rank {rank} of {ranks}, step {step}: the ghosts are the box's neighbours, once each"
            );
            for i in local.owned..g.len() {
                assert_eq!(
                    bits(g, i),
                    bits(state, g.id[i] as usize),
                    "rank {rank}, step {step}: ghost {} bits",
                    g.id[i]
                );
            }
        }
        // gathered at rank 0: the one-process state
        let all = exchange::gather(comm, &local).expect("gather");
        assert_eq!(all.is_some(), rank == 0);
        if let Some(all) = all {
            let last = states.last().unwrap();
            assert_eq!(all.len(), last.len());
            for k in 0..all.len() {
                assert_eq!(bits(&all, k), bits(last, k), "gathered grain {k}");
            }
        }
        (migrated, ghost_bytes)
    }
}

/// A pressure system from a run: the settler's bed under gas, `steps` coupled steps in, then
/// the backward-Euler matrix of the next step, its right-hand side and the warm start `P^n`.
pub struct PressureCase {
    pub matrix: grainflow::gas::pressure::matrix::SystemMatrix,
    pub rhs: Vec<f64>,
    pub start: Vec<f64>,
}

pub fn pressure_case<const D: usize>(text: &str, steps: u64) -> PressureCase {
    use grainflow::gas::pressure::matrix::SystemMatrix;
    let mut built = super::build::<D>(text);
    built.sim.advance_steps(steps).expect("the coupled run steps");
    let dt = built.sim.dt;
    let gas = built.sim.gas.as_ref().expect("a scene with gas");
    let system = gas.system();
    let mut matrix = SystemMatrix::new(system);
    matrix.assemble(system, dt, 1.0);
    let start = gas.pressure().to_vec();
    let mut rhs = vec![0.0; start.len()];
    matrix.rhs(system, &start, dt, 1.0, &mut rhs);
    PressureCase { matrix, rhs, start }
}

/// Solve `case` with PCG and block MIC(0) on the blocks `comm`'s rank owns: the outcome and
/// the rank's rows of the solution.
pub fn solve_on_rank(comm: &impl Comm, case: &PressureCase) -> (grainflow::gas::pressure::pcg::PcgOutcome, Vec<f64>) {
    use grainflow::comm::RankTeam;
    use grainflow::gas::pressure::Preconditioner;
    use grainflow::gas::pressure::pcg::Pcg;
    let m = &case.matrix;
    let team = RankTeam::try_new(comm, m.starts.len() - 1).expect("a block per rank");
    let mut pcg = Pcg::new(m, Preconditioner::BlockMic0);
    assert!(pcg.distributable());
    pcg.factor_on(&team, m);
    let mut x = case.start.clone();
    let out = pcg.solve_on(&team, m, &case.rhs, &mut x, 1e-10, 1000);
    let own = team.owned();
    (out, x[m.starts[own.start]..m.starts[own.end]].to_vec())
}

/// The one-process solve of `case` (threads), the reference.
pub fn solve_in_one_process(case: &PressureCase) -> (grainflow::gas::pressure::pcg::PcgOutcome, Vec<f64>) {
    use grainflow::gas::pressure::Preconditioner;
    use grainflow::gas::pressure::pcg::Pcg;
    let mut pcg = Pcg::new(&case.matrix, Preconditioner::BlockMic0);
    pcg.factor(&case.matrix);
    let mut x = case.start.clone();
    let out = pcg.solve(&case.matrix, &case.rhs, &mut x, 1e-10, 1000);
    (out, x)
}

/// A gas-fluidized bed from the settler, small enough for a test: `dim` 2 or 3, its lattice
/// cut into blocks of `block_nodes` nodes.
pub fn gas_bed(dim: usize, block_nodes: usize) -> String {
    gas_scene(dim, block_nodes, "settled", "closed")
}

/// A suspension sedimenting through the gas (the packer's random grains falling) under an
/// open top (the gas leaves through it), as [`gas_bed`].
pub fn sedimenting(dim: usize, block_nodes: usize) -> String {
    gas_scene(dim, block_nodes, "random", "open")
}

fn gas_scene(dim: usize, block_nodes: usize, init: &str, top: &str) -> String {
    let (size, count) = if dim == 2 { ("[20.0, 30.0]", 900) } else { ("[5.0, 5.0, 12.0]", 700) };
    format!(
        r#"
dim = {dim}
seed = 5
[domain]
size = {size}
[grains]
init = "{init}"
count = {count}
diameter = [0.35, 0.5]
[collisions]
backend = "time_of_contact"
restitution = 0.8
[physics]
froude = 1.0
[gas]
peclet = 2e-4
solver = "implicit"
preconditioner = "block_mic0"
block_nodes = {block_nodes}
top = "{top}"
[[gas.injection]]
region = "bottom"
volume = 20.0
start = 0.0
end = 1.0
[run]
duration = 1.0
output_every = 1.0
"#
    )
}

/// The node fields a deposit forms (`φs` raw and cut, `φ`, `κ`, `u`, `∇·u`) and the assembled
/// rows of eq. 8, as bits, for the nodes `nodes` of `gas`.
fn field_bits<const D: usize>(gas: &grainflow::gas::Gas<D>, dt: f64, nodes: std::ops::Range<usize>) -> Vec<u64> {
    use grainflow::gas::pressure::matrix::SystemMatrix;
    let f = gas.fields();
    let mut out = Vec::new();
    let mut m = SystemMatrix::new(gas.system());
    m.assemble(gas.system(), dt, 1.0);
    for k in nodes {
        out.extend(
            [f.solid_fraction_raw[k], f.solid_fraction[k], f.porosity[k], f.permeability[k], f.divergence[k]]
                .map(f64::to_bits),
        );
        out.extend(f.velocity[k].iter().map(|x| x.to_bits()));
        out.extend(m.val()[m.row_ptr()[k]..m.row_ptr()[k + 1]].iter().map(|x| x.to_bits()));
    }
    out
}

/// `text` built and run `steps` steps, its grains put in ascending id.
fn bed_by_id<const D: usize>(text: &str, steps: u64) -> grainflow::scene::Built<D> {
    let mut built = super::build::<D>(text);
    built.sim.advance_steps(steps).expect("the coupled run steps");
    built.sim.grains.sort_by_id(&mut Vec::new(), &mut PermuteWork::default());
    built
}

/// The deposit of all grains (ascending id) in one process: the field bits of every node.
pub fn deposit_in_one_process<const D: usize>(text: &str, steps: u64) -> Vec<u64> {
    deposit_in_one_process_on::<D>(text, steps, None)
}

/// [`deposit_in_one_process`], the bits of the nodes `nodes` only (all: `None`).
pub fn deposit_in_one_process_on<const D: usize>(
    text: &str,
    steps: u64,
    nodes: Option<std::ops::Range<usize>>,
) -> Vec<u64> {
    let mut built = bed_by_id::<D>(text, steps);
    let (dt, grains) = (built.sim.dt, built.sim.grains.clone());
    let gas = built.sim.gas.as_mut().expect("a scene with gas");
    gas.deposit(&grains);
    let n = gas.grid().len();
    field_bits(gas, dt, nodes.unwrap_or(0..n))
}

/// The rank team over the gas blocks of `built` and this rank's grains: its own (by the
/// lattice cell of their halo point, eq. 13: the ranks own lattice cells) and the ghosts of
/// the cell row below and of the interaction range.
fn gas_ranks<'c, const D: usize, C: Comm>(
    comm: &'c C,
    built: &mut grainflow::scene::Built<D>,
    height: f64,
) -> (grainflow::comm::RankTeam<'c, C>, Local<D>) {
    let reach = 2.0 * built.sim.grains.max_radius() * 1.1;
    let gas = built.sim.gas.as_ref().expect("a scene with gas");
    let team = grainflow::comm::RankTeam::try_new(comm, gas.slabs().len()).expect("a block per rank");
    let cell = gas.grid().lattice();
    let slabs = team.slabs(gas.slabs(), cell, height);
    let locator = grainflow::gas::halo::Locator::new(gas.grid(), gas.config().wall_deposit);
    let halo = |g: &Grains<D>, i: usize| locator.halo_point(&g.pos[i], g.radius[i]);
    let slabs = RankGrid::from(slabs);
    let mut local = Local::scatter(&built.sim.grains, &slabs, comm.rank(), &halo);
    exchange::ghosts(comm, &slabs, &mut local, reach.max(cell), &halo, &mut Exchange::default()).expect("ghosts");
    (team, local)
}

/// The deposit on the blocks of `comm`'s rank, from its owned grains and ghosts: the field
/// bits of its nodes, and those nodes.
pub fn deposit_on_rank<const D: usize>(comm: &impl Comm, text: &str, steps: u64) -> (Vec<u64>, std::ops::Range<usize>) {
    let mut built = bed_by_id::<D>(text, steps);
    let (dt, height) = (built.sim.dt, built.sim.domain.size[D - 1]);
    let (team, local) = gas_ranks(comm, &mut built, height);
    let gas = built.sim.gas.as_mut().expect("a scene with gas");
    gas.deposit_on(&team, &local.grains);
    let own = team.owned();
    let starts = gas.slabs().node_starts();
    let nodes = starts[own.start]..starts[own.end];
    (field_bits(gas, dt, nodes.clone()), nodes)
}

/// One coupled gas step — deposit, pressure step, grain accelerations (eqs. 13–17) — of
/// `text` after `steps` steps: the bits of the pressure of `nodes` (all: `None`), of the step's
/// statistics and ledger, and the grains' accelerations by id.
pub struct GasStep {
    pub pressure: Vec<u64>,
    pub ledger: Vec<u64>,
    pub accel: Vec<(u32, Vec<u64>)>,
}

fn ledger_bits<const D: usize>(
    gas: &grainflow::gas::Gas<D>,
    stats: &grainflow::gas::pressure::PressureStats,
) -> Vec<u64> {
    let b = gas.balance();
    let mut out: Vec<u64> =
        [b.stored, b.injected, b.removed, b.left, b.displaced, b.turnover].map(f64::to_bits).to_vec();
    out.extend(
        [
            stats.stability_limit,
            stats.initial_residual,
            stats.relative_residual,
            stats.conservation_shift,
            stats.outflow,
        ]
        .map(f64::to_bits),
    );
    out.push(stats.iterations as u64);
    out
}

pub fn gas_step_in_one_process<const D: usize>(
    text: &str,
    steps: u64,
    nodes: Option<std::ops::Range<usize>>,
) -> GasStep {
    let mut built = bed_by_id::<D>(text, steps);
    let (t, dt, froude) = (built.sim.time(), built.sim.dt, built.sim.froude);
    let mut grains = built.sim.grains.clone();
    let gas = built.sim.gas.as_mut().expect("a scene with gas");
    gas.deposit(&grains);
    let stats = gas.try_step(t, dt).expect("the pressure step");
    gas.grain_acceleration_deposited(&mut grains, froude);
    let nodes = nodes.unwrap_or(0..gas.grid().len());
    GasStep {
        pressure: gas.pressure()[nodes].iter().map(|p| p.to_bits()).collect(),
        ledger: ledger_bits(gas, &stats),
        accel: (0..grains.len())
            .map(|i| (grains.id[i], grains.accel[i].iter().map(|a| a.to_bits()).collect()))
            .collect(),
    }
}

/// [`gas_step_in_one_process`] on `comm`'s rank: its nodes' pressure, its grains'
/// accelerations, and the nodes it owns.
pub fn gas_step_on_rank<const D: usize>(comm: &impl Comm, text: &str, steps: u64) -> (GasStep, std::ops::Range<usize>) {
    let mut built = bed_by_id::<D>(text, steps);
    let (t, dt, froude, height) = (built.sim.time(), built.sim.dt, built.sim.froude, built.sim.domain.size[D - 1]);
    let (team, mut local) = gas_ranks(comm, &mut built, height);
    let gas = built.sim.gas.as_mut().expect("a scene with gas");
    gas.deposit_on(&team, &local.grains);
    let stats = gas.try_step_on(&team, t, dt).expect("the pressure step");
    gas.grain_acceleration_deposited(&mut local.grains, froude);
    let own = team.owned();
    let starts = gas.slabs().node_starts();
    let nodes = starts[own.start]..starts[own.end];
    let g = &local.grains;
    let step = GasStep {
        pressure: gas.pressure()[nodes.clone()].iter().map(|p| p.to_bits()).collect(),
        ledger: ledger_bits(gas, &stats),
        accel: (0..local.owned).map(|i| (g.id[i], g.accel[i].iter().map(|a| a.to_bits()).collect())).collect(),
    };
    (step, nodes)
}

/// A dry pour: the packer's random grains falling under gravity onto the floor.
pub const POUR_2D: &str = r#"
dim = 2
seed = 3
[domain]
size = [12.0, 16.0]
[grains]
init = "random"
count = 400
diameter = [0.35, 0.5]
[collisions]
backend = "soft_sphere"
restitution = 0.8
[physics]
froude = 1.0
[run]
duration = 1.0
output_every = 1.0
"#;
