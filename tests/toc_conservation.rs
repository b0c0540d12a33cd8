//! Elastic grains (r = 1, no gravity) in a box periodic along every horizontal axis: kinetic
//! energy is conserved per collision to 1e-12 relative and the horizontal momentum to 1e-12.
mod common;
use grainflow::collide::CollisionBackend;

fn scene(dim: usize) -> String {
    let (size, per) =
        if dim == 2 { ("[20.0, 20.0]", "[true, false]") } else { ("[8.0, 8.0, 8.0]", "[true, true, false]") };
    format!(
        r#"
dim = {dim}
seed = 7
[domain]
size = {size}
periodic = {per}
[grains]
init = "random"
count = {n}
diameter = [0.35, 0.5]
fraction = 0.5
speed = 1.0
[collisions]
restitution = 1.0
[physics]
gravity = false
[run]
duration = 2.0
output_every = 1.0
"#,
        n = if dim == 2 { 900 } else { 1500 }
    )
}

fn check<const D: usize>() {
    let mut b = common::build::<D>(&scene(D));
    let sim = &mut b.sim;
    let scale: f64 = sim.grains.mass.iter().zip(&sim.grains.vel).map(|(m, v)| m * v.norm()).sum();
    let p0 = sim.grains.momentum();
    let mut e_prev = sim.grains.kinetic_energy();
    let mut total = 0u64;
    for _ in 0..3000 {
        let s = sim.advance().unwrap();
        total += s.collisions;
        let e = sim.grains.kinetic_energy();
        // each collision may round the energy by a few ulps
        let tol = 1e-12 * (s.collisions.max(1) as f64);
        assert!(
            ((e - e_prev) / e_prev).abs() <= tol,
            "ΔE/E = {:e} with {} collisions",
            (e - e_prev) / e_prev,
            s.collisions
        );
        e_prev = e;
        let p = sim.grains.momentum();
        for k in 0..D - 1 {
            assert!(
                ((p[k] - p0[k]) / scale).abs() < 1e-12,
                "momentum drift along axis {k}: {:e}",
                (p[k] - p0[k]) / scale
            );
        }
    }
    assert!(total > 5_000, "the test must exercise many collisions, got {total}");
    assert_eq!(sim.collider.name(), "time_of_contact");
}

#[test]
fn elastic_gas_conserves_energy_and_momentum_2d() {
    check::<2>();
}

#[test]
fn elastic_gas_conserves_energy_and_momentum_3d() {
    check::<3>();
}
