//! Input a hostile user gives: sizes the machine cannot hold, step counts past exact integers,
//! and the messages of the scene and CSV checks. Every refusal is exit status 2 with the key,
//! the value and what is allowed; what is legal but likely a mistake is a warning.
mod common;
use common::{grainflow, tempdir};
use std::path::Path;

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

const GAS: &str = "[gas]\npeclet = 2e-4\n";

fn with(replacements: &[(&str, &str)]) -> String {
    let mut s = GOOD.to_string();
    for (a, b) in replacements {
        assert!(s.contains(a), "{a}");
        s = s.replacen(a, b, 1);
    }
    s
}

fn write(dir: &Path, text: &str) -> String {
    let p = dir.join("scene.toml");
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

/// `check` and `run` refuse with status 2, the message holding every needle and none of `not`.
fn refused(name: &str, text: &str, needles: &[&str], not: &[&str]) {
    let dir = tempdir(&format!("hi_{name}"));
    let sc = write(&dir, text);
    let out = dir.join("out");
    for args in [vec!["check", &sc], vec!["run", &sc, "--out", out.to_str().unwrap(), "--quiet"]] {
        let (code, _, err) = grainflow(&args);
        assert_eq!(code, 2, "{name} ({}): {err}", args[0]);
        for n in needles {
            assert!(err.contains(n), "{name}: the message lacks `{n}`: {err}");
        }
        for n in not.iter().chain(&["panicked"]) {
            assert!(!err.contains(n), "{name}: the message has `{n}`: {err}");
        }
        assert!(!out.join("series.csv").exists());
    }
}

/// `check` accepts; returns (stdout, stderr).
fn accepted(name: &str, text: &str) -> (String, String) {
    let dir = tempdir(&format!("hi_{name}"));
    let sc = write(&dir, text);
    let (code, out, err) = grainflow(&["check", &sc]);
    assert_eq!(code, 0, "{name}: {err}");
    (out, err)
}

#[test]
fn sizes_are_bounded_before_allocating() {
    refused("count_huge", &with(&[("count = 100", "count = 10000000000")]), &["grains.count", "10000000000"], &[]);
    refused(
        "count_memory",
        &with(&[("count = 100", "count = 2000000000"), ("size = [10.0, 10.0]", "size = [1e5, 1e5]")]),
        &["grains.count", "memory", "available"],
        &[],
    );
    refused(
        "pixels",
        &with(&[("frames = false", "frames = true\npixels_per_length = 1e6")]),
        &["output.pixels_per_length", "1000000", "pixels"],
        &[],
    );
    refused(
        "lattice",
        &with(&[("size = [10.0, 10.0]", "size = [1e9, 1e9]"), ("[run]", &format!("{GAS}[run]"))]),
        &["gas.lattice", "nodes"],
        &[],
    );
    refused(
        "search_cells",
        &with(&[("size = [10.0, 10.0]", "size = [1e8, 1e8]"), ("count = 100", "count = 100\nfill_height = 10.0")]),
        &["domain.size", "memory"],
        &[],
    );
}

#[test]
fn check_prints_the_memory_estimate() {
    let (out, _) = accepted("mem", GOOD);
    for n in ["memory (estimate)", "grains ", "lattice ", "frames ", "vtk ", "memory available"] {
        assert!(out.contains(n), "`{n}` in:\n{out}");
    }
}

#[test]
fn step_counts_are_bounded() {
    refused(
        "duration_2_61",
        &with(&[
            ("duration = 0.01", "duration = 2305843009213693952.0"),
            ("restitution = 0.8", "restitution = 0.8\ndt = 1e-4"),
        ]),
        &["run.duration", "steps", "2^53"],
        &[],
    );
    refused("duration_1e30", &with(&[("duration = 0.01", "duration = 1e30")]), &["run.duration", "steps"], &[]);
    refused(
        "injection",
        &with(&[("[run]", &format!("{GAS}[[gas.injection]]\nregion = \"bottom\"\nvolume = 1e22\nend = 1.0\n[run]"))]),
        &["gas.injection", "steps"],
        &[],
    );
    refused(
        "settle",
        &with(&[("init = \"random\"", "init = \"settled\"\nsettle_time = 1e300")]),
        &["grains.settle_time", "steps"],
        &[],
    );
}

#[test]
fn likely_mistakes_are_warned_about() {
    let (_, err) = accepted("w_dt", &with(&[("restitution = 0.8", "restitution = 0.8\ndt = 0.005")]));
    assert!(err.contains("warning: collisions.dt = 5.000e-3 is 13× the recommended 3.941e-4"), "{err}");
    let (_, err) = accepted(
        "w_every",
        &with(&[("restitution = 0.8", "restitution = 0.8\ndt = 0.01"), ("duration = 0.01", "duration = 0.05")]),
    );
    assert!(err.contains("warning: run.output_every = 0.01 is a single step"), "{err}");
    let (_, err) = accepted(
        "w_late",
        &with(&[(
            "[run]",
            &format!("{GAS}[[gas.injection]]\nregion = \"bottom\"\nrate = 1.0\nstart = 5.0\nend = 6.0\n[run]"),
        )]),
    );
    assert!(err.contains("warning: `gas.injection[0].start` = 5") && err.contains("never acts"), "{err}");
    let long = [("duration = 0.01", "duration = 10.0"), ("output_every = 0.01", "output_every = 1.0")];
    let (_, err) = accepted("w_froude", &with(&[long[0], long[1], ("[run]", "[physics]\nfroude = 1e-10\n[run]")]));
    assert!(err.contains("warning: the run takes") && err.contains("physics.froude = 0.0000000001"), "{err}");
    let (_, err) =
        accepted("w_phi", &with(&[long[0], long[1], ("[run]", "[gas]\npeclet = 2e-4\nphi_min = 1e-6\n[run]")]));
    assert!(err.contains("warning: the run takes") && err.contains("gas.phi_min = 0.000001"), "{err}");
    let (_, err) = accepted("w_none", GOOD);
    assert!(!err.contains("warning"), "{err}");
}

#[test]
fn scene_messages_name_what_the_user_can_set() {
    refused(
        "neg_start",
        &with(&[("[run]", &format!("{GAS}[[gas.injection]]\nregion = \"bottom\"\nrate = 1.0\nstart = -1.0\n[run]"))]),
        &["gas.injection[0].start", "-1"],
        &["injection[0].end"],
    );
    refused(
        "phi_min",
        &with(&[("[run]", "[gas]\npeclet = 2e-4\nphi_min = 0.999\n[run]")]),
        &["gas.phi_min", "0.999", "(0, 0.9]"],
        &["phi_s_max"],
    );
    refused(
        "fraction_zero",
        &with(&[("size = [10.0, 10.0]", "size = [1000.0, 10.0]"), ("count = 100", "count = 2\nfraction = 0.5")]),
        &["grains.fraction", "more grains or a narrower box"],
        &["≤ 0.000"],
    );
    refused(
        "lattice_fit",
        &with(&[("size = [10.0, 10.0]", "size = [10.5, 10.0]"), ("[run]", &format!("{GAS}[run]"))]),
        &["domain.size[0]", "10.5", "gas.lattice"],
        &["`gas` = (table)"],
    );
    refused(
        "box_region",
        &with(&[(
            "[run]",
            &format!("{GAS}[[gas.injection]]\nregion = \"box\"\nlo = [0, 0]\nhi = [40, 2]\nrate = 1.0\n[run]"),
        )]),
        &["gas.injection[0].hi", "[40, 2]", "[11, 11]"],
        &["`gas` = (table)"],
    );
    refused("debug_text", &with(&[("size = [10.0, 10.0]", "size = [12.0]")]), &["domain.size", "[12.0]"], &["Length("]);
    refused(
        "bubble_threshold",
        &with(&[("frames = false", "frames = false\nbubble_threshold = 1.5")]),
        &["output.bubble_threshold", "1.5"],
        &[],
    );
    refused(
        "bubble_nodes",
        &with(&[("frames = false", "frames = false\nbubble_min_nodes = 0")]),
        &["output.bubble_min_nodes"],
        &[],
    );
    refused(
        "bubbles_dry",
        &with(&[("frames = false", "frames = false\nbubbles = true")]),
        &["output.bubbles", "[gas]"],
        &[],
    );
}

fn csv_scene(dir: &Path, csv: Option<&str>) -> String {
    if let Some(c) = csv {
        std::fs::write(dir.join("grains.csv"), c).unwrap();
    }
    write(
        dir,
        "dim = 2\n[domain]\nsize = [10.0, 10.0]\n[grains]\ninit = \"csv\"\ncsv = \"grains.csv\"\n\
         [run]\nduration = 0.01\noutput_every = 0.01\n[output]\nframes = false\n",
    )
}

fn csv_refused(name: &str, csv: Option<&str>, needles: &[&str], not: &[&str]) {
    let dir = tempdir(&format!("hi_csv_{name}"));
    let sc = csv_scene(&dir, csv);
    let (code, _, err) = grainflow(&["check", &sc]);
    assert_eq!(code, 2, "{name}: {err}");
    for n in needles {
        assert!(err.contains(n), "{name}: the message lacks `{n}`: {err}");
    }
    for n in not {
        assert!(!err.contains(n), "{name}: the message has `{n}`: {err}");
    }
}

#[test]
fn csv_messages() {
    let dir = tempdir("hi_csv_bom");
    let sc = csv_scene(&dir, Some("\u{feff}x,y,r\n2,2,0.25\n3,2,0.25\n"));
    let (code, out, err) = grainflow(&["check", &sc]);
    assert_eq!(code, 0, "a byte-order mark is no part of the header: {err}");
    assert!(out.contains("grains               = 2"), "{out}");
    csv_refused("missing", None, &["grains CSV", "grains.csv"], &["scene file"]);
    csv_refused(
        "unknown",
        Some("x,y,r,colour\n2,2,0.25,1\n"),
        &["line 1", "unknown column `colour`", "x, y, vx, vy, r, tag"],
        &[],
    );
    csv_refused("vz_in_2d", Some("x,y,r,vz\n2,2,0.25,1\n"), &["unknown column `vz`"], &[]);
    csv_refused("duplicate", Some("x,y,r,x\n2,2,0.25,3\n"), &["column `x` appears twice"], &[]);
}

#[test]
fn check_into_a_closed_pipe_does_not_panic() {
    let dir = tempdir("hi_pipe");
    let sc = write(&dir, GOOD);
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_grainflow"))
        .args(["check", &sc])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take()); // the reader goes away before anything is written
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(out.status.code(), Some(0), "{err}");
}

#[test]
fn too_soft_a_stiffness_is_named_as_such() {
    let dir = tempdir("hi_soft");
    let sc = write(
        &dir,
        &with(&[
            ("restitution = 0.8", "restitution = 0.8\nbackend = \"soft_sphere\"\nstiffness = 1.0"),
            ("count = 100", "count = 100\nspeed = 2.0"),
            ("duration = 0.01", "duration = 2.0"),
            ("output_every = 0.01", "output_every = 0.5"),
        ]),
    );
    let out = dir.join("out");
    let (code, _, err) = grainflow(&["run", &sc, "--out", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 3, "{err}");
    assert!(err.contains("collisions.stiffness = 1") && err.contains("at least"), "{err}");
    assert!(!err.contains("reduce collisions.dt"), "{err}");
}

#[test]
fn a_scene_larger_than_the_available_memory_is_refused() {
    // an in-between size: fine on a big machine, refused on one with 1 MB available
    let spec = grainflow::scene::parse(
        &with(&[("count = 100", "count = 5000"), ("size = [10.0, 10.0]", "size = [100.0, 100.0]")]),
        &[],
    )
    .unwrap();
    let dir = tempdir("hi_mem_small");
    let e = grainflow::scene::limits::estimate_with(&spec, &dir, (64.0e9, "test")).expect("fits in 64 GB");
    assert!(e.total() > 1.0e6, "{e:?}");
    let err = grainflow::scene::limits::estimate_with(&spec, &dir, (1.0e6, "test")).unwrap_err().to_string();
    assert!(
        err.contains("grains.count") && err.contains("5000") && err.contains("memory") && err.contains("test"),
        "{err}"
    );
}
