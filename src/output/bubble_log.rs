//! `bubbles.csv` and the bubble statistics of `summary.json` (fluidized beds).

use crate::diagnostics::bubbles::{self, Tracker};
use crate::sim::Simulation;
use std::io::Write;

/// Height bands for the bubble statistics (fractions of the box height).
const BANDS: usize = 4;

pub struct BubbleLog {
    file: std::io::BufWriter<std::fs::File>,
    tracker: Tracker,
    threshold: f64,
    min_nodes: usize,
    /// Per height band: (bubble count summed over outputs, summed measure).
    bands: [(u64, f64); BANDS],
    outputs: u64,
}

impl BubbleLog {
    pub fn create(path: &std::path::Path, threshold: f64, min_nodes: usize) -> std::io::Result<Self> {
        let mut file = std::io::BufWriter::new(std::fs::File::create(path)?);
        writeln!(file, "t,id,measure,equivalent_diameter,aspect_ratio,cx,cz")?;
        Ok(Self { file, tracker: Tracker::default(), threshold, min_nodes, bands: [(0, 0.0); BANDS], outputs: 0 })
    }

    /// Record the bubbles now; returns (count, mean measure, coalescences so far).
    pub fn record<const D: usize>(&mut self, sim: &Simulation<D>) -> std::io::Result<(usize, f64, u64)> {
        let Some(gas) = &sim.gas else { return Ok((0, 0.0, 0)) };
        let mut found = bubbles::find(gas.grid(), &gas.fields().solid_fraction_raw, self.threshold, self.min_nodes);
        let t = sim.time();
        self.tracker.update(t, &mut found);
        let h = sim.domain.size[D - 1];
        for b in &found {
            let cz = b.centroid[D - 1];
            writeln!(
                self.file,
                "{t:.6},{},{:.5},{:.5},{:.4},{:.4},{:.4}",
                b.id, b.measure, b.equivalent_diameter, b.aspect_ratio, b.centroid[0], cz
            )?;
            let band = ((cz / h * BANDS as f64) as usize).min(BANDS - 1);
            self.bands[band].0 += 1;
            self.bands[band].1 += b.measure;
        }
        self.outputs += 1;
        let mean =
            if found.is_empty() { 0.0 } else { found.iter().map(|b| b.measure).sum::<f64>() / found.len() as f64 };
        Ok((found.len(), mean, self.tracker.coalescences))
    }

    /// Reopen `path` for a resumed run: cut it to `len` bytes (what the checkpoint saw) and
    /// append from there.
    pub fn reopen(path: &std::path::Path, len: u64, threshold: f64, min_nodes: usize) -> std::io::Result<Self> {
        let f = std::fs::OpenOptions::new().write(true).open(path)?;
        f.set_len(len)?;
        let mut f = f;
        std::io::Seek::seek(&mut f, std::io::SeekFrom::End(0))?;
        Ok(Self {
            file: std::io::BufWriter::new(f),
            tracker: Tracker::default(),
            threshold,
            min_nodes,
            bands: [(0, 0.0); BANDS],
            outputs: 0,
        })
    }

    /// Flush and return the file length (for a checkpoint).
    pub fn flushed_len(&mut self) -> std::io::Result<u64> {
        self.file.flush()?;
        Ok(self.file.get_ref().metadata()?.len())
    }

    /// Checkpoint: tracker, band sums, output count.
    pub fn save_state(&self, e: &mut crate::persist::Encoder) {
        crate::persist_fields!(save e, self; tracker, bands, outputs);
    }

    pub fn load_state(&mut self, d: &mut crate::persist::Decoder<'_>) -> Result<(), crate::persist::DecodeError> {
        crate::persist_fields!(load d, self; tracker, bands, outputs);
        Ok(())
    }

    pub fn finish(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }

    /// Statistics for `summary.json`.
    pub fn summary(&self, height: f64) -> serde_json::Value {
        let bands: Vec<serde_json::Value> = self
            .bands
            .iter()
            .enumerate()
            .map(|(i, &(n, m))| {
                serde_json::json!({
                    "z_from": height * i as f64 / BANDS as f64,
                    "z_to": height * (i + 1) as f64 / BANDS as f64,
                    "bubbles_per_output": n as f64 / self.outputs.max(1) as f64,
                    "mean_measure": if n > 0 { m / n as f64 } else { 0.0 },
                })
            })
            .collect();
        let rise: Vec<f64> = self.tracker.rise_samples.iter().map(|s| s.1).collect();
        let mean_d = self.tracker.rise_samples.iter().map(|s| s.0).sum::<f64>() / rise.len().max(1) as f64;
        serde_json::json!({
            "coalescences": self.tracker.coalescences,
            "rise_samples": rise.len(),
            "mean_rise_velocity": rise.iter().sum::<f64>() / rise.len().max(1) as f64,
            "mean_equivalent_diameter_of_samples": mean_d,
            "by_height": bands,
        })
    }
}
