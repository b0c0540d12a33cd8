//! Bubbles in a fluidized bed, from the grid's solid fraction (paper §III B).
//!
//! A *void* node has an (uncut) solid fraction below `threshold`. Void nodes connected to the
//! top row form the freeboard above the bed; every other connected component (face
//! neighbours) of at least `min_nodes` nodes is a bubble. For each bubble: its measure (area in
//! 2D, volume in 3D, from the node control volumes), centroid, equivalent diameter and aspect
//! ratio (vertical over horizontal r.m.s. extent). [`Tracker`] links bubbles between outputs:
//! each bubble of the earlier output is matched to the nearest bubble of the later one that
//! contains or nearly contains its centroid; a later bubble with two or more predecessors
//! records a coalescence, one with exactly one gives a rise-velocity sample.

use crate::gas::Grid;
use crate::space::{Vector, radius_of_measure};

#[derive(Clone, Debug, PartialEq)]
pub struct Bubble {
    /// Identity, stable between outputs while the bubble is tracked.
    pub id: u64,
    pub measure: f64,
    pub centroid: Vec<f64>,
    pub equivalent_diameter: f64,
    /// Vertical over horizontal r.m.s. extent (1 for a circle).
    pub aspect_ratio: f64,
    pub nodes: usize,
}

/// Find the bubbles in `solid_fraction` (one value per grid node).
pub fn find<const D: usize>(grid: &Grid<D>, solid_fraction: &[f64], threshold: f64, min_nodes: usize) -> Vec<Bubble> {
    let n = grid.len();
    let void: Vec<bool> = solid_fraction.iter().map(|&p| p < threshold).collect();
    let mut label = vec![u32::MAX; n];
    let mut stack = Vec::new();
    let mut flood = |seed: usize, id: u32, label: &mut Vec<u32>, members: &mut Vec<usize>| {
        stack.clear();
        stack.push(seed);
        label[seed] = id;
        while let Some(k) = stack.pop() {
            members.push(k);
            for d in 0..D {
                for up in [false, true] {
                    if let Some(m) = grid.neighbour(k, d, up) {
                        if void[m] && label[m] == u32::MAX {
                            label[m] = id;
                            stack.push(m);
                        }
                    }
                }
            }
        }
    };
    // the freeboard: void connected to the top row
    let mut scratch = Vec::new();
    for k in 0..n {
        if grid.is_top(k) && void[k] && label[k] == u32::MAX {
            flood(k, u32::MAX - 1, &mut label, &mut scratch);
        }
    }
    let mut out = Vec::new();
    let mut members = Vec::new();
    for k in 0..n {
        if void[k] && label[k] == u32::MAX {
            members.clear();
            flood(k, out.len() as u32, &mut label, &mut members);
            if members.len() < min_nodes {
                continue;
            }
            let mut m = 0.0;
            let mut c = Vector::<D>::zeros();
            for &j in &members {
                let w = grid.control_volume(j);
                m += w;
                c += grid.position(j) * w;
            }
            c /= m;
            let mut var = Vector::<D>::zeros();
            for &j in &members {
                let dx = grid.position(j) - c;
                var += dx.component_mul(&dx) * grid.control_volume(j);
            }
            var /= m;
            let horiz = (0..D - 1).map(|d| var[d]).sum::<f64>() / (D - 1) as f64;
            let aspect = if horiz > 0.0 { (var[D - 1] / horiz).sqrt() } else { f64::INFINITY };
            out.push(Bubble {
                id: 0,
                measure: m,
                centroid: c.iter().copied().collect(),
                equivalent_diameter: 2.0 * radius_of_measure::<D>(m),
                aspect_ratio: aspect,
                nodes: members.len(),
            });
        }
    }
    out
}

/// Links bubbles between outputs.
#[derive(Clone, Debug, Default)]
pub struct Tracker {
    previous: Vec<Bubble>,
    t_previous: f64,
    next_id: u64,
    /// Coalescence events counted so far.
    pub coalescences: u64,
    /// Rise-velocity samples `(equivalent diameter, vertical speed)`.
    pub rise_samples: Vec<(f64, f64)>,
}

impl Tracker {
    /// Assign identities to `bubbles` (found at time `t`), count coalescences, sample rise
    /// velocities.
    pub fn update(&mut self, t: f64, bubbles: &mut [Bubble]) {
        let dt = t - self.t_previous;
        let mut preds: Vec<Vec<usize>> = vec![Vec::new(); bubbles.len()];
        for (pi, p) in self.previous.iter().enumerate() {
            let mut best: Option<(usize, f64)> = None;
            for (bi, b) in bubbles.iter().enumerate() {
                let dist2: f64 = p.centroid.iter().zip(&b.centroid).map(|(a, c)| (a - c) * (a - c)).sum();
                let dz = b.centroid[b.centroid.len() - 1] - p.centroid[p.centroid.len() - 1];
                // a bubble moves up (allow a little sinking) by less than its own size plus
                // the distance a fast bubble travels between outputs
                let reach = 0.5 * (p.equivalent_diameter + b.equivalent_diameter) + 2.0 * dt.max(0.0);
                if dz > -0.5 * p.equivalent_diameter && dist2 < reach * reach && best.is_none_or(|(_, d)| dist2 < d) {
                    best = Some((bi, dist2));
                }
            }
            if let Some((bi, _)) = best {
                preds[bi].push(pi);
            }
        }
        for (bi, b) in bubbles.iter_mut().enumerate() {
            match preds[bi].as_slice() {
                [] => {
                    b.id = self.next_id;
                    self.next_id += 1;
                }
                [pi] => {
                    let p = &self.previous[*pi];
                    b.id = p.id;
                    if dt > 0.0 {
                        let dz = b.centroid[b.centroid.len() - 1] - p.centroid[p.centroid.len() - 1];
                        self.rise_samples.push((0.5 * (p.equivalent_diameter + b.equivalent_diameter), dz / dt));
                    }
                }
                many => {
                    // the largest predecessor keeps its identity
                    let keep = many
                        .iter()
                        .max_by(|a, c| self.previous[**a].measure.partial_cmp(&self.previous[**c].measure).unwrap())
                        .unwrap();
                    b.id = self.previous[*keep].id;
                    self.coalescences += many.len() as u64 - 1;
                }
            }
        }
        self.previous = bubbles.to_vec();
        self.t_previous = t;
    }
}

impl crate::persist::Codec for Bubble {
    fn encode(&self, e: &mut crate::persist::Encoder) {
        crate::persist_fields!(save e, self; id, measure, centroid, equivalent_diameter, aspect_ratio, nodes);
    }
    fn decode(d: &mut crate::persist::Decoder<'_>) -> Result<Self, crate::persist::DecodeError> {
        let mut b =
            Bubble { id: 0, measure: 0.0, centroid: Vec::new(), equivalent_diameter: 0.0, aspect_ratio: 0.0, nodes: 0 };
        crate::persist_fields!(load d, b; id, measure, centroid, equivalent_diameter, aspect_ratio, nodes);
        Ok(b)
    }
}

impl crate::persist::Codec for Tracker {
    fn encode(&self, e: &mut crate::persist::Encoder) {
        crate::persist_fields!(save e, self; previous, t_previous, next_id, coalescences, rise_samples);
    }
    fn decode(d: &mut crate::persist::Decoder<'_>) -> Result<Self, crate::persist::DecodeError> {
        let mut t = Self::default();
        crate::persist_fields!(load d, t; previous, t_previous, next_id, coalescences, rise_samples);
        Ok(t)
    }
}
