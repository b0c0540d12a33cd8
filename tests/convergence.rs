//! Convergence of the coupled model (issue 8, part 3), fast cases with asserted orders; the
//! full study is `cargo run --release --example convergence` → `paper/convergence.md`.
//!
//! - dt: a lattice block falling through the gas (no contacts) and a soft-sphere random
//!   suspension (contacts at a fixed DEM sub-step): the coupled step is first order in dt
//!   (lagged pressure acceleration, a Lie splitting).
//! - lattice: a frozen configuration of small grains with a smooth φs, deposited on lattices
//!   h, h/2, h/4(, h/8): the steady pressure under bottom injection is second order in h.

// the harness the study `examples/convergence.rs` runs in full
#[path = "../examples/common/convergence.rs"]
mod harness;

use harness::*;

#[track_caller]
fn within(what: &str, order: f64, lo: f64, hi: f64) {
    assert!(order >= lo && order <= hi, "{what}: observed order {order:.3} not in [{lo}, {hi}]");
}

fn last(v: &[f64]) -> f64 {
    v[v.len() - 1]
}

#[test]
fn coupled_dt_first_order_lattice_block_2d() {
    let l = dt_ladder::<2>(&lattice_block(2, "time_of_contact"), &[], 1.0 / 50.0, 4, 0.64, 6.0);
    assert!(l.runs.iter().all(|r| r.collisions == 0), "the block must fall without contacts");
    // the block has started to settle: the observable is not trivial
    assert!(l.runs[3].mean_vz < -0.1, "mean vz {}", l.runs[3].mean_vz);
    within("pressure", last(&l.order_pressure()), 0.9, 1.1);
    within("positions", last(&l.order_pos()), 0.9, 1.1);
    within("mean velocity", last(&l.order_vz()), 0.9, 1.1);
}

#[test]
fn coupled_dt_first_order_lattice_block_3d() {
    let l = dt_ladder::<3>(&lattice_block(3, "time_of_contact"), &[], 1.0 / 50.0, 3, 0.64, 6.0);
    assert!(l.runs.iter().all(|r| r.collisions == 0));
    within("pressure", last(&l.order_pressure()), 0.9, 1.1);
    within("positions", last(&l.order_pos()), 0.9, 1.1);
}

#[test]
fn coupled_dt_first_order_soft_sphere_suspension_2d() {
    let text = random_suspension(2, "soft_sphere", 400, "direct");
    let spc = substeps_for::<2>(&text, 1.0 / 4096.0);
    let extra = vec![format!("collisions.substeps_per_contact={spc}")];
    let l = dt_ladder::<2>(&text, &extra, 1.0 / 256.0, 4, 0.25, 0.0);
    assert!(l.runs[0].collisions > 1000, "contacts must occur: {}", l.runs[0].collisions);
    within("pressure", last(&l.order_pressure()), 0.85, 1.15);
    within("positions", last(&l.order_pos()), 0.85, 1.15);
    within("mean velocity", last(&l.order_vz()), 0.85, 1.15);
}

#[test]
fn frozen_grains_lattice_second_order_2d() {
    let f = smooth_bed::<2>(8.0, 12.0, 1.0 / 32.0);
    let l = lattice_ladder(&f, 1.0, 4, 0.1);
    within("pressure field", last(&orders(&l.e_field)), 1.8, 2.2);
    within("pressure drop", last(&orders(&l.e_drop)), 1.8, 2.2);
    // the configuration is the same on every lattice: the deposit conserves the mean φs
    for m in &l.mean_phi {
        assert!((m - l.mean_phi[0]).abs() < 1e-6, "{:?}", l.mean_phi);
    }
}

#[test]
fn frozen_grains_lattice_second_order_3d() {
    let f = smooth_bed::<3>(4.0, 8.0, 1.0 / 16.0);
    let l = lattice_ladder(&f, 1.0, 3, 0.1);
    within("pressure field", last(&orders(&l.e_field)), 1.6, 2.3);
}

/// Every (collision, pressure) backend pair converges in dt over a short window (before
/// perturbations grow), against a reference of the same collision backend (direct pressure,
/// dt = 2.5e-4): the error falls by ≥ 3× from dt = 4e-3 to 1e-3 (first order: ≈ 5×, the
/// reference's own error included). This is the deterministic part of
/// `examples/time_vs_error/main.rs`.
#[test]
fn every_backend_pair_converges_in_dt() {
    let t_end = 0.2;
    for collision in ["time_of_contact", "soft_sphere"] {
        let reference =
            coupled_run::<2>(&random_suspension(2, collision, 300, "direct"), &[], 2.5e-4, t_end, 0.0).pressure;
        for solver in ["explicit", "implicit", "direct"] {
            let text = random_suspension(2, collision, 300, solver);
            let e: Vec<f64> = [4e-3, 2e-3, 1e-3]
                .iter()
                .map(|&dt| rel(&coupled_run::<2>(&text, &[], dt, t_end, 0.0).pressure, &reference))
                .collect();
            eprintln!("{collision} + {solver}: {e:?}");
            assert!(e[0] > e[1] && e[1] > e[2], "{collision} + {solver}: errors not decreasing: {e:?}");
            assert!(e[0] / e[2] >= 3.0, "{collision} + {solver}: error ratio {} < 3 ({e:?})", e[0] / e[2]);
            assert!(e[2] < 1e-2, "{collision} + {solver}: error at dt = 1e-3 is {}", e[2]);
        }
    }
}
