//! Same seed ⇒ the same bits for any number of threads: `series.csv` and `summary.json`
//! (wall times and the thread count aside) of small gas scenes run with `--threads 1`, `2`
//! and `3`, in 2D and 3D, with both PCG preconditioners and both collision backends. The
//! lattice is cut into blocks of a few dozen nodes so that every parallel stage has several
//! blocks to share out, and the layers are wide enough for the pipelined MIC(0) sweeps to
//! run in two strips.
mod common;
use common::{grainflow, tempdir};

fn run(scene: &str, threads: usize, tag: &str, extra: &[&str]) -> (Vec<u8>, serde_json::Value) {
    let dir = tempdir(&format!("threads_{tag}_{threads}"));
    let scene = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(scene);
    let out = dir.join("out");
    let threads = threads.to_string();
    let mut args = vec![
        "run",
        scene.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--threads",
        &threads,
        "--set",
        "output.frames=false",
        "--set",
        "gas.block_nodes=40",
    ];
    for e in extra {
        args.extend(["--set", e]);
    }
    let (code, _, err) = grainflow(&args);
    assert_eq!(code, 0, "{err}");
    let series = std::fs::read(out.join("series.csv")).unwrap();
    let mut summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["threads"], serde_json::json!(threads.parse::<usize>().unwrap()));
    for volatile in ["wall_seconds", "ns_per_grain_step", "threads"] {
        summary[volatile] = serde_json::Value::Null;
    }
    (series, summary)
}

fn same_for_any_threads(scene: &str, tag: &str, extra: &[&str]) {
    let one = run(scene, 1, tag, extra);
    assert!(one.0.len() > 200, "{tag}: a short series");
    for threads in [2, 3] {
        let other = run(scene, threads, tag, extra);
        assert!(one.0 == other.0, "{tag}: series.csv differs between 1 and {threads} threads");
        assert_eq!(one.1, other.1, "{tag}: summary.json differs between 1 and {threads} threads");
    }
}

const BED_2D: [&str; 6] = [
    "grains.count=900",
    "grains.init=\"random\"",
    "grains.fill_height=8.0",
    "domain.size=[50.0, 16.0]",
    "run.duration=0.3",
    "run.output_every=0.1",
];

#[test]
fn fluidized_bed_2d_mic0() {
    same_for_any_threads("scenes/fluidized_bed_2d.toml", "fb2_mic0", &BED_2D);
}

#[test]
fn fluidized_bed_2d_block_mic0() {
    let mut extra = BED_2D.to_vec();
    extra.push("gas.preconditioner=\"block_mic0\"");
    same_for_any_threads("scenes/fluidized_bed_2d.toml", "fb2_block", &extra);
}

#[test]
fn fluidized_bed_2d_soft_sphere() {
    let mut extra = BED_2D.to_vec();
    extra.extend(["collisions.backend=\"soft_sphere\"", "run.duration=0.05", "run.output_every=0.01"]);
    same_for_any_threads("scenes/fluidized_bed_2d.toml", "fb2_soft", &extra);
}

#[test]
fn fluidized_bed_3d() {
    let extra = [
        "grains.count=1200",
        "grains.init=\"random\"",
        "grains.fill_height=5.0",
        "domain.size=[6.0, 5.0, 10.0]",
        "run.duration=0.2",
        "run.output_every=0.05",
        "gas.preconditioner=\"block_mic0\"",
    ];
    same_for_any_threads("scenes/fluidized_bed_3d.toml", "fb3", &extra);
}

#[test]
fn sedimentation_3d() {
    let extra = ["grains.count=1500", "domain.size=[6.0, 5.0, 10.0]", "run.duration=0.2", "run.output_every=0.05"];
    same_for_any_threads("scenes/sedimentation_3d.toml", "sed3", &extra);
}
