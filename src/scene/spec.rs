//! The scene file as written by the user (serde), before validation.
//!
//! Every table rejects unknown keys, so a typo is an error naming the key, not a silent default.

use serde::{Deserialize, Serialize};

/// A length along the vertical axis that may be derived: a number or `"auto"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Extent {
    Length(f64),
    Auto(String),
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneSpec {
    /// Scene name (used for the default output directory).
    #[serde(default = "default_name")]
    pub name: String,
    /// 2 or 3.
    pub dim: usize,
    /// Seed of the random number generator.
    #[serde(default = "default_seed")]
    pub seed: u64,
    pub domain: DomainSpec,
    #[serde(default)]
    pub grains: Option<GrainsSpec>,
    #[serde(default)]
    pub collisions: CollisionSpec,
    #[serde(default)]
    pub physics: PhysicsSpec,
    pub run: RunSpec,
    #[serde(default)]
    pub output: OutputSpec,
}

fn default_name() -> String {
    "scene".into()
}
fn default_seed() -> u64 {
    1
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DomainSpec {
    /// Box lengths, one per axis (the last is vertical); the last may be `"auto"` (set by
    /// `grains.fraction`).
    pub size: Vec<Extent>,
    /// Per axis: periodic instead of walls. Only horizontal axes may be periodic.
    #[serde(default)]
    pub periodic: Vec<bool>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InitKind {
    /// Uniform random mixture at `fraction` (or filling `fill_height`).
    Random,
    /// Square/cubic lattice of `spacing`, filled from the bottom.
    Lattice,
    /// Random mixture poured and settled under gravity, coloured in `layers`.
    Settled,
    /// Read from `csv`.
    Csv,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GrainsSpec {
    /// How the initial state is made.
    pub init: InitKind,
    /// Number of grains (not for `csv`).
    #[serde(default)]
    pub count: Option<usize>,
    /// Diameters uniform in `[min, max]` (not for `csv`).
    #[serde(default)]
    pub diameter: Option<[f64; 2]>,
    /// Target fraction (area in 2D, volume in 3D) of the filled region (`random`, `settled`).
    #[serde(default)]
    pub fraction: Option<f64>,
    /// Height of the filled region; default: the box height (`random`, `lattice`).
    #[serde(default)]
    pub fill_height: Option<f64>,
    /// Lattice spacing (`lattice`).
    #[serde(default)]
    pub spacing: Option<f64>,
    /// Number of horizontal colour layers (`settled`; optional elsewhere).
    #[serde(default)]
    pub layers: Option<usize>,
    /// Settling time for `settled`, in τ (default 2: the mixture is packed at the densest
    /// random fraction first, so the grains fall only a little).
    #[serde(default)]
    pub settle_time: Option<f64>,
    /// CSV file (`csv`), relative to the scene file.
    #[serde(default)]
    pub csv: Option<String>,
    /// Standard deviation of each initial velocity component (a granular temperature).
    #[serde(default)]
    pub speed: Option<f64>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CollisionSpec {
    /// `time_of_contact` or `soft_sphere`.
    #[serde(default = "default_backend")]
    pub backend: String,
    /// Normal restitution r ∈ [0, 1].
    #[serde(default = "default_restitution")]
    pub restitution: f64,
    /// Time step; default: the recommended one (`grainflow check` prints it).
    #[serde(default)]
    pub dt: Option<f64>,
    /// Verlet skin as a fraction of the largest diameter (default 0.3).
    #[serde(default)]
    pub skin: Option<f64>,
    /// Soft-sphere normal stiffness k_n.
    #[serde(default)]
    pub stiffness: Option<f64>,
    /// Soft-sphere contact law: `linear` or `hertz`.
    #[serde(default)]
    pub law: Option<String>,
    /// Coulomb friction coefficient μ (soft-sphere); absent = frictionless.
    #[serde(default)]
    pub friction: Option<f64>,
}

impl Default for CollisionSpec {
    fn default() -> Self {
        Self {
            backend: default_backend(),
            restitution: default_restitution(),
            dt: None,
            skin: None,
            stiffness: None,
            law: None,
            friction: None,
        }
    }
}

fn default_backend() -> String {
    "time_of_contact".into()
}
fn default_restitution() -> f64 {
    0.8
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicsSpec {
    /// Froude number Fr = U0²/(g l); gravity in model units is 1/Fr (eq. 11).
    #[serde(default = "one")]
    pub froude: f64,
    /// Switch gravity off (e.g. a granular gas).
    #[serde(default = "yes")]
    pub gravity: bool,
}

impl Default for PhysicsSpec {
    fn default() -> Self {
        Self {
            froude: 1.0,
            gravity: true,
        }
    }
}

fn one() -> f64 {
    1.0
}
fn yes() -> bool {
    true
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    /// Simulated time, in τ.
    pub duration: f64,
    /// Output cadence, in τ.
    pub output_every: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Write PNG frames.
    #[serde(default = "yes")]
    pub frames: bool,
    /// Pixels per unit length in frames.
    #[serde(default = "default_ppl")]
    pub pixels_per_length: f64,
}

impl Default for OutputSpec {
    fn default() -> Self {
        Self {
            frames: true,
            pixels_per_length: default_ppl(),
        }
    }
}

fn default_ppl() -> f64 {
    8.0
}
