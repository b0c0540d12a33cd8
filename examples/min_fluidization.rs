//! Minimum fluidization: pressure drop across a settled bed against the superficial gas
//! velocity, 2D and 3D (issue 5, point 4).
//!
//! `cargo run --release --example min_fluidization` (`-- --plot-only`: redraw the figure from
//! `paper/min_fluidization.csv`, no physics)
//!
//! For each superficial speed U (volume at P0 per unit area and time, injected uniformly
//! across the bottom row of nodes, open top) the settled bed runs until the gas is steady;
//! the pressure drop ΔP between the bottom row and the bed surface is averaged over the last
//! half of the run. The weight of the bed per unit area in pressure units is
//! W = Pe c_D Σ V_i / A (the pressure acceleration −(Fr Pe)⁻¹ ∇P/φs balances gravity 1/Fr).
//! Below U_mf the bed is a fixed porous plug and ΔP = W U / U_mf,CK with the Carman–Kozeny
//! U_mf,CK = (1 − φs)³/φs at the bed's φs; above it ΔP stays at W. Writes
//! `paper/min_fluidization.csv` and `paper/min_fluidization.png`.
mod common;
use grainflow::diagnostics::sedimentation::model_consistent;
use grainflow::output::plot::Plot;
use grainflow::output::table::Table;
use grainflow::scene;
use grainflow::space::fraction_map;
use std::path::Path;

struct Point {
    dim: usize,
    u: f64,
    dp: f64,
    weight: f64,
    phi_bed: f64,
    bed_top: f64,
}

fn sweep<const D: usize>(speeds: &[f64]) -> Vec<Point> {
    let (size, count) = if D == 2 { ("[20.0, 40.0]", 3000) } else { ("[6.0, 6.0, 24.0]", 6000) };
    let mut out = Vec::new();
    for &u in speeds {
        let area: f64 = if D == 2 { 20.0 } else { 36.0 };
        let text = format!(
            "dim = {D}\nseed = 4\n[domain]\nsize = {size}\n[grains]\ninit = \"settled\"\ncount = {count}\ndiameter = [0.35, 0.5]\n\
             [collisions]\nrestitution = 0.8\n[gas]\npeclet = 2e-4\ntop = \"open\"\n[[gas.injection]]\nregion = \"bottom\"\nrate = {}\n\
             [run]\nduration = 12.0\noutput_every = 1.0\n",
            u * area
        );
        let spec = scene::parse(&text, &[]).unwrap();
        let mut b = scene::build::<D>(&spec, Path::new(".")).unwrap();
        let sim = &mut b.sim;
        let pe = 2e-4;
        let weight = pe * fraction_map::<D>() * sim.grains.total_measure() / area;
        let steps = b.derived.steps;
        let (mut dp_sum, mut n, mut phi_sum, mut top_sum) = (0.0, 0usize, 0.0, 0.0);
        for s in 0..steps {
            sim.advance().unwrap();
            if s >= steps / 2 && s % 50 == 0 {
                let m = common::bed_sample(sim, area);
                dp_sum += m.dp;
                phi_sum += m.phi_bed;
                top_sum += m.bed_top;
                n += 1;
            }
        }
        let p = Point {
            dim: D,
            u,
            dp: dp_sum / n as f64,
            weight,
            phi_bed: phi_sum / n as f64,
            bed_top: top_sum / n as f64,
        };
        eprintln!(
            "{D}D U = {u:.3}: ΔP/W = {:.4}, φs(bed) = {:.3}, U_mf,CK = {:.4}, bed top {:.1}",
            p.dp / p.weight,
            p.phi_bed,
            -model_consistent(p.phi_bed),
            p.bed_top
        );
        out.push(p);
    }
    out
}

fn main() {
    std::fs::create_dir_all("paper").unwrap();
    if std::env::args().any(|a| a == "--plot-only") {
        figure(&Table::read(Path::new("paper/min_fluidization.csv")).expect("paper/min_fluidization.csv"));
        return;
    }
    let speeds = [0.02, 0.05, 0.08, 0.11, 0.14, 0.17, 0.2, 0.25, 0.3, 0.4];
    let (a, b) = std::thread::scope(|s| {
        let h2 = s.spawn(|| sweep::<2>(&speeds));
        let h3 = s.spawn(|| sweep::<3>(&speeds));
        (h2.join().unwrap(), h3.join().unwrap())
    });
    let all: Vec<Point> = a.into_iter().chain(b).collect();
    let mut csv = String::from("dim,U,dP,weight,dP_over_weight,phi_s_bed,U_mf_carman_kozeny,bed_top\n");
    for p in &all {
        csv.push_str(&format!(
            "{},{:.4},{:.6e},{:.6e},{:.5},{:.4},{:.5},{:.2}\n",
            p.dim,
            p.u,
            p.dp,
            p.weight,
            p.dp / p.weight,
            p.phi_bed,
            -model_consistent(p.phi_bed),
            p.bed_top
        ));
    }
    std::fs::write("paper/min_fluidization.csv", &csv).unwrap();
    figure(&Table::parse(&csv));
}

/// `paper/min_fluidization.png` from the table: ΔP/W against U per dimension, with the
/// fixed-bed Darcy line at the bed's φs (from the lowest speed).
fn figure(t: &Table) {
    let (dim, u, dpw, phi) = (
        t.column("dim").unwrap(),
        t.column("U").unwrap(),
        t.column("dP_over_weight").unwrap(),
        t.column("phi_s_bed").unwrap(),
    );
    let mut plot = Plot::new("Minimum fluidization", "U/U₀", "ΔP/W");
    plot.yrange = Some((0.0, 1.4));
    for d in [2.0, 3.0] {
        let rows: Vec<usize> = (0..dim.len()).filter(|&i| dim[i] == d).collect();
        plot.add(&format!("grainflow {}D", d as usize), rows.iter().map(|&i| (u[i], dpw[i])).collect(), true, true);
        if let Some(&i0) = rows.first() {
            let umf = -model_consistent(phi[i0]);
            plot.add(
                &format!("Carman–Kozeny {}D, U_mf = {umf:.3}", d as usize),
                vec![(0.0, 0.0), (umf, 1.0), (0.4, 1.0)],
                true,
                false,
            );
        }
    }
    plot.write(Path::new("paper/min_fluidization.png"), 720, 480).unwrap();
}
