//! Ranks on boxes cut along several axes (`grainflow::comm::RankGrid`, `docs/model.md` §16,
//! "Boxes"), on the states users run — the packer's pour and the settler's bed — split over
//! grids of 2–6 ranks run as threads ([`LocalComm`]):
//! - the exchanges along a one-process trajectory: each rank owns exactly the grains of its
//!   box, with the run's bits, and holds as ghosts exactly the other ranks' grains within the
//!   range of its box, the corners' included (they come through the face neighbours);
//! - a grain crossing a corner migrates to its diagonal neighbour with its payload in one
//!   exchange, and one that jumps a box is refused on every rank;
//! - the soft-sphere step: every step's statistics (the floor's impulse too, split among the
//!   lowest boxes) and the final state are those of one rank, bit for bit.

mod common;

use common::dem_ranks::{DemCase, assert_same_run, bed_3d, dem_case, dem_grid, dem_on_grid, dem_on_rank, pour_2d};
use common::ranks::{POUR_2D, check_exchanges_on, grid, trajectory};
use grainflow::comm::exchange::{self, Exchange, Local, centre};
use grainflow::comm::local::LocalComm;
use grainflow::comm::{Comm, CommError};
use grainflow::space::Vector;

/// The pour's box (`POUR_2D`).
fn pour_box() -> Vector<2> {
    Vector::<2>::new(12.0, 16.0)
}

#[test]
fn a_pour_migrates_through_the_boxes_and_the_corner_ghosts_arrive_2d() {
    let (states, _, range) = trajectory::<2>(POUR_2D, 0.01, 1.5);
    for dims in [[2, 1], [2, 2], [3, 2]] {
        let g = grid(&states, &pour_box(), dims);
        let out = LocalComm::run(g.ranks(), |c| check_exchanges_on(&c, &states, &g, range));
        let moved: usize = out.iter().map(|o| o.0[0] + o.0[1]).sum();
        assert!(moved > 0 && out.iter().all(|o| o.1 > 0), "{dims:?}: grains migrate, every rank has ghosts: {out:?}");
        if dims == [2, 2] {
            // the checks above covered corners: rank 0 holds ghosts of rank 3, its diagonal
            let (x, z) = (g.bounds(0, 0), g.bounds(0, 1));
            let corner: usize = states
                .iter()
                .map(|s| {
                    (0..s.len())
                        .filter(|&k| g.owner(&s.pos[k]) == 3 && s.pos[k][0] < x.1 + range && s.pos[k][1] < z.1 + range)
                        .count()
                })
                .sum();
            assert!(corner > 0, "grains of rank 3 within range of rank 0's corner");
        }
    }
}

#[test]
fn a_grain_crosses_a_corner_in_one_exchange_and_one_that_jumps_a_box_is_refused() {
    let (states, _, range) = trajectory::<2>(POUR_2D, 0.01, 0.0);
    let g = grid(&states, &pour_box(), [2, 2]);
    // rank 3's first grain moved into the middle of rank 0's box, carrying its id as payload
    let (x, z) = (g.bounds(0, 0), g.bounds(0, 1));
    let inside = Vector::<2>::new(0.5 * (x.0 + x.1), 0.5 * (z.0 + z.1));
    let out = LocalComm::run(4, |comm| {
        let mut local = Local::scatter(&states[0], &g, comm.rank(), &centre);
        let mut x = Exchange::default();
        let moved = (comm.rank() == 3).then(|| {
            local.grains.pos[0] = inside;
            local.grains.id[0]
        });
        let pack = |g: &grainflow::grains::Grains<2>, i: usize, out: &mut Vec<u8>| out.extend(g.id[i].to_le_bytes());
        exchange::migrate(&comm, &g, &mut local, &centre, &mut x, pack).expect("a corner is one box per axis");
        let held: Vec<u32> = local.grains.id[..local.owned].to_vec();
        (moved, held, x.arrived().to_vec())
    });
    let id = out[3].0.expect("rank 3 moved a grain");
    assert!(out[0].1.contains(&id) && !out[3].1.contains(&id), "the grain is rank 0's now");
    assert!(out[0].1.windows(2).all(|w| w[0] < w[1]), "ascending id");
    assert_eq!(out[0].2, id.to_le_bytes(), "its payload came with it");
    assert!(out[1].2.is_empty() && out[2].2.is_empty(), "and passed through rank 1 or 2 on the way");
    // on a 3 × 1 grid, a grain of the first column moved into the last is refused on every rank
    let g = grid(&states, &pour_box(), [3, 1]);
    let errors = LocalComm::run(3, |comm| {
        let mut local = Local::scatter(&states[0], &g, comm.rank(), &centre);
        let mut x = Exchange::default();
        exchange::ghosts(&comm, &g, &mut local, range, &centre, &mut x).unwrap();
        if comm.rank() == 0 {
            local.grains.pos[0][0] = 11.5;
        }
        exchange::migrate(&comm, &g, &mut local, &centre, &mut x, |_, _, _| {}).unwrap_err()
    });
    assert!(matches!(errors[0], CommError::TooFar { from: 0, to: 2, .. }), "{}", errors[0]);
    assert!(errors[1..].iter().all(|e| matches!(e, CommError::Elsewhere { .. })), "{errors:?}");
}

/// `steps` steps of `case` on one rank and on each grid of `grids`: the same statistics every
/// step (contacts, largest overlap, floor impulse, sub-steps, as bits) and the same final state.
/// Returns the one-rank run's floor impulse over the steps.
fn dem_same_on_grids<const D: usize>(case: &DemCase<D>, steps: u64, grids: &[[usize; D]]) -> f64 {
    let one = LocalComm::run(1, |c| dem_on_rank(&c, case, steps).expect("one rank steps")).remove(0).unwrap();
    for dims in grids {
        let g = dem_grid(case, *dims);
        let mut out = LocalComm::run(g.ranks(), |c| dem_on_grid(&c, case, steps, g.clone()).expect("the ranks step"));
        let k = out.remove(0).unwrap();
        assert_same_run(&one, &k, case.all.len(), &format!("{dims:?}"));
        assert!(k.traffic.ghosts_sent.iter().sum::<usize>() > 0, "{dims:?}: {:?}", k.traffic);
    }
    one.stats.iter().map(|s| f64::from_bits(s[2])).sum()
}

#[test]
fn a_soft_sphere_pour_on_boxes_is_the_same_as_on_one_rank_2d() {
    for law in ["linear", "hertz"] {
        let case = dem_case::<2>(&pour_2d(law));
        let steps = (1.0 / case.dt).ceil() as u64;
        let floor = dem_same_on_grids(&case, steps, &[[2, 1], [2, 2], [3, 1]]);
        assert!(floor > 0.0, "{law}: the pour lands on the floor");
    }
}

#[test]
fn the_settlers_soft_sphere_bed_on_boxes_is_the_same_as_on_one_rank_3d() {
    for law in ["linear", "hertz"] {
        let case = dem_case::<3>(&bed_3d(law));
        // on 2 × 2 × 1 every rank owns grains on the floor: its impulse is summed over four ranks
        let g = dem_grid(&case, [2, 2, 1]);
        let mut on_floor: Vec<usize> = (0..case.all.len())
            .filter(|&i| case.all.pos[i][2] < 1.01 * case.all.radius[i])
            .map(|i| g.owner(&case.all.pos[i]))
            .collect();
        on_floor.sort_unstable();
        on_floor.dedup();
        assert_eq!(on_floor, [0, 1, 2, 3], "{law}: each rank's box holds grains on the floor");
        let floor = dem_same_on_grids(&case, 200, &[[2, 2, 1], [1, 2, 2], [2, 1, 2]]);
        // the floor carries the bed: its impulse over 200 steps is of the order of m g t (less
        // while the bed, started without contact forces, settles onto its contacts)
        let weight: f64 = case.all.mass.iter().sum::<f64>() * case.gravity * 200.0 * case.dt;
        assert!(
            floor > 0.5 * weight && floor < 1.5 * weight,
            "{law}: floor impulse {floor} against the weight's {weight}"
        );
    }
}

#[test]
fn a_periodic_axis_is_refused_where_the_grid_cuts_it() {
    let mut case = dem_case::<2>(&pour_2d("linear"));
    case.domain.periodic[0] = true;
    let cut = dem_grid(&case, [2, 1]);
    let err = LocalComm::run(2, |c| dem_on_grid(&c, &case, 1, cut.clone()).map(|_| ()).unwrap_err().to_string());
    assert!(err.iter().all(|e| e.contains("a periodic axis cut by the rank grid")), "{err:?}");
    // cut along the other axis only, the periodic one stays whole on each rank: it runs
    let slabs = dem_grid(&case, [1, 2]);
    let ok = LocalComm::run(2, |c| dem_on_grid(&c, &case, 5, slabs.clone()).map(|_| ()));
    assert!(ok.iter().all(Result::is_ok), "{ok:?}");
}

/// The pour of [`pour_2d`] (Hertz), 1 τ, outputs every 0.25 τ with VTK files.
fn pour_scene() -> String {
    let text = pour_2d("hertz").replace("output_every = 1.0", "output_every = 0.25");
    format!("name = \"pour_boxes\"\n{text}\n[output]\nvtk = true\n")
}

#[test]
fn grainflow_run_on_a_rank_grid_leaves_the_files_of_one_rank() {
    let dir = common::tempdir("rank_boxes_run");
    let scene = dir.join("pour.toml");
    std::fs::write(&scene, pour_scene()).unwrap();
    let run = |name: &str, args: &[&str]| {
        let out = dir.join(name);
        let mut all = vec!["run", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"];
        all.extend_from_slice(args);
        let (code, _, err) = common::grainflow(&all);
        assert_eq!(code, 0, "{args:?}: {err}");
        out
    };
    let one = run("k1", &["--ranks", "1"]);
    // the pour fills its 12 × 16 box: `auto` picks 2 × 2 for 4 ranks, 1 × 3 for 3 (the grid
    // and each rank's place on it are in summary.json's rank_timing)
    for (name, args, dims) in [
        ("g2x2", ["--ranks", "4", "--rank-grid", "2x2"], [2, 2]),
        ("auto4", ["--ranks", "4", "--rank-grid", "auto"], [2, 2]),
        ("auto3", ["--ranks", "3", "--rank-grid", "auto"], [1, 3]),
    ] {
        let grid = run(name, &args);
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(grid.join("summary.json")).unwrap()).unwrap();
        let timing = s["rank_timing"].as_array().expect("rank_timing");
        assert!(timing.iter().all(|r| r["grid"] == serde_json::json!(dims)), "{args:?}: {timing:?}");
        // rank 1 is the second along the vertical, the fastest axis, on both grids
        assert_eq!(timing[1]["coords"], serde_json::json!([0, 1]));
        let (a, b) = (common::files(&one), common::files(&grid));
        assert_eq!(a.iter().map(|f| &f.0).collect::<Vec<_>>(), b.iter().map(|f| &f.0).collect::<Vec<_>>());
        assert!(a.iter().any(|f| f.0.starts_with("vtk/")), "VTK files");
        for ((file, x), (_, y)) in a.iter().zip(&b) {
            assert!(x == y, "{file} differs between 1 rank and {args:?}");
        }
        assert_eq!(
            common::summary(&one),
            common::summary(&grid),
            "{args:?}: summary.json but for wall times and ranks"
        );
    }
}

/// A run checkpointed on a 2 × 2 grid continues on other grids, `grainflow resume --ranks K
/// --rank-grid G`, and a new run starts from its state on a grid, `run --from`: each leaves the
/// files of the same run on one rank.
#[test]
fn a_run_on_boxes_resumes_and_starts_again_on_other_grids() {
    let dir = common::tempdir("rank_boxes_resume");
    let (whole, half) = (dir.join("pour.toml"), dir.join("half.toml"));
    std::fs::write(&whole, pour_scene()).unwrap();
    std::fs::write(&half, pour_scene().replace("duration = 1.0", "duration = 0.5")).unwrap();
    let grainflow = |args: &[&str]| {
        let (code, _, err) = common::grainflow(args);
        assert_eq!(code, 0, "{args:?}: {err}");
    };
    let path = |p: &std::path::Path| p.to_str().unwrap().to_string();
    let run = |scene: &std::path::Path, name: &str, args: &[&str]| {
        let out = dir.join(name);
        let mut all = vec!["run".to_string(), path(scene), "--out".into(), path(&out), "--quiet".into()];
        all.extend(args.iter().map(|a| a.to_string()));
        grainflow(&all.iter().map(String::as_str).collect::<Vec<_>>());
        out
    };
    // (a checkpoint's header names the ranks that wrote it)
    let files =
        |d: &std::path::Path| common::files(d).into_iter().filter(|f| f.0 != "checkpoint.bin").collect::<Vec<_>>();
    let same = |a: &std::path::Path, b: &std::path::Path, what: &str| {
        let (x, y) = (files(a), files(b));
        assert_eq!(x.iter().map(|f| &f.0).collect::<Vec<_>>(), y.iter().map(|f| &f.0).collect::<Vec<_>>(), "{what}");
        for ((file, u), (_, v)) in x.iter().zip(&y) {
            assert!(u == v, "{what}: {file} differs from one rank's");
        }
        assert_eq!(common::summary(a), common::summary(b), "{what}: summary.json");
    };
    let one = run(&whole, "one", &["--ranks", "1", "--checkpoint-every", "0.25"]);
    let first = run(&half, "first", &["--ranks", "4", "--rank-grid", "2x2", "--checkpoint-every", "0.25"]);
    // the first half, extended to the whole run and continued on 2 × 1 and on auto's 1 × 3
    for (name, ranks, grid, dims) in [("on2x1", "2", "2x1", [2, 1]), ("auto3", "3", "auto", [1, 3])] {
        let to = dir.join(name);
        std::fs::create_dir_all(&to).unwrap();
        for f in common::files(&first).iter().map(|f| f.0.clone()).chain(["summary.json".into()]) {
            std::fs::create_dir_all(to.join(&f).parent().unwrap()).unwrap();
            std::fs::copy(first.join(&f), to.join(&f)).unwrap();
        }
        let scene = std::fs::read_to_string(to.join("scene.toml")).unwrap();
        std::fs::write(to.join("scene.toml"), scene.replace("duration = 0.5", "duration = 1.0")).unwrap();
        grainflow(&["resume", &path(&to), "--ranks", ranks, "--rank-grid", grid, "--quiet"]);
        same(&one, &to, &format!("resumed on {grid}"));
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(to.join("summary.json")).unwrap()).unwrap();
        let timing = s["rank_timing"].as_array().expect("rank_timing");
        assert!(timing.iter().all(|r| r["grid"] == serde_json::json!(dims)), "{grid}: {timing:?}");
    }
    // a new run (another restitution) from the first half's state, on one rank and on 2 × 2
    let from = ["--from", &path(&first), "--set", "collisions.restitution=0.6"];
    let a = run(&whole, "from1", &[&from[..], &["--ranks", "1"]].concat());
    let b = run(&whole, "from2x2", &[&from[..], &["--ranks", "4", "--rank-grid", "2x2"]].concat());
    same(&a, &b, "--from on 2 × 2");
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(b.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["rank_timing"][3]["grid"], serde_json::json!([2, 2]), "{s}");
    // in one process a grid is refused, and the run left as it was
    let before = common::files(&first);
    let (code, _, err) = common::grainflow(&["resume", &path(&first), "--rank-grid", "2x2", "--quiet"]);
    assert!(code == 2 && err.contains("--rank-grid = 2x2") && !err.contains("panicked"), "{code}: {err}");
    assert!(before == common::files(&first), "a refused resume changed the run");
}

#[test]
fn a_rank_grid_that_does_not_fit_is_refused_before_anything_is_written() {
    let dir = common::tempdir("rank_boxes_refused");
    let pour = pour_scene();
    let gas = common::dem_ranks::dem_gas_bed();
    let toc = common::ranks::POUR_2D.replace("soft_sphere", "time_of_contact");
    let cases: [(&str, &[&str], &str); 9] = [
        (&pour, &["--ranks", "30"], "--ranks = 30: ranks: 30 ranks cannot split 16 lattice cell layers"),
        (&pour, &["--ranks", "4", "--rank-grid", "2x3"], "its product must be the number of ranks, 4"),
        (&pour, &["--ranks", "4", "--rank-grid", "2x2x1"], "a 2D scene takes 2 numbers"),
        (&pour, &["--ranks", "4", "--rank-grid", "2xa"], "--rank-grid = 2xa: give the ranks along each axis"),
        (&pour, &["--ranks", "4", "--rank-grid", "2xa"], "or auto"),
        (&pour, &["--rank-grid", "2x2"], "--rank-grid = 2x2: a grid of ranks is for a run across ranks"),
        (&pour, &["--ranks", "30", "--rank-grid", "15x2"], "15 ranks cannot split 12 lattice cell layers"),
        (&gas, &["--ranks", "2", "--rank-grid", "2x1"], "--rank-grid = 2x1: boxes cut across the horizontal"),
        (&toc, &["--ranks", "2", "--rank-grid", "2x1"], "the dry soft-sphere step only"),
    ];
    for (k, (text, args, key)) in cases.iter().enumerate() {
        common::assert_refused(&dir, k, text, args, key);
    }
}
