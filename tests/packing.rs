//! The random-mixture generator reaches area fraction 0.75 (2D) and volume fraction 0.55 (3D)
//! with every overlap under 1e-9 of a diameter, and the mixture is uniform in height.
use grainflow::domain::Domain;
use grainflow::rng::Rng;
use grainflow::scene::init;
use grainflow::space::{Vector, grain_measure, max_random_fraction};

fn dense<const D: usize>(n: usize, width: f64, periodic: bool) {
    let f = max_random_fraction::<D>();
    let mut rng = Rng::new(11);
    let diam = init::diameters(&mut rng, n, 0.35, 0.5);
    let total: f64 = diam.iter().map(|d| grain_measure::<D>(0.5 * d)).sum();
    let h = total / (f * width.powi(D as i32 - 1));
    let mut size = Vector::<D>::from_element(width);
    size[D - 1] = h;
    let mut per = [periodic; D];
    per[D - 1] = false;
    let domain = Domain::new(size, per);
    let g = init::random_mixture(&mut rng, &domain, &diam, h).expect("packs");
    let mut worst = 0.0f64;
    for i in 0..g.len() {
        assert!(domain.contains(&g.pos[i], g.radius[i]), "grain {i} outside");
        for j in i + 1..g.len() {
            let d = domain.delta(&g.pos[i], &g.pos[j]).norm();
            let ov = (g.radius[i] + g.radius[j] - d) / (2.0 * g.radius[i].min(g.radius[j]));
            worst = worst.max(ov);
        }
    }
    assert!(worst < 1e-9, "max overlap {worst:e} of a diameter");
    let frac = g.total_measure() / domain.measure();
    assert!((frac - f).abs() < 1e-12, "fraction {frac} vs target {f}");
    // uniform in height: each third of the box holds a third of the grain measure, within
    // a few times the Poisson noise
    let thirds: Vec<f64> = (0..3)
        .map(|k| {
            g.pos
                .iter()
                .zip(&g.mass)
                .filter(|(x, _)| ((x[D - 1] / h * 3.0) as usize).min(2) == k)
                .map(|(_, m)| m)
                .sum::<f64>()
                / g.total_measure()
        })
        .collect();
    for t in thirds {
        assert!((t - 1.0 / 3.0).abs() < 0.03, "height thirds {t}");
    }
}

#[test]
fn dense_random_mixture_2d() {
    dense::<2>(2500, 15.0, false);
    dense::<2>(2500, 15.0, true);
}

#[test]
fn dense_random_mixture_3d() {
    dense::<3>(2500, 5.0, false);
}
