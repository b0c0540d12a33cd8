//! The rank exchanges across MPI processes (feature `mpi`): run by `cargo test --features mpi`,
//! each test starts itself again under `mpirun -n 2` (and 3, and 4 for a 2 × 2 grid) and
//! checks, on every rank, what `tests/ranks.rs` checks with ranks as threads — the owned sets,
//! the ghosts and the gathered state against the one-process run, bit for bit. `GRAINFLOW_MPIRUN` overrides the launcher
//! (default `mpirun`, with `--allow-run-as-root --oversubscribe`).
#![cfg(feature = "mpi")]

mod common;

use common::ranks::{POUR_2D, check_exchanges_on, slabs, trajectory};
use grainflow::comm::Comm;
use grainflow::comm::mpi::MpiComm;

/// Set in the processes `mpirun` starts.
const CHILD: &str = "GRAINFLOW_MPI_CHILD";

/// In the parent: run test `name` of this binary on `ranks` MPI processes and require success.
/// In a child: false (the caller runs the body).
fn launched(name: &str, ranks: usize) -> bool {
    if std::env::var_os(CHILD).is_some() {
        return false;
    }
    let launcher = std::env::var("GRAINFLOW_MPIRUN").unwrap_or_else(|_| "mpirun".into());
    let exe = std::env::current_exe().expect("the test binary's path");
    let out = std::process::Command::new(&launcher)
        .args(["--allow-run-as-root", "--oversubscribe", "-n", &ranks.to_string()])
        // each rank's lines forwarded whole and tagged with the rank (untagged, the ranks'
        // outputs can interleave within a line)
        .arg("--tag-output")
        .args(["-x", CHILD])
        .arg(&exe)
        .args(["--exact", name, "--nocapture", "--test-threads", "1"])
        .env(CHILD, "1")
        .output()
        .unwrap_or_else(|e| panic!("{launcher} could not start ({e}): install openmpi-bin"));
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{name} on {ranks} ranks failed:\n{text}");
    // every rank ran the test body and passed it
    let streams = per_rank(&String::from_utf8_lossy(&out.stdout), ranks);
    for (r, s) in streams.iter().enumerate() {
        assert!(s.contains("test result: ok. 1 passed"), "{name}: rank {r} of {ranks}:\n{s}\nall:\n{text}");
    }
    true
}

/// Each rank's stdout, from `mpirun --tag-output`'s chunks `[job,rank]<stdout>:text`.
fn per_rank(tagged: &str, ranks: usize) -> Vec<String> {
    let mut out = vec![String::new(); ranks];
    let mut rest = tagged;
    let mut rank = None;
    while !rest.is_empty() {
        // the next tag: '[' digits ',' digits "]<stdout>:"
        let next = rest.match_indices('[').map(|(i, _)| i).find(|&i| {
            let t = &rest[i + 1..];
            let Some(close) = t.find("]<stdout>:") else { return false };
            let inner = &t[..close];
            inner.split_once(',').is_some_and(|(a, b)| {
                !a.is_empty()
                    && !b.is_empty()
                    && a.bytes().all(|c| c.is_ascii_digit())
                    && b.bytes().all(|c| c.is_ascii_digit())
            })
        });
        let end = next.unwrap_or(rest.len());
        if let Some(r) = rank.filter(|&r: &usize| r < ranks) {
            out[r].push_str(&rest[..end]);
        }
        let Some(i) = next else { break };
        let t = &rest[i + 1..];
        let close = t.find("]<stdout>:").expect("found above");
        rank = t[..close].split_once(',').and_then(|(_, b)| b.parse().ok());
        rest = &t[close + "]<stdout>:".len()..];
    }
    out
}

fn pour_on_mpi_ranks() {
    let universe = mpi::initialize().expect("MPI initialises once");
    let comm = MpiComm::new(&universe);
    // every rank computes the one-process reference itself (the same bits on each)
    let (states, height, range) = trajectory::<2>(POUR_2D, 0.01, 1.5);
    let slabs = grainflow::comm::RankGrid::from(slabs(&states, height, comm.size()));
    let (migrated, ghost_bytes) = check_exchanges_on(&comm, &states, &slabs, range);
    println!("rank {} of {}: migrated {migrated:?}, ghost bytes {ghost_bytes}", comm.rank(), comm.size());
    assert!(ghost_bytes > 0, "every rank of a split pour has ghosts to send");
}

#[test]
fn pour_on_2_ranks() {
    if !launched("pour_on_2_ranks", 2) {
        pour_on_mpi_ranks();
    }
}

#[test]
fn pour_on_3_ranks() {
    if !launched("pour_on_3_ranks", 3) {
        pour_on_mpi_ranks();
    }
}

fn pressure_on_mpi_ranks() {
    use common::ranks::{gas_bed, pressure_case, solve_in_one_process, solve_on_rank};
    let universe = mpi::initialize().expect("MPI initialises once");
    let comm = MpiComm::new(&universe);
    let case = pressure_case::<2>(&gas_bed(2, 64), 20);
    let (want, x) = solve_in_one_process(&case);
    let (out, rows) = solve_on_rank(&comm, &case);
    assert_eq!((out.iterations, out.relative_residual.to_bits()), (want.iterations, want.relative_residual.to_bits()));
    let team = grainflow::comm::RankTeam::try_new(&comm, case.matrix.starts.len() - 1).unwrap();
    let own = team.owned();
    let mine = &x[case.matrix.starts[own.start]..case.matrix.starts[own.end]];
    let differ = rows.iter().zip(mine).filter(|(a, b)| a.to_bits() != b.to_bits()).count();
    assert_eq!(differ, 0, "rank {}: {differ} rows differ from one process", comm.rank());
    println!(
        "rank {} of {}: {} rows, {} iterations, the one-process bits",
        comm.rank(),
        comm.size(),
        rows.len(),
        out.iterations
    );
}

#[test]
fn pressure_on_2_ranks() {
    if !launched("pressure_on_2_ranks", 2) {
        pressure_on_mpi_ranks();
    }
}

#[test]
fn pressure_on_3_ranks() {
    if !launched("pressure_on_3_ranks", 3) {
        pressure_on_mpi_ranks();
    }
}

fn deposit_on_mpi_ranks() {
    use common::ranks::{deposit_in_one_process_on, deposit_on_rank, sedimenting};
    let universe = mpi::initialize().expect("MPI initialises once");
    let comm = MpiComm::new(&universe);
    let text = sedimenting(3, 72);
    let (bits, nodes) = deposit_on_rank::<3>(&comm, &text, 20);
    let want = deposit_in_one_process_on::<3>(&text, 20, Some(nodes.clone()));
    let differ = bits.iter().zip(&want).filter(|(a, b)| a != b).count();
    assert_eq!((bits.len(), differ), (want.len(), 0), "rank {}: nodes {nodes:?}", comm.rank());
    println!("rank {} of {}: nodes {nodes:?}, the one-process deposit's bits", comm.rank(), comm.size());
}

#[test]
fn deposit_on_2_ranks() {
    if !launched("deposit_on_2_ranks", 2) {
        deposit_on_mpi_ranks();
    }
}

fn gas_step_on_mpi_ranks() {
    use common::ranks::{gas_step_in_one_process, gas_step_on_rank, sedimenting};
    let universe = mpi::initialize().expect("MPI initialises once");
    let comm = MpiComm::new(&universe);
    let text = sedimenting(3, 72);
    let (step, nodes) = gas_step_on_rank::<3>(&comm, &text, 20);
    let want = gas_step_in_one_process::<3>(&text, 20, Some(nodes.clone()));
    assert_eq!(step.pressure, want.pressure, "rank {}: the pressure of nodes {nodes:?}", comm.rank());
    assert_eq!(step.ledger, want.ledger, "rank {}: the ledger and statistics", comm.rank());
    for (id, a) in &step.accel {
        assert_eq!(Some(a), want.accel.iter().find(|w| w.0 == *id).map(|w| &w.1), "grain {id}");
    }
    println!(
        "rank {} of {}: nodes {nodes:?}, {} grains, the one-process gas step's bits",
        comm.rank(),
        comm.size(),
        step.accel.len()
    );
}

#[test]
fn gas_step_on_2_ranks() {
    if !launched("gas_step_on_2_ranks", 2) {
        gas_step_on_mpi_ranks();
    }
}

/// The soft-sphere step on MPI ranks: a pour (through the faces) and the settler's bed, each
/// against the same run on one rank (computed by every rank in its own process), bit for bit.
fn dem_on_mpi_ranks() {
    use common::dem_ranks::{bed_3d, dem_case, dem_on_rank, pour_2d, state_bits};
    use grainflow::comm::local::LocalComm;
    let universe = mpi::initialize().expect("MPI initialises once");
    let comm = MpiComm::new(&universe);
    let case = dem_case::<2>(&pour_2d("hertz"));
    let steps = (1.0 / case.dt).ceil() as u64;
    let run = dem_on_rank(&comm, &case, steps).expect("the MPI ranks step");
    let bed = dem_case::<3>(&bed_3d("linear"));
    let bed_run = dem_on_rank(&comm, &bed, 100).expect("the MPI ranks step the bed");
    if comm.rank() == 0 {
        let one = LocalComm::run(1, |c| dem_on_rank(&c, &case, steps).unwrap()).remove(0).unwrap();
        let p = run.expect("rank 0 gathers the pour");
        assert_eq!(p.stats, one.stats, "the pour's statistics, every step");
        assert!(state_bits(&p.last) == state_bits(&one.last), "the pour's final state");
        println!("rank 0 of {}: the pour's {steps} steps as on one rank, {:?}", comm.size(), p.traffic);
        let one = LocalComm::run(1, |c| dem_on_rank(&c, &bed, 100).unwrap()).remove(0).unwrap();
        let b = bed_run.expect("rank 0 gathers the bed");
        assert_eq!(b.stats, one.stats, "the bed's statistics, every step");
        assert!(state_bits(&b.last) == state_bits(&one.last), "the bed's final state");
    } else {
        assert!(run.is_none() && bed_run.is_none());
    }
}

#[test]
fn soft_sphere_on_2_ranks() {
    if !launched("soft_sphere_on_2_ranks", 2) {
        dem_on_mpi_ranks();
    }
}

#[test]
fn soft_sphere_on_3_ranks() {
    if !launched("soft_sphere_on_3_ranks", 3) {
        dem_on_mpi_ranks();
    }
}

/// The soft-sphere step on a grid of MPI ranks (`dims2` for the pour, `dims3` for the bed;
/// their products the processes): each against one rank, bit for bit.
fn dem_on_mpi_grid(dims2: [usize; 2], dims3: [usize; 3]) {
    use common::dem_ranks::{bed_3d, dem_case, dem_grid, dem_on_grid, dem_on_rank, pour_2d, state_bits};
    use grainflow::comm::local::LocalComm;
    let universe = mpi::initialize().expect("MPI initialises once");
    let comm = MpiComm::new(&universe);
    let case = dem_case::<2>(&pour_2d("hertz"));
    let steps = (0.5 / case.dt).ceil() as u64;
    let run = dem_on_grid(&comm, &case, steps, dem_grid(&case, dims2)).expect("the MPI ranks step");
    let bed = dem_case::<3>(&bed_3d("linear"));
    let bed_run = dem_on_grid(&comm, &bed, 60, dem_grid(&bed, dims3)).expect("the MPI ranks step the bed");
    if comm.rank() == 0 {
        let one = LocalComm::run(1, |c| dem_on_rank(&c, &case, steps).unwrap()).remove(0).unwrap();
        let p = run.expect("rank 0 gathers the pour");
        assert_eq!(p.stats, one.stats, "the pour's statistics, every step");
        assert!(state_bits(&p.last) == state_bits(&one.last), "the pour's final state");
        let one = LocalComm::run(1, |c| dem_on_rank(&c, &bed, 60).unwrap()).remove(0).unwrap();
        let b = bed_run.expect("rank 0 gathers the bed");
        assert_eq!(b.stats, one.stats, "the bed's statistics, every step");
        assert!(state_bits(&b.last) == state_bits(&one.last), "the bed's final state");
        println!("rank 0 of {}: the pour on {dims2:?} and the bed on {dims3:?} as on one rank", comm.size());
    } else {
        assert!(run.is_none() && bed_run.is_none());
    }
}

#[test]
fn soft_sphere_on_a_2_by_1_grid() {
    if !launched("soft_sphere_on_a_2_by_1_grid", 2) {
        dem_on_mpi_grid([2, 1], [1, 2, 1]);
    }
}

#[test]
fn soft_sphere_on_a_2_by_2_grid() {
    if !launched("soft_sphere_on_a_2_by_2_grid", 4) {
        dem_on_mpi_grid([2, 2], [2, 1, 2]);
    }
}

/// The time-of-contact step on MPI ranks: the settler's bed (3D, 100 steps) and 2 τ of the pour,
/// each against the same run on one rank (computed by rank 0 in its own process), bit for bit.
fn toc_on_mpi_ranks() {
    use common::dem_ranks::state_bits;
    use common::toc_ranks::{toc_bed_3d, toc_case, toc_on_rank, toc_pour_2d, with_resting};
    use grainflow::comm::local::LocalComm;
    let universe = mpi::initialize().expect("MPI initialises once");
    let comm = MpiComm::new(&universe);
    let bed = toc_case::<3>(&toc_bed_3d());
    let (bed_run, traffic) = toc_on_rank(&comm, &bed, 100).expect("the MPI ranks step the bed");
    let pour = toc_case::<2>(&toc_pour_2d());
    let steps = (2.0 / pour.dt).ceil() as u64;
    let (pour_run, _) = toc_on_rank(&comm, &pour, steps).expect("the MPI ranks step the pour");
    let rest = toc_case::<3>(&with_resting(&toc_bed_3d()));
    let (rest_run, rest_traffic) = toc_on_rank(&comm, &rest, 100).expect("the MPI ranks step the resting bed");
    if comm.rank() == 0 {
        let one = LocalComm::run(1, |c| toc_on_rank(&c, &rest, 100).unwrap().0).remove(0).unwrap();
        let k = rest_run.expect("rank 0 gathers the resting bed");
        assert_eq!(k.stats, one.stats, "the bed's statistics with contact dynamics, every step");
        assert!(state_bits(&k.last) == state_bits(&one.last), "the bed's final state with contact dynamics");
        println!("rank 0 of {}: the bed with contact dynamics as on one rank, {rest_traffic:?}", comm.size());
        let one = LocalComm::run(1, |c| toc_on_rank(&c, &bed, 100).unwrap().0).remove(0).unwrap();
        let k = bed_run.expect("rank 0 gathers the bed");
        assert_eq!(k.stats, one.stats, "the bed's statistics, every step");
        assert!(state_bits(&k.last) == state_bits(&one.last), "the bed's final state");
        let one = LocalComm::run(1, |c| toc_on_rank(&c, &pour, steps).unwrap().0).remove(0).unwrap();
        let k = pour_run.expect("rank 0 gathers the pour");
        assert_eq!(k.stats, one.stats, "the pour's statistics, every step");
        assert!(state_bits(&k.last) == state_bits(&one.last), "the pour's final state");
        println!("rank 0 of {}: the bed's 100 and the pour's {steps} steps as on one rank, {traffic:?}", comm.size());
    } else {
        assert!(bed_run.is_none() && pour_run.is_none() && rest_run.is_none());
    }
}

#[test]
fn time_of_contact_on_2_ranks() {
    if !launched("time_of_contact_on_2_ranks", 2) {
        toc_on_mpi_ranks();
    }
}

#[test]
fn time_of_contact_on_3_ranks() {
    if !launched("time_of_contact_on_3_ranks", 3) {
        toc_on_mpi_ranks();
    }
}

/// `mpirun -n 2 grainflow run` of `text`: the files of `grainflow run --ranks 1`, bit for bit.
fn mpirun_leaves_the_files_of_one_rank(name: &str, text: &str) {
    let dir = common::tempdir(name);
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, text).unwrap();
    let exe = env!("CARGO_BIN_EXE_grainflow");
    let (one, two) = (dir.join("one"), dir.join("two"));
    let (code, _, err) =
        common::grainflow(&["run", scene.to_str().unwrap(), "--out", one.to_str().unwrap(), "--ranks", "1", "--quiet"]);
    assert_eq!(code, 0, "{err}");
    let launcher = std::env::var("GRAINFLOW_MPIRUN").unwrap_or_else(|_| "mpirun".into());
    let out = std::process::Command::new(&launcher)
        .args(["--allow-run-as-root", "--oversubscribe", "-n", "2", exe, "run"])
        .args([scene.to_str().unwrap(), "--out", two.to_str().unwrap(), "--quiet"])
        .output()
        .expect("mpirun starts");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for f in ["series.csv", "scene.toml", "grains.pvd"] {
        assert!(std::fs::read(one.join(f)).unwrap() == std::fs::read(two.join(f)).unwrap(), "{f} differs");
    }
    let names: Vec<_> = std::fs::read_dir(one.join("vtk")).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert!(names.len() > 2);
    for n in names {
        assert!(
            std::fs::read(one.join("vtk").join(&n)).unwrap() == std::fs::read(two.join("vtk").join(&n)).unwrap(),
            "{n:?}"
        );
    }
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(two.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["ranks"].as_u64(), Some(2));
}

/// A dry soft-sphere pour.
#[test]
fn grainflow_run_under_mpirun_leaves_the_files_of_one_rank() {
    if std::env::var_os(CHILD).is_some() {
        return;
    }
    let text = common::dem_ranks::pour_2d("linear").replace("[run]", "[output]\nvtk = true\n[run]");
    mpirun_leaves_the_files_of_one_rank("mpi_rank_run", &text);
}

/// The settler's soft spheres under the injected gas: the series' gas columns and the grid's
/// VTK files read the gas rank 0 assembled from both ranks' nodes.
#[test]
fn grainflow_run_under_gas_under_mpirun_leaves_the_files_of_one_rank() {
    if std::env::var_os(CHILD).is_some() {
        return;
    }
    let text = common::dem_ranks::dem_gas_bed()
        .replace("duration = 1.0", "duration = 0.3")
        .replace("output_every = 1.0", "output_every = 0.1");
    mpirun_leaves_the_files_of_one_rank("mpi_rank_run_gas", &format!("{text}\n[output]\nvtk = true\nbubbles = true\n"));
}

/// The settler's discs under the injected gas on the time-of-contact backend.
#[test]
fn time_of_contact_under_gas_under_mpirun_leaves_the_files_of_one_rank() {
    if std::env::var_os(CHILD).is_some() {
        return;
    }
    let text = common::dem_ranks::dem_gas_bed()
        .replace("backend = \"soft_sphere\"", "backend = \"time_of_contact\"")
        .replace("duration = 1.0", "duration = 0.3")
        .replace("output_every = 1.0", "output_every = 0.1");
    mpirun_leaves_the_files_of_one_rank("mpi_rank_run_toc", &format!("{text}\n[output]\nvtk = true\nbubbles = true\n"));
}

/// The same with resting contacts by contact dynamics and sleeping grains.
#[test]
fn contact_dynamics_under_gas_under_mpirun_leaves_the_files_of_one_rank() {
    if std::env::var_os(CHILD).is_some() {
        return;
    }
    let text = common::dem_ranks::dem_gas_bed()
        .replace(
            "backend = \"soft_sphere\"",
            "backend = \"time_of_contact\"\nresting = \"contact_dynamics\"\nsleep = true",
        )
        .replace("duration = 1.0", "duration = 0.3")
        .replace("output_every = 1.0", "output_every = 0.1");
    mpirun_leaves_the_files_of_one_rank(
        "mpi_rank_run_rest",
        &format!("{text}\n[output]\nvtk = true\nbubbles = true\n"),
    );
}

/// Soft spheres under gas on MPI ranks (the coupled step of `tests/ranks.rs`), against one rank.
fn dem_gas_on_mpi_ranks() {
    use common::dem_ranks::{dem_gas, dem_gas_on_rank, state_bits};
    use grainflow::comm::local::LocalComm;
    let universe = mpi::initialize().expect("MPI initialises once");
    let comm = MpiComm::new(&universe);
    let text = dem_gas(3, 36);
    let run = dem_gas_on_rank::<3>(&comm, &text, 30);
    if comm.rank() == 0 {
        let (k, k_its) = run.expect("rank 0 gathers");
        let (one, its) = LocalComm::run(1, |c| dem_gas_on_rank::<3>(&c, &text, 30)).remove(0).unwrap();
        assert_eq!((&one.stats, &its), (&k.stats, &k_its), "statistics and pressure iterations, every step");
        assert!(state_bits(&one.last) == state_bits(&k.last), "the final state");
        println!("rank 0 of {}: 30 coupled steps as on one rank", comm.size());
    } else {
        assert!(run.is_none());
    }
}

#[test]
fn soft_spheres_under_gas_on_2_ranks() {
    if !launched("soft_spheres_under_gas_on_2_ranks", 2) {
        dem_gas_on_mpi_ranks();
    }
}

/// `mpirun -n 2 grainflow resume` of a run checkpointed on 3 ranks (as threads): the files of
/// the uninterrupted run on one rank.
#[test]
fn a_checkpoint_of_three_ranks_resumes_under_mpirun_with_the_files_of_the_uninterrupted_run() {
    if std::env::var_os(CHILD).is_some() {
        return;
    }
    let dir = common::tempdir("mpi_rank_resume");
    let text = common::dem_ranks::dem_gas_bed()
        .replace("duration = 1.0", "duration = 0.3")
        .replace("output_every = 1.0", "output_every = 0.1");
    let (whole, half) = (dir.join("whole.toml"), dir.join("half.toml"));
    std::fs::write(&whole, format!("{text}\n[output]\nvtk = true\n")).unwrap();
    std::fs::write(&half, format!("{}\n[output]\nvtk = true\n", text.replace("duration = 0.3", "duration = 0.2")))
        .unwrap();
    let (one, split) = (dir.join("one"), dir.join("split"));
    for (scene, out, k) in [(&whole, &one, "1"), (&half, &split, "3")] {
        let (code, _, err) = common::grainflow(&[
            "run",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--ranks",
            k,
            "--checkpoint-every",
            "0.1",
            "--quiet",
        ]);
        assert_eq!(code, 0, "{err}");
    }
    let p = split.join("scene.toml");
    std::fs::write(&p, std::fs::read_to_string(&p).unwrap().replace("duration = 0.2", "duration = 0.3")).unwrap();
    let launcher = std::env::var("GRAINFLOW_MPIRUN").unwrap_or_else(|_| "mpirun".into());
    let out = std::process::Command::new(&launcher)
        .args(["--allow-run-as-root", "--oversubscribe", "-n", "2", env!("CARGO_BIN_EXE_grainflow"), "resume"])
        .args([split.to_str().unwrap(), "--quiet"])
        .output()
        .expect("mpirun starts");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let mut names: Vec<_> = std::fs::read_dir(one.join("vtk")).unwrap().map(|e| e.unwrap().file_name()).collect();
    names.sort();
    assert!(names.len() > 4);
    for f in ["series.csv", "grains.pvd", "grid.pvd"]
        .map(std::path::PathBuf::from)
        .into_iter()
        .chain(names.iter().map(|n| std::path::Path::new("vtk").join(n)))
    {
        assert!(std::fs::read(one.join(&f)).unwrap() == std::fs::read(split.join(&f)).unwrap(), "{f:?} differs");
    }
}

/// `mpirun -n 2 grainflow run --from` a one-process run with a changed key: a new run from its
/// grains with the files of `--ranks 1 --from`, and the line that says so printed once, not
/// once per process.
#[test]
fn a_new_run_from_a_checkpoint_under_mpirun_has_the_files_of_one_rank_and_says_so_once() {
    if std::env::var_os(CHILD).is_some() {
        return;
    }
    let dir = common::tempdir("mpi_rank_from");
    let scene = dir.join("pour.toml");
    std::fs::write(&scene, common::dem_ranks::pour_2d("linear")).unwrap();
    let s = |p: &std::path::Path| p.to_str().unwrap().to_owned();
    let (first, one, two) = (dir.join("first"), dir.join("one"), dir.join("two"));
    let (code, _, err) =
        common::grainflow(&["run", &s(&scene), "--out", &s(&first), "--quiet", "--checkpoint-every", "1.0"]);
    assert_eq!(code, 0, "{err}");
    let from = ["--from", &s(&first), "--set", "collisions.restitution=0.5", "--quiet"];
    let (code, _, err) =
        common::grainflow(&[&["run", &s(&scene), "--out", &s(&one), "--ranks", "1"][..], &from].concat());
    assert_eq!(code, 0, "{err}");
    let said = "differs from the checkpoint's";
    assert_eq!(err.matches(said).count(), 1, "{err}");
    let launcher = std::env::var("GRAINFLOW_MPIRUN").unwrap_or_else(|_| "mpirun".into());
    let out = std::process::Command::new(&launcher)
        .args(["--allow-run-as-root", "--oversubscribe", "-n", "2", env!("CARGO_BIN_EXE_grainflow"), "run"])
        .args([s(&scene), "--out".into(), s(&two)])
        .args(from)
        .output()
        .expect("mpirun starts");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert_eq!(err.matches(said).count(), 1, "printed once under mpirun -n 2:\n{err}");
    assert!(std::fs::read(one.join("series.csv")).unwrap() == std::fs::read(two.join("series.csv")).unwrap());
}
