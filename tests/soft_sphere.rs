//! Cross-validation of the soft-sphere backend (2D and 3D).

#![cfg(feature = "soft-sphere")]

use grainflow::collide::{CollisionBackend, ContactLaw, SoftSphere, SoftSphereConfig};
use grainflow::domain::Domain;
use grainflow::grains::Grains;
use grainflow::space::Vector;

fn domain<const D: usize>(size: f64, periodic: bool) -> Domain<D> {
    let mut p = [periodic; D];
    p[D - 1] = false;
    Domain::new(Vector::<D>::repeat(size), p)
}

/// Head-on collision of two grains of radii 0.2 and 0.25 (different masses); returns the
/// measured restitution. `offset` shifts the initial gap to vary the contact phase.
fn binary<const D: usize>(cfg: SoftSphereConfig, offset: f64) -> f64 {
    let dom = domain::<D>(10.0, false);
    let mut g = Grains::<D>::with_capacity(2);
    let mut x = Vector::<D>::repeat(5.0);
    let u0 = 1.0;
    x[0] = 4.0 - offset;
    g.push(x, Vector::<D>::from_fn(|k, _| if k == 0 { 0.6 * u0 } else { 0.0 }), 0.2, 0);
    x[0] = 4.5 + 0.2;
    g.push(x, Vector::<D>::from_fn(|k, _| if k == 0 { -0.4 * u0 } else { 0.0 }), 0.25, 0);
    let mut b = SoftSphere::<D>::try_new(cfg).unwrap();
    let dt = 1e-3;
    let mut touched = false;
    for step in 0..20_000 {
        let st = b.step(&mut g, &dom, 0.0, dt, step).unwrap();
        if st.collisions > 0 {
            touched = true;
        } else if touched {
            break;
        }
    }
    assert!(touched);
    let p = g.momentum();
    assert!(p[0].is_finite());
    let rel = g.vel[1][0] - g.vel[0][0];
    rel / u0
}

/// Worst relative restitution error over seven contact phases.
fn restitution_error<const D: usize>(law: ContactLaw, r: f64, substeps: f64) -> f64 {
    let cfg =
        SoftSphereConfig { stiffness: 1e4, restitution: r, law, substeps_per_contact: substeps, ..Default::default() };
    (0..7).map(|k| (binary::<D>(cfg, 0.0013 * k as f64) - r).abs() / r).fold(0.0, f64::max)
}

/// r within 1% at 160 sub-steps per contact, and within 2% for r ≥ 0.5 at the default 20 (the
/// error falls roughly as h^1–h^2 and is largest for small r, see `restitution_table`).
fn check_restitution<const D: usize>(law: ContactLaw) {
    for r in [0.1, 0.5, 0.8, 1.0] {
        let worst = restitution_error::<D>(law, r, 160.0);
        println!("D={D} {law:?} r={r}: worst relative error {worst:.2e}");
        assert!(worst < 0.01, "D={D} r={r}: relative error {worst}");
    }
    for r in [0.5, 0.8, 1.0] {
        let worst = restitution_error::<D>(law, r, 20.0);
        assert!(worst < 0.02, "D={D} r={r} at 20 sub-steps: relative error {worst}");
    }
}

#[test]
fn restitution_linear_2d() {
    check_restitution::<2>(ContactLaw::Linear);
}

#[test]
fn restitution_linear_3d() {
    check_restitution::<3>(ContactLaw::Linear);
}

#[test]
fn restitution_hertz_2d() {
    check_restitution::<2>(ContactLaw::Hertz { reference_speed: 1.0 });
}

#[test]
fn restitution_hertz_3d() {
    check_restitution::<3>(ContactLaw::Hertz { reference_speed: 1.0 });
}

/// The table in paper/dem.md: `cargo test --release --test soft_sphere restitution_table -- --ignored --nocapture`.
#[test]
#[ignore]
fn restitution_table() {
    for law in [ContactLaw::Linear, ContactLaw::Hertz { reference_speed: 1.0 }] {
        for spc in [20.0, 40.0, 80.0, 160.0] {
            let row: Vec<String> = [0.1, 0.5, 0.8, 1.0]
                .iter()
                .map(|&r| {
                    format!("{:.2e}/{:.2e}", restitution_error::<2>(law, r, spc), restitution_error::<3>(law, r, spc))
                })
                .collect();
            println!("{law:?} spc={spc}: {}", row.join("  "));
        }
    }
}
