//! Migration and ghosts across the faces of the ranks' boxes ([`RankGrid`]; slabs are the grid
//! cut along the vertical only).
//!
//! Which box a grain is in is read off its **key point** (a [`Key`]): its centre for the
//! collisions ([`centre`]), its halo point (eq. 13) when the ranks own the lattice cells that
//! grains deposit into — the key must be the one the computation that is distributed uses, or a
//! grain near a face is owned by one rank and deposited by another.
//!
//! A rank's grains ([`Local`]) are its owned grains, in ascending global id, followed by its
//! ghosts: copies of other ranks' grains within the interaction range of its box. Both
//! exchanges run the cut axes in turn, one [`Comm::shift_along`] each (`docs/model.md` §16,
//! "Boxes"): a migrant travels one box per axis towards its new owner, and a ghost received
//! along one axis is passed on along the next, so the corner ghosts come through the face
//! neighbours. The ghosts are in the order of the axes, along each those from below then those
//! from above, each in the order its sender held them.

use super::{Comm, CommError, RankGrid, record};
use crate::grains::{Grains, PermuteWork};
use crate::space::Vector;

/// The key point of grain slot `i`: where the boxes look for it.
pub trait Key<const D: usize>: Fn(&Grains<D>, usize) -> Vector<D> {}
impl<const D: usize, F: Fn(&Grains<D>, usize) -> Vector<D>> Key<D> for F {}

/// A grain's centre.
pub fn centre<const D: usize>(g: &Grains<D>, i: usize) -> Vector<D> {
    g.pos[i]
}

/// A rank's grains: `grains[..owned]` its own, the rest ghosts.
#[derive(Clone, Debug, Default)]
pub struct Local<const D: usize> {
    /// Owned grains (ascending id), then ghosts.
    pub grains: Grains<D>,
    /// Number of owned grains.
    pub owned: usize,
}

/// The ghosts one axis's shift of the last [`ghosts`] moved.
#[derive(Clone, Debug, Default)]
pub struct GhostStage {
    /// The local slots sent down and up (owned grains, or ghosts of the axes before), in the
    /// order sent: the order of the neighbour's ghosts.
    pub sent: [Vec<u32>; 2],
    /// The first local slot of the ghosts received along this axis.
    pub first: usize,
    /// Ghosts received from below and from above (in that order from `first`).
    pub got: [usize; 2],
}

/// The message buffers and scratch of the exchanges (kept between steps: no allocation once
/// they have grown).
#[derive(Clone, Debug, Default)]
pub struct Exchange<const D: usize> {
    down: Vec<u8>,
    up: Vec<u8>,
    from_below: Vec<u8>,
    from_above: Vec<u8>,
    perm: Vec<u32>,
    work: PermuteWork<D>,
    /// Migrants on their way: [`transit`] records.
    transit: Vec<u8>,
    stay: Vec<u8>,
    /// What the migrants that arrived here carried (their [`migrate`] payloads, in the order
    /// they arrived).
    arrived: Vec<u8>,
    /// The last ghost exchange, one stage per axis (empty stages on the axes not cut).
    stages: Vec<GhostStage>,
}

impl<const D: usize> Exchange<D> {
    /// The owned slots the last ghost exchange sent down and up the vertical axis (in the order
    /// sent: the order of the neighbour's ghosts), for refreshing the ghosts' state without
    /// rebuilding them. On slabs these are all the ghost sends.
    pub fn ghost_sends(&self) -> (&[u32], &[u32]) {
        let s = &self.stages[D - 1];
        (&s.sent[0], &s.sent[1])
    }

    /// Ghosts received by the last exchange from below and from above the vertical axis (on
    /// slabs they follow the owned grains in that order).
    pub fn ghost_counts(&self) -> [usize; 2] {
        self.stages[D - 1].got
    }

    /// The last ghost exchange's stages, one per axis in the order they ran.
    pub fn ghost_stages(&self) -> &[GhostStage] {
        &self.stages
    }

    /// The payloads the last [`migrate`] brought (concatenated).
    pub fn arrived(&self) -> &[u8] {
        &self.arrived
    }
}

/// What one exchange moved, in grains and bytes sent by this rank (over every axis).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Traffic {
    /// Grains sent down and up.
    pub grains: [usize; 2],
    /// Bytes sent down and up.
    pub bytes: [usize; 2],
}

impl<const D: usize> Local<D> {
    /// The grains of `all` that rank `rank` owns (by `key`), in ascending id; no ghosts yet.
    pub fn scatter(all: &Grains<D>, grid: &RankGrid<D>, rank: usize, key: &impl Key<D>) -> Self {
        let mut perm: Vec<u32> = (0..all.len() as u32).filter(|&i| grid.owner(&key(all, i as usize)) == rank).collect();
        perm.sort_by_key(|&i| all.id[i as usize]);
        let mut grains = all.clone();
        grains.permute(&perm, &mut PermuteWork::default());
        let owned = grains.len();
        Self { grains, owned }
    }

    /// Drop the ghosts.
    pub fn drop_ghosts(&mut self, work: &mut Exchange<D>) {
        let perm = &mut work.perm;
        perm.clear();
        perm.extend(0..self.owned as u32);
        self.grains.permute(perm, &mut work.work);
    }
}

/// A migrant on its way (see [`migrate`]): its new owner, its payload's length, its grain
/// record, its payload.
mod transit {
    pub const HEAD: usize = 8;

    pub fn put(to: usize, grain: impl FnOnce(&mut Vec<u8>), payload: impl FnOnce(&mut Vec<u8>), out: &mut Vec<u8>) {
        let at = out.len();
        out.extend_from_slice(&(to as u32).to_le_bytes());
        out.extend_from_slice(&[0; 4]);
        grain(out);
        let grain_end = out.len();
        payload(out);
        let len = (out.len() - grain_end) as u32;
        out[at + 4..at + 8].copy_from_slice(&len.to_le_bytes());
    }

    /// The records of `bytes`: (new owner, the whole record), or `None` at a malformed one.
    pub fn records(bytes: &[u8], grain: usize) -> impl Iterator<Item = Option<(usize, &[u8])>> + '_ {
        let mut rest = bytes;
        std::iter::from_fn(move || {
            if rest.is_empty() {
                return None;
            }
            let head = rest.get(..HEAD);
            let len = head.map(|h| HEAD + grain + u32::from_le_bytes(h[4..8].try_into().expect("4 bytes")) as usize);
            match (head, len) {
                (Some(h), Some(len)) if len <= rest.len() => {
                    let (rec, tail) = rest.split_at(len);
                    rest = tail;
                    Some(Some((u32::from_le_bytes(h[..4].try_into().expect("4 bytes")) as usize, rec)))
                }
                _ => {
                    rest = &[];
                    Some(None)
                }
            }
        })
    }
}

/// Move every owned grain whose key left this rank's box to the rank that owns it now, with
/// all its fields and its `payload` (what `payload(grains, slot, out)` appends: the collision
/// state a backend keeps beside the grain); ghosts are dropped. The migrants travel along the
/// cut axes in turn, one box per axis; the payloads of those that arrived here are then in
/// [`Exchange::arrived`]. Afterwards the owned grains are again in ascending id. A grain that
/// crossed more than one face of an axis is refused ([`CommError::TooFar`]) on every rank,
/// before any message.
pub fn migrate<const D: usize>(
    comm: &impl Comm,
    grid: &RankGrid<D>,
    local: &mut Local<D>,
    key: &impl Key<D>,
    x: &mut Exchange<D>,
    mut payload: impl FnMut(&Grains<D>, usize, &mut Vec<u8>),
) -> Result<Traffic, CommError> {
    let rank = comm.rank();
    let me = grid.coords(rank);
    let g = &mut local.grains;
    x.transit.clear();
    x.arrived.clear();
    x.perm.clear();
    let mut refused = None;
    // the ghosts are still there for the payloads (a row names its partners by their slots);
    // the permutation below keeps the staying owned grains only
    for i in 0..local.owned {
        let p = key(g, i);
        let to = grid.owner(&p);
        if to == rank {
            x.perm.push(i as u32);
            continue;
        }
        let there = grid.coords(to);
        if (0..D).any(|a| there[a].abs_diff(me[a]) > 1) {
            refused.get_or_insert(CommError::TooFar { id: g.id[i], z: p[D - 1], from: rank, to });
            continue;
        }
        transit::put(to, |out| record::push(g, i, out), |out| payload(g, i, out), &mut x.transit);
    }
    // every rank learns whether one refused before any waits for a message
    if super::agree(comm, refused.is_some())? {
        return Err(refused.unwrap_or(CommError::Elsewhere { rank }));
    }
    g.permute(&x.perm, &mut x.work);
    let grain = record::record_len(D);
    let mut t = Traffic::default();
    for a in (0..D).filter(|&a| grid.dims()[a] > 1) {
        let line = grid.line(a, rank);
        x.down.clear();
        x.up.clear();
        x.stay.clear();
        for rec in transit::records(&x.transit, grain) {
            let (to, rec) = rec.expect("records this rank wrote or checked");
            let c = grid.coords(to)[a];
            let (out, side) = match c.cmp(&me[a]) {
                std::cmp::Ordering::Less => (&mut x.down, 0),
                std::cmp::Ordering::Greater => (&mut x.up, 1),
                std::cmp::Ordering::Equal => (&mut x.stay, 2),
            };
            out.extend_from_slice(rec);
            if side < 2 {
                t.grains[side] += 1;
            }
        }
        comm.shift_along(line, &x.down, &x.up, &mut x.from_below, &mut x.from_above)?;
        t.bytes[0] += x.down.len();
        t.bytes[1] += x.up.len();
        std::mem::swap(&mut x.transit, &mut x.stay);
        let (below, above) = line.neighbours(rank);
        for (bytes, from) in [(&x.from_below, below), (&x.from_above, above)] {
            let from = from.unwrap_or(rank);
            if transit::records(bytes, grain).any(|r| r.is_none_or(|(to, _)| to >= grid.ranks())) {
                return Err(CommError::Malformed { from, what: "a migrant's record" });
            }
            x.transit.extend_from_slice(bytes);
        }
    }
    for rec in transit::records(&x.transit, grain) {
        let (to, rec) = rec.expect("records this rank wrote or checked");
        if to != rank {
            return Err(CommError::Malformed { from: rank, what: "a migrant left at the wrong rank" });
        }
        record::extend(g, &rec[transit::HEAD..transit::HEAD + grain], rank)?;
        x.arrived.extend_from_slice(&rec[transit::HEAD + grain..]);
    }
    // ascending id again (the arrivals are interleaved with the stayers by id)
    g.sort_by_id(&mut x.perm, &mut x.work);
    local.owned = g.len();
    Ok(t)
}

/// Refresh the ghosts: along each cut axis in turn, every grain this rank holds (owned, or a
/// ghost received along an axis before) whose key lies within `range` of a face between two
/// ranks is copied to the rank across it (replacing the ghosts of the last call). `range` is
/// the reach of what the ghosts are for, in key units; no box may be thinner along a cut axis
/// (the ghosts come from the face neighbours only).
pub fn ghosts<const D: usize>(
    comm: &impl Comm,
    grid: &RankGrid<D>,
    local: &mut Local<D>,
    range: f64,
    key: &impl Key<D>,
    x: &mut Exchange<D>,
) -> Result<Traffic, CommError> {
    let rank = comm.rank();
    // every rank holds every box: all reach the same verdict, none is left waiting
    if let Some((thin, axis, thickness)) = grid.thinnest().filter(|&(_, _, t)| t < range && comm.size() > 1) {
        return Err(CommError::SlabTooThin { rank: thin, axis, thickness, range });
    }
    local.drop_ghosts(x);
    x.stages.resize_with(D, GhostStage::default);
    let g = &mut local.grains;
    let mut t = Traffic::default();
    for a in 0..D {
        let stage = &mut x.stages[a];
        stage.sent[0].clear();
        stage.sent[1].clear();
        stage.first = g.len();
        stage.got = [0, 0];
        if grid.dims()[a] == 1 {
            continue;
        }
        let line = grid.line(a, rank);
        let (lo, hi) = grid.bounds(rank, a);
        let (below, above) = line.neighbours(rank);
        x.down.clear();
        x.up.clear();
        for i in 0..g.len() {
            let z = key(g, i)[a];
            if below.is_some() && z < lo + range {
                record::push(g, i, &mut x.down);
                stage.sent[0].push(i as u32);
            }
            if above.is_some() && z >= hi - range {
                record::push(g, i, &mut x.up);
                stage.sent[1].push(i as u32);
            }
        }
        comm.shift_along(line, &x.down, &x.up, &mut x.from_below, &mut x.from_above)?;
        let before = g.len();
        record::extend(g, &x.from_below, below.unwrap_or(rank))?;
        let from_below = g.len() - before;
        record::extend(g, &x.from_above, above.unwrap_or(rank))?;
        stage.got = [from_below, g.len() - before - from_below];
        t.grains[0] += stage.sent[0].len();
        t.grains[1] += stage.sent[1].len();
        t.bytes[0] += x.down.len();
        t.bytes[1] += x.up.len();
    }
    Ok(t)
}

/// Every rank's owned grains gathered at rank 0 in ascending id (`None` on the other ranks):
/// the state that outputs and diagnostics read, whatever the rank count.
pub fn gather<const D: usize>(comm: &impl Comm, local: &Local<D>) -> Result<Option<Grains<D>>, CommError> {
    let mut bytes = Vec::with_capacity(local.owned * record::record_len(D));
    for i in 0..local.owned {
        record::push(&local.grains, i, &mut bytes);
    }
    let Some(parts) = comm.gather(&bytes)? else { return Ok(None) };
    let mut all = Grains::<D>::default();
    for (from, part) in parts.iter().enumerate() {
        record::extend(&mut all, part, from)?;
    }
    all.sort_by_id(&mut Vec::new(), &mut PermuteWork::default());
    Ok(Some(all))
}
