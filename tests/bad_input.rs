//! Every bad input gets exit status 2, a message naming the key, the value and what is
//! allowed, and leaves an existing output directory untouched.
mod common;
use common::{grainflow, tempdir};

const GOOD: &str = r#"
dim = 2
[domain]
size = [10.0, 10.0]
[grains]
init = "random"
count = 100
diameter = [0.35, 0.5]
[collisions]
restitution = 0.8
[run]
duration = 0.01
output_every = 0.01
[output]
frames = false
"#;

fn expect_rejected(name: &str, scene: &str, needles: &[&str]) {
    let dir = tempdir(&format!("bad_{name}"));
    let path = dir.join("scene.toml");
    std::fs::write(&path, scene).unwrap();
    for cmd in ["check", "run"] {
        let out = dir.join("out");
        let mut args = vec![cmd, path.to_str().unwrap()];
        if cmd == "run" {
            args.extend(["--out", out.to_str().unwrap()]);
        }
        let (code, _, err) = grainflow(&args);
        assert_eq!(code, 2, "{name} ({cmd}): expected exit 2, got {code}; stderr: {err}");
        for n in needles {
            assert!(err.contains(n), "{name} ({cmd}): message lacks `{n}`: {err}");
        }
        assert!(!err.contains("panicked"), "{name}: panic: {err}");
        assert!(!out.join("series.csv").exists(), "{name}: a rejected run wrote outputs");
    }
}

fn with(key_line: &str, replacement: &str) -> String {
    assert!(GOOD.contains(key_line), "{key_line}");
    GOOD.replace(key_line, replacement)
}

#[test]
fn good_scene_is_accepted() {
    let dir = tempdir("bad_good");
    let path = dir.join("scene.toml");
    std::fs::write(&path, GOOD).unwrap();
    let (code, out, err) = grainflow(&["check", path.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("recommended dt"));
}

#[test]
fn malformed_toml() {
    expect_rejected("malformed", &with("dim = 2", "dim = = 2"), &["not valid"]);
}

#[test]
fn unknown_key() {
    expect_rejected("unknown", &with("restitution = 0.8", "restitution = 0.8\nrestitusion = 0.8"), &["restitusion"]);
}

#[test]
fn zero_or_negative_sizes() {
    expect_rejected("zero_size", &with("size = [10.0, 10.0]", "size = [0.0, 10.0]"), &["domain.size[0]", "> 0"]);
    expect_rejected(
        "neg_diam",
        &with("diameter = [0.35, 0.5]", "diameter = [-0.35, 0.5]"),
        &["grains.diameter", "-0.35"],
    );
    expect_rejected("zero_count", &with("count = 100", "count = 0"), &["grains.count", "0"]);
    expect_rejected("neg_duration", &with("duration = 0.01", "duration = -1.0"), &["run.duration", "-1"]);
}

#[test]
fn restitution_outside_unit_interval() {
    expect_rejected(
        "r_big",
        &with("restitution = 0.8", "restitution = 1.5"),
        &["collisions.restitution", "1.5", "[0, 1]"],
    );
    expect_rejected("r_neg", &with("restitution = 0.8", "restitution = -0.1"), &["collisions.restitution", "-0.1"]);
}

#[test]
fn fraction_that_cannot_be_packed() {
    expect_rejected(
        "fraction",
        &with("count = 100", "count = 100\nfraction = 0.9"),
        &["grains.fraction", "0.9", "0.75"],
    );
    // too many grains for the box
    expect_rejected("too_many", &with("count = 100", "count = 5000"), &["grains", "5000"]);
}

#[test]
fn box_smaller_than_a_grain() {
    expect_rejected(
        "small_box",
        &with("size = [10.0, 10.0]", "size = [0.3, 10.0]"),
        &["domain.size[0]", "0.3", "larger than a grain"],
    );
}

#[test]
fn unknown_backend() {
    expect_rejected(
        "backend",
        &with("restitution = 0.8", "restitution = 0.8\nbackend = \"hard_sphere\""),
        &["collisions.backend", "hard_sphere", "time_of_contact"],
    );
}

#[test]
fn bad_override() {
    let dir = tempdir("bad_override");
    let path = dir.join("scene.toml");
    std::fs::write(&path, GOOD).unwrap();
    let (code, _, err) = grainflow(&["check", path.to_str().unwrap(), "--set", "collisions.restitution=2"]);
    assert_eq!(code, 2);
    assert!(err.contains("collisions.restitution") && err.contains('2'), "{err}");
    let (code, _, err) = grainflow(&["check", path.to_str().unwrap(), "--set", "novalue"]);
    assert_eq!(code, 2);
    assert!(err.contains("key=value"), "{err}");
}

fn csv_scene(dir: &std::path::Path, csv: &str) -> String {
    std::fs::write(dir.join("grains.csv"), csv).unwrap();
    r#"
dim = 2
[domain]
size = [10.0, 10.0]
[grains]
init = "csv"
csv = "grains.csv"
[run]
duration = 0.01
output_every = 0.01
"#
    .to_string()
}

#[test]
fn csv_overlapping_or_outside() {
    let dir = tempdir("bad_csv_overlap");
    let s = csv_scene(&dir, "x,y,r\n2,2,0.25\n2.3,2,0.25\n");
    std::fs::write(dir.join("scene.toml"), &s).unwrap();
    let (code, _, err) = grainflow(&["check", dir.join("scene.toml").to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("line 3") && err.contains("overlaps"), "{err}");

    let dir = tempdir("bad_csv_outside");
    let s = csv_scene(&dir, "x,y,r,tag\n2,2,0.25,0\n9.9,5,0.25,1\n");
    std::fs::write(dir.join("scene.toml"), &s).unwrap();
    let (code, _, err) = grainflow(&["check", dir.join("scene.toml").to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("line 3") && err.contains("outside the box"), "{err}");

    let dir = tempdir("bad_csv_nan");
    let s = csv_scene(&dir, "x,y,r\n2,abc,0.25\n");
    std::fs::write(dir.join("scene.toml"), &s).unwrap();
    let (code, _, err) = grainflow(&["check", dir.join("scene.toml").to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("`y`") && err.contains("abc"), "{err}");

    // and a good CSV is read
    let dir = tempdir("good_csv");
    let s = csv_scene(&dir, "x,y,r,vx,vy,tag\n2,2,0.25,0.1,0,0\n3,2,0.25,0,0,1\n");
    std::fs::write(dir.join("scene.toml"), &s).unwrap();
    let (code, out, err) = grainflow(&["check", dir.join("scene.toml").to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("grains               = 2"), "{out}");
}

#[test]
fn existing_output_is_not_overwritten() {
    let dir = tempdir("bad_existing");
    let path = dir.join("scene.toml");
    std::fs::write(&path, GOOD).unwrap();
    let out = dir.join("run");
    let (code, _, err) = grainflow(&["run", path.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    let before = std::fs::read(out.join("series.csv")).unwrap();
    std::fs::write(out.join("summary.json"), "sentinel").unwrap();
    let (code, _, err) = grainflow(&["run", path.to_str().unwrap(), "--out", out.to_str().unwrap(), "--set", "seed=9"]);
    assert_eq!(code, 2);
    assert!(err.contains("--force"), "{err}");
    assert_eq!(std::fs::read(out.join("series.csv")).unwrap(), before);
    assert_eq!(std::fs::read_to_string(out.join("summary.json")).unwrap(), "sentinel");
    let (code, _, err) =
        grainflow(&["run", path.to_str().unwrap(), "--out", out.to_str().unwrap(), "--force", "--quiet"]);
    assert_eq!(code, 0, "{err}");
    assert_ne!(std::fs::read_to_string(out.join("summary.json")).unwrap(), "sentinel");
}

#[test]
fn bad_flag() {
    let (code, _, _) = grainflow(&["run", "--bogus"]);
    assert_eq!(code, 2);
    let (code, _, err) = grainflow(&["check", "/nonexistent/scene.toml"]);
    assert_eq!(code, 2);
    assert!(err.contains("/nonexistent/scene.toml"), "{err}");
}
