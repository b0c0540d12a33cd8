//! 2D against 3D at matched parameters (issue 8, part 4): `paper/2d_vs_3d.md`.
//!
//! `cargo run --release --example two_d_vs_three_d`
//!
//! Matched: the grains (d ∈ [0.35, 0.5] l, r = 0.8, smooth, time-of-contact), the gas
//! (Pe = 2e-4, φmin = 0.25, implicit BE + MIC(0)-PCG at 1e-8, lattice l = 1), Fr = 1, and the
//! solid fraction φs the gas sees (2D: φs = (2/3) × area fraction; 3D: the volume fraction).
//! Reduced sizes, run one after the other on one thread:
//! - **settling curve**: a uniform random suspension at φs = 0.25, 0.31, 0.38 in a box 20 l
//!   wide (2D) or 6 l × 6 l (3D), 25 l high, open top, 10 τ with five records (every 2 τ), the
//!   paper's settling-speed procedure (`diagnostics::sedimentation`);
//! - **U_mf**: a settled bed (2D: 3000 discs, 20 l wide; 3D: 6000 spheres, 6 l × 6 l), open
//!   top, superficial gas speeds U = 0.01, 0.02, 0.05 (U_mf from the slope of ΔP/W over the
//!   fixed-bed points, ΔP/W < 0.8) and 0.3 (fluidized: ΔP/W ≈ 1), 6 τ each, ΔP averaged over the second half as in
//!   `examples/min_fluidization.rs`;
//! - **bubbles**: a settled bed about 17 l deep (2D: 4000 discs in 40 l × 28 l; 3D: 11 000
//!   spheres in 10 l × 5 l × 28 l), gas injected across the bottom at 0.4 U0 (twice the
//!   paper's), equal removal at the closed top, 16 τ, outputs every 0.5 τ, the bubble tracker
//!   of the run driver (void: node φs < 0.2, ≥ 4 nodes);
//! - **cost per grain-step** of every run (stepping only).
mod common;
use grainflow::collide::CollisionBackend;
use grainflow::diagnostics::sedimentation::{model_consistent, paper_eq20};
use grainflow::output::{self, RunOptions};
use grainflow::scene;
use grainflow::space::{fraction_map, max_random_fraction};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn mean_sphere_measure<const D: usize>() -> f64 {
    // E[measure] for d uniform in [0.35, 0.5]
    let (a, b) = (0.35f64, 0.5f64);
    if D == 2 {
        std::f64::consts::PI / 4.0 * (b.powi(3) - a.powi(3)) / (3.0 * (b - a))
    } else {
        std::f64::consts::PI / 6.0 * (b.powi(4) - a.powi(4)) / (4.0 * (b - a))
    }
}

fn base<const D: usize>() -> (&'static str, f64) {
    if D == 2 { ("20.0", 20.0) } else { ("6.0, 6.0", 36.0) }
}

struct Settle {
    dim: usize,
    phi_target: f64,
    phi: f64,
    u: f64,
    grains: usize,
    ns: f64,
    wall: f64,
}

fn settling<const D: usize>(phi: f64) -> Settle {
    let (w, area) = base::<D>();
    let height = 25.0;
    let fraction = phi / fraction_map::<D>();
    let count = (fraction * area * height / mean_sphere_measure::<D>()).round() as usize;
    let text = format!(
        "name = \"settle_{D}d\"\ndim = {D}\nseed = 31\n[domain]\nsize = [{w}, \"auto\"]\n[grains]\ninit = \"random\"\n\
         count = {count}\ndiameter = [0.35, 0.5]\nfraction = {fraction}\n[collisions]\nrestitution = 0.8\n\
         [gas]\npeclet = 2e-4\ntop = \"open\"\n[run]\nduration = 10.0\noutput_every = 2.0\n[output]\nframes = false\n"
    );
    let spec = scene::parse(&text, &[]).unwrap();
    let mut b = scene::build::<D>(&spec, Path::new(".")).unwrap();
    let out = PathBuf::from(format!("out/2d_vs_3d/settle_{D}d_{phi:.2}"));
    let o = output::run(&mut b, &RunOptions { out, force: true, progress: Some(false) }).unwrap();
    assert_eq!(o.status, grainflow::output::RunStatus::Completed, "{:?}", o.message);
    let (p, u) = o.settling.expect("settling point");
    let n = b.sim.grains.len();
    let ns = 1e9 * o.wall_seconds / (o.steps as f64 * n as f64);
    eprintln!(
        "{D}D settling φs {phi}: measured φs {p:.3}, u {u:.4}, model {:.4}, {:.1} s",
        model_consistent(p),
        o.wall_seconds
    );
    Settle { dim: D, phi_target: phi, phi: p, u, grains: n, ns, wall: o.wall_seconds }
}

struct Umf {
    dim: usize,
    points: Vec<(f64, f64)>,
    phi_bed: f64,
    grains: usize,
    ns: f64,
}

fn umf<const D: usize>(speeds: &[f64]) -> Umf {
    let (w, area) = base::<D>();
    let (height, count) = if D == 2 { (40.0, 3000) } else { (24.0, 6000) };
    let scene_text = |init: &str, rate: f64| {
        format!(
            "dim = {D}\nseed = 4\n[domain]\nsize = [{w}, {height}]\n[grains]\ninit = \"{init}\"\ncount = {count}\n\
             diameter = [0.35, 0.5]\n{}[collisions]\nrestitution = 0.8\n[gas]\npeclet = 2e-4\ntop = \"open\"\n\
             [[gas.injection]]\nregion = \"bottom\"\nrate = {rate}\n[run]\nduration = 6.0\noutput_every = 1.0\n\
             [output]\nframes = false\n",
            if init == "lattice" { "spacing = 0.5\n" } else { "" }
        )
    };
    // settle once; every speed starts from the same bed
    let settled = {
        let spec = scene::parse(&scene_text("settled", 1e-9), &[]).unwrap();
        scene::build::<D>(&spec, Path::new(".")).unwrap().sim.grains
    };
    let pe = 2e-4;
    let weight = pe * fraction_map::<D>() * settled.total_measure() / area;
    let (mut points, mut phi_sum, mut ns_sum) = (Vec::new(), 0.0, 0.0);
    for &u in speeds {
        // a cheap template (lattice), its grains replaced by the settled bed
        let spec = scene::parse(&scene_text("lattice", u * area), &[]).unwrap();
        let mut b = scene::build::<D>(&spec, Path::new(".")).unwrap();
        let sim = &mut b.sim;
        sim.grains = settled.clone();
        for v in sim.grains.vel.iter_mut() {
            *v = grainflow::space::Vector::zeros();
        }
        sim.grains.forget_collisions();
        sim.collider.invalidate();
        let steps = b.derived.steps;
        let (mut dp_sum, mut n, mut phi_acc) = (0.0, 0usize, 0.0);
        let start = std::time::Instant::now();
        for s in 0..steps {
            sim.advance().unwrap();
            if s >= steps / 2 && s % 50 == 0 {
                let m = common::bed_sample(sim, area);
                dp_sum += m.dp;
                phi_acc += m.phi_bed;
                n += 1;
            }
        }
        ns_sum += 1e9 * start.elapsed().as_secs_f64() / (steps as f64 * sim.grains.len() as f64);
        let r = dp_sum / n as f64 / weight;
        phi_sum += phi_acc / n as f64;
        eprintln!("{D}D U = {u}: ΔP/W = {r:.4}, φs {:.3}", phi_acc / n as f64);
        points.push((u, r));
    }
    Umf {
        dim: D,
        points,
        phi_bed: phi_sum / speeds.len() as f64,
        grains: settled.len(),
        ns: ns_sum / speeds.len() as f64,
    }
}

struct Bubbles {
    dim: usize,
    grains: usize,
    json: serde_json::Value,
    ns: f64,
    wall: f64,
    series: String,
}

fn bubbles<const D: usize>() -> Bubbles {
    let (size, count, area) = if D == 2 { ("[40.0, 28.0]", 4000, 40.0) } else { ("[10.0, 5.0, 28.0]", 11000, 50.0) };
    let rate = 0.4 * area;
    let text = format!(
        "name = \"bubbles_{D}d\"\ndim = {D}\nseed = 41\n[domain]\nsize = {size}\n[grains]\ninit = \"settled\"\ncount = {count}\n\
         diameter = [0.35, 0.5]\nlayers = 8\n[collisions]\nrestitution = 0.8\n[gas]\npeclet = 2e-4\ntop = \"closed\"\n\
         [[gas.injection]]\nregion = \"bottom\"\nrate = {rate}\n[[gas.removal]]\nregion = \"top\"\nrate = {rate}\n\
         [run]\nduration = 16.0\noutput_every = 0.5\n[output]\nframes = false\nbubbles = true\n"
    );
    let spec = scene::parse(&text, &[]).unwrap();
    let mut b = scene::build::<D>(&spec, Path::new(".")).unwrap();
    let out = PathBuf::from(format!("out/2d_vs_3d/bubbles_{D}d"));
    let o = output::run(&mut b, &RunOptions { out: out.clone(), force: true, progress: Some(false) }).unwrap();
    assert_eq!(o.status, grainflow::output::RunStatus::Completed, "{:?}", o.message);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let series = std::fs::read_to_string(out.join("series.csv")).unwrap();
    let n = b.sim.grains.len();
    eprintln!("{D}D bubbles: {:.1} s, {}", o.wall_seconds, json["bubbles"]);
    Bubbles {
        dim: D,
        grains: n,
        json,
        ns: 1e9 * o.wall_seconds / (o.steps as f64 * n as f64),
        wall: o.wall_seconds,
        series,
    }
}

/// Mean of a series.csv column over the rows with t ≥ t0.
fn series_mean(csv: &str, col: &str, t0: f64) -> f64 {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let c = header.iter().position(|h| *h == col).unwrap();
    let vals: Vec<f64> = lines
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let t: f64 = f[0].parse().ok()?;
            if t >= t0 { f[c].parse().ok() } else { None }
        })
        .collect();
    vals.iter().sum::<f64>() / vals.len().max(1) as f64
}

/// U_mf from the fixed-bed points (ΔP/W < 0.8): least-squares slope of ΔP/W = U/U_mf
/// through 0.
fn fit_umf(points: &[(f64, f64)]) -> f64 {
    let fixed: Vec<&(f64, f64)> = points.iter().filter(|p| p.1 < 0.8).collect();
    let sxy: f64 = fixed.iter().map(|p| p.0 * p.1).sum();
    let sxx: f64 = fixed.iter().map(|p| p.0 * p.0).sum();
    sxx / sxy
}

fn fmt(v: &[f64], prec: usize) -> String {
    v.iter().map(|x| format!("{x:.prec$}")).collect::<Vec<_>>().join(", ")
}

/// Mean 3D/2D cost ratio of the sedimentation runs.
fn settle_cost_ratio(settle: &[Settle], phis: &[f64]) -> f64 {
    let r: Vec<f64> = phis
        .iter()
        .map(|&p| {
            let a = settle.iter().find(|s| s.dim == 2 && s.phi_target == p).unwrap();
            let b = settle.iter().find(|s| s.dim == 3 && s.phi_target == p).unwrap();
            b.ns / a.ns
        })
        .collect();
    r.iter().sum::<f64>() / r.len() as f64
}

fn main() {
    let t0 = std::time::Instant::now();
    let load0 = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let phis = [0.25, 0.31, 0.38];
    let mut settle = Vec::new();
    for &p in &phis {
        settle.push(settling::<2>(p));
        settle.push(settling::<3>(p));
    }
    let speeds = [0.01, 0.02, 0.05, 0.3];
    let umf2 = umf::<2>(&speeds);
    let umf3 = umf::<3>(&speeds);
    let bub2 = bubbles::<2>();
    let bub3 = bubbles::<3>();
    let load1 = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();

    let mut md = String::new();
    let _ = writeln!(md, "# 2D against 3D at matched parameters\n");
    let _ = writeln!(
        md,
        "Generated by `cargo run --release --example two_d_vs_three_d` in {:.0} s (one thread; load average {} at start, {} at the end, 2 shared cores: absolute times are upper bounds, 2D/3D ratios within this run compare). Run directories: `out/2d_vs_3d/`.\n",
        t0.elapsed().as_secs_f64(),
        load0.split_whitespace().take(3).collect::<Vec<_>>().join(" "),
        load1.split_whitespace().take(3).collect::<Vec<_>>().join(" ")
    );
    let _ = writeln!(
        md,
        "Matched: grains d ∈ [0.35, 0.5] l, r = 0.8, smooth, time-of-contact; Pe = 2e-4, Fr = 1, φmin = 0.25, lattice l = 1, implicit BE + MIC(0)-PCG at 1e-8; the solid fraction φs the gas sees (2D: (2/3) × area fraction, 3D: volume fraction). **Reduced sizes** (stated per section) so that everything runs in a few minutes; the paper-size 2D runs are in `README.md` (Figs. 3–5).\n"
    );

    let _ = writeln!(md, "## Settling curve\n");
    let _ = writeln!(
        md,
        "Uniform random suspension, 25 l high, 2D 20 l wide / 3D 6 l × 6 l, open top, 10 τ, five records (every 2 τ), settling point by the paper's procedure (as `fig4.md`).\n"
    );
    let _ = writeln!(
        md,
        "| φs target | D | grains | φs measured | u/U0 | (1−φs)³/φs | eq. 20 | dev. from (1−φs)³/φs | ns/grain-step | wall s |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|");
    for s in &settle {
        let m = model_consistent(s.phi);
        let _ = writeln!(
            md,
            "| {:.2} | {} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:+.1} % | {:.0} | {:.1} |",
            s.phi_target,
            s.dim,
            s.grains,
            s.phi,
            s.u,
            m,
            paper_eq20(s.phi),
            100.0 * (s.u / m - 1.0),
            s.ns,
            s.wall
        );
    }
    let _ = writeln!(md);
    for &p in &phis {
        let a = settle.iter().find(|s| s.dim == 2 && s.phi_target == p).unwrap();
        let b = settle.iter().find(|s| s.dim == 3 && s.phi_target == p).unwrap();
        let _ = writeln!(
            md,
            "- φs = {p:.2}: u(2D)/u(3D) = {:.3}, u/((1−φs)³/φs): 2D {:.3}, 3D {:.3}",
            a.u / b.u,
            a.u / model_consistent(a.phi),
            b.u / model_consistent(b.phi)
        );
    }

    let _ = writeln!(md, "\n## Minimum fluidization\n");
    let _ = writeln!(
        md,
        "Settled bed (the scene's `settled` init, 2 τ), 2D 3000 discs 20 l wide, 3D 6000 spheres 6 l × 6 l, open top; ΔP between the bottom row and the bed surface over the second half of 6 τ, W = Pe c_D Σ V_i / A the bed weight per area. U_mf is the fixed-bed slope (least squares through 0 over the points with ΔP/W < 0.8).\n"
    );
    let _ = writeln!(
        md,
        "| D | grains | bed φs | ΔP/W at U = 0.01 | 0.02 | 0.05 | 0.3 | U_mf (slope) | Carman–Kozeny (1−φs)³/φs | ratio | ns/grain-step |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|");
    for u in [&umf2, &umf3] {
        let fit = fit_umf(&u.points);
        let ck = -model_consistent(u.phi_bed);
        let _ = writeln!(
            md,
            "| {} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.2} | {:.0} |",
            u.dim,
            u.grains,
            u.phi_bed,
            u.points[0].1,
            u.points[1].1,
            u.points[2].1,
            u.points[3].1,
            fit,
            ck,
            fit / ck,
            u.ns
        );
    }

    let _ = writeln!(md, "\n## Bubbles\n");
    let _ = writeln!(
        md,
        "Settled bed in colour layers about 17 l deep, 2D 4000 discs in 40 l × 28 l, 3D 11 000 spheres in 10 l × 5 l × 28 l; 0.4 U0 injected across the bottom (twice the paper's superficial speed), equal removal at the closed top, 16 τ, bubble tracker every 0.5 τ (void: node φs < 0.2, ≥ 4 nodes; in 3D a node control volume is a cube, so the same threshold and node count describe a smaller void relative to the bed).\n"
    );
    let _ = writeln!(
        md,
        "| D | grains | bubbles per output (t ≥ 4 τ) | coalescences | rise samples | mean rise speed (l/τ) | mean equivalent D (l) | 0.5 √(g D) (2D) / 0.71 √(g D) (3D) | ns/grain-step | wall s |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|");
    for b in [&bub2, &bub3] {
        let j = &b.json["bubbles"];
        let d = j["mean_equivalent_diameter_of_samples"].as_f64().unwrap_or(0.0);
        let c = if b.dim == 2 { 0.5 } else { 0.711 };
        let _ = writeln!(
            md,
            "| {} | {} | {:.2} | {} | {} | {:.3} | {:.2} | {:.3} | {:.0} | {:.1} |",
            b.dim,
            b.grains,
            series_mean(&b.series, "bubbles", 4.0),
            j["coalescences"],
            j["rise_samples"],
            j["mean_rise_velocity"].as_f64().unwrap_or(0.0),
            d,
            c * d.sqrt(),
            b.ns,
            b.wall
        );
    }
    let _ = writeln!(md, "\nBubble counts by height band (bubbles per output, mean measure):\n");
    for b in [&bub2, &bub3] {
        let bands = b.json["bubbles"]["by_height"].as_array().cloned().unwrap_or_default();
        let cells: Vec<String> = bands
            .iter()
            .map(|band| {
                format!(
                    "{:.0}–{:.0} l: {:.2} ({:.1})",
                    band["height_from"].as_f64().unwrap_or(0.0),
                    band["height_to"].as_f64().unwrap_or(0.0),
                    band["bubbles_per_output"].as_f64().unwrap_or(0.0),
                    band["mean_measure"].as_f64().unwrap_or(0.0)
                )
            })
            .collect();
        let _ = writeln!(md, "- {}D: {}", b.dim, cells.join("; "));
    }

    let _ = writeln!(md, "\n## Cost per grain-step (ns, stepping only)\n");
    let _ = writeln!(md, "| run | 2D | 3D | 3D/2D |");
    let _ = writeln!(md, "|---|---|---|---|");
    for &p in &phis {
        let a = settle.iter().find(|s| s.dim == 2 && s.phi_target == p).unwrap();
        let b = settle.iter().find(|s| s.dim == 3 && s.phi_target == p).unwrap();
        let _ = writeln!(md, "| sedimentation φs = {p:.2} | {:.0} | {:.0} | {:.2} |", a.ns, b.ns, b.ns / a.ns);
    }
    let _ = writeln!(
        md,
        "| fixed/fluidized bed (U_mf runs, mean) | {:.0} | {:.0} | {:.2} |",
        umf2.ns,
        umf3.ns,
        umf3.ns / umf2.ns
    );
    let _ = writeln!(md, "| bubbling bed | {:.0} | {:.0} | {:.2} |", bub2.ns, bub3.ns, bub3.ns / bub2.ns);
    let _ = writeln!(
        md,
        "\nFractions the random-mixture packer accepts (before any settling; settled beds end denser, see the U_mf table): 2D area fraction {:.2} (φs = {:.3} after the map), 3D volume fraction {:.2}.\n",
        max_random_fraction::<2>(),
        max_random_fraction::<2>() * fraction_map::<2>(),
        max_random_fraction::<3>()
    );
    // ---------------------------------------------------------------- the 2/3 map
    let s2: Vec<&Settle> = settle.iter().filter(|s| s.dim == 2).collect();
    let s3: Vec<&Settle> = settle.iter().filter(|s| s.dim == 3).collect();
    let dev = |v: &[&Settle]| {
        let d: Vec<f64> = v.iter().map(|s| 100.0 * (s.u / model_consistent(s.phi) - 1.0)).collect();
        (d.iter().copied().fold(f64::INFINITY, f64::min), d.iter().copied().fold(f64::NEG_INFINITY, f64::max))
    };
    let (d2lo, d2hi) = dev(&s2);
    let (d3lo, d3hi) = dev(&s3);
    let ratio: Vec<f64> = phis
        .iter()
        .map(|&p| {
            let a = settle.iter().find(|s| s.dim == 2 && s.phi_target == p).unwrap();
            let b = settle.iter().find(|s| s.dim == 3 && s.phi_target == p).unwrap();
            a.u / b.u
        })
        .collect();
    // without the map: the Darcy law evaluated at the 2D area fraction
    let unmapped: Vec<f64> = s2.iter().map(|s| s.u / model_consistent(s.phi / fraction_map::<2>())).collect();
    let (f2, f3) = (fit_umf(&umf2.points), fit_umf(&umf3.points));
    let _ = writeln!(
        md,
        "## What the 2/3 area→volume map gets right and wrong
"
    );
    let _ = writeln!(
        md,
        "**Right: the permeability scale of a suspension.** At the same φs the 2D settling speeds lie on the Darcy law (1−φs)³/φs within {d2lo:+.0} … {d2hi:+.0} %, the 3D ones within {d3lo:+.0} … {d3hi:+.0} %; u(2D)/u(3D) = {} at φs = {}. Without the map (the law evaluated at the 2D area fraction) the measured 2D speeds would be {}× the prediction: the map is what puts discs on the spheres' curve. In the fluidized state both dimensions carry the whole bed (ΔP/W = {:.3} in 2D and {:.3} in 3D at U = 0.3), which the map does not touch (the force balance holds in either dimension).\n",
        fmt(&ratio, 2),
        fmt(&phis, 2),
        fmt(&unmapped, 1),
        umf2.points[3].1,
        umf3.points[3].1
    );
    let _ = writeln!(
        md,
        "**Wrong: dense packings.** A settled 2D bed of discs (area fraction ≈ {:.2}) maps to φs = {:.3}, looser than the 3D random packing of the same grains ({:.3}): the map is linear, but the discs' contact network jams at an area fraction whose image is far below sphere random close packing. The 2D bed is therefore more permeable than a 3D bed of the same grains: Carman–Kozeny U_mf {:.3} (2D) against {:.3} (3D), measured {f2:.3} against {f3:.3} (ratio to Carman–Kozeny {:.2} and {:.2}: both fixed beds are less permeable than κ(φ̄s), the node-scale φs noise of `README.md`'s minimum-fluidization section, more so in 3D where κ is steeper at the higher φs). Bubbling, which depends on the excess U/U_mf and on how the dense phase holds gas, differs accordingly (table above). A 2D fluidized bed with the map is a model of a looser 3D bed, not of the same one.\n",
        umf2.phi_bed / fraction_map::<2>(),
        umf2.phi_bed,
        umf3.phi_bed,
        -model_consistent(umf2.phi_bed),
        -model_consistent(umf3.phi_bed),
        f2 / -model_consistent(umf2.phi_bed),
        f3 / -model_consistent(umf3.phi_bed)
    );
    let _ = writeln!(
        md,
        "**Caveats.** The 3D columns are narrow (6 l × 6 l: walls within 3 l of every grain) and the settling points come from five records of a 10 τ transient; `paper/README.md`'s Fig. 4 table has the 3D points +14.9 % (φs 0.32) and +26.0 % (0.40) above the law in an 8 l × 8 l column of 40 000 spheres over 20 τ (an earlier −13 … −18 % came from a column so short that its last records measured the consolidating bed), the same sign as here: the 3D suspension settles faster than the law, by more the older and denser it is (its structured lattice is more permeable than κ at the mean φs), and the size of the excess depends on the set-up. Cost: 3D costs {:.1}–{:.1}× more per grain-step than 2D (more neighbours per grain, 8 halo nodes instead of 4, a 3D pressure solve), and a 3D scene needs far more grains for the same box in l.\n",
        [settle_cost_ratio(&settle, &phis), bub3.ns / bub2.ns, umf3.ns / umf2.ns]
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min),
        [settle_cost_ratio(&settle, &phis), bub3.ns / bub2.ns, umf3.ns / umf2.ns]
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max)
    );
    std::fs::create_dir_all("paper").unwrap();
    std::fs::write("paper/2d_vs_3d.md", md).unwrap();
    eprintln!("wrote paper/2d_vs_3d.md in {:.0} s", t0.elapsed().as_secs_f64());
}
