//! The scene file as written by the user (serde), before validation.
//!
//! Every table rejects unknown keys, so a typo is an error naming the key, not a silent default.

pub use super::keywords::*;
use serde::{Deserialize, Serialize};

/// A scene file: every table of the TOML, as written (defaults filled in by serde); the
/// resolved scene a run writes to `scene.toml` is the same type with every derived value set.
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
    /// `[domain]`: the box.
    pub domain: DomainSpec,
    /// `[grains]`: the initial grains; absent = an empty box.
    #[serde(default)]
    pub grains: Option<GrainsSpec>,
    /// `[collisions]`: the collision backend and the time step.
    #[serde(default)]
    pub collisions: CollisionSpec,
    /// `[physics]`: gravity.
    #[serde(default)]
    pub physics: PhysicsSpec,
    /// The gas; absent = a dry scene (no grid is built, no pressure step runs).
    #[serde(default)]
    pub gas: Option<GasSpec>,
    /// Physical units: when given, Pe and Fr are derived from them.
    #[serde(default)]
    pub units: Option<UnitsSpec>,
    /// `[run]`: duration and output cadence.
    pub run: RunSpec,
    /// `[output]`: what the run writes.
    #[serde(default)]
    pub output: OutputSpec,
}

fn default_name() -> String {
    "scene".into()
}
fn default_seed() -> u64 {
    1
}

/// `[domain]`: the box, `[0, L_k]` per axis, walls or periodic.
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

/// `grains.init`: how the initial grains are made.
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
    /// The grains (and, with `state_gas`, the pressure) of another run's checkpoint
    /// (`state`: its run directory or its `checkpoint.bin`).
    State,
}

/// The wall a `settled` bed is packed against.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SettleAgainst {
    /// The floor (gravity's own direction).
    Floor,
    /// The lid: the bed is settled on the floor and mirrored, `z → L_z − z` (the cell inverted
    /// at rest, as in the granular Rayleigh–Taylor experiments).
    Top,
}

/// `[grains]`: the initial grains (what applies depends on `init`).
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
    /// `settled`: the wall the bed is packed against, `floor` (default) or `top` (the cell
    /// inverted: the bed settled on the floor, mirrored to hang from the lid — the same packing
    /// gravity reversed would make; `scenes/rayleigh_taylor_*.toml`).
    #[serde(default)]
    pub settle_against: Option<SettleAgainst>,
    /// How `settled` ends: `time` (default: after `settle_time`, 2 τ) or `converged` (the bed
    /// settles under contact dynamics with sleeping until its kinetic energy is below 1e-6 of
    /// its potential energy above the floor and its mean height moved less than 1e-4 d over the
    /// last 0.5 τ; `settle_time`, default 20 τ, is then the cap, and a bed not settled by it is
    /// refused with the numbers it reached).
    #[serde(default)]
    pub settle: Option<Settle>,
    /// CSV file (`csv`), relative to the scene file.
    #[serde(default)]
    pub csv: Option<String>,
    /// Standard deviation of each initial velocity component (a granular temperature).
    #[serde(default)]
    pub speed: Option<f64>,
    /// Run directory (or checkpoint file) whose state `init = "state"` starts from, relative
    /// to the scene file.
    #[serde(default)]
    pub state: Option<String>,
    /// `init = "state"`: also start from the state's pressure field (the lattices must match).
    #[serde(default)]
    pub state_gas: Option<bool>,
}

/// `[collisions]`: the collision backend, its parameters and the time step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CollisionSpec {
    /// `time_of_contact` (default) or `soft_sphere`.
    #[serde(default = "default_backend")]
    pub backend: Backend,
    /// Normal restitution r ∈ [0, 1].
    #[serde(default = "default_restitution")]
    pub restitution: f64,
    /// Time step: a number (τ), or `"adaptive"` (`docs/model.md` §15); default: the
    /// recommended fixed one (`grainflow check` prints it).
    #[serde(default)]
    pub dt: Option<DtSpec>,
    /// Adaptive dt: the ceiling (default 10× the recommended fixed dt, at most `run.output_every`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dt_max: Option<f64>,
    /// Adaptive dt: the floor (default the recommended fixed dt / 100).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dt_min: Option<f64>,
    /// Adaptive dt: the factor on the bound (default 1, in (0, 1]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dt_safety: Option<f64>,
    /// Adaptive dt: steps between two increases (default 16).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dt_every: Option<u64>,
    /// Adaptive dt: the largest change per change (default 1.25, in (1, 2]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dt_factor: Option<f64>,
    /// Verlet skin as a fraction of the largest diameter (default 0.3).
    #[serde(default)]
    pub skin: Option<f64>,
    /// Soft-sphere normal stiffness k_n.
    #[serde(default)]
    pub stiffness: Option<f64>,
    /// Soft-sphere contact law: `linear` or `hertz`.
    #[serde(default)]
    pub law: Option<Law>,
    /// Coulomb friction coefficient μ (soft-sphere); absent = frictionless.
    #[serde(default)]
    pub friction: Option<f64>,
    /// Soft-sphere sub-steps per contact time (default 20).
    #[serde(default)]
    pub substeps_per_contact: Option<f64>,
    /// Time-of-contact: let grains at rest in a supported bed sleep (default false).
    #[serde(default)]
    pub sleep: bool,
    /// Absolute speed below which a grain counts as at rest for sleeping (default: 10 g Δt with
    /// `resting = "contact_dynamics"`, 0.1 under the elastic rule,
    /// [`crate::collide::SleepConfig`]); it also sets the wake speed to 5× it.
    #[serde(default)]
    pub sleep_speed: Option<f64>,
    /// Time (τ) a grain must stay slower than the rest speed before it may sleep (default 0.1
    /// with `resting = "contact_dynamics"`, none under the elastic rule).
    #[serde(default)]
    pub sleep_window: Option<f64>,
    /// Time-of-contact: how resting contacts carry load — `collisions` (the default: the
    /// elastic rule alone, the paper's scheme) or `contact_dynamics` (accumulated, warm-started
    /// contact impulses, `paper/dense_bed.md`; set by the shipped sedimentation and dry-settle
    /// scenes, whose packed beds it makes cheap).
    #[serde(default = "default_resting")]
    pub resting: Resting,
    /// Time-of-contact with `resting = "contact_dynamics"`: at most this many sweeps of the
    /// resting solve per step (default 20).
    #[serde(default)]
    pub resting_sweeps: Option<u32>,
    /// Time-of-contact: the sweeps run over this many horizontal slabs in colour order, the
    /// slabs of one colour at once on the threads (`docs/model.md` §8, M19a; default
    /// [`DEFAULT_SWEEP_SLABS`]). The results depend on it, never on the threads; 1 is the
    /// serial order.
    #[serde(default)]
    pub sweep_slabs: Option<u32>,
}

/// Default `collisions.sweep_slabs`: enough slabs of about equal grain counts to keep 2–8
/// threads busy in both colours.
pub const DEFAULT_SWEEP_SLABS: u32 = 16;

impl Default for CollisionSpec {
    fn default() -> Self {
        Self {
            backend: default_backend(),
            restitution: default_restitution(),
            dt: None,
            dt_max: None,
            dt_min: None,
            dt_safety: None,
            dt_every: None,
            dt_factor: None,
            skin: None,
            stiffness: None,
            law: None,
            friction: None,
            substeps_per_contact: None,
            sleep: false,
            sleep_speed: None,
            sleep_window: None,
            resting: default_resting(),
            resting_sweeps: None,
            sweep_slabs: None,
        }
    }
}

fn default_backend() -> Backend {
    Backend::TimeOfContact
}
fn default_resting() -> Resting {
    Resting::Collisions
}
fn default_restitution() -> f64 {
    0.8
}

/// `[physics]`: gravity (in model units g = 1/Fr, eq. 11).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicsSpec {
    /// Froude number Fr = U0²/(g l); gravity in model units is 1/Fr (eq. 11). Default 1, or
    /// derived from `[units]`.
    #[serde(default)]
    pub froude: Option<f64>,
    /// Switch gravity off (e.g. a granular gas).
    #[serde(default = "yes")]
    pub gravity: bool,
}

impl Default for PhysicsSpec {
    fn default() -> Self {
        Self { froude: None, gravity: true }
    }
}

fn one() -> f64 {
    1.0
}
fn yes() -> bool {
    true
}

/// `[run]`: how long the run is and how often it writes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    /// Simulated time, in τ.
    pub duration: f64,
    /// Output cadence, in τ.
    pub output_every: f64,
}

/// `[output]`: what the run writes besides `series.csv` and `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Write PNG frames.
    #[serde(default = "yes")]
    pub frames: bool,
    /// Pixels per unit length in frames.
    #[serde(default = "default_ppl")]
    pub pixels_per_length: f64,
    /// Bubble diagnostics (gas scenes): `bubbles.csv`, series and summary columns.
    #[serde(default)]
    pub bubbles: bool,
    /// Void threshold: a node with solid fraction below this is void.
    #[serde(default = "default_bubble_threshold")]
    pub bubble_threshold: f64,
    /// Smallest bubble, in nodes.
    #[serde(default = "default_bubble_nodes")]
    pub bubble_min_nodes: usize,
    /// Detachment-front diagnostics (gas scenes; `diagnostics::front`): `front.csv`, series
    /// columns and the `front` section of `summary.json`.
    #[serde(default)]
    pub front: bool,
    /// The solid fraction φs that bounds the packing for the front (default 0.3).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub front_threshold: Option<f64>,
    /// VTK files for ParaView: `vtk/grains_K.vtp`, `vtk/grid_K.vti` (gas scenes) and the
    /// `grains.pvd` / `grid.pvd` time series.
    #[serde(default)]
    pub vtk: bool,
    /// VTK cadence in τ (rounded to a whole number of outputs); default: every output.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vtk_every: Option<f64>,
    /// VTK data encoding: `ascii` (full precision text), `base64` (inline binary) or
    /// `appended` (raw binary appended to the file).
    #[serde(default = "default_vtk_format")]
    pub vtk_format: VtkFormat,
    /// zlib-compress the binary VTK data (`base64`, `appended`).
    #[serde(default)]
    pub vtk_compress: bool,
    /// What frames draw behind the grains: `none`, `solid_fraction` or `pressure` (gas scenes).
    #[serde(default = "default_overlay")]
    pub frame_overlay: FrameOverlay,
    /// Write `grains/grains_K.csv` at every output, in the columns `init = "csv"` reads.
    #[serde(default)]
    pub grains_csv: bool,
    /// Write `checkpoint.bin` every this much simulated time (τ, whole steps); the
    /// `--checkpoint-every` flag overrides it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checkpoint_every: Option<f64>,
}

fn default_vtk_format() -> VtkFormat {
    VtkFormat::Ascii
}
fn default_overlay() -> FrameOverlay {
    FrameOverlay::None
}

fn default_bubble_threshold() -> f64 {
    0.2
}
fn default_bubble_nodes() -> usize {
    4
}

impl Default for OutputSpec {
    fn default() -> Self {
        Self {
            frames: true,
            pixels_per_length: default_ppl(),
            bubbles: false,
            bubble_threshold: default_bubble_threshold(),
            bubble_min_nodes: default_bubble_nodes(),
            front: false,
            front_threshold: None,
            vtk: false,
            vtk_every: None,
            vtk_format: default_vtk_format(),
            vtk_compress: false,
            frame_overlay: default_overlay(),
            grains_csv: false,
            checkpoint_every: None,
        }
    }
}

fn default_ppl() -> f64 {
    8.0
}

/// `[gas]`: the Darcy pressure field (eq. 8, `docs/model.md` §2–§6); absent = a dry scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GasSpec {
    /// Péclet number Pe = ρ_g g l / P0 (paper eq. 9); derived from `[units]` if given there.
    #[serde(default)]
    pub peclet: Option<f64>,
    /// Cutoff φmin of the solid fraction (paper §II C).
    #[serde(default = "default_phi_min")]
    pub phi_min: f64,
    /// Lattice constant l of the pressure grid (the length unit: 1).
    #[serde(default = "one")]
    pub lattice: f64,
    /// `explicit`, `implicit` or `direct`.
    #[serde(default = "default_solver")]
    pub solver: Solver,
    /// θ of the θ-scheme: 1 backward Euler, 0.5 Crank–Nicolson (implicit, direct).
    #[serde(default = "one")]
    pub theta: f64,
    /// Relative tolerance of the conjugate gradients (implicit).
    #[serde(default = "default_tolerance")]
    pub tolerance: f64,
    /// Cap on CG iterations (implicit) or sub-steps (explicit).
    #[serde(default)]
    pub max_iterations: Option<usize>,
    /// PCG preconditioner (implicit): `mic0` (modified incomplete Cholesky in natural order,
    /// sequential triangular solves), `block_mic0` (MIC(0) per block of the lattice's
    /// decomposition, parallel), `ic0` or `jacobi`.
    #[serde(default = "default_preconditioner")]
    pub preconditioner: PreconditionerKind,
    /// Nodes per block of the lattice's decomposition (rounded to whole node layers): the
    /// parallel work units, the order of every sum, and the blocks of `block_mic0`. Results
    /// depend on it, never on the number of threads.
    #[serde(default = "default_block_nodes")]
    pub block_nodes: usize,
    /// Lattices with fewer nodes take the pressure step on one thread (its regions are too
    /// short to pay for waking the pool). The bits are the same either way.
    #[serde(default = "default_parallel_min_nodes")]
    pub parallel_min_nodes: usize,
    /// Top boundary: `open` (P = 0) or `closed`.
    #[serde(default = "default_top")]
    pub top: Top,
    /// Halo at walls: `pooled` (default: eq. 13, then each wall node pooled with its inner
    /// neighbour, so a settled bed deposits a uniform φs on wall nodes), `accessible` (each
    /// grain's accessible interval `[r, L − r]` mapped onto the box: uniform for centres uniform
    /// where they fit, +40 % on wall nodes of a settled bed) or `plain` (eq. 13 as written).
    #[serde(default = "default_wall_deposit")]
    pub wall_deposit: WallDeposit,
    /// The gas flux of the Darcy term: `model` (default: the model as written, a suspension
    /// settles at `(1 − φs)³/φs`) or `eq18` (the paper's eq. 18 reading, the porosity dropped:
    /// `κ/κ0 = (1 − φs)³/(φs²(1 + φs))`, settling at the paper's eq. 20 `(1 − φs)³/(φs(1 + φs))`
    /// and fluidizing at a U_mf lower by `1 + φs`).
    #[serde(default = "default_flux")]
    pub flux: Flux,
    /// Face permeability between two nodes: `harmonic` (default) or `arithmetic` mean.
    #[serde(default = "default_face_mean")]
    pub face_mean: FaceMean,
    /// Gas injected (volume at P0 per unit time, in total over the region).
    #[serde(default)]
    pub injection: Vec<SourceSpec>,
    /// Gas removed.
    #[serde(default)]
    pub removal: Vec<SourceSpec>,
}

/// A `[[gas.injection]]` or `[[gas.removal]]` entry: a region of nodes, a rate or a total
/// volume, and the interval `[start, end]` it acts over.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SourceSpec {
    /// `bottom` or `top` row of nodes, or `box` with `lo`/`hi` node indices.
    pub region: Region,
    /// `region = "box"`: the lowest node index per axis.
    #[serde(default)]
    pub lo: Option<Vec<usize>>,
    /// `region = "box"`: one past the highest node index per axis.
    #[serde(default)]
    pub hi: Option<Vec<usize>>,
    /// Total rate (volume at P0 per unit time).
    #[serde(default)]
    pub rate: Option<f64>,
    /// Alternatively the total volume over [start, end].
    #[serde(default)]
    pub volume: Option<f64>,
    /// Start time (τ, default 0).
    #[serde(default)]
    pub start: f64,
    /// End time (default: the end of the run).
    #[serde(default)]
    pub end: Option<f64>,
}

fn default_phi_min() -> f64 {
    0.25
}
fn default_solver() -> Solver {
    Solver::Implicit
}
/// PCG tolerance of the implicit pressure. 1e-6: in a coupled 2D sedimentation run it leaves
/// the pressure acceleration on every grain within ~1e-5 g of a 1e-12 solve at ~60 % of the
/// iterations of 1e-8 (`examples/pressure_tolerance.rs`, `tests/coupling.rs`).
fn default_tolerance() -> f64 {
    1e-6
}
fn default_preconditioner() -> PreconditionerKind {
    PreconditionerKind::Mic0
}
fn default_block_nodes() -> usize {
    crate::decomp::BLOCK_NODES
}
fn default_parallel_min_nodes() -> usize {
    crate::gas::PRESSURE_FORK_MIN_NODES
}
fn default_flux() -> Flux {
    Flux::Model
}

fn default_face_mean() -> FaceMean {
    FaceMean::Harmonic
}
fn default_wall_deposit() -> WallDeposit {
    WallDeposit::Pooled
}
fn default_top() -> Top {
    Top::Open
}

/// Physical units (SI): when given, the nondimensional numbers follow (`docs/model.md` §1):
/// κ0 = a²/45 (a = largest grain radius), U0 = κ0 ρ g / μ, τ = l/U0, Pe = ρ g l / P0,
/// Fr = U0²/(g l).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UnitsSpec {
    /// Largest grain diameter d_max in metres (must match `grains.diameter[1]` · lattice).
    pub grain_diameter: f64,
    /// Density of the grain material ρ (kg/m³).
    pub grain_density: f64,
    /// Gas viscosity μ (Pa s).
    pub gas_viscosity: f64,
    /// Background pressure P0 (Pa).
    pub pressure: f64,
    /// Gravity g (m/s²).
    #[serde(default = "earth_g")]
    pub gravity: f64,
    /// Lattice constant l (m).
    pub lattice: f64,
}

fn earth_g() -> f64 {
    9.81
}
