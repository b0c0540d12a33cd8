//! What crosses the rank faces in a real run: `cargo run --release --example rank_traffic --
//! SCENE RANKS STEPS [EVERY]` runs SCENE in one process for STEPS steps and replays, on RANKS
//! ranks run as threads (`comm::local::LocalComm`), the migration and the ghost refresh of
//! every EVERY-th step (default 1) along that trajectory, with the ranks owning runs of the gas
//! blocks balanced by their grains (`RankTeam::try_balanced`, grains keyed by their halo point). It prints, per
//! rank, the grains owned, the ghosts held, the grains migrated and the bytes sent per
//! exchange, and for the pressure solve the bytes per PCG iteration: the ghost node layers and
//! the shared leaves of the three reductions. These are the message volumes of the cost model
//! in `paper/ranks.md`.

use grainflow::comm::exchange::{self, Exchange, Local};
use grainflow::comm::local::LocalComm;
use grainflow::comm::{Comm, RankTeam};
use grainflow::gas::halo::Locator;
use grainflow::grains::{Grains, PermuteWork};
use grainflow::scene::{self, AnyBuilt};

fn by_id<const D: usize>(g: &Grains<D>) -> Grains<D> {
    let mut g = g.clone();
    g.sort_by_id(&mut Vec::new(), &mut PermuteWork::default());
    g
}

fn study<const D: usize>(mut built: scene::Built<D>, ranks: usize, steps: usize, every: usize) {
    let mut states = vec![by_id(&built.sim.grains)];
    for s in 1..=steps {
        built.sim.advance().expect("the run steps");
        if s % every == 0 {
            states.push(by_id(&built.sim.grains));
        }
    }
    let height = built.sim.domain.size[D - 1];
    let reach = 2.0 * states[0].max_radius() * 1.1;
    let gas = built.sim.gas.as_ref().expect("a scene with gas (the ranks follow its blocks)");
    let (cell, blocks, layer) = (gas.grid().lattice(), gas.slabs(), gas.slabs().layer());
    let locator = Locator::new(gas.grid(), gas.config().wall_deposit);
    let key = |g: &Grains<D>, i: usize| locator.halo_point(&g.pos[i], g.radius[i]);
    println!(
        "{} grains, {} lattice blocks of {} nodes per layer, {ranks} ranks, {} exchanges",
        states[0].len(),
        blocks.len(),
        layer,
        states.len() - 1
    );
    println!(
        "| rank | blocks | grains owned (mean) | ghosts (mean) | migrated per exchange | bytes sent per exchange | PCG bytes per iteration |"
    );
    println!("|---|---|---|---|---|---|---|");
    let rows = LocalComm::run(ranks, |comm| {
        // the blocks' runs balanced by their grains (a count per block, the same on every rank)
        let mut weights = vec![0u64; blocks.len()];
        for i in 0..states[0].len() {
            let j = ((key(&states[0], i)[D - 1] / cell).max(0.0) as usize).min(gas.grid().cells()[D - 1] - 1);
            weights[blocks.block_of_layer(j)] += 1;
        }
        let team = RankTeam::try_balanced(&comm, &weights).expect("a block per rank");
        let slabs = team.slabs(blocks, cell, height);
        let rank = comm.rank();
        let slabs = grainflow::comm::RankGrid::from(slabs);
        let mut local = Local::scatter(&states[0], &slabs, rank, &key);
        let mut x = Exchange::default();
        let (mut owned, mut ghosts, mut migrated, mut bytes) = (0usize, 0usize, 0usize, 0usize);
        for state in &states[1..] {
            let g = &mut local.grains;
            for i in 0..local.owned {
                let k = g.id[i] as usize;
                (g.pos[i], g.vel[i], g.accel[i]) = (state.pos[k], state.vel[k], state.accel[k]);
            }
            let m = exchange::migrate(&comm, &slabs, &mut local, &key, &mut x, |_, _, _| {}).expect("migration");
            let gh = exchange::ghosts(&comm, &slabs, &mut local, reach.max(cell), &key, &mut x).expect("ghosts");
            owned += local.owned;
            ghosts += local.grains.len() - local.owned;
            migrated += m.grains[0] + m.grains[1];
            bytes += m.bytes[0] + m.bytes[1] + gh.bytes[0] + gh.bytes[1];
        }
        let n = (states.len() - 1).max(1);
        // a PCG iteration: one ghost layer to each neighbour (the search direction) and the
        // leaves of three reductions (d·q; r·r and r·z; the coarse residual), every block's
        let faces = (rank > 0) as usize + (rank + 1 < ranks) as usize;
        let pcg = faces * layer * 8 + team.owned().len() * (1 + 2 + 1) * 8;
        format!(
            "| {rank} | {:?} | {:.0} | {:.0} | {:.2} | {:.0} | {pcg} |",
            team.owned(),
            owned as f64 / n as f64,
            ghosts as f64 / n as f64,
            migrated as f64 / n as f64,
            bytes as f64 / n as f64
        )
    });
    for r in rows {
        println!("{r}");
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 4 {
        eprintln!("usage: rank_traffic SCENE RANKS STEPS [EVERY]");
        std::process::exit(2);
    }
    let num = |i: usize, name: &str| -> usize {
        args.get(i).map_or(Ok(1), |s| s.parse()).unwrap_or_else(|_| {
            eprintln!("rank_traffic: {name} = {:?}: must be a whole number", args[i]);
            std::process::exit(2)
        })
    };
    let (ranks, steps, every) = (num(2, "RANKS"), num(3, "STEPS"), num(4, "EVERY").max(1));
    let spec = scene::load(&args[1], &[]).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(2)
    });
    match scene::build_any(&spec, std::path::Path::new(".")) {
        Ok(AnyBuilt::Two(b)) => study(b, ranks, steps, every),
        Ok(AnyBuilt::Three(b)) => study(b, ranks, steps, every),
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2)
        }
    }
}
