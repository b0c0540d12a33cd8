//! `validate`: every key of a scene against what is allowed, before anything is built; each
//! refusal a [`SceneError`] naming the key, the value and what is allowed.

use super::spec::*;
use super::{SceneError, froude, gas};
use crate::space::max_random_fraction;

/// Names of the collision backends compiled into this binary.
pub fn compiled_collision_backends() -> Vec<&'static str> {
    let mut v = Vec::new();
    if cfg!(feature = "time-of-contact") {
        v.push("time_of_contact");
    }
    if cfg!(feature = "soft-sphere") {
        v.push("soft_sphere");
    }
    v
}

pub(super) fn positive(key: &str, v: f64) -> Result<(), SceneError> {
    if !(v.is_finite() && v > 0.0) {
        return Err(SceneError::invalid(key, v, "must be a finite number > 0"));
    }
    Ok(())
}

fn non_negative(key: &str, v: f64) -> Result<(), SceneError> {
    if !(v.is_finite() && v >= 0.0) {
        return Err(SceneError::invalid(key, v, "must be a finite number ≥ 0"));
    }
    Ok(())
}

/// Check every key of `spec` against what is allowed (everything that does not need the
/// grains themselves).
pub fn validate(spec: &SceneSpec) -> Result<(), SceneError> {
    if spec.dim != 2 && spec.dim != 3 {
        return Err(SceneError::invalid("dim", spec.dim, "must be 2 or 3"));
    }
    let d = spec.dim;
    if spec.domain.size.len() != d {
        return Err(SceneError::invalid(
            "domain.size",
            show_list(&spec.domain.size),
            format!("needs {d} lengths for a {d}D scene"),
        ));
    }
    for (k, e) in spec.domain.size.iter().enumerate() {
        match e {
            Extent::Length(v) => positive(&format!("domain.size[{k}]"), *v)?,
            Extent::Auto(s) => {
                if s != "auto" || k != d - 1 {
                    return Err(SceneError::invalid(
                        &format!("domain.size[{k}]"),
                        format!("\"{s}\""),
                        "must be a number; only the last (vertical) length may be \"auto\"",
                    ));
                }
            }
        }
    }
    if !spec.domain.periodic.is_empty() {
        if spec.domain.periodic.len() != d {
            return Err(SceneError::invalid(
                "domain.periodic",
                show_list(&spec.domain.periodic),
                format!("needs {d} booleans, or leave it out"),
            ));
        }
        if spec.domain.periodic[d - 1] {
            return Err(SceneError::invalid(
                "domain.periodic",
                show_list(&spec.domain.periodic),
                "the last (vertical) axis cannot be periodic: gravity points along it",
            ));
        }
    }
    let c = &spec.collisions;
    let feature = match c.backend {
        Backend::TimeOfContact => "time-of-contact",
        Backend::SoftSphere => "soft-sphere",
    };
    SceneError::require_compiled("collisions.backend", c.backend.as_str(), feature, &compiled_collision_backends())?;
    if !(0.0..=1.0).contains(&c.restitution) {
        return Err(SceneError::invalid("collisions.restitution", c.restitution, "must lie in [0, 1]"));
    }
    match c.dt {
        Some(super::spec::DtSpec::Fixed(dt)) => positive("collisions.dt", dt)?,
        Some(super::spec::DtSpec::Adaptive) => {
            for (key, v) in [("collisions.dt_max", c.dt_max), ("collisions.dt_min", c.dt_min)] {
                if let Some(v) = v {
                    positive(key, v)?;
                }
            }
            if let (Some(lo), Some(hi)) = (c.dt_min, c.dt_max) {
                if lo > hi {
                    return Err(SceneError::invalid(
                        "collisions.dt_min",
                        lo,
                        format!("must not exceed collisions.dt_max = {hi}"),
                    ));
                }
            }
            if let Some(v) = c.dt_safety {
                if !(v.is_finite() && v > 0.0 && v <= 1.0) {
                    return Err(SceneError::invalid("collisions.dt_safety", v, "must lie in (0, 1]"));
                }
            }
            if let Some(v) = c.dt_factor {
                if !(v.is_finite() && v > 1.0 && v <= 2.0) {
                    return Err(SceneError::invalid("collisions.dt_factor", v, "must lie in (1, 2]"));
                }
            }
            if c.dt_every == Some(0) {
                return Err(SceneError::invalid("collisions.dt_every", 0, "must be at least 1 (steps)"));
            }
        }
        None => {}
    }
    if !matches!(c.dt, Some(super::spec::DtSpec::Adaptive)) {
        let given = [
            ("collisions.dt_max", c.dt_max.is_some()),
            ("collisions.dt_min", c.dt_min.is_some()),
            ("collisions.dt_safety", c.dt_safety.is_some()),
            ("collisions.dt_every", c.dt_every.is_some()),
            ("collisions.dt_factor", c.dt_factor.is_some()),
        ];
        if let Some((key, _)) = given.iter().find(|k| k.1) {
            return Err(SceneError::invalid(
                key,
                "(set)",
                "only with collisions.dt = \"adaptive\" (a fixed dt has no floor, ceiling or controller)",
            ));
        }
    }
    if let Some(s) = c.skin {
        positive("collisions.skin", s)?;
    }
    if let Some(k) = c.stiffness {
        positive("collisions.stiffness", k)?;
    }
    if let Some(v) = c.sleep_window {
        non_negative("collisions.sleep_window", v)?;
    }
    if let Some(v) = c.sleep_speed {
        positive("collisions.sleep_speed", v)?;
    }
    if let Some(k) = c.resting_sweeps {
        if k == 0 {
            return Err(SceneError::invalid("collisions.resting_sweeps", k, "must be at least 1"));
        }
    }
    if let Some(k) = c.sweep_slabs {
        if !(1..=4096).contains(&k) {
            return Err(SceneError::invalid("collisions.sweep_slabs", k, "must be between 1 and 4096"));
        }
        if c.backend != Backend::TimeOfContact {
            return Err(SceneError::invalid(
                "collisions.sweep_slabs",
                k,
                "applies to collisions.backend = \"time_of_contact\" only",
            ));
        }
    }
    if c.sleep && c.backend != Backend::TimeOfContact {
        return Err(SceneError::invalid(
            "collisions.sleep",
            "true",
            format!("sleeping is implemented for backend = \"time_of_contact\" only (backend is \"{}\")", c.backend),
        ));
    }
    if let Some(mu) = c.friction {
        if !(mu.is_finite() && mu >= 0.0) {
            return Err(SceneError::invalid("collisions.friction", mu, "must be a finite number ≥ 0"));
        }
    }
    froude(spec)?;
    if let Some(g) = &spec.gas {
        gas::validate(spec, g)?;
    } else if spec.units.is_some() {
        return Err(SceneError::invalid("units", "(set)", "physical units need a [gas] table (they set Pe and Fr)"));
    }
    positive("run.duration", spec.run.duration)?;
    positive("run.output_every", spec.run.output_every)?;
    if spec.run.output_every > spec.run.duration {
        return Err(SceneError::invalid(
            "run.output_every",
            spec.run.output_every,
            format!("must not exceed run.duration = {}", spec.run.duration),
        ));
    }
    positive("output.pixels_per_length", spec.output.pixels_per_length)?;
    let o = &spec.output;
    if !(o.bubble_threshold > 0.0 && o.bubble_threshold < 1.0) {
        return Err(SceneError::invalid(
            "output.bubble_threshold",
            o.bubble_threshold,
            "must lie in (0, 1): a node whose solid fraction is below it is void (default 0.2)",
        ));
    }
    if let Some(f) = o.front_threshold {
        if !(f > 0.0 && f < 1.0) {
            return Err(SceneError::invalid(
                "output.front_threshold",
                f,
                "must lie in (0, 1): the solid fraction that bounds the packing (default 0.3)",
            ));
        }
    }
    if o.front && spec.gas.is_none() {
        return Err(SceneError::invalid(
            "output.front",
            "true",
            "the detachment front is read from the gas lattice's solid fraction: it needs a [gas] table",
        ));
    }
    if o.bubble_min_nodes == 0 {
        return Err(SceneError::invalid("output.bubble_min_nodes", 0, "must be ≥ 1 (default 4)"));
    }
    if o.bubbles && spec.gas.is_none() {
        return Err(SceneError::invalid(
            "output.bubbles",
            "true",
            "bubbles are voids of the gas lattice: they need a [gas] table",
        ));
    }
    if let Some(t) = spec.output.vtk_every {
        positive("output.vtk_every", t)?;
    }
    if let Some(t) = spec.output.checkpoint_every {
        positive("output.checkpoint_every", t)?;
    }
    if o.vtk_compress && o.vtk_format == VtkFormat::Ascii {
        return Err(SceneError::invalid(
            "output.vtk_compress",
            "true",
            "compression applies to binary data: set output.vtk_format = \"base64\" or \"appended\"",
        ));
    }
    if o.frame_overlay != FrameOverlay::None && spec.gas.is_none() {
        return Err(SceneError::invalid(
            "output.frame_overlay",
            format!("\"{}\"", o.frame_overlay),
            "the overlay draws a gas field: it needs a [gas] table (or \"none\")",
        ));
    }
    if let Some(g) = &spec.grains {
        validate_grains(spec, g)?;
    } else if matches!(spec.domain.size[d - 1], Extent::Auto(_)) {
        return Err(SceneError::invalid("domain.size", "\"auto\"", "an auto height needs [grains] with a fraction"));
    }
    Ok(())
}

fn validate_grains(spec: &SceneSpec, g: &GrainsSpec) -> Result<(), SceneError> {
    let d = spec.dim;
    let lmax = max_random_fraction_dyn(d);
    if matches!(spec.domain.size[d - 1], Extent::Auto(_)) && !matches!(g.init, InitKind::Random | InitKind::Settled) {
        return Err(SceneError::invalid(
            "domain.size",
            "\"auto\"",
            "an auto height is set by grains.fraction, which needs init = \"random\" or \"settled\"; give the height",
        ));
    }
    if g.init != InitKind::State {
        if let Some(v) = g.state_gas {
            return Err(SceneError::invalid("grains.state_gas", v, "only used with init = \"state\""));
        }
        if g.state.is_some() {
            return Err(SceneError::invalid("grains.state", "(set)", "only used with init = \"state\""));
        }
    }
    if g.init == InitKind::State {
        if g.state.is_none() {
            return Err(SceneError::missing(
                "grains.state",
                "the run directory (or checkpoint.bin) to start from, relative to the scene file",
            ));
        }
        if g.diameter.is_some() {
            return Err(SceneError::invalid(
                "grains.diameter",
                "(set)",
                "not used with init = \"state\": the state gives every grain",
            ));
        }
        if g.count == Some(0) {
            return Err(SceneError::invalid("grains.count", 0, "must be > 0 (or left out: the state's count)"));
        }
        if g.state_gas == Some(true) && spec.gas.is_none() {
            return Err(SceneError::invalid(
                "grains.state_gas",
                true,
                "the scene has no [gas] table: there is no pressure field to start",
            ));
        }
    } else if g.init != InitKind::Csv {
        let n = g.count.ok_or_else(|| SceneError::missing("grains.count", "the number of grains (an integer > 0)"))?;
        if n == 0 {
            return Err(SceneError::invalid("grains.count", n, "must be > 0"));
        }
        let [a, b] =
            g.diameter.ok_or_else(|| SceneError::missing("grains.diameter", "[min, max] diameters, 0 < min ≤ max"))?;
        if !(a.is_finite() && b.is_finite() && a > 0.0 && a <= b) {
            return Err(SceneError::invalid(
                "grains.diameter",
                format!("[{a}, {b}]"),
                "must be [min, max] with 0 < min ≤ max",
            ));
        }
        for (k, e) in spec.domain.size.iter().enumerate() {
            if let Extent::Length(l) = e {
                if b > *l {
                    return Err(SceneError::invalid(
                        &format!("domain.size[{k}]"),
                        l,
                        format!("the box must be larger than a grain (largest diameter {b})"),
                    ));
                }
            }
        }
    }
    if let Some(f) = g.fraction {
        let allowed = if g.init == InitKind::Random || g.init == InitKind::Settled {
            lmax
        } else {
            return Err(SceneError::invalid("grains.fraction", f, "only used with init = \"random\" or \"settled\""));
        };
        if !(f.is_finite() && f > 0.0 && f <= allowed) {
            return Err(SceneError::invalid(
                "grains.fraction",
                f,
                format!(
                    "must lie in (0, {allowed}]: the densest uniform random mixture grainflow packs in {d}D ({} fraction)",
                    if d == 2 { "area" } else { "volume" }
                ),
            ));
        }
    }
    match g.init {
        InitKind::Random => {
            if g.fraction.is_none() && matches!(spec.domain.size[d - 1], Extent::Auto(_)) {
                return Err(SceneError::missing("grains.fraction", "an \"auto\" box height is set by the fraction"));
            }
        }
        InitKind::Lattice => {
            let s = g
                .spacing
                .ok_or_else(|| SceneError::missing("grains.spacing", "the lattice spacing (> largest diameter)"))?;
            positive("grains.spacing", s)?;
            if let Some([_, b]) = g.diameter {
                if s < b {
                    return Err(SceneError::invalid(
                        "grains.spacing",
                        s,
                        format!("must be ≥ the largest diameter {b} (grains may not overlap)"),
                    ));
                }
            }
        }
        InitKind::Settled => {
            if g.fraction.is_none() && matches!(spec.domain.size[d - 1], Extent::Auto(_)) {
                return Err(SceneError::missing(
                    "grains.fraction",
                    format!("an \"auto\" box height is set by the fraction (at most {lmax})"),
                ));
            }
            if let Some(t) = g.settle_time {
                positive("grains.settle_time", t)?;
            }
        }
        InitKind::State => {}
        InitKind::Csv => {
            if g.csv.is_none() {
                return Err(SceneError::missing("grains.csv", "the path of the CSV file (relative to the scene file)"));
            }
            for (key, set) in [("grains.count", g.count.is_some()), ("grains.diameter", g.diameter.is_some())] {
                if set {
                    return Err(SceneError::invalid(
                        key,
                        "(set)",
                        "not used with init = \"csv\": the CSV gives every grain",
                    ));
                }
            }
        }
    }
    if g.settle_against.is_some() && g.init != InitKind::Settled {
        return Err(SceneError::invalid(
            "grains.settle_against",
            "(set)",
            "only used with init = \"settled\" (allowed: \"floor\", \"top\")",
        ));
    }
    if let Some(h) = g.fill_height {
        positive("grains.fill_height", h)?;
        if let Extent::Length(l) = spec.domain.size[d - 1] {
            if h > l {
                return Err(SceneError::invalid(
                    "grains.fill_height",
                    h,
                    format!("must not exceed the box height {l}"),
                ));
            }
        }
    }
    if let Some(v) = g.speed {
        if !(v.is_finite() && v >= 0.0) {
            return Err(SceneError::invalid("grains.speed", v, "must be a finite number ≥ 0"));
        }
    }
    Ok(())
}

fn max_random_fraction_dyn(d: usize) -> f64 {
    if d == 2 { max_random_fraction::<2>() } else { max_random_fraction::<3>() }
}

/// A list of values as TOML writes it (`[60.0, "auto"]`), for messages.
fn show_list<T: serde::Serialize>(v: &[T]) -> String {
    toml::Value::try_from(v).map(|v| v.to_string()).unwrap_or_else(|_| "(a list)".into())
}
