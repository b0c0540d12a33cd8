//! `grainflow resume DIR`: continue a run from its checkpoint.
//!
//! The scene now in `DIR/scene.toml` is rebuilt (it may differ from the checkpoint's only in
//! `run.duration`), the state is restored into it — every part checked against the scene, see
//! `persist` — and the output files are checked against what the checkpoint saw: a
//! `series.csv` or `bubbles.csv` shorter than recorded, or a VTK file the `.pvd` lists that is
//! gone, is refused (the continuation could not be the uninterrupted run's). Then the files are
//! cut back to the recorded lengths and the run continues, appending. A run already complete
//! (the checkpoint at its last step and `summary.json` written) is left untouched.

use super::bubble_log::BubbleLog;
use super::run::{RunControl, RunError, RunOptions, RunOutcome, Writers, checkpoint_cadence, drive};
use crate::checkpoint::{self, Book, CheckpointError};
use crate::persist::{DecodeError, Decoder};
use crate::scene::{Built, SceneSpec};
use std::path::{Path, PathBuf};

/// What can stop a resume.
#[derive(Debug, thiserror::Error)]
pub enum ResumeError {
    /// The checkpoint cannot be used.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// The scene it names cannot be rebuilt.
    #[error(transparent)]
    Scene(#[from] crate::scene::SceneError),
    /// The continued run failed.
    #[error(transparent)]
    Run(#[from] RunError),
}

/// How a resume ended.
#[derive(Debug)]
pub enum Resumed {
    /// The run continued (to its end, an interrupt or an instability).
    Ran(RunOutcome),
    /// Nothing to do: the checkpoint is at the end of the run and its summary is written.
    AlreadyComplete {
        /// The run's end time.
        t_end: f64,
        /// Its steps.
        steps: u64,
    },
}

/// The state a checkpoint's body restores besides the simulation.
pub struct Restored {
    pub(super) book: Book,
    pub(super) tracker: Option<Vec<u8>>,
    /// A run across ranks: every grain's contact state keyed by id
    /// (`comm::dem::RankDem::resume_from`; the ranks run soft spheres only).
    #[cfg_attr(not(feature = "soft-sphere"), allow(dead_code))]
    pub(super) records: Option<Vec<u8>>,
}

/// Decode a checkpoint's body (`loaded`, already read and verified by [`checkpoint::read`]) into
/// `built`, a simulation built from the checkpoint's scene. Every part is checked against the
/// scene (the crate's `persist` codec): a mutated checkpoint is a typed refusal, never a panic. The
/// bubble tracker's state is checked here and restored by [`resume`].
pub fn restore<const D: usize>(built: &mut Built<D>, loaded: &checkpoint::Loaded) -> Result<Restored, CheckpointError> {
    let h = &loaded.header;
    let p = loaded.path.display().to_string();
    let bad = |e: DecodeError| CheckpointError::Decode { path: p.clone(), reason: e.to_string() };
    if h.dim != D {
        return Err(CheckpointError::Mismatch(format!("the checkpoint is {}D, resume was asked for {D}D", h.dim)));
    }
    let every = built.spec.run.output_every;
    if built.derived.past_end(h.step, h.time, every) || h.grains != built.sim.grains.len() as u64 {
        return Err(bad(DecodeError::Value {
            what: "the checkpoint header",
            reason: format!(
                "step {} (t = {}) of {} with {} grains; the scene runs {} steps (to t = {}) with {} grains",
                h.step,
                h.time,
                h.total_steps,
                h.grains,
                built.derived.steps,
                built.derived.t_end(every),
                built.sim.grains.len()
            ),
        }));
    }
    let mut d = Decoder::new(&loaded.body);
    d.set_bounds(built.sim.bounds());
    let book: Book = d.get().map_err(bad)?;
    check_book(&book).map_err(bad)?;
    let with_bubbles = built.sim.gas.is_some() && built.spec.output.bubbles;
    let tracker = if with_bubbles {
        let at = d.position();
        let _: crate::diagnostics::bubbles::BubbleStats = d.get().map_err(bad)?;
        Some(loaded.body[at..d.position()].to_vec())
    } else {
        None
    };
    built.sim.load_state(&mut d).map_err(bad)?;
    let records = if h.ranks > 0 { Some(d.get::<Vec<u8>>().map_err(bad)?) } else { None };
    if d.remaining() != 0 {
        return Err(bad(DecodeError::Invalid(format!("{} bytes left over after the state", d.remaining()))));
    }
    if built.sim.step != h.step {
        return Err(bad(DecodeError::Value {
            what: "the simulation step",
            reason: format!("the state is at step {}, the header says {}", built.sim.step, h.step),
        }));
    }
    Ok(Restored { book, tracker, records })
}

fn check_book(b: &Book) -> Result<(), DecodeError> {
    if !(b.wall_before.is_finite() && b.wall_before >= 0.0) {
        return Err(DecodeError::Value {
            what: "the wall time so far",
            reason: format!("{} is no time", b.wall_before),
        });
    }
    for (what, c, prefix, ext) in [
        ("the grains .pvd entries", &b.grains_pvd, "vtk/grains_", ".vtp"),
        ("the grid .pvd entries", &b.grid_pvd, "vtk/grid_", ".vti"),
    ] {
        for (t, name) in &c.entries {
            // `vtk/grains_K_pPPPP.vtp`, a piece (or `vtk/grains_K.vtp`, written before the pieces)
            let digits =
                name.strip_prefix(prefix).and_then(|r| r.strip_suffix(ext)).map(|r| match r.rsplit_once("_p") {
                    Some((k, p)) if p.len() == 4 && p.bytes().all(|c| c.is_ascii_digit()) => k,
                    _ => r,
                });
            if !t.is_finite() || digits.is_none_or(|k| k.is_empty() || !k.bytes().all(|c| c.is_ascii_digit())) {
                return Err(DecodeError::Value {
                    what,
                    reason: format!("`{name}` at t = {t} is no VTK file of a run"),
                });
            }
        }
    }
    Ok(())
}

/// Continue the run in `out` from its checkpoint (already read and checked by the caller with
/// [`checkpoint::read`]); see the module docs. A checkpoint of a run across ranks is refused
/// (it resumes across ranks: `output::ranked::resume_ranked`).
pub fn resume<const D: usize>(
    opts: &RunOptions,
    loaded: &checkpoint::Loaded,
    checkpoint_every: Option<f64>,
) -> Result<(Built<D>, Resumed), ResumeError> {
    if loaded.header.ranks > 0 {
        return Err(CheckpointError::Mismatch(format!(
            "{} is the checkpoint of a run across {} ranks: resume it across ranks (`grainflow resume {} --ranks K`, \
             or under mpirun), on any number of them",
            loaded.path.display(),
            loaded.header.ranks,
            opts.out.display()
        ))
        .into());
    }
    let (mut built, restored, base) = rebuild::<D>(&opts.out, loaded)?;
    let (w, book) = match reopen(opts, &built, restored, loaded, checkpoint_every)? {
        Reopened::Ready(files) => *files,
        Reopened::AlreadyComplete { t_end, steps } => return Ok((built, Resumed::AlreadyComplete { t_end, steps })),
    };
    let ctl = RunControl { checkpoint_every: None, base_dir: base, rank_grid: None };
    let outcome = crate::decomp::exec::install(|| drive(&mut built, opts, &ctl, w, book))?;
    Ok((built, Resumed::Ran(outcome)))
}

/// The scene of the checkpoint in `out` rebuilt from `out/scene.toml` (which may differ from
/// the checkpoint's only in `run.duration`) and the state restored into it; the scene's base
/// directory.
pub(super) fn rebuild<const D: usize>(
    out: &Path,
    loaded: &checkpoint::Loaded,
) -> Result<(Built<D>, Restored, PathBuf), ResumeError> {
    let h = &loaded.header;
    let scene_path = out.join("scene.toml");
    let now_text = std::fs::read_to_string(&scene_path)
        .map_err(|e| CheckpointError::Io { path: scene_path.display().to_string(), reason: e.to_string() })?;
    let spec = check_scene(&h.scene, &now_text, &scene_path)?;
    let base = PathBuf::from(&h.base_dir);
    let mut built = crate::scene::build_for_restart::<D>(&spec, &base)?;
    if built.derived.past_end(h.step, h.time, spec.run.output_every) {
        return Err(CheckpointError::Mismatch(format!(
            "run.duration = {} in {} ends before the checkpoint's t = {}",
            spec.run.duration,
            scene_path.display(),
            h.time
        ))
        .into());
    }
    let restored = restore(&mut built, loaded)?;
    Ok((built, restored, base))
}

/// What [`reopen`] found.
pub(super) enum Reopened {
    /// The output files cut back to the checkpoint and open for appending, and the book.
    Ready(Box<(Writers, Book)>),
    /// The checkpoint is at the end of the run and its summary is written.
    AlreadyComplete {
        /// The run's end time.
        t_end: f64,
        /// Its steps.
        steps: u64,
    },
}

/// The output files of `opts.out` against what the checkpoint saw, then cut back to it and
/// opened for appending (the bubble log restored), unless the run is already complete.
pub(super) fn reopen<const D: usize>(
    opts: &RunOptions,
    built: &Built<D>,
    restored: Restored,
    loaded: &checkpoint::Loaded,
    checkpoint_every: Option<f64>,
) -> Result<Reopened, ResumeError> {
    let (out, h) = (&opts.out, &loaded.header);
    let Restored { mut book, tracker, .. } = restored;
    // the files must hold at least what the checkpoint saw
    let series_path = out.join("series.csv");
    check_output(&series_path, book.series_len)?;
    let bubbles_path = out.join("bubbles.csv");
    if tracker.is_some() {
        check_output(&bubbles_path, book.bubbles_len)?;
    }
    let front_path = out.join("front.csv");
    if built.spec.output.front && built.sim.gas.is_some() {
        check_output(&front_path, book.front_len)?;
    }
    for (_, name) in book.grains_pvd.entries.iter().chain(&book.grid_pvd.entries) {
        for f in std::iter::once(name.clone()).chain(super::vtk::index_of(name)) {
            let p = out.join(f);
            if !p.is_file() {
                return Err(CheckpointError::OutputMissing { path: p.display().to_string() }.into());
            }
        }
    }
    if built.derived.at_end(h.step, h.time, built.spec.run.output_every) && summary_complete(out) {
        return Ok(Reopened::AlreadyComplete { t_end: h.time, steps: h.step });
    }
    // from here on the files change: a Ctrl-C stops the run cleanly instead of exiting
    super::interrupt::arm();
    let bubbles = match tracker {
        Some(state) => {
            let s = &built.spec.output;
            let mut log = BubbleLog::reopen(&bubbles_path, book.bubbles_len, s.bubble_threshold, s.bubble_min_nodes)
                .map_err(|e| RunError::from_io(&bubbles_path, e))?;
            let mut d = Decoder::new(&state);
            d.set_bounds(built.sim.bounds());
            log.load_state(&mut d).map_err(|e| CheckpointError::Decode {
                path: loaded.path.display().to_string(),
                reason: e.to_string(),
            })?;
            Some(log)
        }
        None => None,
    };
    if let Some(t) = checkpoint_every {
        book.checkpoint_every_steps = checkpoint_cadence(Some(t), built);
    }
    let f =
        std::fs::OpenOptions::new().write(true).open(&series_path).map_err(|e| RunError::from_io(&series_path, e))?;
    f.set_len(book.series_len).map_err(|e| RunError::from_io(&series_path, e))?;
    if built.spec.output.front && built.sim.gas.is_some() {
        // the records after the checkpoint are written again
        let g =
            std::fs::OpenOptions::new().write(true).open(&front_path).map_err(|e| RunError::from_io(&front_path, e))?;
        g.set_len(book.front_len).map_err(|e| RunError::from_io(&front_path, e))?;
    }
    let mut f = f;
    std::io::Seek::seek(&mut f, std::io::SeekFrom::End(0)).map_err(|e| RunError::from_io(&series_path, e))?;
    Ok(Reopened::Ready(Box::new((Writers { series_path, series: std::io::BufWriter::new(f), bubbles }, book))))
}

/// `summary.json` is there and says the run completed.
fn summary_complete(out: &Path) -> bool {
    std::fs::read_to_string(out.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .is_some_and(|v| v["status"] == "completed")
}

/// Refuse an output file shorter than the checkpoint recorded (cutting it "back" would pad it).
fn check_output(path: &Path, expected: u64) -> Result<(), CheckpointError> {
    let found = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    if found < expected {
        return Err(CheckpointError::OutputShort { path: path.display().to_string(), found, expected });
    }
    Ok(())
}

/// The scene now in `scene.toml` against the checkpoint's: equal but for `run.duration`.
pub(crate) fn check_scene(checkpoint_scene: &str, now: &str, path: &Path) -> Result<SceneSpec, CheckpointError> {
    let show = path.display().to_string();
    let parse_table = |text: &str, what: &str| {
        toml::from_str::<toml::Table>(text)
            .map_err(|e| CheckpointError::Mismatch(format!("{what} is not a valid scene: {e}")))
    };
    let a = parse_table(checkpoint_scene, "the checkpoint's scene")?;
    let b = parse_table(now, &show)?;
    let keys: Vec<String> =
        checkpoint::scene_differences(&a, &b).into_iter().filter(|k| !k.starts_with("run.duration ")).collect();
    if !keys.is_empty() {
        return Err(CheckpointError::SceneChanged { scene: show, keys: keys.join(", ") });
    }
    crate::scene::parse(now, &[]).map_err(|e| CheckpointError::Mismatch(format!("{show}: {e}")))
}
