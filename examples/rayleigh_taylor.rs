//! The granular Rayleigh–Taylor instability (issue 20, `paper/rayleigh_taylor.md`): runs
//! `scenes/rayleigh_taylor_2d.toml` (40 τ, and its first 10 τ at ten records per τ),
//! `scenes/rayleigh_taylor_3d.toml` and the 2D scene at twice
//! the overall scale (grains and lattice 2× in physical units, the same cell in model units:
//! Pe ×2, Fr ×8; run 2^{3/2} × as many τ, the same physical free-fall time), into
//! `out/rt20/{2d,2d_early,3d,2d_wide,2d_x2}` (the 2D scene also 3× as wide), and draws from their `front.csv`, `series.csv`, `summary.json` and
//! frames: `paper/rayleigh_taylor_frames_{2d,3d,2d_x2}.png`, `_spectra.png`, `_wavelength.png`,
//! `_width.png`, `_collapse.png` and the table `paper/rayleigh_taylor.csv`.
//!
//! ```sh
//! cargo run --release --example rayleigh_taylor               # run the three scenes, then draw
//! cargo run --release --example rayleigh_taylor -- --plot-only # redraw from out/rt20/
//! ```
mod common;
use grainflow::diagnostics::front;
use grainflow::output::plot::Plot;
use grainflow::output::{self, RunOptions};
use grainflow::scene;
use std::path::{Path, PathBuf};

const RUNS: [(&str, &str, usize, &[&str]); 5] = [
    ("2d", "scenes/rayleigh_taylor_2d.toml", 2, &[]),
    // the first 10 τ at ten records per τ, for the early growth
    (
        "2d_early",
        "scenes/rayleigh_taylor_2d.toml",
        2,
        &["run.duration=10", "run.output_every=0.1", "output.frames=false"],
    ),
    ("3d", "scenes/rayleigh_taylor_3d.toml", 3, &[]),
    // three times as wide (120 l, 9600 grains): the scaling range and the wavelength's cell dependence
    (
        "2d_wide",
        "scenes/rayleigh_taylor_2d.toml",
        2,
        &["domain.size=[120.0,40.0]", "grains.count=9600", "run.output_every=0.5", "output.frames=false"],
    ),
    (
        "2d_x2",
        "scenes/rayleigh_taylor_2d.toml",
        2,
        &["units.grain_diameter=2.8e-4", "units.lattice=5.6e-4", "run.duration=113"],
    ),
];

fn run_scene<const D: usize>(path: &str, set: &[&str], out: &Path) {
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    let spec = scene::load(path, &set).unwrap();
    let mut built = scene::build::<D>(&spec, Path::new(".")).unwrap();
    let start = std::time::Instant::now();
    let o =
        output::run(&mut built, &RunOptions { out: out.to_path_buf(), force: true, progress: Some(false) }).unwrap();
    assert_eq!(o.status.as_str(), "completed", "{:?}", o.message);
    eprintln!(
        "{}: {} steps, {:.1} s wall (with packing and settling {:.1} s)",
        out.display(),
        o.steps,
        o.wall_seconds,
        start.elapsed().as_secs_f64()
    );
}

/// One run read back: the time unit τ (s), the box width (l), the front history.
struct Run {
    tag: &'static str,
    tau: f64,
    width: f64,
    times: Vec<f64>,
    fronts: Vec<Vec<f64>>,
    density: Vec<Vec<f64>>,
    l: f64,
    summary: serde_json::Value,
}

fn read(tag: &'static str) -> Run {
    let dir = PathBuf::from(format!("out/rt20/{tag}"));
    let spec = scene::load(dir.join("scene.toml").to_str().unwrap(), &[]).unwrap();
    let tau = scene::units::scales(spec.units.as_ref().unwrap()).unwrap().tau;
    let width = match spec.domain.size[0] {
        scene::Extent::Length(v) => v,
        _ => unreachable!(),
    };
    let front::History { times, fronts, density, l } =
        front::read_history(&std::fs::read_to_string(dir.join("front.csv")).unwrap());
    let summary = serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    Run { tag, tau, width, times, fronts, density, l, summary }
}

fn pm(f: &Option<front::Fit>) -> String {
    f.map(|f| format!("{:.3} ± {:.3}", f.slope, f.stderr)).unwrap_or_else(|| "—".into())
}

fn main() {
    let plot_only = std::env::args().any(|a| a == "--plot-only");
    std::fs::create_dir_all("paper").unwrap();
    if !plot_only {
        for (tag, path, dim, set) in RUNS {
            let out = PathBuf::from(format!("out/rt20/{tag}"));
            if dim == 2 {
                run_scene::<2>(path, set, &out);
            } else {
                run_scene::<3>(path, set, &out);
            }
        }
    }
    common::montage(
        Path::new("out/rt20/2d"),
        &[0, 5, 10, 20, 30, 40],
        Path::new("paper/rayleigh_taylor_frames_2d.png"),
    );
    common::montage(Path::new("out/rt20/3d"), &[0, 5, 10, 20, 30], Path::new("paper/rayleigh_taylor_frames_3d.png"));
    // the same physical times as the 2D montage: τ is half as long, records every τ
    common::montage(
        Path::new("out/rt20/2d_x2"),
        &[0, 14, 28, 57, 85, 113],
        Path::new("paper/rayleigh_taylor_frames_2d_x2.png"),
    );
    let runs: Vec<Run> = RUNS.iter().map(|r| read(r.0)).collect();

    // spectra of the 2D front at a few times
    let r = &runs[0];
    let mut sp = Plot::new("front spectrum, 2D", "wavenumber k (periods per cell)", "P(k) (l²)");
    sp.xlog = true;
    sp.ylog = true;
    for &k in &[1usize, 5, 10, 20, 30, 40] {
        if let Some(f) = r.fronts.get(k) {
            let p = front::spectrum(f);
            sp.add(
                &format!("t = {:.0} τ", r.times[k]),
                p.iter().enumerate().map(|(i, v)| ((i + 1) as f64, *v)).filter(|q| q.1 > 0.0).collect(),
                true,
                false,
            );
        }
    }
    sp.write(Path::new("paper/rayleigh_taylor_spectra.png"), 800, 560).unwrap();

    // wavelength over time (physical time, the wavelength over the cell width) and fingers
    let mut wl = Plot::new("dominant and mean wavelength of the front", "t (ms)", "λ / L");
    let mut fi = Plot::new("fingers", "t (ms)", "fingers");
    let mut csv = String::from("run,record,t_tau,t_ms,front_mean,front_rms,wavelength_peak,wavelength_mean,fingers\n");
    for r in &runs {
        let st: Vec<front::FrontStats> = r.fronts.iter().map(|f| front::stats(f, r.l)).collect();
        let ms = |t: f64| t * r.tau * 1e3;
        wl.add(
            &format!("{} λ̄", r.tag),
            r.times
                .iter()
                .zip(&st)
                .map(|(t, s)| (ms(*t), s.mean_wavelength / r.width))
                .filter(|p| p.1.is_finite())
                .collect(),
            true,
            false,
        );
        wl.add(
            &format!("{} λ*", r.tag),
            r.times
                .iter()
                .zip(&st)
                .map(|(t, s)| (ms(*t), s.wavelength / r.width))
                .filter(|p| p.1.is_finite())
                .collect(),
            false,
            true,
        );
        fi.add(r.tag, r.times.iter().zip(&st).map(|(t, s)| (ms(*t), s.fingers as f64)).collect(), true, true);
        for (k, (t, s)) in r.times.iter().zip(&st).enumerate() {
            csv.push_str(&format!(
                "{},{k},{t},{:.4},{:.4},{:.4},{:.4},{:.4},{}\n",
                r.tag,
                ms(*t),
                s.mean,
                s.rms,
                s.wavelength,
                s.mean_wavelength,
                s.fingers
            ));
        }
    }
    wl.write(Path::new("paper/rayleigh_taylor_wavelength.png"), 800, 560).unwrap();
    fi.write(Path::new("paper/rayleigh_taylor_fingers.png"), 800, 560).unwrap();
    std::fs::write("paper/rayleigh_taylor_fronts.csv", csv).unwrap();

    // width and scaling collapse, of the front displacement and of the lateral density
    let mut wp = Plot::new("front displacement width W(t)", "t (τ)", "W (l)");
    wp.xlog = true;
    wp.ylog = true;
    let mut table = String::from(
        "run,observable,dx_max_l,beta,beta_se,alpha,alpha_se,alpha_points,z,z_se,z_points,z_ratio,z_ratio_se,t_saturation_tau,front_fall_rate_l_per_tau,tau_s\n",
    );
    let mut cp = Plot::new("Family–Vicsek collapse of the front, 2D", "t / Δx^z", "C(Δx, t) / Δx^α");
    cp.xlog = true;
    cp.ylog = true;
    let mut dp = Plot::new("lateral density differences, 2D", "t (τ)", "C_ρ(Δx, t)");
    dp.xlog = true;
    dp.ylog = true;
    for r in &runs {
        for (obs, hist) in [("front", &r.fronts), ("density", &r.density)] {
            let (dxs, w, c) = front::roughness(hist, r.l);
            let st: Vec<front::FrontStats> = r.fronts.iter().map(|f| front::stats(f, r.l)).collect();
            let dx_max = front::scaling_range(&w, &st);
            let fv = front::family_vicsek_below(&r.times, &dxs, &w, &c, dx_max);
            let t0 = r.times[0];
            if obs == "front" {
                wp.add(
                    r.tag,
                    r.times.iter().zip(&w).skip(1).map(|(t, v)| (t - t0, *v)).filter(|p| p.1 > 0.0).collect(),
                    true,
                    true,
                );
            }
            let g =
                |f: &Option<front::Fit>| f.map(|f| (f.slope, f.stderr, f.points)).unwrap_or((f64::NAN, f64::NAN, 0));
            let (b, a, z) = (g(&fv.beta), g(&fv.alpha), g(&fv.z));
            let zr = fv.z_from_ratio.unwrap_or((f64::NAN, f64::NAN));
            table.push_str(&format!(
                "{},{obs},{:.2},{:.4},{:.4},{:.4},{:.4},{},{:.4},{:.4},{},{:.4},{:.4},{:.2},{:.5},{:.4e}\n",
                r.tag,
                dx_max.min(dxs.last().copied().unwrap_or(0.0)),
                b.0,
                b.1,
                a.0,
                a.1,
                a.2,
                z.0,
                z.1,
                z.2,
                zr.0,
                zr.1,
                fv.t_saturation,
                r.summary["front"]["front_fall_rate"].as_f64().unwrap_or(f64::NAN),
                r.tau
            ));
            eprintln!(
                "{} {obs}: β {} α {} z {} (α/β {:.3} ± {:.3}), saturation at {:.1} τ",
                r.tag,
                pm(&fv.beta),
                pm(&fv.alpha),
                pm(&fv.z),
                zr.0,
                zr.1,
                fv.t_saturation
            );
            if r.tag == "2d" {
                // the collapse uses the fitted α and, where z was not measurable, z = α/β
                let zc = if z.0.is_finite() { z.0 } else { zr.0 };
                for (m, dx) in dxs.iter().enumerate().step_by(2) {
                    let pts: Vec<(f64, f64)> =
                        r.times.iter().zip(&c).skip(1).map(|(t, row)| (t - t0, row[m])).collect();
                    if obs == "front" {
                        cp.add(
                            &format!("Δx = {dx:.0} l"),
                            pts.iter()
                                .map(|(t, v)| (t / dx.powf(zc), v / dx.powf(a.0)))
                                .filter(|p| p.1 > 0.0)
                                .collect(),
                            false,
                            true,
                        );
                    } else {
                        dp.add(
                            &format!("Δx = {dx:.0} l"),
                            pts.into_iter().filter(|p| p.1 > 0.0).collect(),
                            true,
                            false,
                        );
                    }
                }
            }
        }
    }
    wp.write(Path::new("paper/rayleigh_taylor_width.png"), 800, 560).unwrap();
    cp.write(Path::new("paper/rayleigh_taylor_collapse.png"), 800, 560).unwrap();
    dp.write(Path::new("paper/rayleigh_taylor_density.png"), 800, 560).unwrap();
    std::fs::write("paper/rayleigh_taylor.csv", table).unwrap();
}
