//! `bubbles.csv` and the bubble statistics of `summary.json` (fluidized beds).
//!
//! `bubbles.csv` has one row per bubble and output: time, identity, measure, equivalent
//! diameter, aspect ratio, centroid, and how the tracker linked it to the previous output
//! (`origin`: `born`, `split`, `tracked`, `merged`, `rejoined`; `predecessors`: 0, 1, or the
//! number of bubbles that merged into it).
//!
//! The statistics are kept per height band of [`BAND_HEIGHT`] lattice constants (the box
//! height split into `round(H / 7 l)` equal bands, at least one): bubbles per output, their
//! mean measure and mean equivalent diameter (each bubble binned by its centroid at every
//! output), and the tracker's events binned by where they happen — births, splits,
//! coalescences and rejoins at the later bubble's centroid, vanished bubbles at the earlier
//! one's.

use crate::diagnostics::bubbles::{self, Band, BubbleStats, Origin};
use crate::sim::Simulation;
use std::io::Write;

/// Height of a statistics band in lattice constants: about two diameters of the bubbles of
/// the 2D fluidized bed (D ≈ 3.7 l), so that a band resolves where bubbles are, not inside one.
pub const BAND_HEIGHT: f64 = 7.0;

/// `bubbles.csv` being written, and the statistics kept for `summary.json`.
pub struct BubbleLog {
    file: std::io::BufWriter<std::fs::File>,
    threshold: f64,
    min_nodes: usize,
    /// The tracker and the sums per height band (what a checkpoint holds).
    stats: BubbleStats,
}

impl BubbleLog {
    /// Create `bubbles.csv` for a `dim`-dimensional run: the centroid columns are named after
    /// the position axes of every other output (`cx, cy` in 2D, `cx, cy, cz` in 3D; the last
    /// one vertical).
    pub fn create(path: &std::path::Path, dim: usize, threshold: f64, min_nodes: usize) -> std::io::Result<Self> {
        let mut file = std::io::BufWriter::new(std::fs::File::create(path)?);
        let centroid = ["cx", "cy", "cz"][..dim.min(3)].join(",");
        writeln!(file, "t,id,measure,equivalent_diameter,aspect_ratio,{centroid},origin,predecessors")?;
        Ok(Self { file, threshold, min_nodes, stats: BubbleStats::default() })
    }

    /// Record the bubbles now; returns (count, mean measure, coalescences so far).
    pub fn record<const D: usize>(&mut self, sim: &Simulation<D>) -> std::io::Result<(usize, f64, u64)> {
        let Some(gas) = &sim.gas else { return Ok((0, 0.0, 0)) };
        let grid = gas.grid();
        let mut found = bubbles::find(grid, &gas.fields().solid_fraction_raw, self.threshold, self.min_nodes);
        let t = sim.time();
        let events = self.stats.tracker.update(grid, sim.gravity, t, &mut found);
        let h = sim.domain.size[D - 1];
        if self.stats.bands.is_empty() {
            let n = ((h / (BAND_HEIGHT * grid.lattice())).round() as usize).max(1);
            self.stats.bands = vec![Band::default(); n];
        }
        let n = self.stats.bands.len();
        let band = |z: f64| ((z.max(0.0) / h * n as f64) as usize).min(n - 1);
        for (b, origin) in found.iter().zip(&events.origin) {
            let cz = b.centroid[D - 1];
            let centroid: Vec<String> = b.centroid.iter().map(|c| format!("{c:.4}")).collect();
            writeln!(
                self.file,
                "{t:.6},{},{:.5},{:.5},{:.4},{},{},{}",
                b.id,
                b.measure,
                b.equivalent_diameter,
                b.aspect_ratio,
                centroid.join(","),
                origin.name(),
                origin.predecessors()
            )?;
            let s = &mut self.stats.bands[band(cz)];
            s.bubbles += 1;
            s.measure += b.measure;
            s.diameter += b.equivalent_diameter;
            match origin {
                Origin::Born => s.births += 1,
                Origin::Split => s.splits += 1,
                Origin::Tracked => {}
                Origin::Merged { coalescences: 0, .. } => s.rejoins += 1,
                Origin::Merged { coalescences, .. } => s.coalescences += *coalescences as u64,
            }
        }
        for &z in &events.vanished {
            self.stats.bands[band(z)].vanished += 1;
        }
        self.stats.outputs += 1;
        let mean =
            if found.is_empty() { 0.0 } else { found.iter().map(|b| b.measure).sum::<f64>() / found.len() as f64 };
        Ok((found.len(), mean, self.stats.tracker.coalescences))
    }

    /// Reopen `path` for a resumed run: cut it to `len` bytes (what the checkpoint saw) and
    /// append from there.
    pub fn reopen(path: &std::path::Path, len: u64, threshold: f64, min_nodes: usize) -> std::io::Result<Self> {
        let f = std::fs::OpenOptions::new().write(true).open(path)?;
        f.set_len(len)?;
        let mut f = f;
        std::io::Seek::seek(&mut f, std::io::SeekFrom::End(0))?;
        Ok(Self { file: std::io::BufWriter::new(f), threshold, min_nodes, stats: BubbleStats::default() })
    }

    /// Flush and return the file length (for a checkpoint).
    pub fn flushed_len(&mut self) -> std::io::Result<u64> {
        self.file.flush()?;
        Ok(self.file.get_ref().metadata()?.len())
    }

    /// Checkpoint: tracker, band sums, output count ([`BubbleStats`]).
    pub(crate) fn save_state(&self, e: &mut crate::persist::Encoder) {
        crate::persist::Codec::encode(&self.stats, e);
    }

    pub(crate) fn load_state(
        &mut self,
        d: &mut crate::persist::Decoder<'_>,
    ) -> Result<(), crate::persist::DecodeError> {
        self.stats = d.get()?;
        Ok(())
    }

    /// Flush `bubbles.csv`.
    pub fn finish(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }

    /// Statistics for `summary.json`.
    pub fn summary(&self, height: f64) -> serde_json::Value {
        let n = self.stats.bands.len().max(1);
        let outputs = self.stats.outputs.max(1) as f64;
        let bands: Vec<serde_json::Value> = self
            .stats
            .bands
            .iter()
            .enumerate()
            .map(|(i, b)| {
                let per = |x: f64| if b.bubbles > 0 { x / b.bubbles as f64 } else { 0.0 };
                serde_json::json!({
                    "height_from": height * i as f64 / n as f64,
                    "height_to": height * (i + 1) as f64 / n as f64,
                    "bubbles_per_output": b.bubbles as f64 / outputs,
                    "mean_measure": per(b.measure),
                    "mean_equivalent_diameter": per(b.diameter),
                    "births": b.births,
                    "splits": b.splits,
                    "coalescences": b.coalescences,
                    "rejoins": b.rejoins,
                    "vanished": b.vanished,
                })
            })
            .collect();
        let t = &self.stats.tracker;
        let rise: Vec<f64> = t.rise_samples.iter().map(|s| s.1).collect();
        let mean_d = t.rise_samples.iter().map(|s| s.0).sum::<f64>() / rise.len().max(1) as f64;
        serde_json::json!({
            "threshold": self.threshold,
            "min_nodes": self.min_nodes,
            "outputs": self.stats.outputs,
            "coalescences": t.coalescences,
            "rejoins": t.rejoins,
            "births": t.births,
            "splits": t.splits,
            "vanished": t.vanished,
            "rise_samples": rise.len(),
            "mean_rise_velocity": rise.iter().sum::<f64>() / rise.len().max(1) as f64,
            "mean_equivalent_diameter_of_samples": mean_d,
            "by_height": bands,
        })
    }
}
