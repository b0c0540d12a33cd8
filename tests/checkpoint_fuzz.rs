//! The checkpoint decoder is total: a valid checkpoint mutated at random — bits flipped, bytes
//! and words overwritten with boundary values, bytes inserted or removed — with its length and
//! CRC recomputed (so that the checksum does not catch it) is either refused with a typed error
//! or restored into a state that steps without panicking; a refused load leaves nothing that
//! stops the next good checkpoint from restoring. 30 000 mutations (10 000 each) over three tiny
//! scenes (2D time-of-contact with gas and bubbles, 2D soft-sphere with friction and a periodic
//! axis, 3D time-of-contact with gas), in-process (a few seconds).
mod common;
use common::tempdir;
use grainflow::output::{self, RunControl, RunOptions, checkpoint, resume};
use grainflow::rng::Rng;
use grainflow::scene;
use std::path::Path;

const TOC_GAS_2D: &str = r#"
name = "fuzz_toc_gas"
dim = 2
seed = 3
[domain]
size = [6.0, 8.0]
[grains]
init = "random"
count = 40
diameter = [0.35, 0.5]
fill_height = 4.0
speed = 0.3
[collisions]
restitution = 0.7
[gas]
peclet = 2e-4
[[gas.injection]]
region = "bottom"
rate = 5.0
[run]
duration = 0.04
output_every = 0.01
[output]
frames = false
bubbles = true
"#;

const SOFT_2D: &str = r#"
name = "fuzz_soft"
dim = 2
seed = 5
[domain]
size = [6.0, 6.0]
periodic = [true, false]
[grains]
init = "random"
count = 40
diameter = [0.35, 0.5]
fill_height = 3.0
speed = 0.5
[collisions]
backend = "soft_sphere"
restitution = 0.7
stiffness = 5000.0
friction = 0.4
[run]
duration = 0.04
output_every = 0.01
[output]
frames = false
"#;

const TOC_GAS_3D: &str = r#"
name = "fuzz_toc_3d"
dim = 3
seed = 7
[domain]
size = [3.0, 3.0, 4.0]
[grains]
init = "random"
count = 30
diameter = [0.35, 0.5]
fill_height = 2.0
speed = 0.3
[collisions]
restitution = 0.7
[gas]
peclet = 2e-4
solver = "direct"
[run]
duration = 0.03
output_every = 0.01
[output]
frames = false
"#;

/// Run `text` with a final checkpoint; the checkpoint's bytes and the resolved scene.
fn checkpoint_of<const D: usize>(tag: &str, text: &str) -> (Vec<u8>, scene::SceneSpec) {
    let dir = tempdir(&format!("fuzz_{tag}"));
    let spec = scene::parse(text, &[]).unwrap();
    let mut built = scene::build::<D>(&spec, &dir).unwrap();
    let opts = RunOptions { out: dir.join("run"), force: false, progress: None };
    let ctl = RunControl { checkpoint_every: Some(0.02), base_dir: dir.clone(), rank_grid: None };
    let o = output::run_controlled(&mut built, &opts, &ctl).unwrap();
    assert_eq!(o.status, grainflow::output::RunStatus::Completed);
    let bytes = std::fs::read(dir.join("run").join(checkpoint::FILE)).unwrap();
    (bytes, built.spec.clone())
}

/// Reassemble a checkpoint around `payload`, with its length and CRC recomputed.
fn assemble(prefix: &[u8], payload: &[u8]) -> Vec<u8> {
    let mut v = prefix[..12].to_vec();
    v.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    v.extend_from_slice(payload);
    v.extend_from_slice(&crc32fast::hash(payload).to_le_bytes());
    v
}

fn mutate(rng: &mut Rng, payload: &[u8], grains: u64) -> (Vec<u8>, String) {
    let mut p = payload.to_vec();
    let n = p.len();
    let at = (rng.next_u64() % n as u64) as usize;
    let interesting = [0u64, 1, 2, 3, grains - 1, grains, grains + 1, 1 << 31, u32::MAX as u64, 1 << 40, u64::MAX];
    let pick = interesting[(rng.next_u64() % interesting.len() as u64) as usize];
    let kind = rng.next_u64() % 7;
    let what = match kind {
        0 => {
            let bit = rng.next_u64() % 8;
            p[at] ^= 1 << bit;
            format!("flip bit {bit} of byte {at}")
        }
        1 => {
            let b = rng.next_u64() as u8;
            p[at] = b;
            format!("byte {at} = {b}")
        }
        2 | 3 => {
            let v = if kind == 2 { pick } else { rng.next_u64() };
            let end = (at + 8).min(n);
            p[at..end].copy_from_slice(&v.to_le_bytes()[..end - at]);
            format!("u64 at {at} = {v}")
        }
        4 => {
            let v = (pick as u32).to_le_bytes();
            let end = (at + 4).min(n);
            p[at..end].copy_from_slice(&v[..end - at]);
            format!("u32 at {at} = {}", pick as u32)
        }
        5 => {
            let k = 1 + (rng.next_u64() % 16) as usize;
            let end = (at + k).min(n);
            p.drain(at..end);
            format!("remove bytes {at}..{end}")
        }
        _ => {
            let k = 1 + (rng.next_u64() % 16) as usize;
            let ins: Vec<u8> = (0..k).map(|_| rng.next_u64() as u8).collect();
            p.splice(at..at, ins);
            format!("insert {k} bytes at {at}")
        }
    };
    (p, what)
}

#[derive(Default, Debug)]
struct Tally {
    parse_refused: u64,
    restore_refused: u64,
    restored: u64,
}

fn fuzz<const D: usize>(tag: &str, text: &str, runs: u64, seed: u64) -> Tally {
    let (good, spec) = checkpoint_of::<D>(tag, text);
    let base = tempdir(&format!("fuzz_{tag}"));
    let path = Path::new("fuzz/checkpoint.bin");
    // the unmutated checkpoint restores
    let good_loaded = checkpoint::parse(path, &good).expect("the checkpoint parses");
    let grains = good_loaded.header.grains;
    let mut built = scene::build::<D>(&spec, &base).unwrap();
    resume::restore(&mut built, &good_loaded).expect("the unmutated checkpoint restores");
    let payload = &good[20..good.len() - 4];
    let mut rng = Rng::new(seed);
    let mut t = Tally::default();
    for k in 0..runs {
        let (p, what) = mutate(&mut rng, payload, grains);
        let bytes = assemble(&good, &p);
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            let loaded = match checkpoint::parse(path, &bytes) {
                Ok(l) => l,
                Err(e) => return (0, e.to_string()),
            };
            // back to the checkpoint's state (building afresh costs more than the rest)
            resume::restore(&mut built, &good_loaded).expect("a refused load leaves nothing that blocks a good one");
            match resume::restore(&mut built, &loaded) {
                Err(e) => (1, e.to_string()),
                Ok(_) => {
                    for _ in 0..3 {
                        if built.sim.advance().is_err() {
                            break;
                        }
                    }
                    let _ = built.sim.check_state();
                    (2, String::new())
                }
            }
        }));
        match outcome {
            Ok((0, m)) => {
                assert!(!m.is_empty());
                t.parse_refused += 1;
            }
            Ok((1, m)) => {
                assert!(m.contains("cannot be decoded") || m.contains("checkpoint"), "{m}");
                t.restore_refused += 1;
            }
            Ok(_) => t.restored += 1,
            Err(e) => {
                let _ = std::panic::take_hook(); // the default hook again, to report
                let m = e.downcast_ref::<String>().cloned().or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()));
                panic!("{tag}: mutation {k} ({what}) panicked: {}", m.unwrap_or_default());
            }
        }
    }
    t
}

#[test]
fn mutated_checkpoints_are_refused_or_restored_never_panic() {
    std::panic::set_hook(Box::new(|_| {}));
    let a = fuzz::<2>("toc_gas_2d", TOC_GAS_2D, 10000, 11);
    let b = fuzz::<2>("soft_2d", SOFT_2D, 10000, 12);
    let c = fuzz::<3>("toc_gas_3d", TOC_GAS_3D, 10000, 13);
    let _ = std::panic::take_hook();
    eprintln!("fuzz: 2D gas {a:?}; 2D soft-sphere {b:?}; 3D gas {c:?}");
    for (name, t) in [("2D gas", &a), ("2D soft-sphere", &b), ("3D gas", &c)] {
        // the decoder itself was exercised: many mutations got past the checksum and the header
        assert!(t.restore_refused > 100, "{name}: {t:?}");
        assert!(t.restored > 100, "{name}: {t:?}");
    }
}
