//! The adaptive dt study (issue 22): `paper/time_vs_error_adaptive.{csv,md,png}`.

use super::*;

/// The scenes of the adaptive study.
#[derive(Clone, Copy, PartialEq)]
enum AScene {
    Sedimentation,
    FluidizedBed,
    DryPour,
}

impl AScene {
    fn name(self) -> &'static str {
        match self {
            AScene::Sedimentation => "sedimentation",
            AScene::FluidizedBed => "fluidized_bed",
            AScene::DryPour => "dry_pour",
        }
    }
    fn t_end(self) -> f64 {
        match self {
            AScene::DryPour => 8.0,
            s => Scene::t_end(if s == AScene::Sedimentation { Scene::Sedimentation } else { Scene::FluidizedBed }),
        }
    }
    fn text(self) -> String {
        match self {
            AScene::Sedimentation => Scene::Sedimentation.text(),
            AScene::FluidizedBed => Scene::FluidizedBed.text(),
            AScene::DryPour => "dim = 2\nseed = 23\n[domain]\nsize = [20.0, 40.0]\n[grains]\ninit = \"random\"\n\
                 count = 2000\ndiameter = [0.35, 0.5]\n[collisions]\nrestitution = 0.8\n[run]\nduration = 1.0\n\
                 output_every = 1.0\n[output]\nframes = false\n"
                .into(),
        }
    }
    /// The collision scheme of the shipped scene it stands for.
    fn sets(self) -> Vec<String> {
        match self {
            AScene::FluidizedBed => vec![],
            _ => vec!["collisions.resting=contact_dynamics".into(), "collisions.sleep=true".into()],
        }
    }
}

/// One run of the adaptive study: observables, cost.
struct ARun {
    early: Vec<Vec<f64>>,
    pressure: Vec<Vec<f64>>,
    observable: f64,
    /// The dry pour's final mean height; the fluidized bed's mean bubble count.
    second: f64,
    max_overlap: f64,
    steps: u64,
    cpu: f64,
}

/// `dt`: a fixed step, or `None` for the adaptive one at `safety`.
fn run_adaptive_case(
    scene: AScene,
    dt: Option<f64>,
    safety: f64,
    pressure: &str,
    bed: Option<&Grains<2>>,
) -> Result<ARun, String> {
    let t_end = scene.t_end();
    // samples every 0.05 τ: the output interval, which the adaptive dt lands on exactly
    let sample = 0.05;
    let mut set = scene.sets();
    set.extend([format!("run.duration={t_end}"), format!("run.output_every={sample}")]);
    match dt {
        Some(dt) => set.push(format!("collisions.dt={dt:e}")),
        None => set.extend(["collisions.dt=\"adaptive\"".to_string(), format!("collisions.dt_safety={safety}")]),
    }
    if scene != AScene::DryPour {
        set.push(format!("gas.solver={pressure}"));
    }
    let mut b = build_from(&scene.text(), &set, bed)?;
    let sim = &mut b.sim;
    let n = sim.grains.len() as f64;
    let z0 = sim.grains.pos.iter().map(|x| x[1]).sum::<f64>() / n;
    let (mut early, mut pressure_at, mut acc, mut n_acc, mut bub, mut n_bub) =
        (Vec::new(), Vec::new(), 0.0, 0usize, 0.0, 0usize);
    let mut max_overlap = 0.0f64;
    let start = thread_cpu_seconds();
    let mut k = 0u64; // samples taken
    while k < (t_end / sample).round() as u64 {
        let s = sim.advance().map_err(|e| e.to_string())?;
        max_overlap = max_overlap.max(s.max_overlap);
        let t = sim.time();
        if (t / sample - (k + 1) as f64).abs() > 1e-6 {
            continue;
        }
        k += 1;
        let tk = k as f64 * sample;
        let near = |x: f64| (tk - x).abs() < 1e-9;
        if let Some(gas) = sim.gas.as_ref() {
            if near(0.2) || near(0.4) {
                early.push(gas.pressure().to_vec());
            }
            if (tk - tk.round()).abs() < 1e-9 {
                pressure_at.push(gas.pressure().to_vec());
            }
        }
        if tk > 1.0 - 1e-9 {
            acc += match scene {
                AScene::Sedimentation => sim.grains.vel.iter().map(|v| v[1]).sum::<f64>() / n,
                AScene::FluidizedBed => sim.grains.pos.iter().map(|x| x[1]).sum::<f64>() / n - z0,
                AScene::DryPour => sim.grains.pos.iter().map(|x| x[1]).sum::<f64>() / n,
            };
            n_acc += 1;
            if scene == AScene::FluidizedBed && k.is_multiple_of(5) {
                let gas = sim.gas.as_ref().unwrap();
                bub += bubbles::find(gas.grid(), &gas.fields().solid_fraction_raw, 0.2, 4).len() as f64;
                n_bub += 1;
            }
        }
    }
    let cpu = thread_cpu_seconds() - start;
    let second = match scene {
        AScene::DryPour => sim.grains.pos.iter().map(|x| x[1]).sum::<f64>() / n,
        AScene::FluidizedBed => bub / n_bub.max(1) as f64,
        AScene::Sedimentation => 0.0,
    };
    Ok(ARun { early, pressure: pressure_at, observable: acc / n_acc as f64, second, max_overlap, steps: sim.step, cpu })
}

/// (early pressure error, late pressure error, observable error, second observable error)
fn adaptive_errors(o: &ARun, r: &ARun) -> [f64; 4] {
    let mean = |a: &[Vec<f64>], b: &[Vec<f64>]| {
        if b.is_empty() { f64::NAN } else { a.iter().zip(b).map(|(x, y)| rel(x, y)).sum::<f64>() / b.len() as f64 }
    };
    let second = if r.second != 0.0 { ((o.second - r.second) / r.second).abs() } else { (o.second - r.second).abs() };
    [
        mean(&o.early, &r.early),
        mean(&o.pressure, &r.pressure),
        ((o.observable - r.observable) / r.observable).abs(),
        second,
    ]
}

/// The pointer from the whole-model front to the adaptive dt study.
pub(super) const ADAPTIVE_SECTION: &str = "\n## Adaptive dt (issue 22)\n\n\
    `collisions.dt = \"adaptive\"` (`docs/model.md` §15) against fixed dt at equal error on the \
    sedimentation, the fluidized bed and a dry pour: `paper/time_vs_error_adaptive.md` (table, \
    summary), `time_vs_error_adaptive.png`, `time_vs_error_adaptive.csv`; regenerated by \
    `cargo run --release --example time_vs_error -- --adaptive`.\n";

/// What the adaptive study measured (written with the data of 2026-12-21; rerunning the study
/// regenerates the tables above it, this reading is to be checked against them).
const ADAPTIVE_READING: &str = "\nReading (measured 2026-12-21 on the loaded machine, issue 22 session 10, (M25) counting the gaps): at these sizes and windows the observable errors sit at the scenes' noise floor — they do not fall steadily with dt (sedimentation: 1.5e-4 at dt = 4e-3, 2.5e-5 at 5e-4, 5.7e-4 at 2.5e-4; chaos, and sleeping in the contact-dynamics scenes) — and the adaptive dt's errors lie at that floor: within the range the fixed ladder 2.5e-4 … 1e-3 spans on the dry pour, at its top on the fluidized bed (1.85e-5 against 8.5e-6 … 1.8e-5, below the fixed recommended dt's 1.1e-4) and 12 % above its top on the sedimentation (8.8e-4 against 7.8e-4; the fixed recommended dt's 8.2e-4); the fluidized bed's bubble count is 0 in every run (4 τ at 0.4 U0 is too early for voids). What the adaptive dt buys is the recommended dt's overlap design at fewer steps: its largest overlap stays at 0.12–0.53 % of a diameter (the fixed recommended dt's 0.07–0.50 %), where on the dry pour the fixed dt 5e-4, at 16 000 steps against the adaptive 13 435, already overlaps 1.2 % and 1e-3 … 4e-3 overlap 2.6–10.7 %. The steps fall 1.7–1.8× on the gas scenes (the gas bound (M26) of the dense bed and the approach speeds of the suspension) and 3.05× on the dry pour (2.35× before (M25) counted the gaps); the CPU time less (1.25–1.96×): the bound costs a pass over the Verlet pairs every step.\n";

const ADAPTIVE_DTS: [f64; 5] = [4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4];
const SAFETIES: [f64; 3] = [1.0, 0.5, 0.25];

pub(super) fn adaptive_study() {
    let t0 = std::time::Instant::now();
    let load0 = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    eprintln!("settling the fluidized bed once…");
    let bed = settled_bed();
    let mut csv = String::from(
        "scene,case,dt,safety,status,cpu_seconds,steps,max_overlap,rel_error_pressure_early,rel_error_pressure,rel_error_observable,rel_error_second,observable,observable_reference,second,second_reference\n",
    );
    for scene in [AScene::Sedimentation, AScene::FluidizedBed, AScene::DryPour] {
        let bed = (scene == AScene::FluidizedBed).then_some(&bed);
        let reference = run_adaptive_case(scene, Some(DT_REF), 1.0, "direct", bed).expect("reference");
        eprintln!("{}: reference {:.1} s, observable {:.5}", scene.name(), reference.cpu, reference.observable);
        // the scene's recommended dt: what a fixed run of it takes by default
        let rec = {
            let mut set = scene.sets();
            set.push(format!("run.output_every={}", 0.05));
            let spec = scene::parse(&scene.text(), &set).unwrap();
            scene::build::<2>(&spec, Path::new(".")).unwrap().derived.dt
        };
        let mut cases: Vec<(&str, Option<f64>, f64)> =
            ADAPTIVE_DTS.iter().map(|&dt| ("fixed", Some(dt), 1.0)).collect();
        cases.push(("fixed recommended", Some(rec), 1.0));
        cases.extend(SAFETIES.iter().map(|&s| ("adaptive", None, s)));
        for (case, dt, safety) in cases {
            let r = run_adaptive_case(scene, dt, safety, "implicit", bed);
            match r {
                Ok(o) => {
                    let e = adaptive_errors(&o, &reference);
                    eprintln!(
                        "  {case:>17} dt {} safety {safety}: {:.2} s, {} steps, e_P0 {:.2e} e_P {:.2e} e_obs {:.2e} e_2 {:.2e}, overlap {:.2e}",
                        dt.map_or("-".into(), |d| format!("{d:.2e}")),
                        o.cpu,
                        o.steps,
                        e[0],
                        e[1],
                        e[2],
                        e[3],
                        o.max_overlap
                    );
                    let _ = writeln!(
                        csv,
                        "{},{case},{},{safety},ok,{:.4},{},{:.4e},{:.4e},{:.4e},{:.4e},{:.4e},{:.6},{:.6},{:.6},{:.6}",
                        scene.name(),
                        dt.map_or(String::new(), |d| format!("{d:e}")),
                        o.cpu,
                        o.steps,
                        o.max_overlap,
                        e[0],
                        e[1],
                        e[2],
                        e[3],
                        o.observable,
                        reference.observable,
                        o.second,
                        reference.second
                    );
                }
                Err(err) => {
                    eprintln!("  {case} dt {dt:?}: refused: {err}");
                    let _ = writeln!(
                        csv,
                        "{},{case},{},{safety},\"{}\",,,,,,,,,,,",
                        scene.name(),
                        dt.map_or(String::new(), |d| format!("{d:e}")),
                        err.replace('"', "'").replace(',', ";")
                    );
                }
            }
        }
    }
    let load1 = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    std::fs::write("paper/time_vs_error_adaptive.csv", &csv).unwrap();
    let table = Table::parse(&csv);
    adaptive_figure(&table);
    adaptive_markdown(&table, t0.elapsed().as_secs_f64(), &load0, &load1);
}

fn adaptive_markdown(t: &Table, wall: f64, load0: &str, load1: &str) {
    let txt = |c: &str| t.text(c).unwrap();
    let (scene, case, dt, safety, status) = (txt("scene"), txt("case"), txt("dt"), txt("safety"), txt("status"));
    let col = |c: &str| t.column(c).unwrap();
    let (cpu, steps, ov) = (col("cpu_seconds"), col("steps"), col("max_overlap"));
    let (e0, ep, eo, e2) = (
        col("rel_error_pressure_early"),
        col("rel_error_pressure"),
        col("rel_error_observable"),
        col("rel_error_second"),
    );
    let load = |l: &str| l.split_whitespace().take(3).collect::<Vec<_>>().join(" ");
    let mut md = format!(
        "# Adaptive dt against fixed dt at equal error\n\n\
         Generated by `cargo run --release --example time_vs_error -- --adaptive` in {wall:.0} s (load average {} at \
         start, {} at the end; 2 shared cores, one thread per run; CPU time of the stepping loop's thread). Data: \
         `time_vs_error_adaptive.csv`; figure: `time_vs_error_adaptive.png` (observable error against steps and \
         against CPU time). The rule: `docs/model.md` §15.\n\n\
         Scenes (2000 discs each, the schemes of the shipped scenes): sedimentation (contact dynamics + sleeping, \
         3 τ; observable the settling speed over [1, 3] τ), fluidized bed (elastic rule, 0.4 U0, 4 τ; the bed \
         expansion over [1, 4] τ; second observable the mean bubble count), dry pour (contact dynamics + sleeping, \
         8 τ; the mean grain height over [1, 8] τ; second the final mean height). Errors against the fixed dt \
         1.25e-4 with direct pressure; every other run implicit pressure at the default tolerance 1e-6.\n\n\
         | scene | case | dt | safety | steps | CPU s | max overlap | e_P(0.2, 0.4 τ) | e_P(1, 2, … τ) | e_obs | e_second |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
        load(load0),
        load(load1)
    );
    let f = |v: f64| if v.is_nan() { "–".to_string() } else { format!("{v:.2e}") };
    for i in 0..t.rows.len() {
        if status[i] != "ok" {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | refused: {} | | | | | | |",
                scene[i], case[i], dt[i], safety[i], status[i]
            );
            continue;
        }
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {:.2} | {} | {} | {} | {} | {} |",
            scene[i],
            case[i],
            if dt[i].is_empty() { "adaptive" } else { dt[i] },
            if case[i] == "adaptive" { safety[i] } else { "" },
            steps[i],
            cpu[i],
            f(ov[i]),
            f(e0[i]),
            f(ep[i]),
            f(eo[i]),
            f(e2[i])
        );
    }
    // the summary: the adaptive dt at safety 1 against the fixed recommended dt
    md.push_str(
        "\nSummary: the adaptive dt (safety 1) against the scene's fixed recommended dt — steps and CPU time \
         of the fixed run over the adaptive one, and both observable errors beside the range the fixed ladder \
         2.5e-4 … 1e-3 spans (its own error at the recommended dt's size).\n\n\
         | scene | steps fixed / adaptive | CPU fixed / adaptive | e_obs adaptive | e_obs fixed recommended | e_obs fixed 2.5e-4 … 1e-3 |\n\
         |---|---|---|---|---|---|\n",
    );
    for name in ["sedimentation", "fluidized_bed", "dry_pour"] {
        let row = |c: &str, s: &str| {
            (0..t.rows.len()).find(|&i| scene[i] == name && case[i] == c && (s.is_empty() || safety[i] == s))
        };
        let (Some(ia), Some(ifx)) = (row("adaptive", "1"), row("fixed recommended", "")) else { continue };
        let ladder: Vec<f64> = (0..t.rows.len())
            .filter(|&i| scene[i] == name && case[i] == "fixed" && ["1e-3", "5e-4", "2.5e-4"].contains(&dt[i]))
            .map(|i| eo[i])
            .collect();
        let (lo, hi) = ladder.iter().fold((f64::INFINITY, 0.0f64), |(l, h), &e| (l.min(e), h.max(e)));
        let _ = writeln!(
            md,
            "| {name} | {:.2} | {:.2} | {} | {} | {} … {} |",
            steps[ifx] / steps[ia],
            cpu[ifx] / cpu[ia],
            f(eo[ia]),
            f(eo[ifx]),
            f(lo),
            f(hi)
        );
    }
    md.push_str(ADAPTIVE_READING);
    std::fs::write("paper/time_vs_error_adaptive.md", md).unwrap();
}

pub(super) fn adaptive_figure(t: &Table) {
    let txt = |c: &str| t.text(c).unwrap();
    let (scene, case, status) = (txt("scene"), txt("case"), txt("status"));
    let col = |c: &str| t.column(c).unwrap();
    let (cpu, steps, eo) = (col("cpu_seconds"), col("steps"), col("rel_error_observable"));
    let mut panels = Vec::new();
    for (name, title) in [
        ("sedimentation", "Sedimentation: settling speed"),
        ("fluidized_bed", "Fluidized bed: bed expansion"),
        ("dry_pour", "Dry pour: mean height"),
    ] {
        for (x, xl) in [(&steps, "steps"), (&cpu, "CPU time (s)")] {
            let mut p = Plot::new(title, xl, "observable error");
            p.xlog = true;
            p.ylog = true;
            for (label, keep) in [("fixed dt", "fixed"), ("adaptive dt, safety 1 … ¼", "adaptive")] {
                let mut pts: Vec<(f64, f64)> = (0..t.rows.len())
                    .filter(|&i| scene[i] == name && status[i] == "ok" && case[i].starts_with(keep))
                    .map(|i| (x[i], eo[i].max(1e-7)))
                    .collect();
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                p.add(label, pts, true, true);
            }
            panels.push(p.render(480, 420).unwrap());
        }
    }
    plot::grid(&panels, 2, 10).write_png(Path::new("paper/time_vs_error_adaptive.png")).unwrap();
}
