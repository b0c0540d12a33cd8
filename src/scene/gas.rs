//! The `[gas]` table → [`GasConfig`], validated with messages naming
//! the key, the value and what is allowed.

use super::SceneError;
use super::spec::{self, GasSpec, PreconditionerKind, Region, SceneSpec, Solver, SourceSpec, Top};
use crate::gas::pressure::Preconditioner;
use crate::gas::{FaceMean, GasConfig, GasFlux, NodeRegion, SolverConfig, Source, TopBoundary, WallDeposit};

/// Names of the pressure backends compiled into this binary.
pub fn compiled_pressure_backends() -> Vec<&'static str> {
    let mut v = vec!["explicit"];
    if cfg!(feature = "implicit-cg") {
        v.push("implicit");
    }
    if cfg!(feature = "direct") {
        v.push("direct");
    }
    v
}

/// The Péclet number: `gas.peclet`, or derived from `[units]`.
pub fn peclet(spec: &SceneSpec, g: &GasSpec) -> Result<f64, SceneError> {
    match (&spec.units, g.peclet) {
        (Some(_), Some(pe)) => {
            Err(SceneError::invalid("gas.peclet", pe, "leave it out when [units] is given: Pe follows from the units"))
        }
        (Some(u), None) => Ok(super::units::scales(u)?.peclet),
        (None, Some(pe)) => {
            if !(pe.is_finite() && pe > 0.0) {
                return Err(SceneError::invalid("gas.peclet", pe, "must be a finite number > 0 (the paper uses 2e-4)"));
            }
            Ok(pe)
        }
        (None, None) => Err(SceneError::missing(
            "gas.peclet",
            "the Péclet number Pe = ρ g l / P0 (the paper uses 2e-4), or a [units] table",
        )),
    }
}

/// Check every key of `[gas]` (and its sources) against what is allowed.
pub fn validate(spec: &SceneSpec, g: &GasSpec) -> Result<(), SceneError> {
    peclet(spec, g)?;
    let cap = GasConfig::default().phi_s_max;
    if !(g.phi_min > 0.0 && g.phi_min <= cap) {
        return Err(SceneError::invalid(
            "gas.phi_min",
            g.phi_min,
            format!("must lie in (0, {cap}]: the cut solid fraction is capped at {cap} (the paper uses 0.25)"),
        ));
    }
    if !(g.lattice.is_finite() && g.lattice > 0.0) {
        return Err(SceneError::invalid("gas.lattice", g.lattice, "must be a finite number > 0"));
    }
    let feature = if g.solver == Solver::Implicit { "implicit-cg" } else { "direct" };
    SceneError::require_compiled("gas.solver", g.solver.as_str(), feature, &compiled_pressure_backends())?;
    if !(0.5..=1.0).contains(&g.theta) {
        return Err(SceneError::invalid(
            "gas.theta",
            g.theta,
            "must lie in [0.5, 1] (1: backward Euler, 0.5: Crank–Nicolson)",
        ));
    }
    if !(g.tolerance > 0.0 && g.tolerance < 1.0) {
        return Err(SceneError::invalid("gas.tolerance", g.tolerance, "must lie in (0, 1)"));
    }
    if g.block_nodes == 0 {
        return Err(SceneError::invalid("gas.block_nodes", 0, "must be ≥ 1"));
    }
    if g.max_iterations == Some(0) {
        return Err(SceneError::invalid("gas.max_iterations", 0, "must be ≥ 1"));
    }
    for (what, list) in [("injection", &g.injection), ("removal", &g.removal)] {
        for (i, s) in list.iter().enumerate() {
            source(spec, what, i, s)?;
        }
    }
    Ok(())
}

fn source(spec: &SceneSpec, what: &str, i: usize, s: &SourceSpec) -> Result<Source, SceneError> {
    let key = |k: &str| format!("gas.{what}[{i}].{k}");
    let region = match s.region {
        Region::Bottom => NodeRegion::BottomRow,
        Region::Top => NodeRegion::TopRow,
        Region::Box => {
            let lo =
                s.lo.clone().ok_or_else(|| SceneError::missing(&key("lo"), "lowest node index per axis of the box"))?;
            let hi =
                s.hi.clone()
                    .ok_or_else(|| SceneError::missing(&key("hi"), "one past the highest node index per axis"))?;
            if lo.len() != spec.dim || hi.len() != spec.dim || lo.iter().zip(&hi).any(|(a, b)| a >= b) {
                return Err(SceneError::invalid(
                    &key("lo"),
                    format!("{lo:?}..{hi:?}"),
                    format!("needs {} indices per corner with lo < hi", spec.dim),
                ));
            }
            if let Some(n) = node_counts(spec) {
                if hi.iter().zip(&n).any(|(h, n)| h > n) {
                    return Err(SceneError::invalid(
                        &key("hi"),
                        format!("{hi:?}"),
                        format!("must be at most the node counts {n:?} (one past the highest node index per axis)"),
                    ));
                }
            }
            NodeRegion::Box { lo, hi }
        }
    };
    let end = s.end.unwrap_or(spec.run.duration);
    if !(s.start.is_finite() && s.start >= 0.0) {
        return Err(SceneError::invalid(&key("start"), s.start, "must be a finite time ≥ 0"));
    }
    if !(end.is_finite() && end > s.start) {
        return Err(SceneError::invalid(&key("end"), end, format!("must exceed start = {}", s.start)));
    }
    let rate = match (s.rate, s.volume) {
        (Some(r), None) => r,
        (None, Some(v)) => v / (end - s.start),
        _ => {
            return Err(SceneError::missing(
                &key("rate"),
                "exactly one of `rate` (volume at P0 per unit time) or `volume` (total over start..end)",
            ));
        }
    };
    if !(rate.is_finite() && rate >= 0.0) {
        return Err(SceneError::invalid(&key("rate"), rate, "must be a finite number ≥ 0"));
    }
    Ok(Source { region, rate, t_start: s.start, t_end: end })
}

/// The gas configuration of `[gas]`, validated: Pe (given or from `[units]`), the solver,
/// the sources as rates over their interval, the boundaries and the halo at walls.
pub fn config(spec: &SceneSpec, g: &GasSpec) -> Result<GasConfig, SceneError> {
    validate(spec, g)?;
    let solver = match g.solver {
        Solver::Explicit => SolverConfig::Explicit { max_substeps: g.max_iterations.unwrap_or(100_000) },
        Solver::Direct => SolverConfig::Direct { theta: g.theta },
        Solver::Implicit => {
            let mut s = SolverConfig::implicit(g.theta, g.tolerance);
            if let SolverConfig::Implicit { max_iterations, preconditioner, .. } = &mut s {
                if let Some(m) = g.max_iterations {
                    *max_iterations = m;
                }
                *preconditioner = match g.preconditioner {
                    PreconditionerKind::Mic0 => Preconditioner::Mic0,
                    PreconditionerKind::BlockMic0 => Preconditioner::BlockMic0,
                    PreconditionerKind::Ic0 => Preconditioner::Ic0,
                    PreconditionerKind::Jacobi => Preconditioner::Jacobi,
                };
            }
            s
        }
    };
    let collect = |what: &str, list: &[SourceSpec]| -> Result<Vec<Source>, SceneError> {
        list.iter().enumerate().map(|(i, s)| source(spec, what, i, s)).collect()
    };
    Ok(GasConfig {
        peclet: peclet(spec, g)?,
        phi_min: g.phi_min,
        lattice: g.lattice,
        top: match g.top {
            Top::Open => TopBoundary::Open,
            Top::Closed => TopBoundary::Closed,
        },
        solver,
        injection: collect("injection", &g.injection)?,
        removal: collect("removal", &g.removal)?,
        face_mean: match g.face_mean {
            spec::FaceMean::Harmonic => FaceMean::Harmonic,
            spec::FaceMean::Arithmetic => FaceMean::Arithmetic,
        },
        wall_deposit: match g.wall_deposit {
            spec::WallDeposit::Pooled => WallDeposit::Pooled,
            spec::WallDeposit::Accessible => WallDeposit::Accessible,
            spec::WallDeposit::Plain => WallDeposit::Plain,
        },
        flux: match g.flux {
            spec::Flux::Model => GasFlux::Model,
            spec::Flux::Eq18 => GasFlux::Eq18,
        },
        block_nodes: g.block_nodes,
        parallel_min_nodes: g.parallel_min_nodes,
        ..GasConfig::default()
    })
}

/// Nodes per axis of the scene's grid, if every box length is given.
fn node_counts(spec: &SceneSpec) -> Option<Vec<usize>> {
    let l = spec.gas.as_ref()?.lattice;
    let periodic = |k: usize| spec.domain.periodic.get(k).copied().unwrap_or(false);
    spec.domain
        .size
        .iter()
        .enumerate()
        .map(|(k, e)| match e {
            super::spec::Extent::Length(v) => {
                let n = (v / l).round() as usize;
                Some(if periodic(k) { n } else { n + 1 })
            }
            super::spec::Extent::Auto(_) => None,
        })
        .collect()
}

/// A [`GasError`](crate::gas::GasError) from building the gas, as a refusal naming the scene key
/// behind it.
pub fn refusal(spec: &SceneSpec, g: &GasSpec, e: crate::gas::GasError) -> SceneError {
    use crate::gas::GasError as E;
    let reason = e.to_string();
    match e {
        E::LatticeMismatch { axis, length, .. } => SceneError::invalid(
            &format!("domain.size[{axis}]"),
            length,
            format!("{reason}: with gas, every box length must be a whole number of gas.lattice = {}", g.lattice),
        ),
        E::PeriodicTooShort { .. } => SceneError::invalid("domain.periodic", "true", reason),
        E::BadRegion(_) | E::BadSource { .. } => SceneError::invalid(
            "gas.injection / gas.removal",
            "(a box region)",
            format!("{reason} (lo, hi are node indices)"),
        ),
        E::InvalidParameter { name, value, .. } => SceneError::invalid(&format!("gas.{name}"), value, reason),
        _ => SceneError::invalid("gas", "(table)", format!("{reason} (dim {})", spec.dim)),
    }
}

/// Largest speed the grains reach in the gas: the Darcy settling speed at the cutoff,
/// `(1 − φmin)³/φmin` (U0 units), plus the superficial speed of the injected gas.
pub fn characteristic_speed(g: &GasSpec, cross_section: f64) -> f64 {
    let (settle, inj) = characteristic_parts(g, cross_section);
    settle + inj
}

/// The two parts of [`characteristic_speed`]: `(settling speed at the cutoff, injected gas's
/// superficial speed)`.
pub fn characteristic_parts(g: &GasSpec, cross_section: f64) -> (f64, f64) {
    let settle = (1.0 - g.phi_min).powi(3) / g.phi_min;
    let inj: f64 = g
        .injection
        .iter()
        .map(|s| {
            s.rate.unwrap_or_else(|| s.volume.unwrap_or(0.0) / (s.end.unwrap_or(f64::INFINITY) - s.start).max(1e-300))
        })
        .sum::<f64>()
        / cross_section;
    (settle, inj)
}
