//! Reproduce the paper's Fig. 5: the two-colour fluidized bed, with bubble statistics.
//!
//! `cargo run --release --example fig5_fluidized_bed [-- --3d]`
//! `cargo run --release --example fig5_fluidized_bed -- --readings` (issue 15: only the paper's
//! run, 240 l² over 20 τ, under both readings — `2d_240` as the scene is written and
//! `2d_240_eq18` with `gas.flux = "eq18"` —, the tracker every 0.25 τ; writes `paper/fig5.png`,
//! `paper/fig5_eq18.png` and their bubble statistics to `paper/fig5_readings.csv`, in the
//! columns of `fig5_summary.csv`; the other figures and CSVs are left as they are)
//! `cargo run --release --example fig5_fluidized_bed -- --plot-only` (the three 2D montages again
//! from the frames already in `out/fig5/`, no physics; the CSVs are left as they are)
//!
//! Runs `scenes/fluidized_bed_2d.toml` four times, the bubble tracker every 0.25 τ:
//!
//! - `2d_240`: as written, the paper's 240 l² of gas over 20 τ (superficial speed 0.2 U0);
//! - `2d_480`: twice the gas over the same 20 τ (0.4 U0);
//! - `2d_240_60`, `2d_480_60`: the same two superficial speeds held for 60 τ, the time a
//!   bubble rising at ≈ 1 l/τ needs to cross the ≈ 55 l deep bed.
//!
//! Writes montages of the frames at t = 0, 4, …, 20 τ to `paper/fig5.png` and
//! `paper/fig5_480.png` and at t = 0, 10, …, 60 τ to `paper/fig5_480_60.png`; every bubble of
//! every output (with how the tracker linked it) to `paper/fig5_bubbles.csv`; per run and
//! height band of 7 l the bubbles per output, their mean area and equivalent diameter, and the
//! births, splits, coalescences, rejoins and vanished bubbles counted there, with the run's totals and
//! rise speeds, to `paper/fig5_summary.csv`. With `--3d` it also runs
//! `scenes/fluidized_bed_3d.toml` (montage `paper/fig5_3d.png`, central slice).
mod common;
use grainflow::output::{self, RunOptions};
use grainflow::scene;
use std::path::{Path, PathBuf};

/// Tracker cadence (τ): well under the time a bubble takes to rise through its own height
/// (≈ 4 τ for D ≈ 4 l), so a merger is seen while both predecessors overlap the merged void.
const OUTPUT_EVERY: f64 = 0.25;

/// The frames at `times` (τ) side by side ([`common::montage`]).
fn montage(dir: &Path, times: &[f64], out: &Path) {
    let records: Vec<usize> = times.iter().map(|t| (t / OUTPUT_EVERY).round() as usize).collect();
    common::montage(dir, &records, out);
}

fn run<const D: usize>(scene_path: &str, tag: &str, set: &[String]) -> (PathBuf, serde_json::Value) {
    let mut set = set.to_vec();
    set.push(format!("run.output_every={OUTPUT_EVERY}"));
    let spec = scene::load(scene_path, &set).unwrap();
    let mut built = scene::build::<D>(&spec, Path::new(".")).unwrap();
    let out = PathBuf::from(format!("out/fig5/{tag}"));
    let o = output::run(&mut built, &RunOptions { out: out.clone(), force: true, progress: Some(false) }).unwrap();
    assert_eq!(o.status, grainflow::output::RunStatus::Completed, "{:?}", o.message);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let b = &summary["bubbles"];
    eprintln!(
        "{tag}: {:.1} s wall, {} steps; coalescences {}, rejoins {}, births {}, splits {}, vanished {}, rise samples {}",
        o.wall_seconds,
        o.steps,
        b["coalescences"],
        b["rejoins"],
        b["births"],
        b["splits"],
        b["vanished"],
        b["rise_samples"]
    );
    (out, summary)
}

/// Injection of `volume` across the bottom over `[0, end]`, the same removed at the top.
fn gas(volume: f64, end: f64) -> Vec<String> {
    let mut s = vec![
        format!("gas.injection=[{{region=\"bottom\",volume={volume:?},start=0.0,end={end:?}}}]"),
        format!("gas.removal=[{{region=\"top\",volume={volume:?},start=0.0,end={end:?}}}]"),
    ];
    if end > 20.0 {
        s.push(format!("run.duration={end:?}"));
    }
    s
}

fn main() {
    let three = std::env::args().any(|a| a == "--3d");
    std::fs::create_dir_all("paper").unwrap();
    let scene = "scenes/fluidized_bed_2d.toml";
    let early = [0.0, 4.0, 8.0, 12.0, 16.0, 20.0];
    let late = [0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0];
    if std::env::args().any(|a| a == "--plot-only") {
        for (tag, times, png) in [
            ("2d_240", &early[..], "fig5.png"),
            ("2d_480", &early[..], "fig5_480.png"),
            ("2d_480_60", &late[..], "fig5_480_60.png"),
        ] {
            montage(&PathBuf::from(format!("out/fig5/{tag}")), times, &Path::new("paper").join(png));
        }
        return;
    }
    if std::env::args().any(|a| a == "--readings") {
        // the two readings side by side (two runs at a time)
        let (model, eq18) = std::thread::scope(|s| {
            let m = s.spawn(|| run::<2>(scene, "2d_240", &[]));
            let e = s.spawn(|| run::<2>(scene, "2d_240_eq18", &["gas.flux=\"eq18\"".to_string()]));
            (m.join().unwrap(), e.join().unwrap())
        });
        let runs = vec![("2d_240", model), ("2d_240_eq18", eq18)];
        montage(&runs[0].1.0, &early, Path::new("paper/fig5.png"));
        montage(&runs[1].1.0, &early, Path::new("paper/fig5_eq18.png"));
        let (_, summary) = tables(&runs);
        std::fs::write("paper/fig5_readings.csv", summary).unwrap();
        return;
    }
    let mut runs = vec![("2d_240", run::<2>(scene, "2d_240", &[]))];
    montage(&runs[0].1.0, &early, Path::new("paper/fig5.png"));
    runs.push(("2d_480", run::<2>(scene, "2d_480", &gas(480.0, 20.0))));
    montage(&runs[1].1.0, &early, Path::new("paper/fig5_480.png"));
    runs.push(("2d_240_60", run::<2>(scene, "2d_240_60", &gas(720.0, 60.0))));
    runs.push(("2d_480_60", run::<2>(scene, "2d_480_60", &gas(1440.0, 60.0))));
    montage(&runs[3].1.0, &late, Path::new("paper/fig5_480_60.png"));
    if three {
        runs.push(("3d", run::<3>("scenes/fluidized_bed_3d.toml", "3d", &[])));
        montage(&runs[4].1.0, &early, Path::new("paper/fig5_3d.png"));
    }
    let (bubbles, summary) = tables(&runs);
    std::fs::write("paper/fig5_bubbles.csv", bubbles).unwrap();
    std::fs::write("paper/fig5_summary.csv", summary).unwrap();
}

/// Every bubble of every run (`fig5_bubbles.csv`) and the statistics per run and height band
/// (`fig5_summary.csv`).
fn tables(runs: &[(&str, (PathBuf, serde_json::Value))]) -> (String, String) {
    let mut bubbles = String::from("run,t,id,measure,equivalent_diameter,aspect_ratio,cx,cy,origin,predecessors\n");
    let mut summary = String::from(
        "run,wall_seconds,steps,outputs,threshold,coalescences,rejoins,births,splits,vanished,rise_samples,mean_rise_velocity,\
         mean_equivalent_diameter,rise_relation_0.5_sqrt_gD,band,height_from,height_to,bubbles_per_output,mean_measure,\
         mean_equivalent_diameter_in_band,band_births,band_splits,band_coalescences,band_rejoins,band_vanished\n",
    );
    for (tag, (dir, s)) in runs {
        for l in std::fs::read_to_string(dir.join("bubbles.csv")).unwrap().lines().skip(1) {
            bubbles.push_str(&format!("{tag},{l}\n"));
        }
        let b = &s["bubbles"];
        let d = b["mean_equivalent_diameter_of_samples"].as_f64().unwrap_or(0.0);
        let g = 1.0; // 1/Fr with Fr = 1
        for (i, band) in b["by_height"].as_array().unwrap().iter().enumerate() {
            summary.push_str(&format!(
                "{tag},{:.2},{},{},{},{},{},{},{},{},{},{:.4},{:.3},{:.4},{i},{},{},{:.4},{:.3},{:.3},{},{},{},{},{}\n",
                s["wall_seconds"].as_f64().unwrap(),
                s["steps"],
                b["outputs"],
                b["threshold"],
                b["coalescences"],
                b["rejoins"],
                b["births"],
                b["splits"],
                b["vanished"],
                b["rise_samples"],
                b["mean_rise_velocity"].as_f64().unwrap_or(0.0),
                d,
                0.5 * (g * d).sqrt(),
                band["height_from"],
                band["height_to"],
                band["bubbles_per_output"].as_f64().unwrap(),
                band["mean_measure"].as_f64().unwrap(),
                band["mean_equivalent_diameter"].as_f64().unwrap(),
                band["births"],
                band["splits"],
                band["coalescences"],
                band["rejoins"],
                band["vanished"],
            ));
        }
    }
    (bubbles, summary)
}
