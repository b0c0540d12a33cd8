//! `init = "state"` (and `run --from DIR` with changed parameters): the grains — and, with
//! `grains.state_gas = true`, the pressure field — of another run's checkpoint, read without
//! rebuilding that run's scene.
//!
//! The checkpoint's body is decoded as far as needed: the run's bookkeeping and bubble tracker
//! are skipped, the grains taken as saved (positions, velocities, radii, tags and identities,
//! bit for bit); for the gas the old collision state is decoded (with a collider built from the
//! checkpoint's own scene) to reach the pressure field behind it. The new run starts at t = 0,
//! step 0, with fresh collision lists: everything but the grains (and the pressure) comes from
//! the new scene.

use super::{Extent, SceneError, SceneSpec};
use crate::checkpoint::{self, Book, Loaded};
use crate::diagnostics::bubbles::BubbleStats;
use crate::grains::Grains;
use crate::persist::{Bounds, DecodeError, Decoder};
use std::path::{Path, PathBuf};

/// What a start from a state takes from the checkpoint.
pub struct Saved<const D: usize> {
    /// The checkpoint file read.
    pub path: PathBuf,
    /// The saved grains, in storage order.
    pub grains: Grains<D>,
    /// The saved pressure per node, when asked for.
    pub pressure: Option<Vec<f64>>,
    /// The saved run's time.
    pub time: f64,
    /// The saved run's resolved scene.
    pub scene: SceneSpec,
}

/// `dir` (a run directory) or `dir` itself (a checkpoint file), read and verified; every
/// refusal names `grains.state` and its value.
pub fn read_checkpoint(key_value: &str, path: &Path) -> Result<Loaded, SceneError> {
    let bad = |why: String| SceneError::invalid("grains.state", format!("\"{key_value}\""), why);
    let loaded = if path.is_dir() {
        checkpoint::read(path)
    } else if path.is_file() {
        let bytes = std::fs::read(path).map_err(|e| bad(format!("cannot read {}: {e}", path.display())))?;
        checkpoint::parse(path, &bytes)
    } else {
        return Err(bad(format!(
            "{} does not exist; give a run directory holding checkpoint.bin (a run writes one with \
             output.checkpoint_every or --checkpoint-every) or the checkpoint file itself",
            path.display()
        )));
    };
    loaded.map_err(|e| bad(e.to_string()))
}

/// The saved state of `loaded` for a `D`-dimensional scene, the pressure only if `gas`.
pub fn saved<const D: usize>(key_value: &str, loaded: &Loaded, gas: bool) -> Result<Saved<D>, SceneError> {
    let h = &loaded.header;
    let bad = |why: String| SceneError::invalid("grains.state", format!("\"{key_value}\""), why);
    if h.dim != D {
        return Err(bad(format!("the checkpoint {} is {}D; the scene has dim = {D}", loaded.path.display(), h.dim)));
    }
    let scene = crate::scene::parse(&h.scene, &[]).map_err(|e| bad(format!("the checkpoint's scene: {e}")))?;
    let corrupt = |e: DecodeError| bad(format!("the checkpoint {} cannot be decoded: {e}", loaded.path.display()));
    let grains_n = usize::try_from(h.grains).map_err(|_| bad(format!("{} grains", h.grains)))?;
    // the old lattice's node count bounds the tracker's and the gas's arrays
    let old_gas = match &scene.gas {
        Some(gs) => {
            let domain = old_domain::<D>(&scene).map_err(&bad)?;
            let cfg = crate::scene::gas::config(&scene, gs).map_err(|e| bad(format!("the checkpoint's scene: {e}")))?;
            Some(crate::gas::Gas::<D>::try_new(&domain, &cfg).map_err(|e| bad(format!("the checkpoint's gas: {e}")))?)
        }
        None => None,
    };
    let mut d = Decoder::new(&loaded.body);
    d.set_bounds(Bounds { grains: Some(grains_n), nodes: old_gas.as_ref().map(|g| g.grid().len()) });
    let _: Book = d.get().map_err(corrupt)?;
    if scene.gas.is_some() && scene.output.bubbles {
        let _: BubbleStats = d.get().map_err(corrupt)?;
    }
    let _dt_gravity_froude: (f64, f64, f64) =
        (d.get().map_err(corrupt)?, d.get().map_err(corrupt)?, d.get().map_err(corrupt)?);
    let _step: u64 = d.get().map_err(corrupt)?;
    let _tally: crate::sim::Tally = d.get().map_err(corrupt)?;
    let grains: Grains<D> = d.get().map_err(corrupt)?;
    if grains.len() != grains_n {
        return Err(corrupt(DecodeError::Invalid(format!("{} grains, the header says {grains_n}", grains.len()))));
    }
    let pressure = if gas {
        let Some(old) = old_gas else {
            return Err(SceneError::invalid(
                "grains.state_gas",
                true,
                format!("the run in \"{key_value}\" had no gas (no [gas] table): set grains.state_gas = false"),
            ));
        };
        let skin = scene.collisions.skin.unwrap_or(0.3) * 2.0 * grains.max_radius().max(1e-12);
        let mut collider = crate::scene::make_collider::<D>(&scene, skin, 0.0, None)
            .map_err(|e| bad(format!("the checkpoint's scene: {e}")))?;
        collider.load_state(&mut d).map_err(corrupt)?;
        let has_gas: bool = d.get().map_err(corrupt)?;
        if !has_gas {
            return Err(corrupt(DecodeError::Invalid("no gas state behind the grains".into())));
        }
        let p: Vec<f64> = d.expect_len("the pressure field", old.grid().len()).map_err(corrupt)?;
        crate::persist::check_finite("the pressure field", p.iter()).map_err(corrupt)?;
        Some(p)
    } else {
        None
    };
    Ok(Saved { path: loaded.path.clone(), grains, pressure, time: h.time, scene })
}

/// `init = "state"`: the saved grains (checked like a grains CSV: inside the box, overlaps ≤
/// [`crate::scene::csv::CSV_OVERLAP`]), the saved pressure with its lattice and box when `state_gas`, and the
/// checkpoint's absolute path (the resolved scene names it so).
#[allow(clippy::type_complexity)]
pub(crate) fn grains_from_state<const D: usize>(
    g: &crate::scene::GrainsSpec,
    base_dir: &std::path::Path,
    domain: &crate::domain::Domain<D>,
) -> Result<(Grains<D>, Option<(Vec<f64>, f64, Vec<f64>)>, String), SceneError> {
    let rel = g.state.clone().expect("validated");
    let loaded = read_checkpoint(&rel, &base_dir.join(&rel))?;
    let saved = saved::<D>(&rel, &loaded, g.state_gas == Some(true))?;
    if let Some(n) = g.count.filter(|&n| n != saved.grains.len()) {
        return Err(SceneError::invalid(
            "grains.count",
            n,
            format!(
                "the state in \"{rel}\" holds {} grains: leave grains.count out or set it to {}",
                saved.grains.len(),
                saved.grains.len()
            ),
        ));
    }
    let what = |k: usize, why: String| {
        SceneError::invalid(
            "grains.state",
            format!("\"{rel}\""),
            format!("grain id {k} of the state at t = {}: {why}", saved.time),
        )
    };
    let grains = state_grains(&saved.grains, domain).map_err(|(k, why)| what(k, why))?;
    let pressure = match (saved.pressure, &saved.scene.gas) {
        (Some(p), Some(gs)) => {
            let size = (0..D)
                .map(|k| match saved.scene.domain.size.get(k) {
                    Some(Extent::Length(v)) => *v,
                    _ => f64::NAN,
                })
                .collect();
            Some((p, gs.lattice, size))
        }
        _ => None,
    };
    let abs = std::fs::canonicalize(&saved.path).unwrap_or(saved.path);
    Ok((grains, pressure, abs.display().to_string()))
}

/// The saved grains as a run starts from them, checked as a grains CSV is
/// ([`crate::scene::csv`]): renumbered `0..n` in the order of their ids, each with its position,
/// velocity, radius and tag and nothing else of its past (as [`Grains::push`] makes a grain),
/// every number finite, every radius positive, every grain inside the box and none overlapping
/// another by more than [`crate::scene::csv::CSV_OVERLAP`] of the smaller diameter. The same
/// grains, bit for bit, as the state written as a grains CSV and read back (the CSV keeps every
/// bit), without the text. `Err((id, why))` for the first grain found wanting.
fn state_grains<const D: usize>(
    saved: &Grains<D>,
    domain: &crate::domain::Domain<D>,
) -> Result<Grains<D>, (usize, String)> {
    use crate::scene::csv::{CSV_OVERLAP, outside, worst_overlap};
    if saved.is_empty() {
        return Err((0, "the state holds no grains".into()));
    }
    let order = saved.id_order();
    let mut grains = Grains::with_capacity(saved.len());
    for (k, &i) in order.iter().enumerate() {
        let (x, v, r) = (saved.pos[i], saved.vel[i], saved.radius[i]);
        for (name, value) in [("position", x.as_slice()), ("velocity", v.as_slice()), ("radius", &[r][..])] {
            if let Some(bad) = value.iter().find(|c| !c.is_finite()) {
                return Err((k, format!("its {name} has {bad}, not a finite number")));
            }
        }
        if r <= 0.0 {
            return Err((k, format!("radius r = {r}; must be > 0")));
        }
        if let Some(why) = outside(&x, r, domain) {
            return Err((k, why));
        }
        grains.push(x, v, r, saved.tag[i]);
    }
    if let Some((i, j, ov)) = worst_overlap(&grains, domain) {
        return Err((
            j,
            format!("it overlaps grain id {i} by {ov:.3e} of the smaller diameter (allowed ≤ {CSV_OVERLAP:e})"),
        ));
    }
    Ok(grains)
}

/// Before the output directory is claimed: with `init = "state"`, the checkpoint exists, is
/// sound, of the scene's dimension and (if `grains.count` is set) of its grain count.
pub fn precheck(spec: &SceneSpec, base_dir: &Path) -> Result<(), SceneError> {
    let Some(g) = spec.grains.as_ref().filter(|g| g.init == crate::scene::InitKind::State) else { return Ok(()) };
    let rel = g.state.clone().unwrap_or_default();
    let loaded = read_checkpoint(&rel, &base_dir.join(&rel))?;
    if loaded.header.dim != spec.dim {
        return Err(SceneError::invalid(
            "grains.state",
            format!("\"{rel}\""),
            format!(
                "the checkpoint {} is {}D; the scene has dim = {}",
                loaded.path.display(),
                loaded.header.dim,
                spec.dim
            ),
        ));
    }
    if let Some(n) = g.count.filter(|&n| n as u64 != loaded.header.grains) {
        return Err(SceneError::invalid(
            "grains.count",
            n,
            format!(
                "the state in \"{rel}\" holds {} grains: leave grains.count out or set it to {}",
                loaded.header.grains, loaded.header.grains
            ),
        ));
    }
    Ok(())
}

/// The box of a resolved scene.
pub(crate) fn old_domain<const D: usize>(scene: &SceneSpec) -> Result<crate::domain::Domain<D>, String> {
    let mut size = crate::space::Vector::<D>::zeros();
    for k in 0..D {
        size[k] = match scene.domain.size.get(k) {
            Some(Extent::Length(v)) => *v,
            _ => return Err("the checkpoint's scene has no resolved box size".into()),
        };
    }
    let periodic: [bool; D] = std::array::from_fn(|k| scene.domain.periodic.get(k).copied().unwrap_or(false));
    Ok(crate::domain::Domain::new(size, periodic))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::Domain;
    use crate::space::Vector;

    /// A settled-looking state: grains on a jittered lattice, stored out of id order, with a
    /// past (accelerations, collision counts) a new run must not inherit.
    fn state() -> (Grains<2>, Domain<2>) {
        let domain = Domain::new(Vector::<2>::new(6.0, 4.0), [true, false]);
        let mut g = Grains::<2>::default();
        for k in 0..40u32 {
            let (i, j) = (f64::from(k % 10), f64::from(k / 10));
            let x = Vector::<2>::new(0.3 + 0.6 * i + 1e-3 * j.sin(), 0.3 + 0.6 * j + 1e-3 * i.cos());
            g.push(x, Vector::<2>::new(0.1 * i - 0.45, -0.05 * j), 0.25 + 0.01 * f64::from(k % 3), k % 4);
        }
        for i in 0..g.len() {
            g.accel[i] = Vector::<2>::new(1.0, -2.0);
            g.collisions[i] = 7;
        }
        // storage order is not id order (the cell sort's)
        let n = g.len() as u32;
        for (i, id) in g.id.iter_mut().enumerate() {
            *id = (i as u32 * 7 + 3) % n;
        }
        (g, domain)
    }

    /// The bed the packer and the settler leave (stored in the cell sort's order), as a state
    /// saves it.
    fn settled_bed() -> (Grains<2>, Domain<2>) {
        let text = "name = \"bed\"\ndim = 2\nseed = 5\n[domain]\nsize = [8.0, 10.0]\n[grains]\n\
                    init = \"settled\"\ncount = 200\ndiameter = [0.35, 0.5]\n[collisions]\nrestitution = 0.5\n\
                    [run]\nduration = 0.1\noutput_every = 0.1\n";
        let spec = crate::scene::parse(text, &[]).unwrap();
        let sim = crate::scene::build::<2>(&spec, std::path::Path::new(".")).unwrap().sim;
        assert!(!sim.grains.id.windows(2).all(|w| w[0] < w[1]), "the settler's cell sort leaves no id order");
        (sim.grains, sim.domain)
    }

    /// The checked state is the state written as a grains CSV and read back, bit for bit and
    /// field for field — the round trip it replaces — on a jittered lattice stored out of id
    /// order and on the settler's bed.
    #[test]
    fn the_state_is_its_csv_round_trip() {
        for (saved, domain) in [state(), settled_bed()] {
            same_as_round_trip(&saved, &domain);
        }
    }

    fn same_as_round_trip(saved: &Grains<2>, domain: &Domain<2>) {
        let direct = state_grains(saved, domain).unwrap();
        let (via, _) = crate::scene::csv::read::<2>("state", &crate::scene::csv::write(saved), domain).unwrap();
        assert_eq!(direct.len(), saved.len());
        let bits = |v: &[Vector<2>]| v.iter().flat_map(|x| x.iter().map(|c| c.to_bits())).collect::<Vec<_>>();
        assert_eq!(bits(&direct.pos), bits(&via.pos));
        assert_eq!(bits(&direct.vel), bits(&via.vel));
        assert_eq!(bits(&direct.accel), bits(&via.accel));
        assert_eq!(direct.radius, via.radius);
        assert_eq!(direct.mass, via.mass);
        assert_eq!((&direct.tag, &direct.id), (&via.tag, &via.id));
        assert_eq!((&direct.last_collision, &direct.collisions), (&via.last_collision, &via.collisions));
        // grain k is the saved grain of id k
        let k = saved.id.iter().position(|&id| id == 5).unwrap();
        assert_eq!(direct.pos[5], saved.pos[k]);
    }

    /// A state that is no start is refused naming the grain: one pressed onto another, one
    /// outside the box, a NaN, a radius ≤ 0.
    #[test]
    fn a_bad_state_names_its_grain() {
        let (good, domain) = state();
        let slot = |g: &Grains<2>, id: u32| g.id.iter().position(|&i| i == id).unwrap();
        type Spoil<'a> = &'a dyn Fn(&mut Grains<2>);
        let cases: [(Spoil, usize, &str); 4] = [
            (
                &|g| {
                    let (i, j) = (slot(g, 9), slot(g, 8));
                    g.pos[i] = g.pos[j];
                },
                9,
                "overlaps grain id 8",
            ),
            (
                &|g| {
                    let i = slot(g, 12);
                    g.pos[i][1] = 3.9;
                },
                12,
                "outside the box",
            ),
            (
                &|g| {
                    let i = slot(g, 3);
                    g.vel[i][0] = f64::NAN;
                },
                3,
                "velocity has NaN",
            ),
            (
                &|g| {
                    let i = slot(g, 30);
                    g.radius[i] = 0.0;
                },
                30,
                "must be > 0",
            ),
        ];
        for (spoil, id, needle) in cases {
            let mut g = good.clone();
            spoil(&mut g);
            let (k, why) = state_grains(&g, &domain).unwrap_err();
            assert_eq!(k, id, "{why}");
            assert!(why.contains(needle), "{why}");
        }
        assert!(state_grains(&Grains::<2>::default(), &domain).is_err());
    }
}
