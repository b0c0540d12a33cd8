//! The output directory's contract: nothing of an earlier run is overwritten or deleted without
//! `--force`; `--force` leaves nothing of it behind; a refused scene leaves nothing that blocks
//! the corrected rerun; an unusable directory is the same I/O failure (exit 1) with and without
//! `--force`, before any work; the resolved `DIR/scene.toml` re-runs from anywhere.
mod common;
use common::{grainflow, tempdir};
use std::path::Path;

const GAS: &str = r#"
name = "rd"
dim = 2
[domain]
size = [6.0, 8.0]
[grains]
init = "random"
count = 40
diameter = [0.35, 0.5]
fill_height = 4.0
[gas]
peclet = 2e-4
[[gas.injection]]
region = "bottom"
rate = 5.0
[run]
duration = 0.02
output_every = 0.01
[output]
frames = true
pixels_per_length = 4.0
bubbles = true
vtk = true
"#;

const DRY: &str = r#"
name = "rd_dry"
dim = 2
[domain]
size = [6.0, 8.0]
[grains]
init = "random"
count = 40
diameter = [0.35, 0.5]
fill_height = 4.0
[run]
duration = 0.02
output_every = 0.01
[output]
frames = false
"#;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn scene_file(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn force_leaves_nothing_of_the_earlier_run() {
    let dir = tempdir("rd_force");
    let (gas, dry) = (scene_file(&dir, "gas.toml", GAS), scene_file(&dir, "dry.toml", DRY));
    let out = dir.join("out");
    let (code, _, err) = grainflow(&["run", s(&gas), "--out", s(&out), "--quiet", "--checkpoint-every", "0.01"]);
    assert_eq!(code, 0, "{err}");
    for f in ["frames", "bubbles.csv", "vtk", "grains.pvd", "grid.pvd", "checkpoint.bin"] {
        assert!(out.join(f).exists(), "{f}");
    }
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let (code, _, err) = grainflow(&["run", s(&dry), "--out", s(&out), "--quiet", "--force"]);
    assert_eq!(code, 0, "{err}");
    for f in ["frames", "bubbles.csv", "vtk", "grains.pvd", "grid.pvd", "checkpoint.bin"] {
        assert!(!out.join(f).exists(), "--force left the earlier run's {f}");
    }
    assert_eq!(std::fs::read_to_string(out.join("notes.txt")).unwrap(), "mine", "a file the user put there stays");
}

#[test]
fn every_run_file_is_guarded() {
    let dir = tempdir("rd_guard");
    let dry = scene_file(&dir, "dry.toml", DRY);
    for f in ["bubbles.csv", "grains.pvd", "grid.pvd", ".checkpoint.bin.tmp"] {
        let out = dir.join(format!("out_{}", f.trim_start_matches('.')));
        std::fs::create_dir_all(&out).unwrap();
        std::fs::write(out.join(f), "earlier").unwrap();
        let (code, _, err) = grainflow(&["run", s(&dry), "--out", s(&out), "--quiet"]);
        assert_eq!(code, 2, "{f}: {err}");
        assert!(err.contains(f) && err.contains("--force"), "{f}: {err}");
        assert_eq!(std::fs::read_to_string(out.join(f)).unwrap(), "earlier", "{f} was touched");
        assert!(!out.join("series.csv").exists(), "{f}");
    }
}

#[test]
fn a_refused_scene_does_not_block_the_corrected_rerun() {
    let dir = tempdir("rd_refused");
    let out = dir.join("out");
    // refused while building (the grains do not fit), after the early checks
    let bad = scene_file(&dir, "bad.toml", &GAS.replace("count = 40", "count = 4000"));
    let (code, _, err) = grainflow(&["run", s(&bad), "--out", s(&out), "--quiet"]);
    assert_eq!(code, 2, "{err}");
    assert!(!out.join("frames").exists(), "a refused scene left frames/");
    let good = scene_file(&dir, "good.toml", GAS);
    let (code, _, err) = grainflow(&["run", s(&good), "--out", s(&out), "--quiet"]);
    assert_eq!(code, 0, "the corrected rerun: {err}");
    // refused at validation
    let out2 = dir.join("out2");
    let bad = scene_file(&dir, "bad2.toml", &GAS.replace("rate = 5.0", "rate = -5.0"));
    let (code, _, err) = grainflow(&["run", s(&bad), "--out", s(&out2), "--quiet"]);
    assert_eq!(code, 2, "{err}");
    let (code, _, err) = grainflow(&["run", s(&good), "--out", s(&out2), "--quiet"]);
    assert_eq!(code, 0, "the corrected rerun: {err}");
}

#[test]
fn an_unusable_output_directory_is_the_same_failure_with_or_without_force() {
    let dir = tempdir("rd_unusable");
    let dry = scene_file(&dir, "dry.toml", DRY);
    std::fs::write(dir.join("a_file"), "x").unwrap();
    let out = dir.join("a_file").join("out");
    let (c1, _, e1) = grainflow(&["run", s(&dry), "--out", s(&out), "--quiet"]);
    let (c2, _, e2) = grainflow(&["run", s(&dry), "--out", s(&out), "--quiet", "--force"]);
    assert_eq!(c1, 1, "an I/O failure: {e1}");
    assert_eq!(c2, 1, "the same I/O failure with --force: {e2}");
    assert!(e1.contains("a_file") && e2.contains("a_file"), "{e1} / {e2}");
}

#[test]
fn the_resolved_scene_of_a_csv_run_reruns_from_anywhere() {
    let dir = tempdir("rd_csv");
    let sub = dir.join("scenes");
    std::fs::create_dir_all(&sub).unwrap();
    std::fs::write(sub.join("grains.csv"), "x,y,r\n2,2,0.25\n3,2,0.25\n4,3,0.25\n").unwrap();
    let sc = scene_file(
        &sub,
        "csv.toml",
        "dim = 2\n[domain]\nsize = [6.0, 6.0]\n[grains]\ninit = \"csv\"\ncsv = \"grains.csv\"\n\
         [run]\nduration = 0.02\noutput_every = 0.01\n[output]\nframes = false\n",
    );
    let a = dir.join("a");
    let (code, _, err) = grainflow(&["run", s(&sc), "--out", s(&a), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    let b = dir.join("b");
    let (code, _, err) = grainflow(&["run", s(&a.join("scene.toml")), "--out", s(&b), "--quiet"]);
    assert_eq!(code, 0, "DIR/scene.toml re-runs: {err}");
    assert_eq!(std::fs::read(a.join("series.csv")).unwrap(), std::fs::read(b.join("series.csv")).unwrap());
}
