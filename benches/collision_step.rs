//! One time-of-contact step of the settled 2D bed of 18 104 grains (issue target: ≤ 40 ns per
//! grain-step on one core). Report: ns per grain-step = time per iteration / 18 104.
use criterion::{Criterion, criterion_group, criterion_main};
use grainflow::scene;

fn settled_bed(count: usize, width: f64) -> scene::Built<2> {
    let text = format!(
        r#"
dim = 2
[domain]
size = [{width}, 92.0]
[grains]
init = "settled"
count = {count}
diameter = [0.35, 0.5]
[collisions]
restitution = 0.8
[run]
duration = 1.0
output_every = 1.0
"#
    );
    let spec = scene::parse(&text, &[]).unwrap();
    scene::build::<2>(&spec, std::path::Path::new(".")).unwrap()
}

fn bench(c: &mut Criterion) {
    let mut b = settled_bed(18104, 60.0);
    // let the bed run a little so the collision bookkeeping is in its steady state
    b.sim.advance_steps(200).unwrap();
    let mut g = c.benchmark_group("time_of_contact");
    g.sample_size(30);
    g.bench_function("settled_bed_2d_18104_step", |bch| bch.iter(|| b.sim.advance().unwrap()));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
