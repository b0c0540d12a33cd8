//! Reproduce the paper's Fig. 5: the two-colour fluidized bed, with bubble statistics.
//!
//! `cargo run --release --example fig5_fluidized_bed [-- --3d]`
//!
//! Runs `scenes/fluidized_bed_2d.toml` as written (240 l² of gas over 20 τ, the paper's) and once
//! with twice the gas (480 l²), writes montages of the frames at t = 0, 4, …, 20 τ to
//! `paper/fig5.png` and `paper/fig5_480.png`, and the bubble statistics of both runs to
//! `paper/fig5_bubbles.csv` and `paper/fig5_summary.csv`. With `--3d` it also runs
//! `scenes/fluidized_bed_3d.toml` (montage `paper/fig5_3d.png`, central slice).
use grainflow::output::frames::Image;
use grainflow::output::{self, RunOptions};
use grainflow::scene;
use std::path::{Path, PathBuf};

fn montage(dir: &Path, picks: &[usize], out: &Path) {
    let imgs: Vec<Image> = picks
        .iter()
        .map(|k| {
            let p = dir.join(format!("frames/frame_{k:04}.png"));
            let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&p).unwrap()));
            let mut r = dec.read_info().unwrap();
            let mut buf = vec![0; r.output_buffer_size().unwrap()];
            let info = r.next_frame(&mut buf).unwrap();
            Image { width: info.width as usize, height: info.height as usize, rgb: buf[..info.buffer_size()].to_vec() }
        })
        .collect();
    let gap = 8;
    let w = imgs.iter().map(|i| i.width + gap).sum::<usize>() - gap;
    let h = imgs.iter().map(|i| i.height).max().unwrap();
    let mut m = Image::new(w, h, [255, 255, 255]);
    let mut x = 0;
    for i in &imgs {
        m.blit(i, x, 0);
        x += i.width + gap;
    }
    m.write_png(out).unwrap();
}

fn run<const D: usize>(scene_path: &str, tag: &str, set: &[String]) -> (PathBuf, serde_json::Value) {
    let spec = scene::load(scene_path, set).unwrap();
    let mut built = scene::build::<D>(&spec, Path::new(".")).unwrap();
    let out = PathBuf::from(format!("out/fig5/{tag}"));
    let o = output::run(&mut built, &RunOptions { out: out.clone(), force: true, progress: Some(false) }).unwrap();
    assert_eq!(o.status, "completed", "{:?}", o.message);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    eprintln!("{tag}: {:.1} s wall, {} steps", o.wall_seconds, o.steps);
    (out, summary)
}

fn main() {
    let three = std::env::args().any(|a| a == "--3d");
    std::fs::create_dir_all("paper").unwrap();
    let picks = [0, 4, 8, 12, 16, 20];
    let double = [
        "gas.injection=[{region=\"bottom\",volume=480.0,start=0.0,end=20.0}]".to_string(),
        "gas.removal=[{region=\"top\",volume=480.0,start=0.0,end=20.0}]".to_string(),
    ];
    let mut runs = vec![("2d_240", run::<2>("scenes/fluidized_bed_2d.toml", "2d_240", &[]))];
    montage(&runs[0].1.0, &picks, Path::new("paper/fig5.png"));
    runs.push(("2d_480", run::<2>("scenes/fluidized_bed_2d.toml", "2d_480", &double)));
    montage(&runs[1].1.0, &picks, Path::new("paper/fig5_480.png"));
    if three {
        runs.push(("3d", run::<3>("scenes/fluidized_bed_3d.toml", "3d", &[])));
        montage(&runs[2].1.0, &picks, Path::new("paper/fig5_3d.png"));
    }
    let mut bubbles = String::from("run,t,id,measure,equivalent_diameter,aspect_ratio,cx,cz\n");
    let mut summary = String::from(
        "run,wall_seconds,steps,coalescences,rise_samples,mean_rise_velocity,mean_equivalent_diameter,rise_relation_0.5_sqrt_gD,band,z_from,z_to,bubbles_per_output,mean_measure\n",
    );
    for (tag, (dir, s)) in &runs {
        for l in std::fs::read_to_string(dir.join("bubbles.csv")).unwrap().lines().skip(1) {
            bubbles.push_str(&format!("{tag},{l}\n"));
        }
        let b = &s["bubbles"];
        let d = b["mean_equivalent_diameter_of_samples"].as_f64().unwrap_or(0.0);
        let g = 1.0; // 1/Fr with Fr = 1
        for (i, band) in b["by_height"].as_array().unwrap().iter().enumerate() {
            summary.push_str(&format!(
                "{tag},{:.2},{},{},{},{:.4},{:.3},{:.4},{i},{},{},{:.3},{:.3}\n",
                s["wall_seconds"].as_f64().unwrap(),
                s["steps"],
                b["coalescences"],
                b["rise_samples"],
                b["mean_rise_velocity"].as_f64().unwrap_or(0.0),
                d,
                0.5 * (g * d).sqrt(),
                band["z_from"],
                band["z_to"],
                band["bubbles_per_output"].as_f64().unwrap(),
                band["mean_measure"].as_f64().unwrap()
            ));
        }
    }
    std::fs::write("paper/fig5_bubbles.csv", bubbles).unwrap();
    std::fs::write("paper/fig5_summary.csv", summary).unwrap();
}
