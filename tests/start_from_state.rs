//! Settle once, run variants: a run's grains CSV (`output.grains_csv`) loads as the initial
//! state of another scene (`init = "csv"`), bit for bit, with the `radius` column the outputs
//! write and the overlaps a run leaves; a run's checkpoint starts another scene with any
//! parameter changed (`init = "state"`, `run --from DIR`), grains bit for bit and the pressure
//! if asked (`grains.state_gas`); with unchanged parameters `--from` is `resume`.
mod common;
use grainflow::grains::Grains;
use grainflow::output::{self, RunOptions, RunOutcome, RunStatus};
use grainflow::scene::Built;
use std::path::{Path, PathBuf};

/// Options writing into `out` (overwriting), silent.
fn into(out: &Path) -> RunOptions {
    RunOptions { out: out.to_path_buf(), force: true, progress: None }
}

/// Build `text` (2D) and run it into `dir/name`; it completes. Returns the run and its
/// directory.
fn run_scene(text: &str, dir: &Path, name: &str) -> (Built<2>, PathBuf) {
    let out = dir.join(name);
    let mut built = common::build::<2>(text);
    let o = run_built(&mut built, &out);
    assert_eq!(o.status, RunStatus::Completed, "{:?}", o.message);
    (built, out)
}

/// Run a built scene into `out`.
fn run_built(built: &mut Built<2>, out: &Path) -> RunOutcome {
    output::run(built, &into(out)).expect("run")
}

/// The fluidized bed the settled bed starts: a gas scene `height` tall injecting `rate` at the
/// bottom, its `[grains]` lines `grains` (from a CSV or a state), `[collisions]` lines
/// `collisions`.
fn fluidize(height: f64, grains: &str, collisions: &str, rate: f64) -> String {
    format!(
        "name = \"fluidize\"\ndim = 2\nseed = 5\n[domain]\nsize = [6.0, {height:?}]\n[grains]\n{grains}\n\
         [collisions]\n{collisions}\n[gas]\npeclet = 2e-4\n[[gas.injection]]\nregion = \"bottom\"\nrate = {rate:?}\n\
         [run]\nduration = 0.2\noutput_every = 0.1\n[output]\nframes = false\n"
    )
}

/// Run `bed` (a [`fluidize`] scene) into `out`: it completes and the gas flows.
fn fluidizes(bed: &mut Built<2>, out: &Path) -> RunOutcome {
    let o = run_built(bed, out);
    assert_eq!(o.status, RunStatus::Completed, "{:?}", o.message);
    assert!(bed.sim.gas.as_ref().unwrap().pressure().iter().any(|&p| p > 0.0), "the gas flows");
    o
}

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
    let dir = common::tempdir("start_from_state");
    let (settle, out) = run_scene(SETTLE, &dir, "settle");
    // the scene's checkpoint cadence, without a flag
    let info = grainflow::output::checkpoint::read(&out).expect("output.checkpoint_every wrote a checkpoint");
    assert_eq!(info.header.reason, "final");
    let last = out.join("grains/grains_0002.csv");
    let text = std::fs::read_to_string(&last).expect("the last output's grains");
    assert!(text.starts_with("x,y,radius,vx,vy,tag,id\n"), "{}", text.lines().next().unwrap());
    // the CSV holds the run's final state exactly; the new scene's storage order may differ
    // (cell sort), and the CSV loader assigns ids in file order (id order)
    let mut bed =
        common::build::<2>(&fluidize(10.0, &format!("init = \"csv\"\ncsv = \"{}\"", last.display()), "", 3.0));
    same_grains(&settle.sim.grains, &bed.sim.grains);
    fluidizes(&mut bed, &dir.join("fluidize"));
}

const GAS: &str = r#"
name = "from_checkpoint"
dim = 2
seed = 6
[domain]
size = [8.0, 12.0]
[grains]
init = "random"
count = 100
diameter = [0.35, 0.5]
fill_height = 5.0
[gas]
peclet = 2e-4
[[gas.injection]]
region = "bottom"
rate = 5.0
end = 1.0
[run]
duration = 0.2
output_every = 0.05
[output]
frames = false
bubbles = true
checkpoint_every = 0.1
"#;

/// Starting a new run from a checkpoint with unchanged parameters (`run --from`) continues
/// exactly as `resume` does: the records after the checkpoint and the final state are the
/// same bits.
#[test]
fn starting_from_a_checkpoint_is_resuming_it() {
    use grainflow::output::{RunControl, checkpoint, resume, start};
    let dir = common::tempdir("from_checkpoint");
    let (_, a) = run_scene(GAS, &dir, "a");
    let (r, f) = (dir.join("r"), dir.join("f"));
    // resume a copy of it, extended to 0.4 τ
    std::fs::create_dir_all(&r).unwrap();
    for e in std::fs::read_dir(&a).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, r.join(p.file_name().unwrap())).unwrap();
    }
    let scene = std::fs::read_to_string(r.join("scene.toml")).unwrap();
    assert!(scene.contains("duration = 0.2"), "{scene}");
    std::fs::write(r.join("scene.toml"), scene.replace("duration = 0.2", "duration = 0.4")).unwrap();
    let opts_r = into(&r);
    let (resumed, how) = resume::resume::<2>(&opts_r, &checkpoint::read(&r).unwrap(), None).unwrap();
    assert!(matches!(how, resume::Resumed::Ran(ref o) if o.status == RunStatus::Completed), "{how:?}");
    // start a new run from the first one's checkpoint, the same scene run to 0.4 τ
    let spec = grainflow::scene::parse(GAS, &["run.duration=0.4".into()]).unwrap();
    // what `run --from` decides on: the scene as written against the checkpoint's resolved one
    let header = checkpoint::read(&a).unwrap().header;
    let here = Path::new(".");
    assert_eq!(start::changed_keys(&header.scene, &spec, here).unwrap(), Vec::<String>::new());
    let other = grainflow::scene::parse(GAS, &["collisions.restitution=0.5".into(), "gas.injection.0.rate=6.0".into()]);
    assert_eq!(
        start::changed_keys(&header.scene, &other.unwrap(), here).unwrap(),
        ["collisions.restitution", "gas.injection.0.rate"]
    );
    let mut started = grainflow::scene::build::<2>(&spec, Path::new(".")).unwrap();
    let ctl = RunControl { checkpoint_every: None, base_dir: ".".into(), rank_grid: None };
    let o = start::from_checkpoint(&mut started, &checkpoint::read(&a).unwrap(), &into(&f), &ctl).unwrap();
    assert_eq!(o.status, RunStatus::Completed);
    let (rs, fs) = (&resumed.sim, &started.sim);
    assert_eq!(rs.step, fs.step);
    assert_eq!(rs.grains.pos, fs.grains.pos, "final positions");
    assert_eq!(rs.grains.vel, fs.grains.vel, "final velocities");
    assert_eq!(rs.gas.as_ref().unwrap().pressure(), fs.gas.as_ref().unwrap().pressure(), "final pressure");
    // the records after the checkpoint (t > 0.2): R holds 1 + 5 rows before them, F 1 + 1
    let lines = |p: &Path| std::fs::read_to_string(p).unwrap().lines().map(String::from).collect::<Vec<_>>();
    let (sr, sf) = (lines(&r.join("series.csv")), lines(&f.join("series.csv")));
    assert_eq!(sr.len(), 10);
    assert_eq!(sr[6..], sf[2..], "series.csv after the checkpoint");
    let after = |v: Vec<String>| {
        v.into_iter()
            .skip(1)
            .filter(|l| l.split(',').next().unwrap().parse::<f64>().unwrap() > 0.2001)
            .collect::<Vec<_>>()
    };
    assert_eq!(
        after(lines(&r.join("bubbles.csv"))),
        after(lines(&f.join("bubbles.csv"))),
        "bubbles.csv after the checkpoint"
    );
    // a changed parameter is refused, naming it and the way to change parameters
    let spec = grainflow::scene::parse(GAS, &["run.duration=0.4".into(), "collisions.restitution=0.5".into()]).unwrap();
    let mut other = grainflow::scene::build::<2>(&spec, Path::new(".")).unwrap();
    let e = start::from_checkpoint(&mut other, &checkpoint::read(&a).unwrap(), &into(&dir.join("x")), &ctl)
        .unwrap_err()
        .to_string();
    assert!(e.contains("collisions.restitution") && e.contains("init = \"state\""), "{e}");
    assert!(!dir.join("x").exists(), "nothing written for a refused start");
}

/// The grains of `a` and `b` are the same bits, grain by grain (matched by id).
fn same_grains(a: &Grains<2>, b: &Grains<2>) {
    assert_eq!(a.len(), b.len());
    let by_id = |g: &Grains<2>| {
        let mut o: Vec<usize> = (0..g.len()).collect();
        o.sort_by_key(|&i| g.id[i]);
        o
    };
    for (&i, &j) in by_id(a).iter().zip(&by_id(b)) {
        assert_eq!(a.id[i], b.id[j]);
        assert_eq!(a.pos[i], b.pos[j], "position of grain {}", a.id[i]);
        assert_eq!(a.vel[i], b.vel[j], "velocity of grain {}", a.id[i]);
        assert_eq!(a.radius[i], b.radius[j], "radius of grain {}", a.id[i]);
        assert_eq!(a.tag[i], b.tag[j], "tag of grain {}", a.id[i]);
    }
}

/// A fluidized bed (gas, another box height, other restitution) from a settled dry bed's final
/// checkpoint: `init = "state"` takes the grains bit for bit and the run proceeds.
#[test]
fn a_settled_bed_state_starts_a_fluidized_bed() {
    let dir = common::tempdir("start_from_state_init");
    let (settle, out) = run_scene(SETTLE, &dir, "settle");
    let fluid = fluidize(12.0, &format!("init = \"state\"\nstate = \"{}\"", out.display()), "restitution = 0.7", 4.0);
    let mut bed = common::build::<2>(&fluid);
    same_grains(&settle.sim.grains, &bed.sim.grains);
    assert_eq!((bed.sim.step, bed.sim.time()), (0, 0.0), "a new run from t = 0");
    let o = fluidizes(&mut bed, &dir.join("fluidize"));
    assert!(o.steps > 0 && (bed.sim.time() - 0.2).abs() < 1e-9, "the run proceeds to its end");
    // the resolved scene names the checkpoint by its absolute path: it re-runs from anywhere
    let scene = std::fs::read_to_string(dir.join("fluidize/scene.toml")).unwrap();
    let abs = std::fs::canonicalize(out.join("checkpoint.bin")).unwrap();
    assert!(scene.contains(&format!("state = \"{}\"", abs.display())), "{scene}");
}

/// `grains.state_gas = true`: the pressure field starts from the state's as well (same lattice),
/// with the injection changed; a lattice that differs is refused naming the key.
#[test]
fn the_gas_starts_from_the_state_too() {
    let dir = common::tempdir("start_from_state_gas");
    let (first, a) = run_scene(GAS, &dir, "a");
    let saved = first.sim.gas.as_ref().unwrap().pressure().to_vec();
    assert!(saved.iter().any(|&p| p > 0.0));
    let state = format!("grains.state=\"{}\"", a.display());
    let with = |extra: &[&str]| {
        let mut set: Vec<String> = ["grains.init=\"state\"", state.as_str(), "gas.injection.0.rate=9.0"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        set.extend(extra.iter().map(|s| s.to_string()));
        // grains.count and .diameter are the state's
        let text = GAS.replace("count = 100\n", "").replace("diameter = [0.35, 0.5]\n", "");
        grainflow::scene::parse(&text, &set).unwrap()
    };
    let mut b = grainflow::scene::build::<2>(&with(&["grains.state_gas=true"]), Path::new(".")).unwrap();
    same_grains(&first.sim.grains, &b.sim.grains);
    assert_eq!(b.sim.gas.as_ref().unwrap().pressure(), &saved[..], "the saved pressure, bit for bit");
    let o = run_built(&mut b, &dir.join("b"));
    assert_eq!(o.status, RunStatus::Completed, "{:?}", o.message);
    // without state_gas the pressure starts at zero
    let c = grainflow::scene::build::<2>(&with(&[]), Path::new(".")).unwrap();
    assert!(c.sim.gas.as_ref().unwrap().pressure().iter().all(|&p| p == 0.0));
    // another lattice: refused, naming the key
    let wider = with(&["grains.state_gas=true", "domain.size=[10.0, 12.0]"]);
    let e = grainflow::scene::build::<2>(&wider, Path::new(".")).err().expect("refused").to_string();
    assert!(e.contains("grains.state_gas") && e.contains("lattice"), "{e}");
}

fn run_in(dir: &Path, args: &[&str]) -> (i32, String) {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_grainflow")).args(args).current_dir(dir).output().unwrap();
    (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stderr).into_owned())
}

/// `grainflow run SCENE --from DIR` with changed parameters starts from DIR's grains; bad input
/// (a missing directory, another dimension, a grain count the state does not have) is refused
/// with status 2 and a message naming the key and value, and overwrites nothing.
#[test]
fn run_from_a_state_with_other_parameters_and_bad_input() {
    let dir = common::tempdir("start_from_state_cli");
    std::fs::write(dir.join("settle.toml"), SETTLE).unwrap();
    let (code, err) = run_in(&dir, &["run", "settle.toml", "--out", "settle", "--quiet"]);
    assert_eq!(code, 0, "{err}");
    let fluid = "name = \"fluid\"\ndim = 2\n[domain]\nsize = [6.0, 10.0]\n[grains]\ninit = \"settled\"\ncount = 30\n\
                 diameter = [0.6, 0.8]\n[gas]\npeclet = 2e-4\n[[gas.injection]]\nregion = \"bottom\"\nrate = 2.0\n\
                 [run]\nduration = 0.1\noutput_every = 0.05\n[output]\nframes = false\n";
    std::fs::write(dir.join("fluid.toml"), fluid).unwrap();
    let (code, err) =
        run_in(&dir, &["run", "fluid.toml", "--from", "settle", "--out", "f", "--set", "gas.injection.0.rate=3.0"]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("starting from the grains") && err.contains("gas"), "{err}");
    let scene = std::fs::read_to_string(dir.join("f/scene.toml")).unwrap();
    assert!(scene.contains("init = \"state\""), "{scene}");
    assert_eq!(std::fs::read_to_string(dir.join("f/series.csv")).unwrap().lines().count(), 4, "t = 0, 0.05, 0.1");
    // bad input: nothing is overwritten, even with --force
    let before = std::fs::read(dir.join("f/series.csv")).unwrap();
    let bad: [(&[&str], &[&str]); 3] = [
        (&["--from", "nowhere"], &["--from nowhere", "checkpoint"]),
        (&["--from", "settle", "--set", "dim=3", "--set", "domain.size=[6.0, 6.0, 10.0]"], &["--from settle", "2D"]),
        (
            &["--set", "grains.init=\"state\"", "--set", "grains.state=\"settle\"", "--set", "grains.count=61"],
            &["grains.diameter", "init = \"state\""],
        ),
    ];
    for (args, needles) in bad {
        let mut a = vec!["run", "fluid.toml", "--out", "f", "--force", "--quiet"];
        a.extend_from_slice(args);
        let (code, err) = run_in(&dir, &a);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(needles.iter().all(|n| err.contains(n)), "{args:?}: {err}");
        assert_eq!(std::fs::read(dir.join("f/series.csv")).unwrap(), before, "{args:?} overwrote f/");
    }
    let fluid_state = fluid.replace(
        "init = \"settled\"\ncount = 30\ndiameter = [0.6, 0.8]\n",
        "init = \"state\"\nstate = \"settle\"\ncount = 61\n",
    );
    std::fs::write(dir.join("fluid_state.toml"), &fluid_state).unwrap();
    let (code, err) = run_in(&dir, &["run", "fluid_state.toml", "--out", "f", "--force", "--quiet"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("grains.count") && err.contains("61") && err.contains("60 grains"), "{err}");
    assert_eq!(std::fs::read(dir.join("f/series.csv")).unwrap(), before);
    let (code, err) = run_in(
        &dir,
        &["run", "fluid_state.toml", "--out", "f", "--force", "--quiet", "--set", "grains.state=\"gone\""],
    );
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("grains.state") && err.contains("gone") && err.contains("does not exist"), "{err}");
    assert_eq!(std::fs::read(dir.join("f/series.csv")).unwrap(), before);
}
