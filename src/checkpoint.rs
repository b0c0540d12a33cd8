//! Checkpoints: `DIR/checkpoint.bin`, written atomically, read back with every check a
//! restart needs; the run driver's bookkeeping the payload carries (`Book`, its `.pvd`
//! [`Collection`]s).
//!
//! Below `scene` and `output` in the module graph: a scene started from a state
//! (`init = "state"`, `scene::state`) reads a checkpoint, a run writes and resumes one.
//!
//! ## Format (version [`VERSION`])
//! ```text
//!   magic  b"GFCKPT\r\n"   8 bytes (the CR LF catches text-mode mangling)
//!   version                u32 LE
//!   payload length         u64 LE
//!   payload                (see below)
//!   CRC-32 of the payload  u32 LE
//! ```
//! The payload starts with a [`Header`] (dimension, the resolved scene as TOML and its hash,
//! the scene's base directory, time, steps, grain count), then the run driver's bookkeeping
//! (`Book`), the bubble log's statistics (scenes with `output.bubbles`) and
//! the simulation state ([`crate::sim::Simulation::snapshot`]), all in the explicit codec of
//! `persist` (little-endian bit patterns: a restart is bit-identical). The random
//! generator is not part of it: it is used only to make the initial state, which a resume
//! rebuilds from the scene and then overwrites.
//!
//! ## Atomicity
//! The bytes go to `DIR/.checkpoint.bin.tmp`, which is fsynced, renamed over `checkpoint.bin`,
//! and the directory is fsynced. A process killed at any point leaves either the previous
//! checkpoint or the new one, never a torn file. The test seam [`stall_write`] makes the N-th
//! checkpoint write of the process stop half-way (after writing and syncing half the temporary
//! file), print `checkpoint: stalled mid-write` on stderr and sleep, so a test can SIGKILL it
//! there; the program sets it from `GRAINFLOW_TEST_STALL_CHECKPOINT=N` (the library reads no
//! environment).

use crate::persist::{Codec, DecodeError, Decoder, Encoder};
use std::io::Write;
use std::path::{Path, PathBuf};

/// File name of the checkpoint in the output directory.
pub const FILE: &str = "checkpoint.bin";
/// Temporary file the writer fills before the rename.
pub(crate) const TEMP: &str = ".checkpoint.bin.tmp";
/// The format version this build reads and writes. 2: the soft-sphere backend saves its contact
/// touch flags. 3: the bubble tracker saves node sets, families and event counts; sleeping saves its
/// support-pass phase and its awake and candidate-pair lists. 4: the run tally saves the floor
/// impulse, sleeping lists its candidate pairs by Verlet index, the resting-contact solver saves
/// its contacts and impulses. 5: the driver's book keeps the length of `front.csv`. 6: the
/// soft-sphere backend saves its wall dashpots (per contact with the Hertz law). 7: the run
/// tally saves the interval's duration, the simulation the adaptive dt's controller (time,
/// controller dt, steps since its last change, outputs landed; `docs/model.md` §15). 8: the
/// soft-sphere backend no longer saves the unused `band` slot. 9: the header names the ranks of a
/// run across ranks, whose contact state follows the simulation's. An older checkpoint is
/// refused with [`CheckpointError::Version`].
pub const VERSION: u32 = 9;
const MAGIC: &[u8; 8] = b"GFCKPT\r\n";
const PREFIX: usize = 8 + 4 + 8;

/// What is wrong with a checkpoint (all are input errors: exit status 2).
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// No checkpoint file in the directory.
    #[error("no checkpoint in {dir}: {FILE} is missing (was the run started with --checkpoint-every, or interrupted?)")]
    Missing {
        /// The directory.
        dir: String,
    },
    /// The file cannot be read.
    #[error("cannot read {path}: {reason}")]
    Io {
        /// The file.
        path: String,
        /// Why.
        reason: String,
    },
    /// Not a checkpoint (bad magic bytes).
    #[error("{path} is not a grainflow checkpoint (bad magic bytes)")]
    NotACheckpoint {
        /// The file.
        path: String,
    },
    /// Another format version.
    #[error("{path} has checkpoint format version {found}; this grainflow reads version {supported} only")]
    Version {
        /// The file.
        path: String,
        /// Its version.
        found: u32,
        /// [`VERSION`].
        supported: u32,
    },
    /// Shorter than its header announces.
    #[error("{path} is truncated: {got} bytes, the header announces {expected}")]
    Truncated {
        /// The file.
        path: String,
        /// Its bytes.
        got: u64,
        /// The bytes announced.
        expected: u64,
    },
    /// The checksum does not match.
    #[error("{path} is corrupt: its checksum does not match (CRC-32 {stored:08x} stored, {computed:08x} computed)")]
    Corrupt {
        /// The file.
        path: String,
        /// The CRC-32 stored.
        stored: u32,
        /// The CRC-32 of the payload.
        computed: u32,
    },
    /// The payload cannot be decoded.
    #[error("{path} cannot be decoded: {reason}")]
    Decode {
        /// The file.
        path: String,
        /// Why (the codec's refusal).
        reason: String,
    },
    /// A run across ranks' resting contacts cannot be held.
    #[cfg(feature = "time-of-contact")]
    #[error("{path}: {source}")]
    Contacts {
        /// The file.
        path: String,
        /// Why.
        #[source]
        source: crate::collide::time_of_contact::ranked::ContactRecordError,
    },
    /// A restart with a scene changed beyond `run.duration`.
    #[error(
        "the scene in {scene} differs from the one the checkpoint was written with, in {keys}; \
         a restart must continue the same run (only run.duration may change, to extend it)"
    )]
    SceneChanged {
        /// The scene file.
        scene: String,
        /// The keys that differ.
        keys: String,
    },
    /// An output file shorter than the checkpoint saw.
    #[error(
        "{path} is shorter than the checkpoint recorded ({found} bytes, the checkpoint saw {expected}): \
         it was truncated, or the checkpoint comes from another run; refusing to resume"
    )]
    OutputShort {
        /// The output file.
        path: String,
        /// Its bytes.
        found: u64,
        /// The bytes the checkpoint recorded.
        expected: u64,
    },
    /// A VTK file the `.pvd` collections list is missing.
    #[error("{path} is listed by the checkpoint's .pvd entries but is missing; refusing to resume")]
    OutputMissing {
        /// The missing file.
        path: String,
    },
    /// The checkpoint does not fit the scene it is restored into.
    #[error("{0}")]
    Mismatch(String),
}

/// The first part of the payload: enough for `grainflow info` and the consistency checks.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Header {
    /// The scene's dimension.
    pub dim: usize,
    /// The resolved scene (TOML) of the run.
    pub scene: String,
    /// FNV-1a of `scene`.
    pub scene_hash: u64,
    /// Directory the scene's relative paths (a grains CSV) resolve against.
    pub base_dir: String,
    /// Simulated time at the checkpoint.
    pub time: f64,
    /// Steps taken.
    pub step: u64,
    /// Steps of the whole run.
    pub total_steps: u64,
    /// Grains.
    pub grains: u64,
    /// `interrupted`, `periodic` or `final`.
    pub reason: String,
    /// The ranks of a run across ranks (`output::ranked`), 0 for one process. A rank run's
    /// state follows the simulation's: the contact state of every grain keyed by id
    /// (`comm::dem::RankDem::contact_records`), which resumes on any number of ranks.
    pub ranks: u64,
}

impl Header {
    crate::persist::persisted!(dim, scene, scene_hash, base_dir, time, step, total_steps, grains, reason, ranks);
}

impl Codec for Header {
    fn encode(&self, e: &mut Encoder) {
        self.save_fields(e);
    }
    fn decode(d: &mut Decoder<'_>) -> Result<Self, DecodeError> {
        let mut h = Header::default();
        h.load_fields(d)?;
        if fnv1a(h.scene.as_bytes()) != h.scene_hash {
            return Err(DecodeError::Invalid("the stored scene does not match its hash".into()));
        }
        Ok(h)
    }
}

/// The driver's bookkeeping between outputs; saved in checkpoints.
#[derive(Clone, Debug, Default)]
pub(crate) struct Book {
    /// The records' settling points `(φs, v)` (gas scenes), combined in `summary.json`.
    pub(crate) points: Vec<(f64, f64)>,
    /// Bytes of `series.csv` at the checkpoint: a resume cuts the file back to them.
    pub(crate) series_len: u64,
    /// Bytes of `bubbles.csv` at the checkpoint (0 without `output.bubbles`).
    pub(crate) bubbles_len: u64,
    /// Bytes of `front.csv` at the checkpoint (0 without `output.front`): a resume cuts the
    /// file back to them, as it does `series.csv`.
    pub(crate) front_len: u64,
    /// The grains' `.pvd` collection.
    pub(crate) grains_pvd: Collection,
    /// The lattice's `.pvd` collection.
    pub(crate) grid_pvd: Collection,
    /// Wall time of the run before this process (s).
    pub(crate) wall_before: f64,
    /// The checkpoint cadence (steps, or outputs under the adaptive dt).
    pub(crate) checkpoint_every_steps: u64,
}

impl Book {
    crate::persist::persisted!(
        points,
        series_len,
        bubbles_len,
        front_len,
        grains_pvd,
        grid_pvd,
        wall_before,
        checkpoint_every_steps
    );
}
crate::persist::codec_by_fields!(Book);

/// A `.pvd` collection: `(time, file name relative to the .pvd)` per step (written by
/// `output::vtk`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Collection {
    /// `(time, file name)` per output, in time order.
    pub entries: Vec<(f64, String)>,
}

impl Codec for Collection {
    fn encode(&self, e: &mut Encoder) {
        self.entries.encode(e);
    }
    fn decode(d: &mut Decoder<'_>) -> Result<Self, DecodeError> {
        Ok(Self { entries: d.get()? })
    }
}

/// FNV-1a, 64 bits.
pub(crate) fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3))
}

/// A checkpoint read from disk: the header and the rest of the payload.
#[derive(Debug)]
pub struct Loaded {
    /// The file read.
    pub path: PathBuf,
    /// Its size in bytes.
    pub size: u64,
    /// Its header.
    pub header: Header,
    /// The payload after the header.
    pub body: Vec<u8>,
}

static WRITES: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// The write [`stall_write`] stalls (0: none).
static STALL_AT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// Test seam: the `n`-th checkpoint write of the process (counting from 1; 0: none) stops
/// half-way and sleeps, so that a test can kill the process mid-write (see the module docs).
#[doc(hidden)]
pub fn stall_write(n: u64) {
    STALL_AT.store(n, std::sync::atomic::Ordering::SeqCst);
}

/// Write `header` + `body` as `dir/checkpoint.bin`, atomically (see the module docs).
pub fn write(dir: &Path, header: &Header, body: &[u8]) -> std::io::Result<u64> {
    let mut e = Encoder::new();
    header.encode(&mut e);
    e.bytes(body);
    let payload = e.buf;
    let mut bytes = Vec::with_capacity(PREFIX + payload.len() + 4);
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&VERSION.to_le_bytes());
    bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&payload);
    bytes.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());

    let n = WRITES.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1;
    let stall = match STALL_AT.load(std::sync::atomic::Ordering::SeqCst) {
        0 => None,
        k => Some(k),
    };
    let tmp = dir.join(TEMP);
    let mut f = std::fs::File::create(&tmp)?;
    if stall == Some(n) {
        let half = bytes.len() / 2;
        f.write_all(&bytes[..half])?;
        f.sync_all()?;
        eprintln!("checkpoint: stalled mid-write");
        std::thread::sleep(std::time::Duration::from_secs(600));
        f.write_all(&bytes[half..])?;
    } else {
        f.write_all(&bytes)?;
    }
    f.sync_all()?;
    drop(f);
    std::fs::rename(&tmp, dir.join(FILE))?;
    std::fs::File::open(dir)?.sync_all()?;
    Ok(bytes.len() as u64)
}

/// Read and verify `dir/checkpoint.bin`: magic, version, length, checksum, header.
pub fn read(dir: &Path) -> Result<Loaded, CheckpointError> {
    let path = dir.join(FILE);
    let p = path.display().to_string();
    let bytes = match std::fs::read(&path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(CheckpointError::Missing { dir: dir.display().to_string() });
        }
        Err(e) => return Err(CheckpointError::Io { path: p, reason: e.to_string() }),
    };
    parse(&path, &bytes)
}

/// Verify the bytes of a checkpoint read from `path`: magic, version, length, checksum, header.
pub fn parse(path: &Path, bytes: &[u8]) -> Result<Loaded, CheckpointError> {
    let p = path.display().to_string();
    let path = path.to_path_buf();
    let size = bytes.len() as u64;
    if bytes.len() < 8 || &bytes[..8] != MAGIC {
        // a file shorter than the magic but a prefix of it is a truncated checkpoint
        if bytes.len() < 8 && MAGIC.starts_with(bytes) {
            return Err(CheckpointError::Truncated { path: p, got: size, expected: PREFIX as u64 });
        }
        return Err(CheckpointError::NotACheckpoint { path: p });
    }
    if bytes.len() < PREFIX {
        return Err(CheckpointError::Truncated { path: p, got: size, expected: PREFIX as u64 });
    }
    let version = u32::from_le_bytes(bytes[8..12].try_into().expect("4"));
    if version != VERSION {
        return Err(CheckpointError::Version { path: p, found: version, supported: VERSION });
    }
    let len = u64::from_le_bytes(bytes[12..20].try_into().expect("8"));
    let expected = len.saturating_add(PREFIX as u64 + 4);
    if size != expected {
        if size < expected {
            return Err(CheckpointError::Truncated { path: p, got: size, expected });
        }
        return Err(CheckpointError::Decode { path: p, reason: format!("{} bytes after the end", size - expected) });
    }
    let payload = &bytes[PREFIX..PREFIX + len as usize];
    let stored = u32::from_le_bytes(bytes[PREFIX + len as usize..].try_into().expect("4"));
    let computed = crc32fast::hash(payload);
    if stored != computed {
        return Err(CheckpointError::Corrupt { path: p, stored, computed });
    }
    let mut d = Decoder::new(payload);
    let header: Header = d.get().map_err(|e| CheckpointError::Decode { path: p.clone(), reason: e.to_string() })?;
    let body = payload[d.position()..].to_vec();
    Ok(Loaded { path, size, header, body })
}

/// Keys (dotted paths) where two scene tables differ.
pub(crate) fn scene_differences(a: &toml::Table, b: &toml::Table) -> Vec<String> {
    fn walk(prefix: &str, a: Option<&toml::Value>, b: Option<&toml::Value>, out: &mut Vec<String>) {
        match (a, b) {
            (Some(toml::Value::Table(x)), Some(toml::Value::Table(y))) => {
                let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
                keys.sort();
                keys.dedup();
                for k in keys {
                    let p = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                    walk(&p, x.get(k), y.get(k), out);
                }
            }
            (x, y) if x == y => {}
            (x, y) => {
                let show = |v: Option<&toml::Value>| v.map(|v| v.to_string()).unwrap_or_else(|| "(absent)".into());
                out.push(format!("{prefix} (checkpoint {}, now {})", show(x), show(y)));
            }
        }
    }
    let mut out = Vec::new();
    walk("", Some(&toml::Value::Table(a.clone())), Some(&toml::Value::Table(b.clone())), &mut out);
    out
}
