//! Sizes a scene asks for, bounded before anything is allocated.
//!
//! [`estimate`] computes from the validated scene alone — before a grain, a cell, a node or a
//! pixel exists — how many grains, neighbour-search cells, grid nodes and frame pixels the run
//! will hold and roughly how much memory they take (grains with their collision lists, the
//! pressure lattice with its solver, one frame, one VTK file's text). A size past a hard limit
//! of the code (32-bit grain and node indices, a PNG side) or an estimate above the memory the
//! machine has available (`MemAvailable` of `/proc/meminfo`, or [`FALLBACK_AVAILABLE`] where
//! that cannot be read) is refused with a [`SceneError`] naming the key that sets the size.
//! The per-item byte counts are deliberately generous round numbers: the estimate is meant to
//! catch a scene that cannot fit, not to budget one that can.

use super::SceneError;
use super::spec::{Backend, Extent, InitKind, SceneSpec, Solver};
use std::fmt;

/// Memory assumed available where `/proc/meminfo` cannot be read.
pub const FALLBACK_AVAILABLE: f64 = 4.0 * 1024.0 * 1024.0 * 1024.0;
/// Most grains: identities and contact partners are 32-bit, with the top values reserved.
pub const MAX_GRAINS: f64 = (u32::MAX - 64) as f64;
/// Most grid nodes (32-bit node indices).
pub const MAX_NODES: f64 = (u32::MAX - 1) as f64;
/// Most pixels along a side of a frame.
pub const MAX_FRAME_SIDE: f64 = 32768.0;

/// Bytes per grain: the grain arrays, the collision backend's lists (Verlet pairs, contacts,
/// adjacency; soft-sphere: forces, spins, history) and the initial packing's scratch.
fn bytes_per_grain(dim: usize, soft: bool) -> f64 {
    let base = if dim == 2 { 600.0 } else { 1000.0 };
    if soft { 2.0 * base } else { base }
}
/// Bytes per neighbour-search cell (offsets of two cell lists).
const BYTES_PER_CELL: f64 = 16.0;
/// Bytes per grid node: the fields, the pressure system, the solver's vectors and matrix.
fn bytes_per_node(dim: usize) -> f64 {
    if dim == 2 { 600.0 } else { 900.0 }
}
/// Bytes of VTK text per grain and per node (the `.vtp`/`.vti` is built in memory).
const VTK_BYTES_PER_GRAIN: f64 = 400.0;
const VTK_BYTES_PER_NODE: f64 = 250.0;

/// What a scene needs, estimated before building it.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct MemoryEstimate {
    /// Grains (for a CSV, until it is read: estimated from the file's size).
    pub grains: f64,
    /// Neighbour-search cells (at most one per grain).
    pub cells: f64,
    /// Pressure lattice nodes (0 in a dry scene).
    pub nodes: f64,
    /// Frame width × height in pixels (0 × 0 without frames).
    pub frame: (f64, f64),
    /// Bytes of the grains with their collision lists and of the cells.
    pub grain_bytes: f64,
    /// Bytes of the lattice: fields, the pressure system and its solver (the direct
    /// backend's factor counted 8×).
    pub lattice_bytes: f64,
    /// Bytes of a frame (RGB).
    pub frame_bytes: f64,
    /// Bytes of a VTK file being written (0 without `output.vtk`).
    pub vtk_bytes: f64,
    /// Memory available on this machine, and where the number comes from.
    pub available: f64,
    /// Where `available` comes from (`MemAvailable` in `/proc/meminfo`, or the 4 GiB assumed).
    pub available_source: &'static str,
}

impl MemoryEstimate {
    /// The estimate once the grain count is known (a CSV's, after reading it: the estimate
    /// before was an upper bound from the file's size).
    pub fn with_grains(mut self, spec: &SceneSpec, n: usize) -> Self {
        let (d, soft, n) = (spec.dim, spec.collisions.backend == Backend::SoftSphere, n as f64);
        let cells = self.cells.min(n.max(1.0));
        self.grain_bytes = n * bytes_per_grain(d, soft) + cells * BYTES_PER_CELL;
        if spec.output.vtk {
            self.vtk_bytes = n * VTK_BYTES_PER_GRAIN + self.nodes * VTK_BYTES_PER_NODE;
        }
        (self.grains, self.cells) = (n, cells);
        self
    }

    /// Bytes in all.
    pub fn total(&self) -> f64 {
        self.grain_bytes + self.lattice_bytes + self.frame_bytes + self.vtk_bytes
    }
}

fn mib(b: f64) -> String {
    format!("{:.1} MiB", b / (1024.0 * 1024.0))
}

impl fmt::Display for MemoryEstimate {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "memory (estimate)    = {}", mib(self.total()))?;
        writeln!(
            f,
            "  grains             = {} ({:.0} grains, {:.0} search cells)",
            mib(self.grain_bytes),
            self.grains,
            self.cells
        )?;
        writeln!(f, "  lattice            = {} ({:.0} nodes)", mib(self.lattice_bytes), self.nodes)?;
        writeln!(
            f,
            "  frames             = {} ({:.0} x {:.0} pixels)",
            mib(self.frame_bytes),
            self.frame.0,
            self.frame.1
        )?;
        writeln!(f, "  vtk                = {}", mib(self.vtk_bytes))?;
        writeln!(f, "memory available     = {} ({})", mib(self.available), self.available_source)
    }
}

/// `MemAvailable` from `/proc/meminfo`, in bytes, and where it came from.
pub fn available_memory() -> (f64, &'static str) {
    let kib = std::fs::read_to_string("/proc/meminfo").ok().and_then(|t| {
        t.lines()
            .find_map(|l| l.strip_prefix("MemAvailable:"))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
    });
    match kib {
        Some(k) if k > 0.0 => (k * 1024.0, "MemAvailable in /proc/meminfo"),
        _ => (FALLBACK_AVAILABLE, "assumed: /proc/meminfo unreadable"),
    }
}

fn length(e: &Extent) -> Option<f64> {
    match e {
        Extent::Length(v) => Some(*v),
        Extent::Auto(_) => None,
    }
}

/// Estimate the sizes of a validated `spec` and refuse what cannot be held. `base_dir`
/// resolves a grains CSV (its size bounds the grain count).
pub fn estimate(spec: &SceneSpec, base_dir: &std::path::Path) -> Result<MemoryEstimate, SceneError> {
    estimate_with(spec, base_dir, available_memory())
}

/// [`estimate`] against a given amount of available memory.
pub fn estimate_with(
    spec: &SceneSpec,
    base_dir: &std::path::Path,
    (available, available_source): (f64, &'static str),
) -> Result<MemoryEstimate, SceneError> {
    let d = spec.dim;
    let soft = spec.collisions.backend == Backend::SoftSphere;
    let horizontal: Vec<f64> = spec.domain.size[..d - 1].iter().map(|e| length(e).unwrap_or(1.0)).collect();
    let width: f64 = horizontal.iter().product();
    let (mut grains, mut dmax, mut dmean_measure, mut csv_text) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    if let Some(g) = &spec.grains {
        if g.init == InitKind::State {
            // a grain takes ≥ 60 bytes of a checkpoint (position, velocity, radius, mass, …)
            let p = base_dir.join(g.state.as_deref().unwrap_or_default());
            let file = if p.is_dir() { p.join("checkpoint.bin") } else { p };
            let len = std::fs::metadata(&file).map(|m| m.len() as f64).unwrap_or(0.0);
            grains = g.count.map_or(len / 60.0, |n| n as f64);
            csv_text = len;
        } else if g.init == InitKind::Csv {
            // a grain's line is some 20 bytes ("12.345,6.789,0.25\n"); the text is read whole
            let p = base_dir.join(g.csv.as_deref().unwrap_or_default());
            let len = std::fs::metadata(&p).map(|m| m.len() as f64).unwrap_or(0.0);
            grains = len / 20.0;
            csv_text = len;
        } else {
            grains = g.count.unwrap_or(0) as f64;
            let [a, b] = g.diameter.unwrap_or([0.0, 0.0]);
            dmax = b;
            // mean measure of a diameter uniform in [a, b]
            dmean_measure = if d == 2 {
                std::f64::consts::PI / 4.0 * (a * a + a * b + b * b) / 3.0
            } else {
                std::f64::consts::PI / 6.0 * (a + b) * (a * a + b * b) / 4.0
            };
        }
    }
    if grains > MAX_GRAINS {
        return Err(SceneError::invalid(
            "grains.count",
            grains,
            format!("must be at most {MAX_GRAINS} (32-bit grain indices)"),
        ));
    }
    let height = match length(&spec.domain.size[d - 1]) {
        Some(h) => h,
        None => {
            let f = spec.grains.as_ref().and_then(|g| g.fraction).unwrap_or(0.5);
            (grains * dmean_measure / (f * width)).max(1.0)
        }
    };
    let mut sizes = horizontal.clone();
    sizes.push(height);
    // neighbour search: cells of side ≥ the largest diameter plus the skin
    let cutoff = dmax * (1.0 + spec.collisions.skin.unwrap_or(0.3));
    let cells =
        if cutoff > 0.0 { sizes.iter().map(|l| (l / cutoff).floor().max(1.0)).product::<f64>() } else { grains };
    let nodes = match &spec.gas {
        Some(g) => sizes.iter().map(|l| (l / g.lattice).round() + 1.0).product::<f64>(),
        None => 0.0,
    };
    if nodes > MAX_NODES {
        return Err(SceneError::invalid(
            "gas.lattice",
            spec.gas.as_ref().map_or(0.0, |g| g.lattice),
            format!(
                "the box {} holds {nodes:.3e} grid nodes at this lattice constant, more than {MAX_NODES} (32-bit node indices)",
                show_box(&sizes)
            ),
        ));
    }
    let frame = if spec.output.frames {
        let s = spec.output.pixels_per_length;
        ((sizes[0] * s).ceil().max(1.0), (height * s).ceil().max(1.0))
    } else {
        (0.0, 0.0)
    };
    if frame.0 > MAX_FRAME_SIDE || frame.1 > MAX_FRAME_SIDE {
        return Err(SceneError::invalid(
            "output.pixels_per_length",
            spec.output.pixels_per_length,
            format!(
                "frames of the box {} would be {:.0} × {:.0} pixels; at most {MAX_FRAME_SIDE} per side: use ≤ {:.3}, or frames = false",
                show_box(&sizes),
                frame.0,
                frame.1,
                (MAX_FRAME_SIDE / sizes[0].max(height) * 1000.0).floor() / 1000.0
            ),
        ));
    }
    let e = MemoryEstimate {
        grains,
        cells,
        nodes,
        frame,
        grain_bytes: grains * bytes_per_grain(d, soft) + cells * BYTES_PER_CELL + csv_text,
        lattice_bytes: nodes
            * bytes_per_node(d)
            * if spec.gas.as_ref().is_some_and(|g| g.solver == Solver::Direct) { 8.0 } else { 1.0 },
        frame_bytes: 6.0 * frame.0 * frame.1,
        vtk_bytes: if spec.output.vtk { grains * VTK_BYTES_PER_GRAIN + nodes * VTK_BYTES_PER_NODE } else { 0.0 },
        available,
        available_source,
    };
    if e.total().is_nan() || e.total() > available {
        // name the key behind the largest part
        let parts = [
            (
                e.grain_bytes,
                if e.cells * BYTES_PER_CELL > grains * bytes_per_grain(d, soft) {
                    "domain.size"
                } else {
                    "grains.count"
                },
            ),
            (e.lattice_bytes, "gas.lattice"),
            (e.frame_bytes, "output.pixels_per_length"),
            (e.vtk_bytes, "output.vtk"),
        ];
        let (_, key) = parts.iter().copied().fold((f64::MIN, ""), |a, b| if b.0 > a.0 { b } else { a });
        let value = match key {
            "grains.count" => format!("{grains}"),
            "domain.size" => show_box(&sizes),
            "gas.lattice" => format!("{}", spec.gas.as_ref().map_or(0.0, |g| g.lattice)),
            "output.pixels_per_length" => format!("{}", spec.output.pixels_per_length),
            _ => "true".into(),
        };
        return Err(SceneError::Invalid {
            key: key.into(),
            value,
            allowed: format!(
                "the scene needs about {} of memory, more than the {} available ({}): grains {}, lattice {}, frames {}, vtk {}",
                mib(e.total()),
                mib(available),
                available_source,
                mib(e.grain_bytes),
                mib(e.lattice_bytes),
                mib(e.frame_bytes),
                mib(e.vtk_bytes)
            ),
        });
    }
    Ok(e)
}

fn show_box(sizes: &[f64]) -> String {
    let v: Vec<String> = sizes.iter().map(|l| format!("{l}")).collect();
    format!("[{}]", v.join(", "))
}

/// Most steps a run may take: step counts and times stay exact in `f64` up to 2⁵³.
pub const MAX_STEPS: f64 = 9_007_199_254_740_992.0;
/// Above this many steps a run is legal but likely a mistake (a warning).
pub const MANY_STEPS: f64 = 1e9;
