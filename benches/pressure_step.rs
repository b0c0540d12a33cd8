//! One pressure step per backend on paper-like fields (criterion).
//!
//! Grids: 2D 61 × 85 nodes (the fluidized bed's 60 l × 84 l box) and 3D 41³ nodes. Fields: a
//! settled bed φs ≈ 0.5 (± 0.05 noise) below mid-height, dilute gas (φs = 0.1, cut to 0.25)
//! above, plus a travelling perturbation `0.05 sin(2π (x - t)/15)` in the bed that moves by
//! `dt` each step, so the coefficients change every step as they do in a coupled run (the
//! implicit backend re-assembles and re-factors MIC(0) each step, the direct one re-factors).
//! Gas injected over the bottom row (the paper's 240 l² over 20 τ: rate 12); `Pe = 2e-4`,
//! `dt = 1e-3`, open top. The state is run 50 steps into the transient before timing, and only
//! `try_step` is timed (`iter_custom`); the field update of each step is not.
//!
//! Group `matvec`: the product `y = M x` of the assembled matrix, the PCG's kernel against
//! sprs's CSR product (run alone: `cargo bench --bench pressure_step -- matvec`).

use criterion::{Criterion, criterion_group, criterion_main};
use grainflow::domain::Domain;
use grainflow::gas::pressure::SystemMatrix;
use grainflow::gas::{Gas, GasConfig, NodeRegion, SolverConfig, Source};
use grainflow::rng::Rng;
use grainflow::space::Vector;
use std::hint::black_box;
use std::time::{Duration, Instant};

const DT: f64 = 1e-3;

struct Bed<const D: usize> {
    gas: Gas<D>,
    noise: Vec<f64>,
    height: f64,
    t: f64,
}

impl<const D: usize> Bed<D> {
    fn new(size: Vector<D>, solver: SolverConfig) -> Self {
        let domain = Domain::new(size, [false; D]);
        let cfg =
            GasConfig { solver, injection: vec![Source::constant(NodeRegion::BottomRow, 12.0)], ..Default::default() };
        let gas = Gas::<D>::try_new(&domain, &cfg).unwrap();
        let mut rng = Rng::new(7);
        let noise = (0..gas.grid().len()).map(|_| 0.05 * (2.0 * rng.uniform() - 1.0)).collect();
        let mut bed = Self { gas, noise, height: 0.5 * size[D - 1], t: 0.0 };
        for _ in 0..50 {
            bed.advance();
        }
        bed
    }

    fn update_fields(&mut self) {
        let (t, h) = (self.t, self.height);
        let mut k = 0;
        let noise = &self.noise;
        self.gas.set_solid_fraction(|x| {
            let v = if x[D - 1] < h {
                0.5 + noise[k] + 0.05 * (2.0 * std::f64::consts::PI * (x[0] - t) / 15.0).sin()
            } else {
                0.1
            };
            k += 1;
            v
        });
    }

    fn advance(&mut self) -> Duration {
        self.update_fields();
        let start = Instant::now();
        black_box(self.gas.try_step(self.t, DT).unwrap());
        let elapsed = start.elapsed();
        self.t += DT;
        elapsed
    }
}

fn solvers() -> Vec<(&'static str, SolverConfig)> {
    vec![
        ("explicit", SolverConfig::Explicit { max_substeps: 100_000 }),
        ("implicit-BE-1e-8", SolverConfig::implicit(1.0, 1e-8)),
        ("implicit-CN-1e-8", SolverConfig::implicit(0.5, 1e-8)),
        ("direct-BE", SolverConfig::Direct { theta: 1.0 }),
    ]
}

fn bench<const D: usize>(c: &mut Criterion, size: Vector<D>, label: &str) {
    let mut group = c.benchmark_group(format!("pressure_step/{label}"));
    group.sample_size(20).warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(3));
    for (name, solver) in solvers() {
        if matches!(solver, SolverConfig::Direct { .. }) && !cfg!(feature = "direct") {
            continue;
        }
        let mut bed = Bed::new(size, solver);
        group.bench_function(name, |b| {
            b.iter_custom(|iters| (0..iters).map(|_| bed.advance()).sum());
        });
    }
    group.finish();
}

fn pressure_step(c: &mut Criterion) {
    bench::<2>(c, Vector::<2>::new(60.0, 84.0), "2d_61x85");
    bench::<3>(c, Vector::<3>::new(40.0, 40.0, 40.0), "3d_41x41x41");
}

/// `y = M x` on the assembled matrix of the bed: the PCG's own kernel
/// ([`SystemMatrix::mul`], the `row_dot` of its product) against sprs's CSR product
/// (`mul_acc_mat_vec_csr`, `y` zeroed first) on the same sprs matrix. The PCG keeps its kernel
/// while it is the faster; `tests/pressure_matrix.rs` checks both give the same bits.
fn matvec_bench<const D: usize>(c: &mut Criterion, size: Vector<D>, label: &str) {
    let bed = Bed::new(size, SolverConfig::implicit(1.0, 1e-8));
    let m = SystemMatrix::assembled(bed.gas.system(), DT, 1.0);
    let mut rng = Rng::new(11);
    let x: Vec<f64> = (0..m.n).map(|_| rng.uniform()).collect();
    let mut y = vec![0.0; m.n];
    let mut group = c.benchmark_group(format!("matvec/{label}"));
    group.sample_size(50).warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(3));
    group.bench_function("pcg-row-dot", |b| {
        b.iter(|| {
            m.mul(black_box(&x), &mut y);
            black_box(&y);
        })
    });
    group.bench_function("sprs-csr", |b| {
        b.iter(|| {
            y.fill(0.0);
            sprs::prod::mul_acc_mat_vec_csr(m.csr().view(), black_box(&x[..]), &mut y[..]);
            black_box(&y);
        })
    });
    group.finish();
}

fn matvec(c: &mut Criterion) {
    matvec_bench::<2>(c, Vector::<2>::new(60.0, 84.0), "2d_61x85");
    matvec_bench::<3>(c, Vector::<3>::new(40.0, 40.0, 40.0), "3d_41x41x41");
}

criterion_group!(benches, pressure_step, matvec);
criterion_main!(benches);
