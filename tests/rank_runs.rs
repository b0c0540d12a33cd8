//! `grainflow run --ranks K` (`output::ranked`): a dry soft-sphere pour through the slab faces
//! leaves the same files on 1 and 3 ranks — `series.csv`, every VTK file, the frames and
//! `summary.json` but for its wall times and rank count — and what a rank run cannot do yet is
//! refused before anything is written (exit status 2, the key named).

mod common;

use common::{grainflow, tempdir};

/// The pour of 400 discs from the packer (Hertz), 2 τ, outputs every 0.25 τ with VTK files.
fn pour() -> String {
    let text = common::dem_ranks::pour_2d("hertz");
    let text = text.replace("duration = 1.0", "duration = 2.0").replace("output_every = 1.0", "output_every = 0.25");
    format!("name = \"pour_ranks\"\n{text}\n[output]\nvtk = true\n")
}

fn files(dir: &std::path::Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for sub in ["", "vtk", "frames"] {
        let d = dir.join(sub);
        let mut names: Vec<_> =
            std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().path()).filter(|p| p.is_file()).collect();
        names.sort();
        for p in names {
            let name = p.strip_prefix(dir).unwrap().display().to_string();
            if name != "summary.json" {
                out.push((name, std::fs::read(&p).unwrap()));
            }
        }
    }
    out
}

fn summary(dir: &std::path::Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    for volatile in ["wall_seconds", "ns_per_grain_step", "threads", "ranks"] {
        v[volatile] = serde_json::Value::Null;
    }
    v
}

#[test]
fn a_rank_run_leaves_the_same_files_on_one_and_three_ranks() {
    let dir = tempdir("rank_runs_same");
    let scene = dir.join("pour.toml");
    std::fs::write(&scene, pour()).unwrap();
    let mut runs = Vec::new();
    for k in [1, 3] {
        let out = dir.join(format!("k{k}"));
        let (code, _, err) = grainflow(&[
            "run",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--ranks",
            &k.to_string(),
            "--quiet",
        ]);
        assert_eq!(code, 0, "--ranks {k}: {err}");
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
        assert_eq!((s["ranks"].as_u64(), s["status"].as_str()), (Some(k), Some("completed")), "--ranks {k}");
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
        assert!(x == y, "{name} differs between 1 and 3 ranks");
    }
    assert_eq!(summary(&runs[0]), summary(&runs[1]), "summary.json but for wall times and ranks");
    // the pour fell and made contacts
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
            pour.replace("backend = \"soft_sphere\"", "backend = \"time_of_contact\""),
            vec!["--ranks", "2"],
            "collisions.backend",
        ),
        (
            pour.replace("law = \"hertz\"", "law = \"hertz\"\nfriction = 0.5"),
            vec!["--ranks", "2"],
            "collisions.friction",
        ),
        (pour.clone(), vec!["--ranks", "0"], "--ranks = 0"),
        (pour.clone(), vec!["--ranks", "2", "--checkpoint-every", "0.5"], "--checkpoint-every"),
    ];
    for (k, (text, args, key)) in cases.iter().enumerate() {
        let scene = dir.join(format!("s{k}.toml"));
        std::fs::write(&scene, text).unwrap();
        let out = dir.join(format!("out{k}"));
        let mut all = vec!["run", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"];
        all.extend(args.iter().copied());
        let (code, _, err) = grainflow(&all);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(key) && !err.contains("panicked"), "{args:?}: {err}");
        assert!(!out.join("series.csv").exists(), "{args:?}: nothing written");
    }
}
