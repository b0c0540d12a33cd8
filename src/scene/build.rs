//! A validated scene built into a [`Simulation`]: the box (an `"auto"` height from the drawn
//! diameters), the initial grains, the time step and step counts, the collider and the gas,
//! the settled bed. The stages run in a fixed order (the random draws with them), so the same
//! scene builds the same bits.

use super::collider::make_collider;
use super::derived::{AdaptiveReport, Derived, froude, recommended_dt};
use super::limits::{self, MemoryEstimate};
use super::settle::settle_bed;
use super::spec::{DtSpec, Extent, GrainsSpec, InitKind, SceneSpec};
use super::speed::speed_cause;
use super::{SceneError, csv, gas, init, validate, warnings};
use crate::domain::Domain;
use crate::grains::Grains;
use crate::rng::Rng;
use crate::sim::Simulation;
use crate::space::{Vector, grain_measure, max_random_fraction, measure_name};

/// A scene ready to run: the resolved spec (what is written to `scene.toml`), the derived
/// numbers and the simulation.
pub struct Built<const D: usize> {
    /// The resolved scene: every derived value filled in (the dt, an `"auto"` height, source
    /// ends, absolute paths), so that it reproduces the run.
    pub spec: SceneSpec,
    /// The numbers derived from it.
    pub derived: Derived,
    /// The simulation at t = 0 (after settling, for `init = "settled"`).
    pub sim: Simulation<D>,
}

/// A scene built in the dimension it names, for a dimension known only at run time (see
/// [`build_any`]).
pub enum AnyBuilt {
    /// A 2D scene (`dim = 2`).
    Two(Built<2>),
    /// A 3D scene (`dim = 3`).
    Three(Built<3>),
}

impl AnyBuilt {
    /// The dimension of the scene, 2 or 3.
    pub fn dim(&self) -> usize {
        match self {
            AnyBuilt::Two(_) => 2,
            AnyBuilt::Three(_) => 3,
        }
    }

    /// The resolved scene.
    pub fn spec(&self) -> &SceneSpec {
        match self {
            AnyBuilt::Two(b) => &b.spec,
            AnyBuilt::Three(b) => &b.spec,
        }
    }
}

/// Build a scene in the dimension its `dim` key names: the entry point when the dimension is
/// known only at run time. Every failure, a `dim` other than 2 or 3 included, is a
/// [`SceneError`]; it never panics on input.
///
/// ```
/// let spec = grainflow::scene::parse(
///     "dim = 3\n[domain]\nsize = [2.0, 2.0, 2.0]\n[run]\nduration = 0.01\noutput_every = 0.01\n",
///     &[],
/// )?;
/// let built = grainflow::scene::build_any(&spec, std::path::Path::new("."))?;
/// assert_eq!(built.dim(), 3);
/// # Ok::<(), grainflow::scene::SceneError>(())
/// ```
pub fn build_any(spec: &SceneSpec, base_dir: &std::path::Path) -> Result<AnyBuilt, SceneError> {
    validate(spec)?;
    match spec.dim {
        2 => Ok(AnyBuilt::Two(build::<2>(spec, base_dir)?)),
        3 => Ok(AnyBuilt::Three(build::<3>(spec, base_dir)?)),
        d => Err(SceneError::invalid("dim", d, "must be 2 or 3")),
    }
}

/// Build the simulation in `D` dimensions. `base_dir` resolves relative paths (the CSV). A
/// scene whose `dim` is not `D` is refused with a [`SceneError`] naming the key (use
/// [`build_any`] when the dimension is known only at run time).
///
/// ```
/// let text = "dim = 2\n[domain]\nsize = [4.0, 4.0]\n[run]\nduration = 0.01\noutput_every = 0.01\n";
/// let spec = grainflow::scene::parse(text, &[])?;
/// let err = grainflow::scene::build::<3>(&spec, std::path::Path::new(".")).err().unwrap();
/// assert!(err.to_string().contains("`dim` = 2"), "{err}");
/// # Ok::<(), grainflow::scene::SceneError>(())
/// ```
pub fn build<const D: usize>(spec: &SceneSpec, base_dir: &std::path::Path) -> Result<Built<D>, SceneError> {
    build_inner(spec, base_dir, true)
}

/// As [`build`], without the settling of `init = "settled"`: for a restart, whose checkpoint
/// replaces the grains and the collider's state (settling the 18 104 grains of Fig. 5 again
/// was 81 % of the instructions of a 0.1 τ resume).
pub fn build_for_restart<const D: usize>(spec: &SceneSpec, base_dir: &std::path::Path) -> Result<Built<D>, SceneError> {
    build_inner(spec, base_dir, false)
}

/// The pressure of an `init = "state"` checkpoint (`grains.state_gas`): values, lattice
/// constant, box size.
type SavedPressure = (Vec<f64>, f64, Vec<f64>);

// without a collision backend no scene builds: what follows the collider is unreachable
#[cfg_attr(
    not(any(feature = "time-of-contact", feature = "soft-sphere")),
    allow(unreachable_code, unused_variables, unused_mut, unused_assignments)
)]
fn build_inner<const D: usize>(
    spec: &SceneSpec,
    base_dir: &std::path::Path,
    settle_grains: bool,
) -> Result<Built<D>, SceneError> {
    validate(spec)?;
    if spec.dim != D {
        return Err(SceneError::invalid(
            "dim",
            spec.dim,
            format!("scene::build::<{D}> builds {D}D scenes; scene::build_any builds a scene in its own dimension"),
        ));
    }
    // sizes bounded before anything is allocated
    let mut memory = limits::estimate(spec, base_dir)?;
    let user_dt = spec.collisions.dt.and_then(DtSpec::fixed).is_some();
    let adaptive = spec.collisions.dt == Some(DtSpec::Adaptive);
    let mut spec = spec.clone();
    let mut rng = Rng::new(spec.seed);
    let fr = froude(&spec)?;
    let gravity = if spec.physics.gravity { 1.0 / fr } else { 0.0 };

    // Draw diameters first: an "auto" height follows from them exactly.
    let diam: Vec<f64> = match &spec.grains {
        Some(g) if !matches!(g.init, InitKind::Csv | InitKind::State) => {
            let [a, b] = g.diameter.expect("validated");
            init::diameters(&mut rng, g.count.expect("validated"), a, b)
        }
        _ => Vec::new(),
    };
    let total: f64 = diam.iter().map(|d| grain_measure::<D>(0.5 * d)).sum();
    let (domain, width) = resolve_box::<D>(&mut spec, total);
    let height = domain.size[D - 1];

    let mut grains = Grains::<D>::with_capacity(diam.len());
    let mut fill_fraction = None;
    let mut saved_pressure = None;
    if let Some(g) = spec.grains.clone() {
        let fill = Fill { diam: &diam, total, width, height };
        (grains, fill_fraction, saved_pressure) =
            initial_grains(&mut spec, &g, base_dir, &domain, &fill, &mut rng, &mut memory)?;
        if let Some(v) = g.speed {
            init::thermalize(&mut grains, &mut rng, v, &domain);
        }
    }

    let steps = resolve_steps(&mut spec, &grains, fr, gravity, width, height, user_dt, adaptive)?;
    let Steps { rec_dt, dt, steps_per_output, outputs, char_speed, d_min, mut adaptive_report, warnings } = steps;
    let skin = spec.collisions.skin.unwrap_or(0.3) * 2.0 * grains.max_radius().max(1e-12);

    // under the adaptive dt, sleeping keeps the fixed run's rest speed (a dt-relative one would
    // let a bed at a larger dt fall asleep while it still compacts: docs/model.md §15) from
    // the run's start: the settling runs at the settler's fixed step, with the rest speed
    // relative to it as under a fixed dt, so both start from the same packing
    #[cfg(feature = "time-of-contact")]
    let rest = (adaptive && spec.collisions.resting == super::spec::Resting::ContactDynamics)
        .then_some(crate::collide::time_of_contact::sleep::REST_SPEED * gravity * dt);
    #[cfg(not(feature = "time-of-contact"))]
    let rest = None;
    let collider = make_collider::<D>(&spec, skin, char_speed, None)?;
    let gas = make_gas(&spec, &domain, saved_pressure.as_ref())?;
    let mut sim = Simulation::new(grains, domain, collider, gravity, dt);
    sim.froude = fr;
    // the settling is dry: the gas joins after it
    let bed = settle_bed(&mut sim, &spec, skin, char_speed, rest, d_min, settle_grains)?;
    #[cfg(feature = "time-of-contact")]
    if let (Some(v), crate::collide::Collider::TimeOfContact(toc)) = (rest, &mut sim.collider) {
        toc.fill_rest_speed(v);
    }
    // under the adaptive dt, the time-of-contact rule without the resting solver relieves the
    // overlaps the impacts leave to half the closing δ one step of (M25) may make, from t = 0
    // (the settling, at the settler's own fixed step, is the fixed dt's): docs/model.md §15, (M29)
    #[cfg(feature = "time-of-contact")]
    if let (true, crate::collide::Collider::TimeOfContact(toc)) = (adaptive, &mut sim.collider) {
        if toc.resting().is_none() && !sim.grains.is_empty() {
            let depth = crate::timestep::RELIEF_FRACTION * crate::timestep::MOTION_FRACTION * d_min;
            toc.set_overlap_relief(Some(depth));
        }
    }
    sim.gas = gas;
    if let Some(a) = adaptive_report.as_mut() {
        // a soft-sphere step shorter than the contact sub-step would only shorten the sub-step
        #[cfg(feature = "soft-sphere")]
        #[allow(irrefutable_let_patterns)] // the only variant when soft-sphere is the only backend
        if let crate::collide::Collider::SoftSphere(ss) = &sim.collider {
            if !sim.grains.is_empty() {
                a.dt_min = ss.recommended_substep(&sim.grains).max(a.dt_min).min(a.dt_max);
                spec.collisions.dt_min = Some(a.dt_min);
            }
        }
        sim.clock = Some(crate::timestep::AdaptiveDt::new(crate::timestep::AdaptiveConfig {
            d_min: if sim.grains.is_empty() { 1.0 } else { d_min },
            safety: a.safety,
            dt_min: a.dt_min,
            dt_max: a.dt_max,
            every: a.every,
            factor: a.factor,
            output_every: spec.run.output_every,
        }));
    }
    let derived = Derived {
        recommended_dt: rec_dt,
        dt,
        steps: if adaptive { 0 } else { outputs * steps_per_output },
        steps_per_output: if adaptive { 0 } else { steps_per_output },
        outputs,
        adaptive: adaptive_report,
        gravity,
        characteristic_speed: char_speed,
        grain_fraction: fill_fraction,
        bed,
        memory,
        warnings,
    };
    Ok(Built { spec, derived, sim })
}

/// The box: periodic flags per axis, an `"auto"` height from the grains' total measure `total`
/// at `grains.fraction` (a whole number of lattice constants with gas), written back into the
/// resolved scene. Returns the domain and the horizontal measure (width in 2D, area in 3D).
fn resolve_box<const D: usize>(spec: &mut SceneSpec, total: f64) -> (Domain<D>, f64) {
    let periodic: [bool; D] = std::array::from_fn(|k| spec.domain.periodic.get(k).copied().unwrap_or(false));
    let width: f64 = spec.domain.size[..D - 1]
        .iter()
        .map(|e| match e {
            Extent::Length(v) => *v,
            Extent::Auto(_) => unreachable!("validated"),
        })
        .product();
    if let Extent::Auto(_) = spec.domain.size[D - 1] {
        let f = spec.grains.as_ref().and_then(|g| g.fraction).expect("validated");
        let mut h = total / (f * width);
        if let Some(gs) = &spec.gas {
            // the pressure lattice needs a box height that is a multiple of l
            h = (h / gs.lattice - 1e-9).ceil() * gs.lattice;
        }
        spec.domain.size[D - 1] = Extent::Length(h);
    }
    let size = Vector::<D>::from_fn(|k, _| match spec.domain.size[k] {
        Extent::Length(v) => v,
        Extent::Auto(_) => unreachable!(),
    });
    spec.domain.periodic = periodic.to_vec();
    (Domain::new(size, periodic), width)
}

/// What the drawn diameters fill: the diameters, their total measure, the horizontal measure
/// of the box and its height.
struct Fill<'a> {
    diam: &'a [f64],
    total: f64,
    width: f64,
    height: f64,
}

/// The initial grains of `[grains]` (`g`, a copy of the scene's table): a random mixture, a
/// lattice, a checkpoint's state or a CSV, checked against the box. Returns the grains, the
/// fill fraction (random, settled) and the state's pressure (`grains.state_gas`); the
/// resolved scene gets absolute paths and the memory estimate the real grain count.
fn initial_grains<const D: usize>(
    spec: &mut SceneSpec,
    g: &GrainsSpec,
    base_dir: &std::path::Path,
    domain: &Domain<D>,
    fill: &Fill<'_>,
    rng: &mut Rng,
    memory: &mut MemoryEstimate,
) -> Result<(Grains<D>, Option<f64>, Option<SavedPressure>), SceneError> {
    let Fill { diam, total, width, height } = *fill;
    let err_init = |e: init::InitError| SceneError::Init {
        key: "grains.fraction".into(),
        value: g.fraction.map_or_else(|| "(unset)".into(), |f| f.to_string()),
        reason: e.to_string(),
    };
    match g.init {
        InitKind::Random | InitKind::Settled => {
            let f = match (g.fraction, g.fill_height) {
                (Some(f), _) => f,
                (None, Some(h)) => total / (width * h),
                (None, None) => {
                    if g.init == InitKind::Settled {
                        max_random_fraction::<D>()
                    } else {
                        total / (width * height)
                    }
                }
            };
            let fill = total / (f * width);
            if fill > height * (1.0 + 1e-12) {
                return Err(SceneError::invalid(
                    "grains.fraction",
                    f,
                    format!(
                        "{} grains at this fraction fill a height of {fill:.3}, more than the box height {height}",
                        diam.len()
                    ),
                ));
            }
            if f > max_random_fraction::<D>() * (1.0 + 1e-12) {
                return Err(SceneError::invalid(
                    "grains.count",
                    diam.len(),
                    format!(
                        "the grains would fill the box to a {} fraction {f:.3}, above the packable {}",
                        measure_name::<D>(),
                        max_random_fraction::<D>()
                    ),
                ));
            }
            // The packer needs room to move grains past each other vertically: a layer
            // thinner than two of the largest diameters does not relax (stress suite).
            let dmax = diam.iter().copied().fold(0.0, f64::max);
            if fill < 2.0 * dmax {
                // rounded down, so that the printed value is safe
                let safe = (1000.0 * total / (width * 2.0 * dmax)).floor() / 1000.0;
                let remedy = if safe >= 0.001 {
                    format!("use a fraction ≤ {safe:.3}, more grains or a narrower box")
                } else {
                    "no fraction is small enough for so few grains in so wide a box: use more grains or a narrower box"
                        .into()
                };
                return Err(SceneError::invalid(
                    "grains.fraction",
                    f,
                    format!(
                        "{} grains at this fraction fill a layer of height {fill:.3}, thinner than two of the \
                         largest diameters ({:.3}); {remedy}",
                        diam.len(),
                        2.0 * dmax,
                    ),
                ));
            }
            let grains = init::random_mixture(rng, domain, diam, fill.min(height)).map_err(err_init)?;
            Ok((grains, Some(f), None))
        }
        InitKind::Lattice => {
            let s = g.spacing.expect("validated");
            let h = g.fill_height.unwrap_or(height);
            let grains = init::lattice(domain, diam, s, h);
            if grains.len() < diam.len() {
                return Err(SceneError::invalid(
                    "grains.count",
                    diam.len(),
                    format!("a lattice of spacing {s} up to height {h} holds only {} grains", grains.len()),
                ));
            }
            Ok((grains, None, None))
        }
        InitKind::State => {
            let (grains, p, abs) = super::state::grains_from_state::<D>(g, base_dir, domain)?;
            *memory = memory.clone().with_grains(spec, grains.len());
            if let Some(gs) = spec.grains.as_mut() {
                gs.state = Some(abs);
            }
            Ok((grains, None, p))
        }
        InitKind::Csv => {
            let rel = g.csv.clone().expect("validated");
            let path = base_dir.join(&rel);
            let text = std::fs::read_to_string(&path)
                .map_err(|e| SceneError::ReadCsv { path: path.display().to_string(), reason: e.to_string() })?;
            let grains = csv::read::<D>(&path.display().to_string(), &text, domain)?.0;
            *memory = memory.clone().with_grains(spec, grains.len());
            // the resolved scene names the CSV by its absolute path: DIR/scene.toml re-runs
            // from anywhere
            let abs = std::fs::canonicalize(&path).unwrap_or(path);
            if let Some(gs) = spec.grains.as_mut() {
                gs.csv = Some(abs.display().to_string());
            }
            Ok((grains, None, None))
        }
    }
}

/// The time step and the step counts a scene resolves to (`docs/model.md` §15).
struct Steps {
    rec_dt: f64,
    dt: f64,
    steps_per_output: u64,
    outputs: u64,
    char_speed: f64,
    d_min: f64,
    adaptive_report: Option<AdaptiveReport>,
    warnings: Vec<warnings::SceneWarning>,
}

/// The characteristic speed (the largest of the free-fall or Darcy settling speed across the
/// box, 4σ of the initial velocities and the fastest grain), the recommended dt
/// ([`recommended_dt`]), the dt (a whole number of steps per output) or the adaptive bounds,
/// and the step counts, bounded by [`limits::MAX_STEPS`]. The resolved scene gets the dt (or
/// the adaptive parameters) and the sources' ends; the warnings are collected here.
fn resolve_steps<const D: usize>(
    spec: &mut SceneSpec,
    grains: &Grains<D>,
    fr: f64,
    gravity: f64,
    width: f64,
    height: f64,
    user_dt: bool,
    adaptive: bool,
) -> Result<Steps, SceneError> {
    let speed0 = spec.grains.as_ref().and_then(|g| g.speed).unwrap_or(0.0);
    let vmax0 = grains.vel.iter().map(|v| v.norm()).fold(0.0, f64::max);
    let fall = match &spec.gas {
        // in the gas the grains reach at most the Darcy settling speed at the cutoff
        Some(gs) => gas::characteristic_speed(gs, width),
        None => (2.0 * gravity * height).sqrt(),
    };
    let char_speed = fall.max(4.0 * speed0).max(vmax0).max(1e-3);
    let cause = speed_cause(spec, fr, width, fall, speed0, vmax0, char_speed);
    let d_min = 2.0 * grains.min_radius().min(1e300);
    let rec_dt = if grains.is_empty() { spec.run.output_every / 100.0 } else { recommended_dt(d_min, char_speed) };
    let want_dt = spec.collisions.dt.and_then(DtSpec::fixed).unwrap_or(rec_dt).min(spec.run.output_every);
    // dt divides the output interval exactly; the counts are bounded in f64 before any cast
    let spo = (spec.run.output_every / want_dt - 1e-9).ceil().max(1.0);
    let outputs_f = (spec.run.duration / spec.run.output_every - 1e-9).ceil().max(1.0);
    // the adaptive dt: floor and ceiling (docs/model.md §15); its steps are bounded by the floor
    let adaptive_report = adaptive.then(|| {
        let c = &spec.collisions;
        let dt_max = c.dt_max.unwrap_or(10.0 * rec_dt).min(spec.run.output_every);
        AdaptiveReport {
            dt_min: c.dt_min.unwrap_or(0.01 * rec_dt).min(dt_max),
            dt_max,
            safety: c.dt_safety.unwrap_or(1.0),
            every: c.dt_every.unwrap_or(16),
            factor: c.dt_factor.unwrap_or(1.25),
        }
    });
    let steps_f = match &adaptive_report {
        Some(a) => (spec.run.duration / a.dt_min).ceil() + outputs_f,
        None => spo * outputs_f,
    };
    if steps_f.is_nan() || steps_f > limits::MAX_STEPS {
        let (key, value) = if user_dt || rec_dt >= 1e-9 {
            ("run.duration".to_string(), spec.run.duration.to_string())
        } else {
            (cause.0.clone(), cause.1.clone())
        };
        return Err(SceneError::invalid(
            &key,
            value,
            format!(
                "the run would take {steps_f:.3e} steps of dt = {want_dt:.3e} (the characteristic speed {char_speed:.3e} \
                 is set by {}); at most {:e} steps are allowed (2^53: step counts and times stay exact)",
                cause.2,
                limits::MAX_STEPS
            ),
        ));
    }
    let steps_per_output = spo as u64;
    let dt = spec.run.output_every / steps_per_output as f64;
    let outputs = outputs_f as u64;
    match &adaptive_report {
        Some(a) => {
            let c = &mut spec.collisions;
            (c.dt_min, c.dt_max, c.dt_safety, c.dt_every, c.dt_factor) =
                (Some(a.dt_min), Some(a.dt_max), Some(a.safety), Some(a.every), Some(a.factor));
        }
        None => spec.collisions.dt = Some(DtSpec::Fixed(dt)),
    }
    let warnings = warnings::collect(spec, user_dt, dt, rec_dt, steps_f, steps_per_output, char_speed, &cause.2);
    // a source without an end ends with the run *as resolved*: extending run.duration on a
    // resume must not stretch it
    if let Some(gs) = spec.gas.as_mut() {
        for s in gs.injection.iter_mut().chain(gs.removal.iter_mut()) {
            s.end.get_or_insert(spec.run.duration);
        }
    }
    Ok(Steps { rec_dt, dt, steps_per_output, outputs, char_speed, d_min, adaptive_report, warnings })
}

/// The gas of `[gas]` on the scene's lattice (none for a dry scene), its pressure set from an
/// `init = "state"` checkpoint's when `grains.state_gas` asks for it (the same lattice only).
fn make_gas<const D: usize>(
    spec: &SceneSpec,
    domain: &Domain<D>,
    saved_pressure: Option<&SavedPressure>,
) -> Result<Option<crate::gas::Gas<D>>, SceneError> {
    let Some(gs) = &spec.gas else { return Ok(None) };
    let cfg = gas::config(spec, gs)?;
    let mut g = crate::gas::Gas::<D>::try_new(domain, &cfg).map_err(|e| gas::refusal(spec, gs, e))?;
    if let Some((p, old_lattice, old_size)) = saved_pressure {
        let size: Vec<f64> = (0..D).map(|k| domain.size[k]).collect();
        if *old_lattice != gs.lattice || *old_size != size {
            return Err(SceneError::invalid(
                "grains.state_gas",
                true,
                format!(
                    "the state's pressure lives on a lattice l = {old_lattice} in a box {old_size:?}, the scene \
                     has l = {} in {size:?}: the pressure starts only on the same lattice (or set \
                     grains.state_gas = false)",
                    gs.lattice
                ),
            ));
        }
        g.set_pressure_values(p);
    }
    Ok(Some(g))
}
