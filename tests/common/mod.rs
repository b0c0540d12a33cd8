#![allow(dead_code)]
use grainflow::scene::{self, Built};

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
