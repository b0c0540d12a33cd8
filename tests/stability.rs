//! Numerical-stability stress cases (fast subset of `examples/stability_suite.rs`; the full
//! sweep and its table are in `paper/stability.md`). Every case either runs with its
//! invariants held (no NaN, every grain in the box, overlaps ≤ 0.25 d, gas ledger ≤ 1e-10
//! relative) or stops with a typed error naming the limit and a safe value.

// the harness the full sweep `examples/stability_suite.rs` runs
#[path = "../examples/common/stability.rs"]
mod harness;

use harness::{Limits, Outcome, Report, bed, fluidized, gas_only, run_case, run_inline, sets};

const STEPS: u64 = 60;

fn lim() -> Limits {
    Limits::new(STEPS, 5.0)
}

#[track_caller]
fn held(r: &Report) {
    assert_eq!(r.outcome, Outcome::Ok, "case must run: {r:?}");
    assert!(r.steps > 0);
    assert!(r.max_overlap <= harness::OVERLAP_BOUND, "{r:?}");
    if let Some(b) = r.balance {
        assert!(b <= harness::BALANCE_BOUND, "{r:?}");
    }
}

#[track_caller]
fn refused(r: &Report, needles: &[&str]) {
    match &r.outcome {
        Outcome::Refused(m) => {
            for n in needles {
                assert!(m.contains(n), "message {m:?} lacks {n:?}");
            }
        }
        o => panic!("expected a refusal, got {o:?}"),
    }
}

/// Regression: at r = 0 the time-of-contact sweeps used to collide round-off approach speeds
/// forever and refused with "reduce collisions.dt", which did not help at any dt.
#[test]
fn toc_restitution_zero_converges() {
    for (dim, n, w) in [(2, 400, 16.0), (3, 1500, 6.0)] {
        for r in ["0.0", "1.0"] {
            let ov = sets(&[("collisions.restitution", r.into()), ("grains.speed", "1.0".into())]);
            held(&run_case(&bed(dim, n, w, 0.5, "time_of_contact", None), &ov, lim()));
        }
    }
}

#[test]
fn soft_sphere_restitution_extremes() {
    for r in ["0.0", "1.0"] {
        let ov = sets(&[("collisions.restitution", r.into()), ("grains.speed", "1.0".into())]);
        held(&run_case(&bed(2, 400, 16.0, 0.5, "soft_sphere", None), &ov, lim()));
    }
}

/// Regression: a bed thinner than two diameters made the packer fail with "use a fraction ≤
/// 0.55" although the fraction was 0.5; it is now refused up front with a fraction that fits.
#[test]
fn thin_layer_refused_with_safe_fraction() {
    let r = run_inline(&bed(3, 100, 4.0, 0.5, "time_of_contact", None), &[], lim());
    refused(&r, &["grains.fraction", "thinner than two", "use a fraction ≤"]);
    let safe: f64 = r.outcome.message().split("use a fraction ≤ ").nth(1).unwrap()[..5].parse().unwrap();
    let ok = run_inline(&bed(3, 100, 4.0, safe, "time_of_contact", None), &[], lim());
    held(&ok);
}

#[test]
fn peclet_extremes_every_pressure_backend() {
    for solver in ["explicit", "implicit", "direct"] {
        for pe in ["1e-6", "1.0"] {
            let r = run_case(
                &bed(2, 400, 16.0, 0.5, "time_of_contact", Some(solver)),
                &sets(&[("gas.peclet", pe.into())]),
                lim(),
            );
            held(&r);
        }
    }
}

#[test]
fn pressure_dt_100x_explicit_limit() {
    let text = bed(2, 400, 16.0, 0.5, "time_of_contact", Some("implicit"));
    let limit = run_inline(&text, &[], Limits::new(1, 5.0)).pressure_limit.unwrap();
    let dt = ("collisions.dt", format!("{:e}", 100.0 * limit));
    for solver in ["implicit", "direct", "explicit"] {
        held(&run_case(&text, &sets(&[dt.clone(), ("gas.solver", format!("\"{solver}\""))]), lim()));
    }
    let capped = run_case(
        &text,
        &sets(&[dt, ("gas.solver", "\"explicit\"".into()), ("gas.max_iterations", "20".into())]),
        lim(),
    );
    refused(&capped, &["stability limit", "max_substeps = 20", "implicit backend"]);
}

#[test]
fn grain_dt_10x_recommended() {
    for (dim, n, w) in [(2, 400, 16.0), (3, 1500, 6.0)] {
        for c in ["time_of_contact", "soft_sphere"] {
            let text = bed(dim, n, w, 0.5, c, Some("implicit"));
            let rec = run_inline(&text, &[], Limits::new(0, 5.0)).recommended_dt;
            let r = run_case(&text, &sets(&[("collisions.dt", format!("{:e}", 10.0 * rec))]), lim());
            if let Outcome::Refused(_) = r.outcome {
                refused(&r, &["reduce collisions.dt (at most"]);
            } else {
                held(&r);
            }
        }
    }
}

#[test]
fn solid_fraction_up_to_jamming() {
    held(&run_case(&bed(2, 400, 16.0, 0.75, "time_of_contact", Some("implicit")), &[], lim()));
    held(&run_case(&bed(3, 1500, 6.0, 0.55, "time_of_contact", Some("implicit")), &[], lim()));
    let r = run_inline(&bed(2, 400, 16.0, 0.8, "time_of_contact", Some("implicit")), &[], lim());
    refused(&r, &["grains.fraction", "0.75"]);
}

#[test]
fn injection_50x_paper_rate() {
    for (dim, n, w) in [(2, 400, 16.0), (3, 1500, 6.0)] {
        held(&run_case(&fluidized(dim, n, w, "time_of_contact", "implicit", 50.0), &[], lim()));
    }
}

#[test]
fn gas_only_scene_runs_the_pressure_alone() {
    for solver in ["implicit", "direct", "explicit"] {
        let r = run_case(&gas_only(2, 16.0, 16.0, solver, 1.0), &[], lim());
        held(&r);
        assert_eq!(r.grains, 0);
    }
    // the explicit backend at Pe = 1e-6 needs more sub-steps than its cap: refused, not slow
    let r = run_case(&gas_only(2, 16.0, 16.0, "explicit", 1e-6), &[], lim());
    refused(&r, &["max_substeps", "implicit backend"]);
}

/// Regression: an auto box height with `init = "settled"` and no fraction, or with
/// `init = "lattice"`, panicked in the builder (`expect("validated")`).
#[test]
fn auto_height_without_fraction_is_a_typed_error() {
    let settled = bed(2, 400, 16.0, 0.5, "time_of_contact", None)
        .replace("init = \"random\"", "init = \"settled\"")
        .replace("fraction = 0.5\n", "");
    refused(&run_case(&settled, &[], lim()), &["grains.fraction", "auto"]);
    let lattice = bed(2, 400, 16.0, 0.5, "time_of_contact", None)
        .replace("init = \"random\"", "init = \"lattice\"\nspacing = 0.55")
        .replace("fraction = 0.5\n", "");
    refused(&run_case(&lattice, &[], lim()), &["domain.size", "auto", "give the height"]);
}
