//! The granular Rayleigh–Taylor instability (issue 20): a packing made by grainflow's settler
//! hangs against the lid of a closed box above air. The gas in the box is conserved, the front
//! roughens from the packing's own disorder (nothing is perturbed), the front detector is exact
//! on a constructed field, and the Family–Vicsek fitter recovers known exponents.
mod common;
use common::{build, grainflow, rt_cell as cell, tempdir};
use grainflow::diagnostics::front;

/// A small cell of the shipped 2D scene: 16 l × 20 l, the packing ≈ 8 l thick.
fn cell_2d() -> String {
    cell("rt_small_2d", 2, "[16.0, 20.0]", 670, 8.0)
}

/// A thin 3D cell, 8 l × 2 l × 12 l.
fn cell_3d() -> String {
    cell("rt_small_3d", 3, "[8.0, 2.0, 12.0]", 1000, 5.0)
}

/// Run a cell record by record; per record the front, the gas ledger and the grains' mean height.
fn run_cell<const D: usize>(text: &str) -> (Vec<Vec<f64>>, Vec<f64>, f64) {
    let mut built = build::<D>(text);
    let spo = built.derived.steps_per_output;
    let records = built.derived.steps / spo;
    let sim = &mut built.sim;
    let h_box = sim.domain.size[D - 1];
    // the settler's packing hangs from the lid, at rest, with air below
    let zmin = sim.grains.pos.iter().map(|p| p[D - 1]).fold(f64::MAX, f64::min);
    assert!(zmin > 0.3 * h_box, "{D}D: the packing reaches down to {zmin} in a box of {h_box}");
    assert!(sim.grains.vel.iter().all(|v| v.norm() == 0.0));
    let mean_z =
        |s: &grainflow::sim::Simulation<D>| s.grains.pos.iter().map(|p| p[D - 1]).sum::<f64>() / s.grains.len() as f64;
    let z0 = mean_z(sim);
    let mut fronts = Vec::new();
    let mut residuals = Vec::new();
    sim.advance().unwrap(); // the first step deposits the grains on the lattice
    fronts.push(front::front(sim.gas.as_ref().unwrap(), 0.3));
    let m0 = gas_mass(sim.gas.as_ref().unwrap());
    for _ in 0..records {
        sim.advance_steps(spo - 1).unwrap();
        sim.advance().unwrap();
        let gas = sim.gas.as_ref().unwrap();
        fronts.push(front::front(gas, 0.3));
        let b = gas.balance();
        // closed box: nothing enters or leaves; what is stored is what the grains displaced
        assert_eq!((b.injected, b.removed, b.left), (0.0, 0.0, 0.0), "{D}D: {b:?}");
        assert!(b.relative_residual() <= 1e-10, "{D}D: {b:?}");
        // the grains' volume is conserved in a closed box: they displace no net gas
        assert!(b.displaced.abs() <= 1e-12 * b.turnover, "{D}D: displaced {} of turnover {}", b.displaced, b.turnover);
        // the gas mass M = Σ_k c_k (1 + P_k), c_k = ΔV_k φ_k: eq. 8 is linear in P, so M is
        // conserved to first order; what it drops, Σ P Δc, is of order max|P| relative
        let pmax = gas.pressure().iter().fold(0.0f64, |a, p| a.max(p.abs()));
        let drift = (gas_mass(gas) - m0) / m0;
        eprintln!(
            "{D}D t = {:.1}: gas mass drift {drift:.3e}, max |P| {pmax:.3e}, ledger {:.2e}",
            sim.time(),
            b.relative_residual()
        );
        assert!(drift.abs() <= pmax, "{D}D: gas mass drift {drift:e} vs max |P| {pmax:e}");
        residuals.push(b.relative_residual());
    }
    let fell = z0 - mean_z(sim);
    (fronts, residuals, fell)
}

/// `M = Σ_k c_k (1 + P_k)`: the gas in the box, in volumes at `P0`.
fn gas_mass<const D: usize>(gas: &grainflow::gas::Gas<D>) -> f64 {
    gas.system().storage.iter().zip(gas.pressure()).map(|(c, p)| c * (1.0 + p)).sum()
}

fn roughening<const D: usize>(text: &str) {
    let (fronts, _, fell) = run_cell::<D>(text);
    let l = 1.0;
    let (_, w, _) = front::roughness(&fronts, l);
    let initial = front::stats(&fronts[0], l);
    eprintln!("{D}D: initial front {initial:?}; displacement width per τ {w:?}; the grains fell {fell:.3} l");
    // the packing falls (sleeping does not freeze it: a hanging grain has no support to sleep on)
    assert!(fell > 0.2, "{D}D: the grains' mean height fell only {fell}");
    // the front roughens from the packing's own disorder: the displacement field's width grows
    let n = w.len() - 1;
    // by an order of magnitude over its first τ, and to more than half a grain diameter
    // (d_max = l/2): the front is no longer flat at the grain scale
    assert!(w[n] > 10.0 * w[1], "{D}D: width {w:?}");
    assert!(w[n] > 0.25 * l, "{D}D: width {w:?}");
}

#[test]
fn closed_box_conserves_gas_and_front_roughens_2d() {
    roughening::<2>(&cell_2d());
}

#[test]
fn closed_box_conserves_gas_and_front_roughens_3d() {
    roughening::<3>(&cell_3d());
}

/// A sinusoidal interface of 4 whole periods over 40 l: the detector returns it exactly, the
/// spectrum peaks at k = 4 (λ = 10 l), and the four troughs are four fingers.
#[test]
fn front_detector_exact_on_sinusoid() {
    let (nx, nz, l) = (41usize, 30usize, 1.0);
    let h = |i: usize| 15.0 - 3.0 * (2.0 * std::f64::consts::PI * 4.0 * i as f64 / 40.0).sin();
    // φ linear in z across the interface (0.1 per l), so the interpolation is exact
    let mut phi = vec![0.0; nx * nz];
    for j in 0..nz {
        for i in 0..nx {
            phi[i + nx * j] = (0.3 + 0.1 * (j as f64 * l - h(i)) / l).clamp(0.0, 0.6);
        }
    }
    let got = front::front_from_field(&phi, nx, nz, l, 0.3);
    for (i, g) in got.iter().enumerate() {
        assert!((g - h(i)).abs() < 1e-12, "column {i}: {g} vs {}", h(i));
    }
    let s = front::stats(&got, l);
    assert_eq!(s.wavelength, 10.0);
    assert!((s.mean_wavelength - 10.0).abs() < 1e-9, "{s:?}");
    assert_eq!(s.fingers, 4);
    let p = front::spectrum(&got);
    // all the power in k = 4: P(4) = N A²/4 = 40 · 9 / 4
    assert!((p[3] - 90.0).abs() < 1e-9, "{p:?}");
    assert!(p.iter().enumerate().all(|(k, v)| k == 3 || *v < 1e-18));
    // a dilute column reads 0; a flat front has no fingers
    assert_eq!(front::front_from_field(&[0.0; 10], 1, 10, 1.0, 0.3), vec![0.0]);
    assert_eq!(front::stats(&[5.0; 11], 1.0).fingers, 0);
}

/// `C(Δx, t) = Δx^α f(t/Δx^z)`, `f(u) = u^β` below 1 and 1 above, `W(t) = min(t^β, L^α)`:
/// the fitter returns α, β and z, and z = α/β.
#[test]
fn exponent_fitter_recovers_known_exponents() {
    for (alpha, z) in [(0.75, 1.0), (0.5, 1.5), (0.9, 2.0)] {
        let beta = alpha / z;
        let dxs: Vec<f64> = (1..=10).map(|m| m as f64).collect();
        let times: Vec<f64> = (0..=4000).map(|n| n as f64 * 0.05).collect();
        let wsat = 40f64.powf(alpha);
        let w: Vec<f64> = times.iter().map(|t| t.powf(beta).min(wsat)).collect();
        let c: Vec<Vec<f64>> = times
            .iter()
            .map(|t| dxs.iter().map(|dx| dx.powf(alpha) * (t / dx.powf(z)).powf(beta).min(1.0)).collect())
            .collect();
        let fv = front::family_vicsek(&times, &dxs, &w, &c);
        let (b, a, zz) = (fv.beta.unwrap(), fv.alpha.unwrap(), fv.z.unwrap());
        eprintln!("α {alpha} β {beta} z {z}: fitted {a:?} {b:?} {zz:?} {:?}", fv.z_from_ratio);
        assert!((b.slope - beta).abs() < 1e-9 && b.stderr < 1e-9, "β {b:?}");
        assert!((a.slope - alpha).abs() < 1e-9, "α {a:?}");
        // crossover times are interpolated between records (Δt = 0.05)
        assert!((zz.slope - z).abs() < 0.01 && zz.stderr < 0.01, "z {zz:?} (want {z})");
        let (r, _) = fv.z_from_ratio.unwrap();
        assert!((r - z).abs() < 1e-9);
        // the same over the four smallest Δx only (a scaling range below λ/2)
        let short = front::family_vicsek_below(&times, &dxs, &w, &c, 4.0);
        let (a4, z4) = (short.alpha.unwrap(), short.z.unwrap());
        assert_eq!((a4.points, z4.points), (4, 4));
        assert!((a4.slope - alpha).abs() < 1e-9 && (z4.slope - z).abs() < 0.01, "{a4:?} {z4:?}");
    }
    // noise: multiplicative scatter of ±5 % keeps β within its standard error's reach
    let mut rng = grainflow::rng::Rng::new(7);
    let t: Vec<f64> = (1..=50).map(|n| n as f64).collect();
    let y: Vec<f64> = t.iter().map(|v| 2.0 * v.powf(0.6) * (1.0 + 0.05 * (rng.uniform() - 0.5))).collect();
    let f = front::power_fit(&t, &y).unwrap();
    assert!((f.slope - 0.6).abs() < 4.0 * f.stderr && f.stderr < 0.01, "{f:?}");
}

/// `grains.settle_against` outside `init = "settled"`, or with a value it does not know, is
/// refused with exit 2, naming the key and what is allowed; so is a front without gas.
#[test]
fn bad_settle_against_and_front_are_refused() {
    let dir = tempdir("rt_bad_input");
    let cases = [
        (
            cell_2d().replace("init = \"settled\"", "init = \"random\"\nfraction = 0.5"),
            vec!["grains.settle_against", "init = \\\"settled\\\"", "floor"],
        ),
        (
            cell_2d().replace("settle_against = \"top\"", "settle_against = \"lid\""),
            vec!["settle_against", "floor", "top"],
        ),
        (
            cell_2d().replace("[output]", "[output]\nfront_threshold = 1.5"),
            vec!["output.front_threshold", "1.5", "(0, 1)"],
        ),
    ];
    for (k, (text, needles)) in cases.iter().enumerate() {
        let p = dir.join(format!("scene_{k}.toml"));
        std::fs::write(&p, text).unwrap();
        let (code, _, err) = grainflow(&["check", p.to_str().unwrap()]);
        assert_eq!(code, 2, "case {k}: {err}");
        for n in needles {
            let n = n.replace("\\\"", "\"");
            assert!(err.contains(&n), "case {k}: `{n}` not in {err}");
        }
    }
}

/// A run with `output.front` resumed from a checkpoint older than its last records (a crash
/// after the checkpoint) gives the `front.csv` and `series.csv` of the run that never stopped:
/// the records after the checkpoint are cut and written again, not appended twice.
#[test]
fn front_csv_resumes_like_the_uninterrupted_run() {
    let dir = tempdir("rt_front_resume");
    let text = cell_2d()
        .replace("duration = 8.0", "duration = 1.5")
        .replace("output_every = 1.0", "output_every = 0.25")
        .replace("[output]", "[output]\nfront = true");
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, &text).unwrap();
    let run = |out: &std::path::Path, extra: &[&str]| {
        let mut args = vec!["run", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"];
        args.extend_from_slice(extra);
        let (code, _, err) = grainflow(&args);
        assert_eq!(code, 0, "{err}");
    };
    let straight = dir.join("straight");
    run(&straight, &[]);
    // the interrupted run: its checkpoint at t = 1, its files written on to t = 1.5
    let cut = dir.join("cut");
    run(&cut, &["--set", "run.duration=1.0", "--checkpoint-every", "1.0"]);
    let at_one = std::fs::read(cut.join("checkpoint.bin")).unwrap();
    let toml = cut.join("scene.toml");
    let t = std::fs::read_to_string(&toml).unwrap();
    std::fs::write(&toml, t.replace("duration = 1.0", "duration = 1.5")).unwrap();
    let (code, _, err) = grainflow(&["resume", cut.to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    std::fs::write(cut.join("checkpoint.bin"), at_one).unwrap();
    std::fs::remove_file(cut.join("summary.json")).unwrap();
    let (code, _, err) = grainflow(&["resume", cut.to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    for f in ["front.csv", "series.csv"] {
        let (a, b) = (std::fs::read(straight.join(f)).unwrap(), std::fs::read(cut.join(f)).unwrap());
        assert!(a == b, "{f} differs from the uninterrupted run ({} against {} bytes)", b.len(), a.len());
    }
}
