//! Same seed ⇒ bit-identical `series.csv`; another seed ⇒ a different one.
mod common;
use common::{grainflow, tempdir};

fn run(dim: usize, seed: u64, tag: &str) -> Vec<u8> {
    let dir = tempdir(&format!("det_{dim}_{tag}"));
    let scene = if dim == 2 { "scenes/dry_settle_2d.toml" } else { "scenes/dry_settle_3d.toml" };
    let scene = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(scene);
    let out = dir.join("out");
    let seed = format!("seed={seed}");
    let (code, _, err) = grainflow(&[
        "run",
        scene.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--set",
        "grains.count=600",
        "--set",
        &seed,
        "--set",
        "run.duration=0.4",
        "--set",
        "run.output_every=0.1",
        "--set",
        "output.frames=false",
        "--set",
        if dim == 2 { "domain.size=[15.0, 20.0]" } else { "domain.size=[4.0, 4.0, 6.0]" },
    ]);
    assert_eq!(code, 0, "{err}");
    std::fs::read(out.join("series.csv")).unwrap()
}

#[test]
fn same_seed_bit_identical_series_2d() {
    let a = run(2, 5, "a");
    assert_eq!(a, run(2, 5, "b"));
    assert_ne!(a, run(2, 6, "c"));
}

#[test]
fn same_seed_bit_identical_series_3d() {
    let a = run(3, 5, "a");
    assert_eq!(a, run(3, 5, "b"));
    assert_ne!(a, run(3, 6, "c"));
}
