//! The numerical-stability stress suite (issue 8, point 1): sweeps Pe, the grain and pressure
//! time steps, the solid fraction, the restitution, the injection rate and the grain count, in
//! both dimensions and for both collision backends and all pressure backends, and writes
//! `paper/stability.md`: case × backend → outcome (ok / refused with message / FAILED
//! SILENTLY) with the invariant residuals.
//!
//! ```sh
//! cargo run --release --example stability_suite            # the full sweep (~10 min)
//! cargo run --release --example stability_suite -- quick   # a subset
//! ```

mod common;

use common::stability as harness;
use harness::{Limits, Outcome, Report, bed, fluidized, gas_only, run_case, run_inline, sets};
use std::fmt::Write as _;

struct Case {
    group: &'static str,
    name: String,
    dim: usize,
    backend: String,
    text: String,
    overrides: Vec<String>,
    limits: Limits,
}

fn case(
    group: &'static str,
    name: String,
    dim: usize,
    backend: String,
    text: String,
    ov: Vec<String>,
    l: Limits,
) -> Case {
    Case { group, name, dim, backend, text, overrides: ov, limits: l }
}

/// Grains of the small beds per dimension.
fn small_n(dim: usize) -> (usize, f64) {
    if dim == 2 { (400, 16.0) } else { (1500, 6.0) }
}

fn cases(quick: bool) -> Vec<Case> {
    let mut v = Vec::new();
    let steps = if quick { 60 } else { 200 };
    let lim = Limits::new(steps, if quick { 2.0 } else { 4.0 });
    let dims = [2usize, 3];
    let colliders = ["time_of_contact", "soft_sphere"];
    let solvers = ["explicit", "implicit", "direct"];

    // 1. Péclet number 1e-6 .. 1, every pressure backend
    let pes: &[f64] = if quick { &[1e-6, 2e-4, 1.0] } else { &[1e-6, 1e-5, 1e-4, 2e-4, 1e-3, 1e-2, 1e-1, 1.0] };
    for &dim in &dims {
        let (n, w) = small_n(dim);
        for &pe in pes {
            for s in solvers {
                v.push(case(
                    "Péclet number",
                    format!("Pe = {pe:.0e}"),
                    dim,
                    format!("toc + {s}"),
                    bed(dim, n, w, 0.5, "time_of_contact", Some(s)),
                    sets(&[("gas.peclet", format!("{pe:e}"))]),
                    lim,
                ));
            }
        }
    }

    // 2. grain dt: fine .. 10× recommended (set after a probe), dry and with gas
    let fs: &[f64] = if quick { &[0.1, 10.0] } else { &[0.1, 1.0, 3.0, 10.0] };
    for &dim in &dims {
        let (n, w) = small_n(dim);
        for c in colliders {
            for gas in [None, Some("implicit")] {
                let text = bed(dim, n, w, 0.5, c, gas);
                let probe = run_inline(&text, &[], Limits::new(0, 10.0));
                for &f in fs {
                    v.push(case(
                        "grain dt",
                        format!("dt = {f}× recommended{}", if gas.is_some() { ", gas" } else { ", dry" }),
                        dim,
                        format!("{}{}", short(c), gas.map(|s| format!(" + {s}")).unwrap_or_default()),
                        text.clone(),
                        sets(&[("collisions.dt", format!("{:e}", f * probe.recommended_dt))]),
                        lim,
                    ));
                }
            }
        }
    }

    // 3. pressure dt: 1 .. 100× the explicit stability limit, every backend (and the explicit
    //    one with a sub-step cap of 20, which must refuse)
    let fs: &[f64] = if quick { &[100.0] } else { &[1.0, 10.0, 100.0] };
    for &dim in &dims {
        let (n, w) = small_n(dim);
        let text = bed(dim, n, w, 0.5, "time_of_contact", Some("implicit"));
        let probe = run_inline(&text, &[], Limits::new(1, 10.0));
        let limit = probe.pressure_limit.unwrap_or(f64::NAN);
        for &f in fs {
            for (label, solver, cap) in [
                ("explicit", "explicit", None),
                ("explicit, cap 20", "explicit", Some(20)),
                ("implicit", "implicit", None),
                ("direct", "direct", None),
            ] {
                let mut ov =
                    vec![("gas.solver", format!("\"{solver}\"")), ("collisions.dt", format!("{:e}", f * limit))];
                if let Some(c) = cap {
                    ov.push(("gas.max_iterations", c.to_string()));
                }
                v.push(case(
                    "pressure dt",
                    format!("dt = {f}× explicit limit ({limit:.2e})"),
                    dim,
                    format!("toc + {label}"),
                    text.clone(),
                    sets(&ov),
                    lim,
                ));
            }
        }
    }

    // 4. solid fraction up to jamming (and one past the packable fraction: refused)
    for &dim in &dims {
        let (n, w) = small_n(dim);
        let fr: &[f64] = match (dim, quick) {
            (2, true) => &[0.75, 0.8],
            (2, false) => &[0.05, 0.3, 0.5, 0.7, 0.75, 0.8],
            (_, true) => &[0.55],
            (_, false) => &[0.05, 0.3, 0.45, 0.55, 0.6],
        };
        for c in colliders {
            for &f in fr {
                v.push(case(
                    "solid fraction",
                    format!("fraction {f}"),
                    dim,
                    format!("{} + implicit", short(c)),
                    bed(dim, n, w, f, c, Some("implicit")),
                    vec![],
                    lim,
                ));
            }
        }
        // a layer thinner than two grain diameters: the packer refuses it
        v.push(case(
            "solid fraction",
            "thin layer (fill < 2 d_max)".into(),
            dim,
            "toc + implicit".into(),
            bed(dim, 100, if dim == 2 { 40.0 } else { 4.0 }, 0.5, "time_of_contact", Some("implicit")),
            vec![],
            lim,
        ));
        if !quick {
            // a settled (jammed) bed under gas
            let jam = if dim == 2 { 0.75 } else { 0.55 };
            let t = bed(dim, n, w, jam, "time_of_contact", Some("implicit"))
                .replace("init = \"random\"", "init = \"settled\"\nsettle_time = 1.0");
            v.push(case(
                "solid fraction",
                "settled (jammed) bed".into(),
                dim,
                "toc + implicit".into(),
                t.clone(),
                vec![],
                lim,
            ));
            // auto height without a fraction (used to panic in the builder)
            let t = t.replace(&format!("fraction = {jam}\n"), "");
            v.push(case(
                "solid fraction",
                "settled, auto height, no fraction".into(),
                dim,
                "toc".into(),
                t,
                vec![],
                lim,
            ));
        }
    }

    // 5. restitution 0 .. 1 (dry, granular gas under gravity)
    let rs: &[f64] = if quick { &[0.0, 1.0] } else { &[0.0, 0.5, 0.8, 1.0] };
    for &dim in &dims {
        let (n, w) = small_n(dim);
        for c in colliders {
            for &r in rs {
                v.push(case(
                    "restitution",
                    format!("r = {r}"),
                    dim,
                    short(c).into(),
                    bed(dim, n, w, 0.5, c, None),
                    sets(&[("collisions.restitution", format!("{r:?}")), ("grains.speed", "1.0".into())]),
                    lim,
                ));
            }
        }
    }

    // 6. injection 1 .. 50× the paper's rate (fluidized bed, closed top with removal)
    let ms: &[f64] = if quick { &[50.0] } else { &[1.0, 5.0, 10.0, 50.0] };
    for &dim in &dims {
        let (n, w) = small_n(dim);
        for c in colliders {
            for &m in ms {
                for s in if quick { &["implicit"][..] } else { &["implicit", "direct"][..] } {
                    v.push(case(
                        "injection",
                        format!("{m}× paper rate"),
                        dim,
                        format!("{} + {s}", short(c)),
                        fluidized(dim, n, w, c, s, m),
                        vec![],
                        lim,
                    ));
                }
            }
        }
    }

    // 7. grain count 10² .. 10⁶ (big cases: a few steps)
    let counts: &[usize] = if quick { &[100, 10_000] } else { &[100, 1_000, 10_000, 100_000, 1_000_000] };
    for &dim in &dims {
        for &n in counts {
            if dim == 3 && n > 100_000 && quick {
                continue;
            }
            // width so that the bed is about as high as wide (2D) or a quarter of the width (3D)
            let vol = n as f64 * if dim == 2 { 0.135 } else { 0.039 } / 0.5;
            let w = if dim == 2 { vol.sqrt().ceil() } else { vol.cbrt().floor() }.max(2.0);
            let (st, budget) = match n {
                0..=10_000 => (100, 4.0),
                10_001..=100_000 => (20, 15.0),
                _ => (5, 20.0),
            };
            for c in colliders {
                let (text, label) = if n >= 1_000_000 {
                    let w = if dim == 2 { 1000.0 } else { 60.0 };
                    (harness::lattice_bed(dim, n, w, c, Some("implicit")), format!("{n} grains (lattice)"))
                } else {
                    (bed(dim, n, w, 0.5, c, Some("implicit")), format!("{n} grains"))
                };
                v.push(case(
                    "grain count",
                    label,
                    dim,
                    format!("{} + implicit", short(c)),
                    text,
                    vec![],
                    Limits::new(st, budget),
                ));
            }
        }
    }

    // 8. gas only (no grains), every backend, extreme Pe
    for &dim in &dims {
        for s in solvers {
            for pe in [1e-6, 1.0] {
                v.push(case(
                    "gas only",
                    format!("no grains, Pe = {pe:.0e}"),
                    dim,
                    s.into(),
                    gas_only(dim, 16.0, 16.0, s, pe),
                    vec![],
                    lim,
                ));
            }
        }
    }
    v
}

fn short(c: &str) -> &'static str {
    if c == "soft_sphere" { "soft" } else { "toc" }
}

fn sci(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if x.is_nan() {
        "–".into()
    } else {
        format!("{x:.1e}")
    }
}

fn main() {
    let quick = std::env::args().any(|a| a == "quick");
    let t0 = std::time::Instant::now();
    let cases = cases(quick);
    eprintln!("{} cases", cases.len());
    let mut rows: Vec<(Case, Report)> = Vec::new();
    for (i, c) in cases.into_iter().enumerate() {
        let r = run_case(&c.text, &c.overrides, c.limits);
        eprintln!(
            "[{i:3}] {:14} {:40} {}D {:24} {:16} steps {:5} ov {:8} bal {:8} {:.1}s {}",
            c.group,
            c.name,
            c.dim,
            c.backend,
            r.outcome.label(),
            r.steps,
            sci(r.max_overlap),
            r.balance.map(sci).unwrap_or("–".into()),
            r.wall_seconds,
            r.outcome.message()
        );
        rows.push((c, r));
    }
    let n_ok = rows.iter().filter(|(_, r)| r.outcome == Outcome::Ok).count();
    let n_ref = rows.iter().filter(|(_, r)| matches!(r.outcome, Outcome::Refused(_))).count();
    let n_bad = rows.iter().filter(|(_, r)| matches!(r.outcome, Outcome::FailedSilently(_))).count();
    let mut md = String::new();
    let _ = writeln!(md, "# Numerical stability stress suite\n");
    let _ = writeln!(
        md,
        "Generated by `cargo run --release --example stability_suite`{} in {:.0} s on the shared 2-core machine. \
         Harness: `examples/common/stability.rs`; fast cases: `tests/stability.rs`.\n",
        if quick { " -- quick" } else { "" },
        t0.elapsed().as_secs_f64()
    );
    let _ = writeln!(
        md,
        "**{} cases: {n_ok} ok, {n_ref} refused with a typed error, {n_bad} failed silently.**\n",
        rows.len()
    );
    md += SUMMARY;
    let _ = writeln!(
        md,
        "\n| group | case | D | backend | outcome | steps | max overlap | gas balance | dt | wall s | message |\n|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for (c, r) in &rows {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.1} | {} |",
            c.group,
            c.name,
            c.dim,
            c.backend,
            r.outcome.label(),
            r.steps,
            sci(r.max_overlap),
            r.balance.map(sci).unwrap_or("–".into()),
            sci(r.dt),
            r.wall_seconds,
            r.outcome.message().replace('|', "\\|")
        );
    }
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("paper/stability.md");
    std::fs::write(&path, md).expect("write paper/stability.md");
    eprintln!("wrote {} ({n_ok} ok, {n_ref} refused, {n_bad} failed silently)", path.display());
    // a hung worker thread (if any) must not keep the process alive
    std::process::exit(if n_bad == 0 { 0 } else { 1 });
}

const SUMMARY: &str = "\
## What is checked

Every case is a scene run for up to 200 steps (fewer for the 10⁵ and 10⁶ grain cases, and at \
most a few seconds of wall time each). After every step the harness checks, independently of the \
simulation: every grain finite and inside the box; the largest overlap (from the collision \
backend, and by brute force on the final state for ≤ 3000 grains) ≤ 0.25 of the smaller \
diameter; the gas pressure finite; the cumulative gas ledger `stored + removed + left − injected \
− displaced` ≤ 1e-10 relative to its largest entry. A case is *ok* if all held, *refused* if the \
scene validation or `Simulation::advance` stopped it with a typed error (the message names the \
limit crossed and a safe value), and *FAILED SILENTLY* if an invariant broke and no error came \
within 64 steps (the simulation's own NaN/box scan cadence), or a case hung.

Sweeps: Pe 1e-6 … 1 (explicit, implicit, direct pressure); grain dt 0.1 … 10× the recommended \
(dry and with gas, both collision backends); pressure dt 1 … 100× the explicit stability limit \
(explicit with the default cap, explicit with a cap of 20 sub-steps, implicit, direct); solid \
fraction 0.05 … the packable limit and one past it, plus a settled bed; restitution 0 … 1; \
injection 1 … 50× the paper's 0.2 l/τ superficial speed (closed top, equal removal); 10² … 10⁶ \
grains (10⁶ on a lattice, 5 steps: the random packer takes minutes at that size); gas-only boxes \
at the extreme Pe. Both dimensions throughout.

## Findings and the fixes they led to

The first sweep found five failures; each was fixed in the code, not in the table, and has a \
regression test in `tests/stability.rs`:

1. **Time-of-contact at r = 0 never converged** (2D and 3D, at every dt): a collision at r = 0 \
   leaves `v_rel·n̂` at round-off of either sign; the sweeps kept colliding those round-off \
   approaches (elastically, by the recency rule), each nudging the neighbours by round-off, until \
   the sweep cap refused with \"reduce collisions.dt\", which did not help at 0.01× dt. Fix \
   (`src/collide/time_of_contact.rs`): a pair approaches only if `v_rel·n̂ < −1e-12 (|v_i|+|v_j|)` \
   (walls alike).
2. **A bed thinner than two grain diameters** (e.g. 100 spheres in a 4 × 4 base at fraction 0.5) \
   made the packer fail with \"use a fraction ≤ 0.55\" although the fraction was 0.5. Fix \
   (`src/scene/mod.rs`): refused up front, naming the layer height and a fraction that fits \
   (rounded down).
3. **`init = \"settled\"` with an `\"auto\"` height and no fraction panicked** in the builder \
   (`expect(\"validated\")`); **`init = \"lattice\"` (or `csv`) with an auto height** likewise. Fix \
   (`src/scene/mod.rs`, validation): typed `SceneError`s naming the key.
4. **Gas ledger at 10⁶ grains read 7e-10** although its absolute residual was 5e-18: the net \
   entries cancel (nearly still grains in a large box), so round-off measured against the net \
   looked like a leak. Fix (`src/gas/mod.rs`): the ledger also accumulates its gross turnover \
   (Σ of the magnitudes of its terms, the scale of its round-off), and the relative residual \
   uses the larger of that and the largest net entry.
5. (performance, found while measuring `paper/skip.md`) a gas-only scene deposited its (absent) \
   grains every step, which bumped the coefficient version and made the implicit and direct \
   backends re-assemble and re-factor each step. Fix (`src/sim.rs`): no deposit, drag or \
   collider when there are no grains.

Refusals that remain are the intended ones: explicit pressure beyond its sub-step cap (names \
the stability limit, the sub-steps needed and the cap); overlaps beyond 0.25 d at large grain dt \
(names a safe dt); fractions beyond the packable limit (names it); thin layers (names a \
fraction).
";
