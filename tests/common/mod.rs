#![allow(dead_code)]
use grainflow::scene::{self, Built};

pub mod dem_ranks;
pub mod ranks;
pub mod toc_ranks;

/// Build a scene from TOML text (paths relative to the crate root).
pub fn build<const D: usize>(text: &str) -> Built<D> {
    let spec = scene::parse(text, &[]).expect("scene parses");
    scene::build::<D>(&spec, std::path::Path::new(env!("CARGO_MANIFEST_DIR"))).expect("scene builds")
}

/// Run the `grainflow` binary; returns (status, stdout, stderr).
pub fn grainflow(args: &[&str]) -> (i32, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_grainflow")).args(args).output().expect("binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A fresh temporary directory under the target dir.
pub fn tempdir(name: &str) -> std::path::PathBuf {
    let d = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A small cell of the shipped Rayleigh–Taylor scenes (the same grains, collisions, gas and units; closed box):
/// `name`, `dim`, box `size`, grain `count` and run `duration` vary.
pub fn rt_cell(name: &str, dim: usize, size: &str, count: usize, duration: f64) -> String {
    format!(
        r#"
name = "{name}"
dim = {dim}
seed = 3
[domain]
size = {size}
[grains]
init = "settled"
settle_against = "top"
count = {count}
diameter = [0.35, 0.5]
[collisions]
backend = "time_of_contact"
restitution = 0.8
resting = "contact_dynamics"
sleep = true
[gas]
phi_min = 0.25
solver = "implicit"
tolerance = 1e-6
top = "closed"
wall_deposit = "accessible"
[units]
grain_diameter = 1.4e-4
grain_density = 2500.0
gas_viscosity = 1.8e-5
pressure = 1e5
gravity = 9.81
lattice = 2.8e-4
[run]
duration = {duration:.1}
output_every = 1.0
[output]
frames = false
"#
    )
}

/// The files of run directory `dir` (its top level, `vtk/`, `frames/`) but `summary.json`, by
/// name.
pub fn files(dir: &std::path::Path) -> Vec<(String, Vec<u8>)> {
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

/// `dir`'s `summary.json` with its wall times and rank counts blanked.
pub fn summary(dir: &std::path::Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    for volatile in ["wall_seconds", "ns_per_grain_step", "threads", "ranks", "rank_timing"] {
        v[volatile] = serde_json::Value::Null;
    }
    v
}

/// `grainflow run` of scene `text` (written as `dir/s{k}.toml`) with `args`, into `dir/out{k}`:
/// refused with exit status 2, a message holding `key` and no panic, nothing written.
pub fn assert_refused(dir: &std::path::Path, k: usize, text: &str, args: &[&str], key: &str) {
    let scene = dir.join(format!("s{k}.toml"));
    std::fs::write(&scene, text).unwrap();
    let out = dir.join(format!("out{k}"));
    let mut all = vec!["run", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"];
    all.extend_from_slice(args);
    let (code, _, err) = grainflow(&all);
    assert_eq!(code, 2, "{args:?}: {err}");
    assert!(err.contains(key) && !err.contains("panicked"), "{args:?}: {err}");
    assert!(!out.join("series.csv").exists(), "{args:?}: nothing written");
}
