//! Bubbles in a fluidized bed, from the grid's solid fraction (paper §III B).
//!
//! A *void* node has an (uncut) solid fraction below `threshold`. Void nodes connected to the
//! top row form the freeboard above the bed; every other connected component (face
//! neighbours) of at least `min_nodes` nodes is a bubble. For each bubble: its nodes, its
//! measure (area in 2D, volume in 3D, from the node control volumes), centroid, equivalent
//! diameter and aspect ratio (vertical over horizontal r.m.s. extent).
//!
//! ## Tracking rule
//!
//! [`Tracker`] links the bubbles of consecutive outputs by **node overlap**. Each earlier
//! bubble `p` (equivalent diameter `D_p`) is swept upward through its expected rise: its node
//! set is taken together with copies shifted up by `1, …, S` nodes, where
//! `S = ⌈c_D √(g D_p) Δt / l⌉` (`U = c_D √(g D)` is the rise speed of an isolated bubble,
//! `c_2 = 0.5` for plane bubbles in 2D, `c_3 = 0.711` in 3D; `g = 0` gives `S = 0`, plain
//! overlap). The later bubble that shares the most nodes with this swept set is `p`'s
//! *successor* (a tie goes to the nearer centroid); `p` has none if the swept set touches no
//! later bubble. Then, for each later bubble `b`:
//!
//! - two or more predecessors: they merged, and `b` keeps the identity of its largest
//!   predecessor (of equal ones, the older). Every bubble belongs to a *family*: the bubble it was born as, passed on to
//!   the parts that split off it. A merger of predecessors from `f` different families counts
//!   `f − 1` **coalescences**; predecessors of one family merging again (a split healed, as a
//!   void flickers across the threshold along a thin neck) are a **rejoin**, not a
//!   coalescence;
//! - exactly one: `b` keeps that identity and gives a rise-velocity sample
//!   `(mean equivalent diameter, Δz/Δt)` of the centroid;
//! - none, but it shares nodes with the swept set of an earlier bubble whose successor is
//!   another bubble: a **split** (a part broken off), with a new identity and the family of
//!   the earlier bubble it shares the most nodes with;
//! - none at all: a **birth**, with a new identity.
//!
//! An earlier bubble without a successor has **vanished** (its void refilled above the
//! threshold, or it left through the bed surface into the freeboard). A split therefore never
//! counts as a coalescence, a bubble that refills beside another is no coalescence, and a
//! merger is found as long as every predecessor still overlaps (after the sweep) the bubble it
//! merged into — true whenever the outputs are closer than the time a bubble takes to rise
//! through its own height, `Δt ≪ D / U ≈ 2 √(D/g)` (≈ 4 τ for D = 4 l at g = 1).

use crate::gas::Grid;
use crate::space::{Vector, radius_of_measure};

/// A void of the bed: a connected set of nodes whose solid fraction lies under the threshold.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Bubble {
    /// Identity, stable between outputs while the bubble is tracked.
    pub id: u64,
    /// Its measure (area in 2D, volume in 3D): the control volumes of its nodes.
    pub measure: f64,
    /// Its centroid (one coordinate per axis, the last vertical).
    pub centroid: Vec<f64>,
    /// The diameter of the disc (sphere) of the same measure.
    pub equivalent_diameter: f64,
    /// Vertical over horizontal r.m.s. extent (1 for a circle).
    pub aspect_ratio: f64,
    /// Its nodes, counted.
    pub nodes: usize,
    /// The bubble's grid nodes (linear indices, ascending).
    pub members: Vec<usize>,
    /// The identity of the bubble this one was born as or split off from (set by the tracker).
    pub family: u64,
}

/// The coefficient `c_D` of the isolated-bubble rise speed `U = c_D √(g D)`: 0.5 for plane
/// (2D) bubbles (Davies–Taylor, as used for 2D beds), 0.711 in 3D (Davidson–Harrison).
pub const fn rise_coefficient(dim: usize) -> f64 {
    if dim == 2 { 0.5 } else { 0.711 }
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
            members.sort_unstable();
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
                members: members.clone(),
                family: 0,
            });
        }
    }
    out
}

/// How a bubble of the later output came about (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Origin {
    /// New: it overlaps no bubble of the earlier output.
    Born,
    /// One of several parts of one earlier bubble.
    Split,
    /// The continuation of one earlier bubble.
    Tracked,
    /// A merger of `predecessors` earlier bubbles counting `coalescences` coalescences (the
    /// number of families merged, less one; 0: a rejoin).
    Merged {
        /// Earlier bubbles it overlaps.
        predecessors: usize,
        /// Families merged, less one.
        coalescences: usize,
    },
}

impl Origin {
    /// Its word in `bubbles.csv` (`born`, `split`, `tracked`, `merged`, `rejoined`).
    pub fn name(self) -> &'static str {
        match self {
            Origin::Born => "born",
            Origin::Split => "split",
            Origin::Tracked => "tracked",
            Origin::Merged { coalescences: 0, .. } => "rejoined",
            Origin::Merged { .. } => "merged",
        }
    }

    /// Earlier bubbles linked to this one.
    pub fn predecessors(self) -> usize {
        match self {
            Origin::Born | Origin::Split => 0,
            Origin::Tracked => 1,
            Origin::Merged { predecessors, .. } => predecessors,
        }
    }
}

/// What one [`Tracker::update`] found.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Events {
    /// Per later bubble, in order.
    pub origin: Vec<Origin>,
    /// Centroid heights of the earlier bubbles that vanished.
    pub vanished: Vec<f64>,
}

/// Links bubbles between outputs (the rule is in the module doc).
#[derive(Clone, Debug, Default)]
pub struct Tracker {
    previous: Vec<Bubble>,
    t_previous: f64,
    next_id: u64,
    /// Coalescence events counted so far (a merger of `f` families counts `f − 1`).
    pub coalescences: u64,
    /// Mergers of bubbles of one family (a split healed).
    pub rejoins: u64,
    /// Bubbles that appeared without any earlier bubble overlapping them.
    pub births: u64,
    /// Bubbles broken off an earlier bubble that lives on in another.
    pub splits: u64,
    /// Earlier bubbles that no later bubble overlaps (refilled, or escaped at the surface).
    pub vanished: u64,
    /// Rise-velocity samples `(equivalent diameter, vertical speed)`.
    pub rise_samples: Vec<(f64, f64)>,
}

impl Tracker {
    /// Assign identities to `bubbles` (found on `grid` at time `t`, under gravity `g`), count
    /// coalescences, splits, births and vanished bubbles, sample rise velocities.
    pub fn update<const D: usize>(&mut self, grid: &Grid<D>, g: f64, t: f64, bubbles: &mut [Bubble]) -> Events {
        let dt = (t - self.t_previous).max(0.0);
        let z = D - 1;
        let (stride, rows) = (grid.stride(z), grid.nodes()[z]);
        // owner of each node among the later bubbles
        let mut owner = vec![u32::MAX; grid.len()];
        for (bi, b) in bubbles.iter().enumerate() {
            for &k in &b.members {
                owner[k] = bi as u32;
            }
        }
        let mut stamp = vec![u32::MAX; grid.len()];
        let mut preds: Vec<Vec<usize>> = vec![Vec::new(); bubbles.len()];
        // per later bubble: the earlier bubble sharing the most nodes with it (for splits)
        let mut touched: Vec<Option<(usize, usize)>> = vec![None; bubbles.len()];
        let mut events = Events::default();
        for (pi, p) in self.previous.iter().enumerate() {
            let rise = rise_coefficient(D) * (g.max(0.0) * p.equivalent_diameter).sqrt() * dt;
            let sweep = (rise / grid.lattice()).ceil() as usize;
            let mut overlap: Vec<(usize, usize)> = Vec::new();
            for &k in &p.members {
                let row = grid.coord(k, z);
                for s in 0..=sweep.min(rows - 1 - row) {
                    let m = k + s * stride;
                    if stamp[m] == pi as u32 {
                        continue;
                    }
                    stamp[m] = pi as u32;
                    if owner[m] != u32::MAX {
                        let bi = owner[m] as usize;
                        match overlap.iter_mut().find(|e| e.0 == bi) {
                            Some(e) => e.1 += 1,
                            None => overlap.push((bi, 1)),
                        }
                    }
                }
            }
            let dist2 = |bi: usize| -> f64 {
                p.centroid.iter().zip(&bubbles[bi].centroid).map(|(a, c)| (a - c) * (a - c)).sum()
            };
            let mut best: Option<(usize, usize)> = None;
            for &(bi, n) in &overlap {
                if touched[bi].is_none_or(|(_, m)| n > m) {
                    touched[bi] = Some((pi, n));
                }
                best = match best {
                    Some((bj, nj)) if nj > n || (nj == n && dist2(bj) <= dist2(bi)) => Some((bj, nj)),
                    _ => Some((bi, n)),
                };
            }
            match best {
                Some((bi, _)) => preds[bi].push(pi),
                None => {
                    self.vanished += 1;
                    events.vanished.push(p.centroid[z]);
                }
            }
        }
        for (bi, b) in bubbles.iter_mut().enumerate() {
            let origin = match preds[bi].as_slice() {
                [] => {
                    b.id = self.next_id;
                    self.next_id += 1;
                    if let Some((pi, _)) = touched[bi] {
                        self.splits += 1;
                        b.family = self.previous[pi].family;
                        Origin::Split
                    } else {
                        self.births += 1;
                        b.family = b.id;
                        Origin::Born
                    }
                }
                [pi] => {
                    let p = &self.previous[*pi];
                    b.id = p.id;
                    b.family = p.family;
                    if dt > 0.0 {
                        let dz = b.centroid[z] - p.centroid[z];
                        self.rise_samples.push((0.5 * (p.equivalent_diameter + b.equivalent_diameter), dz / dt));
                    }
                    Origin::Tracked
                }
                many => {
                    // the largest predecessor keeps its identity (equal sizes: the older one)
                    let keep = many
                        .iter()
                        .map(|&pi| &self.previous[pi])
                        .max_by(|a, c| a.measure.total_cmp(&c.measure).then(c.id.cmp(&a.id)))
                        .unwrap();
                    (b.id, b.family) = (keep.id, keep.family);
                    let mut families: Vec<u64> = many.iter().map(|&pi| self.previous[pi].family).collect();
                    families.sort_unstable();
                    families.dedup();
                    let coalescences = families.len() - 1;
                    self.coalescences += coalescences as u64;
                    self.rejoins += (coalescences == 0) as u64;
                    Origin::Merged { predecessors: many.len(), coalescences }
                }
            };
            events.origin.push(origin);
        }
        self.previous = bubbles.to_vec();
        self.t_previous = t;
        events
    }
}

impl Bubble {
    crate::persist::persisted!(id, measure, centroid, equivalent_diameter, aspect_ratio, nodes, members, family);
}
crate::persist::codec_by_fields!(Bubble);

impl Tracker {
    crate::persist::persisted!(
        previous,
        t_previous,
        next_id,
        coalescences,
        rejoins,
        births,
        splits,
        vanished,
        rise_samples
    );
}

impl crate::persist::Codec for Tracker {
    fn encode(&self, e: &mut crate::persist::Encoder) {
        self.save_fields(e);
    }
    fn decode(d: &mut crate::persist::Decoder<'_>) -> Result<Self, crate::persist::DecodeError> {
        let mut t = Self::default();
        t.load_fields(d)?;
        // node sets index the scene's grid (see `crate::persist`)
        let nodes = d.nodes("the bubble tracker")?;
        for b in &t.previous {
            crate::persist::check_indices("a tracked bubble's nodes", &b.members, nodes)?;
            if b.members.windows(2).any(|w| w[0] >= w[1]) {
                return Err(crate::persist::DecodeError::Value {
                    what: "a tracked bubble's nodes",
                    reason: "not ascending".into(),
                });
            }
        }
        if t.next_id == u64::MAX {
            return Err(crate::persist::DecodeError::Value {
                what: "the bubble tracker",
                reason: "identities exhausted".into(),
            });
        }
        Ok(t)
    }
}

/// Sums over the outputs for one height band (the statistics `output::bubble_log` writes).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Band {
    /// Bubbles whose centroid lay in the band, summed over the outputs.
    pub bubbles: u64,
    /// Their measure (area in 2D, volume in 3D), summed.
    pub measure: f64,
    /// Their equivalent diameter, summed.
    pub diameter: f64,
    /// Bubbles born in the band.
    pub births: u64,
    /// Splits in the band.
    pub splits: u64,
    /// Coalescences in the band.
    pub coalescences: u64,
    /// Rejoins (a bubble merging with a part of itself) in the band.
    pub rejoins: u64,
    /// Bubbles that vanished from the band.
    pub vanished: u64,
}

impl Band {
    crate::persist::persisted!(bubbles, measure, diameter, births, splits, coalescences, rejoins, vanished);
}
crate::persist::codec_by_fields!(Band);

/// What the bubble log carries from output to output (and in checkpoints): the tracker, the
/// sums per height band, the outputs recorded.
#[derive(Clone, Debug, Default)]
pub struct BubbleStats {
    /// The tracker linking the bubbles of successive outputs.
    pub tracker: Tracker,
    /// Per height band (sized at the first record, from the box height and lattice).
    pub bands: Vec<Band>,
    /// Outputs recorded.
    pub outputs: u64,
}

impl BubbleStats {
    crate::persist::persisted!(tracker, bands, outputs);
}
crate::persist::codec_by_fields!(BubbleStats);
