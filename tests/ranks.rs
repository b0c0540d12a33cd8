//! The rank decomposition (`grainflow::comm`) on the states users run: a dry pour from the
//! packer (grains raining through the slab faces) and the settler's bed, split over 1–4 ranks
//! run as threads ([`LocalComm`]). Each step every rank takes its owned grains' new states from
//! the one-process run, then migrates and refreshes its ghosts; after each exchange:
//! - the owned sets partition the grains, each rank owning exactly the grains in its slab, in
//!   ascending id, with the one-process run's bits;
//! - each rank's ghosts are exactly the other ranks' grains within the range of its slab;
//! - the grains gathered at rank 0 are the one-process state, bit for bit.

mod common;

use common::ranks::{POUR_2D, check_exchanges_on, slabs, trajectory};
use grainflow::comm::exchange::{self, Exchange, Local, centre};
use grainflow::comm::local::LocalComm;
use grainflow::comm::{Comm, CommError, RankGrid, RankSlabs};

/// The exchanges along `states` on `ranks` ranks run as threads: each rank's traffic.
fn check_exchanges<const D: usize>(
    states: &[grainflow::grains::Grains<D>],
    height: f64,
    range: f64,
    ranks: usize,
) -> Vec<([usize; 2], usize)> {
    let slabs = RankGrid::from(slabs(states, height, ranks));
    LocalComm::run(ranks, |comm| check_exchanges_on(&comm, states, &slabs, range))
}

#[test]
fn a_pour_migrates_through_the_faces_and_the_ghosts_follow_2d() {
    let (states, height, range) = trajectory::<2>(POUR_2D, 0.01, 1.5);
    // the pour falls: grains have crossed faces downwards, not upwards
    let mut total_down = 0;
    for ranks in 1..=4 {
        let out = check_exchanges(&states, height, range, ranks);
        let down: usize = out.iter().map(|o| o.0[0]).sum();
        let up: usize = out.iter().map(|o| o.0[1]).sum();
        if ranks == 1 {
            assert_eq!((down, up, out[0].1), (0, 0, 0), "one rank sends nothing");
        } else {
            assert!(down > 10 * up.max(1) || up == 0 && down > 0, "{ranks} ranks: {down} grains went down, {up} up");
        }
        total_down += down;
    }
    assert!(total_down > 0);
}

#[test]
fn the_settlers_bed_keeps_its_ghosts_3d() {
    let text = r#"
dim = 3
seed = 2
[domain]
size = [3.0, 3.0, 8.0]
[grains]
init = "settled"
count = 500
diameter = [0.4, 0.5]
[collisions]
backend = "time_of_contact"
restitution = 0.8
[physics]
froude = 1.0
[run]
duration = 1.0
output_every = 1.0
"#;
    let (states, height, range) = trajectory::<3>(text, 0.01, 0.3);
    for ranks in [1, 2, 3] {
        let out = check_exchanges(&states, height, range, ranks);
        if ranks > 1 {
            assert!(out.iter().all(|o| o.1 > 0), "every face through a bed has ghosts: {out:?}");
        }
    }
}

#[test]
fn a_grain_that_jumps_a_slab_is_refused_on_every_rank() {
    let (states, height, range) = trajectory::<2>(POUR_2D, 0.01, 0.0);
    let slabs = RankSlabs::try_new(height, 1.0, 4).unwrap();
    assert_eq!(slabs.bounds(3), (12.0, 16.0));
    let slabs = RankGrid::<2>::from(slabs);
    let errors = LocalComm::run(4, |comm| {
        let mut local = Local::scatter(&states[0], &slabs, comm.rank(), &centre);
        let mut x = Exchange::default();
        exchange::ghosts(&comm, &slabs, &mut local, range, &centre, &mut x).unwrap();
        if comm.rank() == 3 && local.owned > 0 {
            local.grains.pos[0][1] = 0.5; // from the top slab to the bottom one
        }
        exchange::migrate(&comm, &slabs, &mut local, &centre, &mut x, |_, _, _| {}).unwrap_err()
    });
    let texts: Vec<String> = errors.iter().map(ToString::to_string).collect();
    assert!(matches!(errors[3], CommError::TooFar { from: 3, to: 0, .. }), "{}", texts[3]);
    assert!(texts[3].contains("may cross one slab face per exchange"), "{}", texts[3]);
    for e in &errors[..3] {
        assert!(matches!(e, CommError::Elsewhere { .. }), "{e}");
    }
    // a range wider than a slab is refused by all, before any message
    let thin = LocalComm::run(4, |comm| {
        let mut local = Local::scatter(&states[0], &slabs, comm.rank(), &centre);
        exchange::ghosts(&comm, &slabs, &mut local, 5.0, &centre, &mut Exchange::default()).unwrap_err().to_string()
    });
    assert!(thin.iter().all(|t| t.contains("less than the interaction range 5")), "{thin:?}");
}

/// The pressure solve over ranks (PCG, block MIC(0) with its coarse level): on 1–4 ranks the
/// iterations, the residuals and every row of the solution are the one-process solve's bits.
fn pressure_same_on_any_ranks<const D: usize>(text: &str, max_ranks: usize) {
    use common::ranks::{pressure_case, solve_in_one_process, solve_on_rank};
    let case = pressure_case::<D>(text, 20);
    let blocks = case.matrix.starts.len() - 1;
    assert!(blocks >= max_ranks, "{blocks} blocks");
    let (want, x) = solve_in_one_process(&case);
    assert!(want.converged && want.iterations > 3, "{want:?}");
    eprintln!("{blocks} blocks, {} rows, {} iterations", x.len(), want.iterations);
    for ranks in 1..=max_ranks {
        let parts = LocalComm::run(ranks, |comm| solve_on_rank(&comm, &case));
        let mut rows = Vec::new();
        for (out, part) in &parts {
            assert_eq!(out.iterations, want.iterations, "{ranks} ranks");
            assert_eq!(out.relative_residual.to_bits(), want.relative_residual.to_bits(), "{ranks} ranks");
            rows.extend_from_slice(part);
        }
        assert_eq!(rows.len(), x.len());
        let differ = rows.iter().zip(&x).filter(|(a, b)| a.to_bits() != b.to_bits()).count();
        assert_eq!(differ, 0, "{ranks} ranks: {differ} of {} rows differ from one process", x.len());
    }
}

#[test]
fn the_pressure_solve_is_the_same_on_any_number_of_ranks_2d() {
    pressure_same_on_any_ranks::<2>(&common::ranks::gas_bed(2, 64), 4);
}

#[test]
fn the_pressure_solve_is_the_same_on_any_number_of_ranks_3d() {
    pressure_same_on_any_ranks::<3>(&common::ranks::gas_bed(3, 72), 3);
}

/// The deposit over ranks: every node of every rank gets the fields and the assembled rows of
/// eq. 8 that a deposit of all grains (in ascending id) gives in one process.
fn deposit_same_on_any_ranks<const D: usize>(text: &str, max_ranks: usize) {
    use common::ranks::{deposit_in_one_process, deposit_on_rank};
    let want = deposit_in_one_process::<D>(text, 20);
    for ranks in 1..=max_ranks {
        let parts = LocalComm::run(ranks, |comm| deposit_on_rank::<D>(&comm, text, 20));
        let got: Vec<u64> = parts.iter().flat_map(|(bits, _)| bits.iter().copied()).collect();
        assert_eq!(got.len(), want.len(), "{ranks} ranks");
        let differ = got.iter().zip(&want).filter(|(a, b)| a != b).count();
        if differ > 0 {
            let mut at = 0;
            for (r, (bits, nodes)) in parts.iter().enumerate() {
                let first = bits.iter().zip(&want[at..]).position(|(a, b)| a != b);
                eprintln!("rank {r}: nodes {nodes:?}, {} numbers, first difference at {first:?}", bits.len());
                at += bits.len();
            }
        }
        assert_eq!(differ, 0, "{ranks} ranks: {differ} of {} numbers differ from one process", want.len());
    }
}

#[test]
fn the_deposit_is_the_same_on_any_number_of_ranks_2d() {
    deposit_same_on_any_ranks::<2>(&common::ranks::gas_bed(2, 64), 4);
}

#[test]
fn the_deposit_is_the_same_on_any_number_of_ranks_3d() {
    deposit_same_on_any_ranks::<3>(&common::ranks::sedimenting(3, 72), 3);
}

#[test]
fn block_runs_balance_the_grains_and_give_each_rank_a_block() {
    use grainflow::comm::RankTeam;
    // a bed in the lower blocks of a tall box: equal weights where the grains are
    let weights = [40u64, 40, 40, 40, 2, 1, 0, 0, 0, 0];
    let runs = LocalComm::run(3, |comm| {
        let team = RankTeam::try_balanced(&comm, &weights).unwrap();
        (team.owned(), (0..3).map(|r| team.owned_by(r)).collect::<Vec<_>>())
    });
    // every rank places the same runs; they tile the blocks in order
    assert!(runs.iter().all(|(_, all)| *all == runs[0].1));
    let all = &runs[0].1;
    assert_eq!((all[0].start, all[2].end), (0, 10));
    assert!(all.windows(2).all(|w| w[0].end == w[1].start && !w[0].is_empty()), "{all:?}");
    let load: Vec<u64> = all.iter().map(|r| weights[r.clone()].iter().sum()).collect();
    assert!(load.iter().all(|&l| (40..=83).contains(&l)), "{load:?}");
    // more ranks than blocks: refused with the numbers
    let err = LocalComm::run(3, |comm| RankTeam::try_balanced(&comm, &[5, 5]).err().map(|e| e.to_string()));
    assert!(err[0].as_deref().is_some_and(|e| e.contains("3 ranks cannot own 2 lattice blocks")), "{err:?}");
}

/// One coupled gas step over ranks — deposit, pressure step (sources, warm start, PCG,
/// conservation shift, ledger), accelerations: on 1–4 ranks the pressure of every node, the
/// ledger and statistics, and every grain's acceleration have the one-process bits.
fn gas_step_same_on_any_ranks<const D: usize>(text: &str, max_ranks: usize) {
    use common::ranks::{gas_step_in_one_process, gas_step_on_rank};
    let want = gas_step_in_one_process::<D>(text, 20, None);
    for ranks in 1..=max_ranks {
        let parts = LocalComm::run(ranks, |comm| gas_step_on_rank::<D>(&comm, text, 20));
        let pressure: Vec<u64> = parts.iter().flat_map(|(s, _)| s.pressure.iter().copied()).collect();
        let differ = pressure.iter().zip(&want.pressure).filter(|(a, b)| a != b).count();
        assert_eq!((pressure.len(), differ), (want.pressure.len(), 0), "{ranks} ranks: pressure");
        for (r, (s, _)) in parts.iter().enumerate() {
            assert_eq!(s.ledger, want.ledger, "{ranks} ranks, rank {r}: ledger and statistics");
        }
        let mut accel: Vec<(u32, Vec<u64>)> = parts.iter().flat_map(|(s, _)| s.accel.iter().cloned()).collect();
        accel.sort_by_key(|a| a.0);
        assert_eq!(accel.len(), want.accel.len(), "{ranks} ranks: every grain once");
        let differ = accel.iter().zip(&want.accel).filter(|(a, b)| a != b).count();
        assert_eq!(differ, 0, "{ranks} ranks: {differ} grains' accelerations differ");
    }
}

#[test]
fn a_gas_step_is_the_same_on_any_number_of_ranks_2d() {
    gas_step_same_on_any_ranks::<2>(&common::ranks::gas_bed(2, 64), 4);
}

#[test]
fn a_gas_step_is_the_same_on_any_number_of_ranks_3d() {
    gas_step_same_on_any_ranks::<3>(&common::ranks::sedimenting(3, 72), 3);
}

// ---- the soft-sphere step across ranks (`comm::dem`) ----

use common::dem_ranks::{DemCase, bed_3d, dem_case, dem_on_rank, pour_2d, state_bits};
use grainflow::comm::dem::{RankDem, RankDemError};

/// `steps` steps of `case` on 1 rank and on 2..=`max_ranks` ranks: the same statistics every
/// step and the same final state, bit for bit; returns the one-rank run's contacts.
fn dem_same_on_any_ranks<const D: usize>(case: &DemCase<D>, steps: u64, max_ranks: usize, rebuilds: bool) -> u64 {
    let one = LocalComm::run(1, |c| dem_on_rank(&c, case, steps).expect("one rank steps")).remove(0).unwrap();
    for ranks in 2..=max_ranks {
        let mut out = LocalComm::run(ranks, |c| dem_on_rank(&c, case, steps).expect("the ranks step"));
        assert!(out[1..].iter().all(Option::is_none), "only rank 0 gathers");
        let k = out.remove(0).unwrap();
        common::dem_ranks::assert_same_run(&one, &k, case.all.len(), &format!("{ranks} ranks"));
        assert!(k.traffic.ghosts_sent[1] > 0 && (k.traffic.builds > 1 || !rebuilds), "{ranks} ranks: {:?}", k.traffic);
    }
    one.stats.iter().map(|s| s[0]).sum()
}

#[test]
fn a_soft_sphere_pour_is_the_same_on_any_number_of_ranks_2d() {
    for law in ["linear", "hertz"] {
        let case = dem_case::<2>(&pour_2d(law));
        let before: f64 = case.all.pos.iter().map(|x| x[1]).sum();
        let steps = (1.0 / case.dt).ceil() as u64;
        let contacts = dem_same_on_any_ranks(&case, steps, 4, true);
        assert!(contacts > 0, "{law}: the pour makes contacts");
        let one = LocalComm::run(1, |c| dem_on_rank(&c, &case, steps).unwrap()).remove(0).unwrap();
        let after: f64 = one.last.pos.iter().map(|x| x[1]).sum();
        assert!(after < before - 0.1 * case.all.len() as f64, "{law}: the grains fell ({before} → {after})");
        let migrants = LocalComm::run(3, |c| {
            let slabs = common::dem_ranks::dem_slabs(&case, 3);
            let mut dem = RankDem::try_new(&c, &case.all, slabs, case.cfg, &case.domain).unwrap();
            for s in 0..steps {
                dem.step(&c, &case.domain, case.gravity, case.dt, s).unwrap();
            }
            dem.traffic().migrants
        });
        assert!(migrants.iter().sum::<u64>() > 10, "{law}: grains crossed the faces: {migrants:?}");
    }
}

#[test]
fn the_settlers_soft_sphere_bed_is_the_same_on_any_number_of_ranks_3d() {
    for law in ["linear", "hertz"] {
        let case = dem_case::<3>(&bed_3d(law));
        let contacts = dem_same_on_any_ranks(&case, 200, 3, false);
        assert!(contacts > 200 * case.all.len() as u64, "{law}: a bed in contact ({contacts} contacts over 200 steps)");
    }
}

#[test]
fn the_soft_sphere_ranks_match_the_one_process_backend_to_round_off() {
    // one step from the settler's bed, where every grain has several contacts: the two-sided
    // sums add the same terms in another order
    let text = bed_3d("linear");
    let mut case = dem_case::<3>(&text);
    let mut built = common::build::<3>(&text);
    // a fresh backend (the settler's carries the contact flags and forces of its last step)
    built.sim.collider =
        grainflow::collide::Collider::SoftSphere(grainflow::collide::SoftSphere::try_new(case.cfg).unwrap());
    built.sim.advance().expect("the one-process step");
    // the length of the step taken (the scene's dt, or the adaptive clock's first)
    case.dt = built.sim.dt;
    let mut shared = built.sim.grains.clone();
    shared.sort_by_id(&mut Vec::new(), &mut grainflow::grains::PermuteWork::default());
    let ranked = LocalComm::run(2, |c| dem_on_rank(&c, &case, 1).unwrap()).remove(0).unwrap().last;
    let (mut dx, mut dv, mut moved) = (0.0f64, 0.0f64, 0.0f64);
    for i in 0..shared.len() {
        dx = dx.max((shared.pos[i] - ranked.pos[i]).amax());
        dv = dv.max((shared.vel[i] - ranked.vel[i]).amax());
        moved = moved.max((shared.vel[i] - case.all.vel[i]).amax());
    }
    assert!(moved > 1e-6, "the step changed the velocities ({moved})");
    eprintln!(
        "one step, shared-memory backend against two ranks: max abs dx {dx:e}, dv {dv:e}, velocity change {moved:e}"
    );
    eprintln!(
        "one step, shared-memory backend against two ranks: max |dx| {dx:e}, |dv| {dv:e}, velocity change {moved:e}"
    );
    assert!(dx <= 1e-14 && dv <= 1e-13 * moved, "round-off only: |Δx| {dx:e}, |Δv| {dv:e}");
}

#[test]
fn the_soft_sphere_ranks_refuse_friction_and_agree_on_an_overlap() {
    let mut case = dem_case::<2>(&pour_2d("linear"));
    case.cfg.friction = Some(grainflow::collide::Friction::new(0.5));
    let err = LocalComm::run(2, |c| {
        let slabs = common::dem_ranks::dem_slabs(&case, 2);
        RankDem::try_new(&c, &case.all, slabs, case.cfg, &case.domain).map(|_| ()).unwrap_err().to_string()
    });
    assert!(err.iter().all(|e| e.contains("friction is not carried across ranks")), "{err:?}");
    // too soft a contact for the pour: every rank stops at the same step with the same limit
    let mut case = dem_case::<2>(&pour_2d("linear"));
    case.cfg.stiffness *= 1e-4;
    let out = LocalComm::run(3, |c| match dem_on_rank(&c, &case, 2000) {
        Err(RankDemError::Collision(e)) => e.to_string(),
        other => panic!("expected an overlap refusal, got {:?}", other.map(|_| ())),
    });
    assert!(out[0].contains("overlap") && out.iter().all(|e| *e == out[0]), "{out:?}");
}

#[test]
fn soft_spheres_under_gas_are_the_same_on_any_number_of_ranks() {
    use common::dem_ranks::{dem_gas, dem_gas_on_rank};
    fn check<const D: usize>(text: &str, steps: u64, max_ranks: usize) {
        let (one, its) = LocalComm::run(1, |c| dem_gas_on_rank::<D>(&c, text, steps)).remove(0).unwrap();
        assert!(its.iter().all(|&k| k > 0), "{D}D: the pressure steps iterate");
        let moved = one.last.vel.iter().map(|v| v.amax()).fold(0.0, f64::max);
        assert!(moved > 1e-3, "{D}D: the suspension moves ({moved})");
        for ranks in 2..=max_ranks {
            let (k, k_its) = LocalComm::run(ranks, |c| dem_gas_on_rank::<D>(&c, text, steps)).remove(0).unwrap();
            assert_eq!(its, k_its, "{D}D, {ranks} ranks: the pressure steps' iterations");
            assert_eq!(one.stats, k.stats, "{D}D, {ranks} ranks: the statistics, every step");
            let (a, b) = (state_bits(&one.last), state_bits(&k.last));
            let first = a.iter().zip(&b).position(|(x, y)| x != y);
            assert!(first.is_none(), "{D}D, {ranks} ranks: the final state differs at word {first:?}");
            assert!(k.traffic.ghosts_sent[1] > 0, "{D}D, {ranks} ranks: ghosts across the faces");
        }
    }
    check::<2>(&dem_gas(2, 64), 60, 3);
    // the settler's bed under the injected gas: grains migrate at the exchange before a gas
    // step's deposit, between two steps, and take their contact force to the next half-kick
    // (a build there that dropped it made 2 ranks differ from step 64 on)
    check::<2>(&common::dem_ranks::dem_gas_bed(), 160, 3);
    // blocks of one node layer (36 nodes): the top one all Dirichlet under the open top
    check::<3>(&dem_gas(3, 36), 40, 3);
}

// ---- the time-of-contact step across ranks (`comm::toc`) ----

use common::toc_ranks::{TocCase, toc_bed_3d, toc_case, toc_on_rank, toc_pour_2d, with_resting, with_sleep};
use grainflow::comm::grains::DemTraffic;

/// `steps` steps of `case` on 1 rank and on 2..=`max_ranks` ranks: the same statistics every
/// step and the same final state, bit for bit; returns the one-rank run's collisions, and the
/// phase bytes and migrants of the `max_ranks` run summed over its ranks.
fn toc_same_on_any_ranks<const D: usize>(case: &TocCase<D>, steps: u64, max_ranks: usize) -> (u64, u64, u64) {
    let ranks: Vec<usize> = (2..=max_ranks).collect();
    let (one, t) = toc_same_on_ranks(case, steps, &ranks);
    (one.stats.iter().map(|s| s[0]).sum(), t.phase_bytes, t.migrants)
}

/// `steps` steps of `case` on 1 rank and on each of `ranks`: the same statistics every step and
/// the same final state, bit for bit; returns the one-rank run and the traffic of the last
/// run summed over its ranks.
fn toc_same_on_ranks<const D: usize>(
    case: &TocCase<D>,
    steps: u64,
    ranks: &[usize],
) -> (common::dem_ranks::DemRun<D>, DemTraffic) {
    let run = |ranks: usize| LocalComm::run(ranks, |c| toc_on_rank(&c, case, steps).expect("the ranks step"));
    let one = run(1).remove(0).0.expect("rank 0 gathers");
    let mut total = DemTraffic::default();
    for &ranks in ranks {
        let mut out = run(ranks);
        assert!(out[1..].iter().all(|r| r.0.is_none()), "only rank 0 gathers");
        let sum = |f: fn(&DemTraffic) -> u64| out.iter().map(|r| f(&r.1)).sum::<u64>();
        total = DemTraffic {
            phase_bytes: sum(|t| t.phase_bytes),
            migrants: sum(|t| t.migrants),
            handed: sum(|t| t.handed),
            pushes: sum(|t| t.pushes),
            sleeping: sum(|t| t.sleeping),
            ..DemTraffic::default()
        };
        let k = out.remove(0).0.unwrap();
        for (s, (a, b)) in one.stats.iter().zip(&k.stats).enumerate() {
            assert_eq!(a, b, "{ranks} ranks, step {s}: (collisions, overlap, floor impulse, sweeps) as bits");
        }
        assert_eq!(k.last.len(), case.all.len(), "{ranks} ranks: every grain gathered");
        let (a, b) = (state_bits(&one.last), state_bits(&k.last));
        let first = a.iter().zip(&b).position(|(x, y)| x != y);
        assert!(first.is_none(), "{ranks} ranks: the final state differs from one rank's at word {first:?}");
    }
    (one, total)
}

#[test]
fn a_time_of_contact_pour_is_the_same_on_any_number_of_ranks_2d() {
    let case = toc_case::<2>(&toc_pour_2d());
    let before: f64 = case.all.pos.iter().map(|x| x[1]).sum();
    // 6 τ: the discs land and pile up across the lowest faces
    let steps = (6.0 / case.dt).ceil() as u64;
    let (collisions, phase_bytes, migrants) = toc_same_on_any_ranks(&case, steps, 4);
    eprintln!("the pour: {collisions} collisions, {phase_bytes} phase bytes, {migrants} migrants");
    assert!(collisions > 100, "the pour collides ({collisions})");
    // the phases sent changed grains across the faces, and grains crossed them
    assert!(phase_bytes > 0 && migrants > 10, "phase bytes {phase_bytes}, migrants {migrants}");
    let one = LocalComm::run(1, |c| toc_on_rank(&c, &case, steps).unwrap()).remove(0).0.unwrap();
    let after: f64 = one.last.pos.iter().map(|x| x[1]).sum();
    assert!(after < before - 0.1 * case.all.len() as f64, "the grains fell ({before} → {after})");
}

#[test]
fn the_settlers_time_of_contact_bed_is_the_same_on_any_number_of_ranks_3d() {
    let case = toc_case::<3>(&toc_bed_3d());
    let (collisions, phase_bytes, _) = toc_same_on_any_ranks(&case, 200, 3);
    // a bed at rest carries its weight by collisions: many per grain and step
    // (a third of a collision per grain and step)
    assert!(collisions > 200 * case.all.len() as u64 / 3, "a bed in contact ({collisions} collisions over 200 steps)");
    assert!(phase_bytes > 0, "no phase crossed a face");
}

/// The floor impulse per step over the last `k` steps against the weight's impulse `M g Δt`.
fn floor_load<const D: usize>(run: &common::dem_ranks::DemRun<D>, case: &TocCase<D>, k: usize) -> f64 {
    let weight: f64 = case.all.mass.iter().sum::<f64>() * case.gravity * case.dt;
    let tail = &run.stats[run.stats.len() - k..];
    tail.iter().map(|s| f64::from_bits(s[2])).sum::<f64>() / (k as f64 * weight)
}

#[test]
fn a_pour_with_resting_contacts_is_the_same_on_any_number_of_ranks_2d() {
    let case = toc_case::<2>(&with_resting(&toc_pour_2d()));
    assert!(case.cfg.resting.is_some(), "the scene runs contact dynamics");
    // 4 τ: the discs land and pile up across the lowest faces (on 3 ranks: the rank step's
    // phases are many, and ranks as threads on two cores wait long at each)
    let steps = (4.0 / case.dt).ceil() as u64;
    let (one, t) = toc_same_on_ranks(&case, steps, &[3]);
    eprintln!("the pour with contact dynamics: {t:?}");
    assert!(t.phase_bytes > 0 && t.migrants > 10, "phase bytes {}, migrants {}", t.phase_bytes, t.migrants);
    // the resting contacts crossed the faces: handed over by ids
    assert!(t.handed > 1000, "handed {}", t.handed);
    // the pile carries its weight through the floor (impulse per step M g Δt) at 4 τ, the
    // later grains still landing on it
    let load = floor_load(&one, &case, 200);
    assert!(load > 0.9, "the floor carries {load} of the weight");
}

#[test]
fn the_settlers_bed_with_resting_contacts_is_the_same_on_any_number_of_ranks_3d() {
    let case = toc_case::<3>(&with_resting(&toc_bed_3d()));
    let (one, t) = toc_same_on_ranks(&case, 200, &[2, 3]);
    eprintln!("the bed with contact dynamics: {t:?}");
    let collisions: u64 = one.stats.iter().map(|s| s[0]).sum();
    // contact dynamics carry the bed's weight by impulses, not by collisions
    assert!(collisions < 200 * case.all.len() as u64 / 30, "a resting bed collides little ({collisions})");
    assert!(t.phase_bytes > 0 && t.handed > 0, "no phase crossed a face ({t:?})");
    // the floor carries the bed's weight (the steps' impulses fluctuate: over all 200)
    let load = floor_load(&one, &case, 200);
    assert!((load - 1.0).abs() < 0.05, "the floor carries {load} of the weight");
    // its overlaps stay below the position correction's slop: with no slop every
    // load-bearing contact is corrected, the top slabs' pushes of ghosts sent to their owners
    let mut tight = case;
    tight.cfg.resting = tight.cfg.resting.map(|r| grainflow::collide::RestingConfig { slop: 0.0, ..r });
    let (_, t) = toc_same_on_ranks(&tight, 100, &[3]);
    assert!(t.pushes > 100, "no correction crossed a face ({t:?})");
}

#[test]
fn the_settlers_sleeping_bed_is_the_same_on_any_number_of_ranks_3d() {
    let case = toc_case::<3>(&with_sleep(&toc_bed_3d()));
    let asleep0 = case.sleep0.as_ref().map_or(0, |s| s.0.iter().filter(|&&a| a != 0).count());
    // the settler leaves most of the bed asleep; 0.2 τ: the rest falls asleep past its window,
    // and the support passes wake none
    let (one, t) = toc_same_on_ranks(&case, 400, &[2, 3]);
    eprintln!("the sleeping bed: {asleep0} asleep at the start, {t:?}");
    assert!(asleep0 > case.all.len() / 2, "the settler's sleepers ({asleep0})");
    assert!(t.sleeping as usize >= asleep0 && t.handed > 0, "{t:?}");
    // the floor carries the sleepers' weight and the awake grains' (over the last 200 steps)
    let load = floor_load(&one, &case, 200);
    assert!((load - 1.0).abs() < 0.02, "the floor carries {load} of the weight");
}

#[test]
fn a_pour_with_sleeping_is_the_same_on_any_number_of_ranks_2d() {
    let case = toc_case::<2>(&with_sleep(&toc_pour_2d()));
    // 5 τ: the discs land and pile up across the faces (a frictionless pile still slides:
    // its grains sleep and wake, and few are asleep at the end)
    let steps = (5.0 / case.dt).ceil() as u64;
    let (_, t) = toc_same_on_ranks(&case, steps, &[3]);
    eprintln!("the pour onto sleepers: {t:?}");
    assert!(t.migrants > 10 && t.handed > 100, "{t:?}");
}
