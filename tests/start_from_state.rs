//! Settle once, run variants: a run's grains CSV (`output.grains_csv`) loads as the initial
//! state of another scene (`init = "csv"`), bit for bit, with the `radius` column the outputs
//! write and the overlaps a run leaves.
mod common;
use grainflow::output::{self, RunOptions};

const SETTLE: &str = r#"
name = "settle"
dim = 2
seed = 4
[domain]
size = [6.0, 10.0]
[grains]
init = "random"
count = 60
diameter = [0.6, 0.8]
fill_height = 6.0
[collisions]
restitution = 0.5
[run]
duration = 1.0
output_every = 0.5
[output]
frames = false
grains_csv = true
checkpoint_every = 0.5
"#;

#[test]
fn a_settled_bed_starts_a_fluidized_bed() {
    let mut settle = common::build::<2>(SETTLE);
    let dir = common::tempdir("start_from_state");
    let out = dir.join("settle");
    let o = output::run(&mut settle, &RunOptions { out: out.clone(), force: true, progress: None }).expect("run");
    assert_eq!(o.status, "completed");
    // the scene's checkpoint cadence, without a flag
    let info = grainflow::output::checkpoint::read(&out).expect("output.checkpoint_every wrote a checkpoint");
    assert_eq!(info.header.reason, "final");
    let last = out.join("grains/grains_0002.csv");
    let text = std::fs::read_to_string(&last).expect("the last output's grains");
    assert!(text.starts_with("x,y,radius,vx,vy,tag,id\n"), "{}", text.lines().next().unwrap());
    // the CSV holds the run's final state exactly (in id order)
    let g = &settle.sim.grains;
    let mut order: Vec<usize> = (0..g.len()).collect();
    order.sort_by_key(|&i| g.id[i]);
    let fluid = format!(
        r#"
name = "fluidize"
dim = 2
seed = 5
[domain]
size = [6.0, 10.0]
[grains]
init = "csv"
csv = "{}"
[gas]
peclet = 2e-4
[[gas.injection]]
region = "bottom"
rate = 3.0
[run]
duration = 0.2
output_every = 0.1
[output]
frames = false
"#,
        last.display()
    );
    let mut bed = common::build::<2>(&fluid);
    let h = &bed.sim.grains;
    assert_eq!(h.len(), g.len());
    // the new scene's storage order may differ (cell sort): compare grain by grain via the id,
    // which the CSV loader assigns in file order
    let mut by_id: Vec<usize> = (0..h.len()).collect();
    by_id.sort_by_key(|&i| h.id[i]);
    for (&a, &b) in order.iter().zip(&by_id) {
        assert_eq!(g.pos[a], h.pos[b], "position of grain {}", g.id[a]);
        assert_eq!(g.vel[a], h.vel[b], "velocity of grain {}", g.id[a]);
        assert_eq!(g.radius[a], h.radius[b]);
        assert_eq!(g.tag[a], h.tag[b]);
    }
    let o = output::run(&mut bed, &RunOptions { out: dir.join("fluidize"), force: true, progress: None }).expect("run");
    assert_eq!(o.status, "completed", "{:?}", o.message);
    assert!(bed.sim.gas.as_ref().unwrap().pressure().iter().any(|&p| p > 0.0), "the gas flows");
}
