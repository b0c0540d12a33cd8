//! Criterion bench of the soft-sphere backend on the dry 2D settle (see examples/dem_settle.rs):
//! 18 000 discs in a 60 × 90 box, k = 2·10⁴, r = 0.8, dt = 2.5·10⁻⁴ (one sub-step per step).
//! The bed is first collapsed for 8 000 steps, then 200-step batches are timed, on one thread
//! and (with `parallel`) on two.

use criterion::{Criterion, criterion_group, criterion_main};
use grainflow::collide::{CollisionBackend, SoftSphere, SoftSphereConfig};
use grainflow::domain::Domain;
use grainflow::grains::Grains;
use grainflow::rng::Rng;
use grainflow::scene::init::{diameters, lattice};
use grainflow::space::Vector;

fn setup() -> (Domain<2>, Grains<2>, SoftSphere<2>) {
    let domain = Domain::<2>::new(Vector::<2>::new(60.0, 90.0), [false, false]);
    let diam = diameters(&mut Rng::new(1), 18_000, 0.35, 0.5);
    let grains = lattice(&domain, &diam, 0.5, 75.0);
    let cfg = SoftSphereConfig { stiffness: 2e4, restitution: 0.8, substeps_per_contact: 19.0, ..Default::default() };
    (domain, grains, SoftSphere::<2>::try_new(cfg).unwrap())
}

fn bench(c: &mut Criterion) {
    let (domain, mut grains, mut b) = setup();
    let dt = 2.5e-4;
    let mut step = 0u64;
    for _ in 0..8_000 {
        b.step(&mut grains, &domain, 1.0, dt, step).unwrap();
        step += 1;
    }
    let mut g = c.benchmark_group("dem_settle");
    g.sample_size(10);
    let mut threads = vec![1usize];
    if cfg!(feature = "parallel") {
        threads.push(2);
    }
    for t in threads {
        let (mut gr, mut bk) = (grains.clone(), b.clone());
        #[cfg(feature = "parallel")]
        let pool = rayon::ThreadPoolBuilder::new().num_threads(t).build().unwrap();
        g.bench_function(format!("200 steps, {t} thread(s)"), |bch| {
            bch.iter(|| {
                #[allow(unused_mut)]
                let mut batch = || {
                    for _ in 0..200 {
                        bk.step(&mut gr, &domain, 1.0, dt, step).unwrap();
                        step += 1;
                    }
                };
                #[cfg(feature = "parallel")]
                pool.install(batch);
                #[cfg(not(feature = "parallel"))]
                batch();
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
