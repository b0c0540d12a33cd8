//! Two grains colliding head-on: the normal relative velocity reverses with factor r, and
//! momentum is conserved for unequal masses — under the elastic rule alone and with the
//! resting-contact solver on (an impact far above its resting threshold keeps the paper's rules).
use grainflow::collide::{CollisionBackend, RestingConfig, TimeOfContact};
use grainflow::domain::Domain;
use grainflow::grains::Grains;
use grainflow::space::Vector;

fn binary<const D: usize>(r: f64, r1: f64, r2: f64, resting: bool) -> (f64, f64, Vector<D>, Vector<D>) {
    let size = Vector::<D>::from_element(20.0);
    let domain = Domain::new(size, [false; D]);
    let mut g = Grains::<D>::with_capacity(2);
    let mut x1 = Vector::<D>::from_element(10.0);
    let mut x2 = x1;
    x1[0] = 10.0 - r1 - 0.05;
    x2[0] = 10.0 + r2 + 0.05;
    // a small offset on another axis makes the collision oblique: only the normal part changes
    x2[1] += 0.1 * r2;
    let mut v1 = Vector::<D>::zeros();
    v1[0] = 1.0;
    v1[1] = 0.3;
    let mut v2 = Vector::<D>::zeros();
    v2[0] = -0.5;
    g.push(x1, v1, r1, 0);
    g.push(x2, v2, r2, 0);
    let p0 = g.momentum();
    let mut toc = TimeOfContact::<D>::new(r, 0.1);
    if resting {
        toc = toc.with_resting(RestingConfig::default());
    }
    let mut normal_before = None;
    for step in 0..400 {
        let dv = g.vel[1] - g.vel[0];
        toc.step(&mut g, &domain, 0.0, 1e-3, step).unwrap();
        // no force acts: velocities change only in the collision, at the post-flight positions
        let n = domain.delta(&g.pos[0], &g.pos[1]).normalize();
        let vn = dv.dot(&n);
        if g.collisions[0] > 0 && normal_before.is_none() {
            let vn_after = (g.vel[1] - g.vel[0]).dot(&n);
            normal_before = Some((vn, vn_after, n));
        }
    }
    let (vn, vn_after, n) = normal_before.expect("the grains collided");
    assert!(n.norm() > 0.99);
    (vn, vn_after, p0, g.momentum())
}

fn check<const D: usize>(resting: bool) {
    for r in [0.0, 0.1, 0.5, 0.8, 1.0] {
        let (vn, vn_after, p0, p1) = binary::<D>(r, 0.25, 0.25, resting);
        assert!(vn < 0.0);
        assert!((vn_after + r * vn).abs() < 1e-14, "r = {r}: v_n' = {vn_after}, expected {}", -r * vn);
        assert!((p1 - p0).norm() < 1e-14);
        // unequal masses
        let (vn, vn_after, p0, p1) = binary::<D>(r, 0.2, 0.5, resting);
        assert!((vn_after + r * vn).abs() < 1e-14);
        assert!((p1 - p0).norm() < 1e-13 * p0.norm(), "momentum {p0} → {p1}");
    }
}

#[test]
fn binary_collision_restitution_and_momentum_2d() {
    check::<2>(false);
}

#[test]
fn binary_collision_restitution_and_momentum_3d() {
    check::<3>(false);
}

/// Dilute collisions are unchanged with `collisions.resting = "contact_dynamics"`.
#[test]
fn binary_collision_unchanged_with_resting_contacts_2d() {
    check::<2>(true);
}

#[test]
fn binary_collision_unchanged_with_resting_contacts_3d() {
    check::<3>(true);
}
