//! ns per grain-step of the time-of-contact backend on settled 2D beds of 10⁴, 18 104 and 10⁵
//! grains (the same bed height; the box widens), measured in one run so the ratios compare.
//!
//! `cargo run --release --example toc_scaling [steps]`
use grainflow::scene;
use std::time::Instant;

fn main() {
    let steps: u64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(500);
    println!("grains,width,ns_per_grain_step,collisions_per_grain_step");
    for (count, width) in
        [(10_000usize, 60.0 * 10_000.0 / 18104.0), (18_104, 60.0), (100_000, 60.0 * 100_000.0 / 18104.0)]
    {
        let text = format!(
            "dim = 2\n[domain]\nsize = [{width}, 92.0]\n[grains]\ninit = \"settled\"\ncount = {count}\ndiameter = [0.35, 0.5]\n\
             [collisions]\nrestitution = 0.8\n[run]\nduration = 1.0\noutput_every = 1.0\n"
        );
        let spec = scene::parse(&text, &[]).unwrap();
        let mut b = scene::build::<2>(&spec, std::path::Path::new(".")).unwrap();
        b.sim.advance_steps(200).unwrap();
        b.sim.take_tally();
        let t = Instant::now();
        b.sim.advance_steps(steps).unwrap();
        let ns = t.elapsed().as_secs_f64() * 1e9 / (steps as f64 * count as f64);
        let tally = b.sim.take_tally();
        println!("{count},{width:.2},{ns:.2},{:.3}", tally.collisions as f64 / (steps as f64 * count as f64));
    }
}
