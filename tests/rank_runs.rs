//! `grainflow run --ranks K` (`output::ranked`): a dry soft-sphere pour through the slab faces
//! and the settler's bed under gas leave the same files on 1 and 3 ranks — `series.csv`, every
//! VTK file, the frames, the bubble log and `summary.json` but for its wall times and rank count;
//! a run checkpointed on 3 ranks and resumed on 2 leaves the files of the uninterrupted run; and
//! what a rank run cannot do yet is refused before anything is written (exit status 2, the key
//! named).

mod common;

use common::{files, grainflow, summary, tempdir};

/// The collision backends a rank run steps (`contact_dynamics`: the time of contact with
/// resting contacts by contact dynamics; `sleeping`: and sleeping grains, as the shipped dense
/// scenes run).
const BACKENDS: [&str; 4] = ["soft_sphere", "time_of_contact", "contact_dynamics", "sleeping"];

/// The `[collisions]` lines of a backend of [`BACKENDS`].
fn backend_lines(backend: &str) -> String {
    match backend {
        "contact_dynamics" => "backend = \"time_of_contact\"\nresting = \"contact_dynamics\"".into(),
        "sleeping" => "backend = \"time_of_contact\"\nresting = \"contact_dynamics\"\nsleep = true".into(),
        b => format!("backend = \"{b}\""),
    }
}

/// The pour of 400 discs from the packer (soft spheres: Hertz), 2 τ, outputs every 0.25 τ with
/// VTK files.
fn pour_with(backend: &str) -> String {
    let text = match backend {
        "soft_sphere" => common::dem_ranks::pour_2d("hertz"),
        b => common::ranks::POUR_2D.replace("backend = \"soft_sphere\"", &backend_lines(b)),
    };
    let text = text.replace("duration = 1.0", "duration = 2.0").replace("output_every = 1.0", "output_every = 0.25");
    format!("name = \"pour_ranks\"\n{text}\n[output]\nvtk = true\n")
}

fn pour() -> String {
    pour_with("soft_sphere")
}

/// The time-of-contact pour with `line` added to its `[collisions]`.
fn toc_with(line: &str) -> String {
    let b = "backend = \"time_of_contact\"";
    pour_with("time_of_contact").replace(b, &format!("{b}\n{line}"))
}

#[test]
fn a_rank_run_leaves_the_same_files_on_one_and_three_ranks() {
    for backend in BACKENDS {
        pour_on_one_and_three_ranks(backend);
    }
}

fn pour_on_one_and_three_ranks(backend: &str) {
    let dir = tempdir(&format!("rank_runs_same_{backend}"));
    let scene = dir.join("pour.toml");
    std::fs::write(&scene, pour_with(backend)).unwrap();
    let mut runs = Vec::new();
    for k in [1, 3] {
        let out = dir.join(format!("k{k}"));
        let s = run_ranks(&scene, &out, k, &[]);
        assert_eq!((s["ranks"].as_u64(), s["status"].as_str()), (Some(k as u64), Some("completed")), "--ranks {k}");
        runs.push(out);
    }
    let (a, b) = (files(&runs[0]), files(&runs[1]));
    assert_eq!(
        a.iter().map(|f| &f.0).collect::<Vec<_>>(),
        b.iter().map(|f| &f.0).collect::<Vec<_>>(),
        "the same files"
    );
    assert!(a.iter().any(|f| f.0.starts_with("vtk/")) && a.len() > 10, "VTK files and frames: {}", a.len());
    for ((name, x), (_, y)) in a.iter().zip(&b) {
        assert!(x == y, "{backend}: {name} differs between 1 and 3 ranks");
    }
    assert_eq!(summary(&runs[0]), summary(&runs[1]), "{backend}: summary.json but for wall times and ranks");
    // the pour fell and made contacts (or collisions)
    let series = String::from_utf8(a.iter().find(|f| f.0 == "series.csv").unwrap().1.clone()).unwrap();
    let contacts: u64 = series.lines().skip(2).map(|l| l.split(',').nth(4).unwrap().parse::<u64>().unwrap()).sum();
    assert!(contacts > 0, "{series}");
}

#[test]
fn what_a_rank_run_cannot_do_is_refused_before_anything_is_written() {
    let dir = tempdir("rank_runs_refused");
    let pour = pour();
    let cases = [
        (
            pour.replace("law = \"hertz\"", "law = \"hertz\"\nfriction = 0.5"),
            vec!["--ranks", "2"],
            "collisions.friction",
        ),
        (pour.clone(), vec!["--ranks", "0"], "--ranks = 0"),
        (pour.clone(), vec!["--ranks", "2", "--from", "elsewhere"], "--from elsewhere"),
    ];
    for (k, (text, args, key)) in cases.iter().enumerate() {
        common::assert_refused(&dir, k, text, args, key);
    }
}

#[test]
fn a_rank_run_starts_from_another_runs_grains() {
    let dir = tempdir("rank_runs_from");
    let scene = dir.join("pour.toml");
    std::fs::write(&scene, toc_with("resting = \"contact_dynamics\"")).unwrap();
    // the pour in one process, its state at the end in a checkpoint
    let first = dir.join("first");
    let (code, _, err) = grainflow(&[
        "run",
        scene.to_str().unwrap(),
        "--out",
        first.to_str().unwrap(),
        "--quiet",
        "--checkpoint-every",
        "2.0",
    ]);
    assert_eq!(code, 0, "{err}");
    // another restitution from its grains: a new run from t = 0, the same files on 1 and 3 ranks
    let (a, b) = (dir.join("k1"), dir.join("k3"));
    let from = ["--from", first.to_str().unwrap(), "--set", "collisions.restitution=0.5"];
    for (out, k) in [(&a, 1), (&b, 3)] {
        let s = run_ranks(&scene, out, k, &from);
        assert_eq!(s["status"].as_str(), Some("completed"), "--ranks {k}");
    }
    let (fa, fb) = (files(&a), files(&b));
    assert_eq!(fa.iter().map(|f| &f.0).collect::<Vec<_>>(), fb.iter().map(|f| &f.0).collect::<Vec<_>>());
    for ((name, x), (_, y)) in fa.iter().zip(&fb) {
        assert!(x == y, "--from: {name} differs between 1 and 3 ranks");
    }
    assert_eq!(summary(&a), summary(&b), "--from: summary.json but for wall times and ranks");
    // it starts from the first run's last state: the potential energy at t = 0 is its last
    let pe = |dir: &std::path::Path, row: usize| -> String {
        let series = std::fs::read_to_string(dir.join("series.csv")).unwrap();
        let lines: Vec<&str> = series.lines().collect();
        let line = if row == usize::MAX { lines[lines.len() - 1] } else { lines[row] };
        line.split(',').nth(2).unwrap().to_string()
    };
    assert_eq!(pe(&a, 1), pe(&first, usize::MAX), "the new run starts from the first run's grains");
    // the checkpoint's own scene would continue its state: refused on ranks, nothing written
    let same = dir.join("same");
    let (code, _, err) = grainflow(&[
        "run",
        scene.to_str().unwrap(),
        "--out",
        same.to_str().unwrap(),
        "--quiet",
        "--ranks",
        "2",
        "--from",
        first.to_str().unwrap(),
    ]);
    assert!(code == 2 && err.contains("resume") && !err.contains("panicked"), "{code}: {err}");
    assert!(!same.join("series.csv").exists(), "nothing written");
}

/// A small fluidized bed of soft spheres: 900 grains from the settler under a closed top, gas
/// injected at the bottom row and removed at the top, the implicit pressure step with the
/// block preconditioner on blocks of 64 nodes; outputs every 0.1 τ with VTK files and the
/// bubble log.
fn bed_under_gas() -> String {
    bed_under_gas_with("soft_sphere")
}

/// [`bed_under_gas`] on `backend` (see [`BACKENDS`]).
fn bed_under_gas_with(backend: &str) -> String {
    let text = common::dem_ranks::dem_gas_bed()
        .replace("backend = \"soft_sphere\"", &backend_lines(backend))
        .replace("duration = 1.0", "duration = 0.6")
        .replace("output_every = 1.0", "output_every = 0.1");
    format!("name = \"bed_ranks\"\n{text}\n[output]\nvtk = true\nbubbles = true\n")
}

/// `grainflow run SCENE --out OUT --ranks K --quiet EXTRA…`, required to succeed: its summary.
fn run_ranks(scene: &std::path::Path, out: &std::path::Path, k: usize, extra: &[&str]) -> serde_json::Value {
    let k_text = k.to_string();
    let mut args = vec!["run", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--ranks", &k_text, "--quiet"];
    args.extend_from_slice(extra);
    let (code, _, err) = grainflow(&args);
    assert_eq!(code, 0, "--ranks {k} {extra:?}: {err}");
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn a_rank_run_under_gas_leaves_the_same_files_on_one_and_three_ranks() {
    for backend in BACKENDS {
        bed_under_gas_on_one_and_three_ranks(backend);
    }
}

fn bed_under_gas_on_one_and_three_ranks(backend: &str) {
    let dir = tempdir(&format!("rank_runs_gas_{backend}"));
    let scene = dir.join("bed.toml");
    std::fs::write(&scene, bed_under_gas_with(backend)).unwrap();
    let runs: Vec<_> = [1, 3].iter().map(|&k| (dir.join(format!("k{k}")), k)).collect();
    for (out, k) in &runs {
        let s = run_ranks(&scene, out, *k, &[]);
        assert_eq!((s["ranks"].as_u64(), s["status"].as_str()), (Some(*k as u64), Some("completed")), "--ranks {k}");
    }
    let (a, b) = (files(&runs[0].0), files(&runs[1].0));
    assert_eq!(a.iter().map(|f| &f.0).collect::<Vec<_>>(), b.iter().map(|f| &f.0).collect::<Vec<_>>());
    // the grid's VTK pieces (P and the node fields rank 0 assembled) and the grains'
    let grids = a.iter().filter(|f| f.0.starts_with("vtk/") && f.0.ends_with(".vti")).count();
    assert_eq!(grids, 7, "a grid file per output: {:?}", a.iter().map(|f| &f.0).collect::<Vec<_>>());
    for ((name, x), (_, y)) in a.iter().zip(&b) {
        assert!(x == y, "{backend}: {name} differs between 1 and 3 ranks");
    }
    assert_eq!(summary(&runs[0].0), summary(&runs[1].0), "{backend}: summary.json but for wall times and ranks");
    // the gas acted: a pressure under the bed, the ledger closed, the pressure step iterated
    let series = String::from_utf8(a.iter().find(|f| f.0 == "series.csv").unwrap().1.clone()).unwrap();
    let header: Vec<&str> = series.lines().next().unwrap().trim_start_matches('#').split(',').collect();
    let col = |name: &str| header.iter().position(|h| h.trim() == name).unwrap_or_else(|| panic!("{name}: {header:?}"));
    let last: Vec<f64> = series.lines().last().unwrap().split(',').map(|v| v.parse().unwrap()).collect();
    assert!(last[col("pressure_max")] > 1e-3, "the injected gas raised the pressure: {series}");
    assert!(last[col("pressure_iterations")] >= 1.0, "{series}");
    assert!(last[col("gas_balance_residual")].abs() < 1e-9 * last[col("gas_injected")].max(1.0), "{series}");
    // and a bubble formed, found in the solid fraction rank 0 assembled
    assert!(last[col("bubbles")] >= 1.0, "{series}");
    let log = String::from_utf8(a.iter().find(|f| f.0 == "bubbles.csv").unwrap().1.clone()).unwrap();
    assert!(log.lines().count() > 1, "{log}");
    // the time of contact's rank order is another sweep order of the paper's rule than one
    // process's: the same flow, the kinetic energy within 10⁻³ at every output
    if backend != "soft_sphere" {
        let one = dir.join("one");
        let (code, _, err) = grainflow(&["run", scene.to_str().unwrap(), "--out", one.to_str().unwrap(), "--quiet"]);
        assert_eq!(code, 0, "{err}");
        let other = std::fs::read_to_string(one.join("series.csv")).unwrap();
        let ke = col("kinetic_energy");
        for (x, y) in series.lines().skip(2).zip(other.lines().skip(2)) {
            let (x, y): (f64, f64) =
                (x.split(',').nth(ke).unwrap().parse().unwrap(), y.split(',').nth(ke).unwrap().parse().unwrap());
            assert!((x - y).abs() <= 1e-3 * y, "kinetic energy {x} on ranks against {y} in one process");
        }
    }
}

#[test]
fn a_gas_the_ranks_cannot_step_is_refused_before_anything_is_written() {
    let dir = tempdir("rank_runs_gas_refused");
    let bed = bed_under_gas();
    let cases = [
        (bed.replace("preconditioner = \"block_mic0\"", "preconditioner = \"mic0\""), "gas.preconditioner = \"mic0\""),
        (bed.replace("solver = \"implicit\"", "solver = \"explicit\""), "gas.solver = \"explicit\""),
        (bed.replace("block_nodes = 64", "block_nodes = 100000"), "gas.block_nodes = 100000"),
    ];
    for (k, (text, key)) in cases.iter().enumerate() {
        let scene = dir.join(format!("s{k}.toml"));
        std::fs::write(&scene, text).unwrap();
        let out = dir.join(format!("out{k}"));
        let (code, _, err) =
            grainflow(&["run", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet", "--ranks", "2"]);
        assert_eq!(code, 2, "{key}: {err}");
        assert!(err.contains(key) && !err.contains("panicked"), "{key}: {err}");
        assert!(!out.join("series.csv").exists(), "{key}: nothing written");
    }
}

/// Every file of `dir` but the checkpoint (its header names the ranks that wrote it) and
/// `summary.json`, with `summary.json` but for its volatile fields.
fn run_files(dir: &std::path::Path) -> (Vec<(String, Vec<u8>)>, serde_json::Value) {
    (files(dir).into_iter().filter(|f| f.0 != "checkpoint.bin").collect(), summary(dir))
}

#[test]
fn a_rank_run_checkpointed_on_three_ranks_resumes_on_two_with_the_files_of_the_uninterrupted_run() {
    for backend in BACKENDS {
        resumed_on_two(backend);
    }
}

fn resumed_on_two(backend: &str) {
    let dir = tempdir(&format!("rank_runs_resume_{backend}"));
    let scene = dir.join("bed.toml");
    std::fs::write(&scene, bed_under_gas_with(backend)).unwrap();
    let half = dir.join("half.toml");
    std::fs::write(&half, bed_under_gas_with(backend).replace("duration = 0.6", "duration = 0.3")).unwrap();
    // the whole run on one rank, checkpoints every 0.1 τ
    let whole = dir.join("whole");
    let every = ["--checkpoint-every", "0.1"];
    run_ranks(&scene, &whole, 1, &every);
    // half of it on three ranks, extended and resumed on two
    let split = dir.join("split");
    run_ranks(&half, &split, 3, &every);
    let text = std::fs::read_to_string(split.join("scene.toml")).unwrap();
    std::fs::write(split.join("scene.toml"), text.replace("duration = 0.3", "duration = 0.6")).unwrap();
    let (code, _, err) = grainflow(&["resume", split.to_str().unwrap(), "--ranks", "2", "--quiet"]);
    assert_eq!(code, 0, "{err}");
    let (a, mut sa) = run_files(&whole);
    let (b, sb) = run_files(&split);
    // a resume rebuilds the scene without settling it: its summary has no record of the
    // settled bed (as a one-process resume's)
    assert!(sa["bed"].is_object() && sb["bed"].is_null(), "{sa} {sb}");
    sa.as_object_mut().unwrap().remove("bed");
    assert_eq!(a.iter().map(|f| &f.0).collect::<Vec<_>>(), b.iter().map(|f| &f.0).collect::<Vec<_>>());
    for ((name, x), (_, y)) in a.iter().zip(&b) {
        assert!(x == y, "{backend}: {name}: the resumed run differs from the uninterrupted one");
    }
    let keys = |v: &serde_json::Value| v.as_object().unwrap().keys().cloned().collect::<Vec<_>>();
    let differ: Vec<_> = keys(&sa).into_iter().filter(|k| sa[k] != sb[k]).collect();
    assert!(differ.is_empty() && keys(&sa) == keys(&sb), "summary.json differs at {differ:?}: {sa} against {sb}");
    assert!(a.iter().filter(|f| f.0.starts_with("vtk/grid_")).count() >= 7, "the grid's files after the resume");
    // a rank run's checkpoint does not resume in one process, and a one-process one not on ranks
    let (code, _, err) = grainflow(&["resume", split.to_str().unwrap(), "--quiet"]);
    assert!(code == 2 && err.contains("--ranks") && !err.contains("panicked"), "{code}: {err}");
    let one = dir.join("one");
    let (code, _, err) = grainflow(&[
        "run",
        half.to_str().unwrap(),
        "--out",
        one.to_str().unwrap(),
        "--quiet",
        "--checkpoint-every",
        "0.1",
    ]);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = grainflow(&["resume", one.to_str().unwrap(), "--ranks", "2", "--quiet"]);
    assert!(code == 2 && err.contains("one-process") && !err.contains("panicked"), "{code}: {err}");
}
