//! Migration and ghosts across the rank slabs' faces.
//!
//! Which slab a grain is in is read off its **key height** `h(i)` (a [`Key`]): its centre's
//! height for the collisions ([`centre_height`]), the height of its halo point (eq. 13) when
//! the ranks own the lattice cells that grains deposit into — the key must be the one the
//! computation that is distributed uses, or a grain near a face is owned by one rank and
//! deposited by another.
//!
//! A rank's grains ([`Local`]) are its owned grains, in ascending global id, followed by its
//! ghosts: copies of the neighbours' grains within the interaction range of its slab, those
//! from below then those from above, each in ascending id. Both exchanges are one
//! [`Comm::shift`] with the two neighbours; with blocks instead of slabs they become one shift
//! per axis in turn, so that corner ghosts travel through the face neighbours.

use super::{Comm, CommError, RankSlabs, record};
use crate::grains::{Grains, PermuteWork};

/// The key height of grain slot `i`: where the slabs look for it.
pub trait Key<const D: usize>: Fn(&Grains<D>, usize) -> f64 {}
impl<const D: usize, F: Fn(&Grains<D>, usize) -> f64> Key<D> for F {}

/// The height of a grain's centre.
pub fn centre_height<const D: usize>(g: &Grains<D>, i: usize) -> f64 {
    g.pos[i][D - 1]
}

/// A rank's grains: `grains[..owned]` its own, the rest ghosts.
#[derive(Clone, Debug, Default)]
pub struct Local<const D: usize> {
    /// Owned grains (ascending id), then ghosts.
    pub grains: Grains<D>,
    /// Number of owned grains.
    pub owned: usize,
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
    /// The owned slots the last [`ghosts`] sent down and up, in the order they were sent.
    sent: [Vec<u32>; 2],
    /// The ghosts the last [`ghosts`] received from below and from above.
    got: [usize; 2],
}

impl<const D: usize> Exchange<D> {
    /// The owned slots the last ghost exchange sent down and up (in the order sent: the order
    /// of the neighbour's ghosts), for refreshing the ghosts' state without rebuilding them.
    pub fn ghost_sends(&self) -> (&[u32], &[u32]) {
        (&self.sent[0], &self.sent[1])
    }

    /// Ghosts received by the last exchange from below and from above (they follow the owned
    /// grains in that order).
    pub fn ghost_counts(&self) -> [usize; 2] {
        self.got
    }
}

/// What one exchange moved, in grains and bytes sent by this rank.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Traffic {
    /// Grains sent down and up.
    pub grains: [usize; 2],
    /// Bytes sent down and up.
    pub bytes: [usize; 2],
}

impl<const D: usize> Local<D> {
    /// The grains of `all` that rank `rank` owns (by `key`), in ascending id; no ghosts yet.
    pub fn scatter(all: &Grains<D>, slabs: &RankSlabs, rank: usize, key: &impl Key<D>) -> Self {
        let mut perm: Vec<u32> = (0..all.len() as u32).filter(|&i| slabs.owner(key(all, i as usize)) == rank).collect();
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

/// Move every owned grain whose centre left this rank's slab to the neighbour rank that owns
/// it now, with all its fields; ghosts are dropped. Afterwards the owned grains are again in
/// ascending id. A grain that crossed more than one face is refused ([`CommError::TooFar`]).
pub fn migrate<const D: usize>(
    comm: &impl Comm,
    slabs: &RankSlabs,
    local: &mut Local<D>,
    key: &impl Key<D>,
    x: &mut Exchange<D>,
) -> Result<Traffic, CommError> {
    let rank = comm.rank();
    local.drop_ghosts(x);
    let g = &mut local.grains;
    x.down.clear();
    x.up.clear();
    x.perm.clear();
    let mut sent = [0, 0];
    let mut refused = None;
    for i in 0..g.len() {
        let z = key(g, i);
        let to = slabs.owner(z);
        if to == rank {
            x.perm.push(i as u32);
        } else if to + 1 == rank {
            record::push(g, i, &mut x.down);
            sent[0] += 1;
        } else if to == rank + 1 {
            record::push(g, i, &mut x.up);
            sent[1] += 1;
        } else if refused.is_none() {
            refused = Some(CommError::TooFar { id: g.id[i], z, from: rank, to });
        }
    }
    // every rank learns whether one refused before any waits for a message
    if super::agree(comm, refused.is_some())? {
        return Err(refused.unwrap_or(CommError::Elsewhere { rank }));
    }
    g.permute(&x.perm, &mut x.work);
    comm.shift(&x.down, &x.up, &mut x.from_below, &mut x.from_above)?;
    record::extend(g, &x.from_below, rank.wrapping_sub(1))?;
    record::extend(g, &x.from_above, rank + 1)?;
    // ascending id again (the arrivals are interleaved with the stayers by id)
    g.sort_by_id(&mut x.perm, &mut x.work);
    local.owned = g.len();
    Ok(Traffic { grains: sent, bytes: [x.down.len(), x.up.len()] })
}

/// Refresh the ghosts: every owned grain whose key height lies within `range` of a face
/// between two ranks is copied to the rank across it (replacing the ghosts of the last call).
/// `range` is the reach of what the ghosts are for, in key heights; no slab may be thinner
/// (the ghosts come from the face neighbours only).
pub fn ghosts<const D: usize>(
    comm: &impl Comm,
    slabs: &RankSlabs,
    local: &mut Local<D>,
    range: f64,
    key: &impl Key<D>,
    x: &mut Exchange<D>,
) -> Result<Traffic, CommError> {
    let rank = comm.rank();
    // every rank holds every slab: all reach the same verdict, none is left waiting
    if let Some((thin, thickness)) = slabs.thinnest().filter(|&(_, t)| t < range && comm.size() > 1) {
        return Err(CommError::SlabTooThin { rank: thin, thickness, range });
    }
    local.drop_ghosts(x);
    let (lo, hi) = slabs.bounds(rank);
    let g = &mut local.grains;
    x.down.clear();
    x.up.clear();
    x.sent[0].clear();
    x.sent[1].clear();
    for i in 0..local.owned {
        let z = key(g, i);
        if rank > 0 && z < lo + range {
            record::push(g, i, &mut x.down);
            x.sent[0].push(i as u32);
        }
        if rank + 1 < comm.size() && z >= hi - range {
            record::push(g, i, &mut x.up);
            x.sent[1].push(i as u32);
        }
    }
    comm.shift(&x.down, &x.up, &mut x.from_below, &mut x.from_above)?;
    let before = g.len();
    record::extend(g, &x.from_below, rank.wrapping_sub(1))?;
    let below = g.len() - before;
    record::extend(g, &x.from_above, rank + 1)?;
    x.got = [below, g.len() - before - below];
    Ok(Traffic { grains: [x.sent[0].len(), x.sent[1].len()], bytes: [x.down.len(), x.up.len()] })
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
