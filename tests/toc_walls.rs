//! With walls and gravity no grain ever leaves the box, and the largest overlap stays under
//! 1 % of the smaller diameter at the recommended dt; a dense inelastic bed (r = 0.5) comes
//! to rest without the sweep loop hanging (the time-of-contact rule prevents collapse).
mod common;

fn fall_scene(dim: usize, r: f64, resting: &str) -> String {
    let (size, n) = if dim == 2 { ("[15.0, 25.0]", 1500) } else { ("[6.0, 6.0, 12.0]", 2000) };
    format!(
        r#"
dim = {dim}
seed = 3
[domain]
size = {size}
[grains]
init = "random"
count = {n}
diameter = [0.35, 0.5]
speed = 0.5
[collisions]
restitution = {r}
resting = "{resting}"
[run]
duration = 4.0
output_every = 1.0
"#
    )
}

fn no_escape_small_overlap<const D: usize>() {
    let mut b = common::build::<D>(&fall_scene(D, 0.8, "contact_dynamics"));
    let steps = b.derived.steps;
    let sim = &mut b.sim;
    let mut worst = 0.0f64;
    for _ in 0..steps {
        let s = sim.advance().unwrap();
        worst = worst.max(s.max_overlap);
        for (x, _) in sim.grains.pos.iter().zip(&sim.grains.radius) {
            for k in 0..D {
                assert!(x[k] >= 0.0 && x[k] <= sim.domain.size[k], "grain centre outside the box: {x}");
            }
        }
    }
    assert!(worst < 0.01, "max overlap {worst} of a diameter at the recommended dt");
    assert!(worst > 0.0, "the grains must have collided");
}

#[test]
fn grains_stay_in_box_overlap_bounded_2d() {
    no_escape_small_overlap::<2>();
}

#[test]
fn grains_stay_in_box_overlap_bounded_3d() {
    no_escape_small_overlap::<3>();
}

fn comes_to_rest<const D: usize>() {
    // the paper's elastic rule alone (under contact dynamics the frictionless bed's surface is
    // still flattening at 12 τ: kinetic energy 1.03e-4 of the peak, paper/dense_bed.md)
    let mut b = common::build::<D>(&fall_scene(D, 0.5, "collisions"));
    let sim = &mut b.sim;
    let n = sim.grains.len() as f64;
    let m = sim.grains.total_measure() / n;
    let g = sim.gravity;
    let d = 2.0 * sim.grains.radius.iter().sum::<f64>() / n;
    // settle for 12 τ (the free fall takes ~ sqrt(2 H / g) ≈ 7 τ), recording the peak energy
    let steps = (12.0 / sim.dt) as u64;
    let mut peak = 0.0f64;
    for _ in 0..steps {
        sim.advance().expect("the sweeps converge every step");
        peak = peak.max(sim.grains.kinetic_energy());
    }
    let ke = sim.grains.kinetic_energy();
    // at rest: the kinetic energy has fallen by four orders of magnitude from the peak of the
    // fall, and the mean per grain is far below the energy of a fall through one diameter
    assert!(ke < 1e-4 * peak, "KE {ke:e} vs peak {peak:e}");
    assert!(ke / n < 1e-3 * m * g * d, "mean KE per grain {:e} vs m g d = {:e}", ke / n, m * g * d);
    let zmax = sim.grains.pos.iter().zip(&sim.grains.radius).map(|(x, r)| x[D - 1] + r).fold(0.0, f64::max);
    let packed = sim.grains.total_measure() / (zmax * sim.domain.size.iter().take(D - 1).product::<f64>());
    assert!(packed > if D == 2 { 0.7 } else { 0.5 }, "a dense bed forms: fraction {packed}");
}

#[test]
fn inelastic_bed_comes_to_rest_2d() {
    comes_to_rest::<2>();
}

#[test]
fn inelastic_bed_comes_to_rest_3d() {
    comes_to_rest::<3>();
}
