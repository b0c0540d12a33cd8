//! A sweep phase's exchange with the neighbour ranks (`docs/model.md` §16.6): the grains a
//! phase changed that a neighbour holds, and the contacts they touch queued on the receiver's
//! side exactly as one process hands them between two slabs.

use super::super::colour::{Sweep, SweepSlabs};
use super::super::impact::Motion;
use super::{DOWN, PhaseLink, UP};
use crate::space::Vector;
use std::ops::Range;

/// A record's place with this bit set: the receiver writes the grain and queues none of its
/// contacts (a velocity the resting solve changed by less than its tolerance, or the warm
/// start's: the sender's slab queued nothing for it either).
const WRITE_ONLY: u32 = 1 << 31;

/// Bytes of a phase record: the place in the ghost list, velocity, last collision, count;
/// with sleeping, the sleep flag, the slow steps and the hits off sleepers.
const fn record_len(d: usize, sleep: bool) -> usize {
    4 + 8 * d + 16 + if sleep { 12 } else { 0 }
}

/// The per-grain sleep state a phase record carries when grains may sleep (raw pointers, as
/// [`Motion`]).
#[derive(Clone, Copy)]
pub(super) struct Flags {
    pub(super) asleep: *mut u8,
    pub(super) slow: *mut u32,
    pub(super) hits: *mut u32,
}

/// The ghost lists of [`super::RankSweeps::build`], for a phase's exchange.
pub(super) struct Face<'a> {
    pub(super) to_below: &'a [u32],
    pub(super) above: Range<usize>,
    pub(super) down_index: &'a [u32],
    /// With sleeping: the sleep state, which the records carry too.
    pub(super) flags: Option<Flags>,
}

impl Face<'_> {
    /// After a phase of `colour`: send what this rank's slabs `lo..hi` of that colour changed
    /// in grains the neighbours hold, take in theirs and queue the contacts they touch. With
    /// `dirty` (per grain: its velocity changed at all), every such grain the neighbours hold
    /// goes too, written without queueing, and its mark is cleared. Returns the contacts
    /// queued.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn exchange<const D: usize, L: PhaseLink>(
        &self,
        slabs: &mut SweepSlabs,
        (lo, hi): (usize, usize),
        colour: usize,
        m: &Motion<D>,
        sweep: &Sweep<'_>,
        bufs: &mut [Vec<u8>; 4],
        link: &mut L,
        dirty: Option<*mut u8>,
    ) -> Result<u64, L::Error> {
        let [down, up, from_below, from_above] = bufs;
        down.clear();
        up.clear();
        // SAFETY: between phases nothing else reads or writes the grains and the marks
        let put = |out: &mut Vec<u8>, k: u32, g: usize| unsafe {
            out.extend_from_slice(&k.to_le_bytes());
            for x in (*m.vel.add(g)).iter() {
                out.extend_from_slice(&x.to_le_bytes());
            }
            out.extend_from_slice(&(*m.last.add(g)).to_le_bytes());
            out.extend_from_slice(&(*m.count.add(g)).to_le_bytes());
            if let Some(f) = self.flags {
                out.extend_from_slice(&u32::from(*f.asleep.add(g)).to_le_bytes());
                out.extend_from_slice(&(*f.slow.add(g)).to_le_bytes());
                out.extend_from_slice(&(*f.hits.add(g)).to_le_bytes());
            }
            if let Some(d) = dirty {
                *d.add(g) = 0;
            }
        };
        let watch = sweep.watch.unwrap_or(&[]);
        if lo % 2 == colour {
            for &g in &slabs.slab(lo).touched {
                let g = g as usize;
                if watch[g] & DOWN != 0 {
                    put(down, self.down_index[g], g);
                }
            }
        }
        if (hi - 1) % 2 == colour {
            for &g in &slabs.slab(hi - 1).touched {
                let g = g as usize;
                if watch[g] & UP != 0 {
                    put(up, (g - self.above.start) as u32, g);
                }
            }
        }
        if let Some(d) = dirty {
            for (k, &g) in self.to_below.iter().enumerate() {
                if unsafe { *d.add(g as usize) } != 0 {
                    put(down, k as u32 | WRITE_ONLY, g as usize);
                }
            }
            for g in self.above.clone() {
                if unsafe { *d.add(g) } != 0 {
                    put(up, (g - self.above.start) as u32 | WRITE_ONLY, g);
                }
            }
        }
        link.shift(down, up, from_below, from_above)?;
        let mut queued = 0;
        // from below: the rank below's top slab changed owned grains of the lowest slab; the
        // contacts they touch go on the queue that slab below hands this rank's lowest
        if !from_below.is_empty() && lo > 0 {
            let q = std::mem::take(&mut slabs.slab_mut(lo - 1).up);
            let (got, q) = arrive(from_below, |k| self.to_below.get(k).map(|&s| s as usize), m, self.flags, sweep, q);
            slabs.slab_mut(lo - 1).up = q;
            queued += got.ok_or_else(|| link.malformed(false))?;
        }
        if !from_above.is_empty() && hi < slabs.len() {
            let q = std::mem::take(&mut slabs.slab_mut(hi).down);
            let first = self.above.start;
            let count = self.above.len();
            let (got, q) = arrive(from_above, |k| (k < count).then_some(first + k), m, self.flags, sweep, q);
            slabs.slab_mut(hi).down = q;
            queued += got.ok_or_else(|| link.malformed(true))?;
        }
        Ok(queued)
    }
}

/// Write the records of `bytes` into the grains (`slot(k)`: the slot of a record's place) and
/// push every contact of each onto `queue`, in order (none for a write-only record). `None`
/// if a record is malformed.
fn arrive<const D: usize>(
    bytes: &[u8],
    slot: impl Fn(usize) -> Option<usize>,
    m: &Motion<D>,
    flags: Option<Flags>,
    sweep: &Sweep<'_>,
    mut queue: Vec<u32>,
) -> (Option<u64>, Vec<u32>) {
    let len = record_len(D, flags.is_some());
    if !bytes.len().is_multiple_of(len) {
        return (None, queue);
    }
    let mut pushed = 0;
    for rec in bytes.chunks_exact(len) {
        let place = u32::from_le_bytes(rec[..4].try_into().expect("4 bytes"));
        let k = (place & !WRITE_ONLY) as usize;
        let Some(g) = slot(k).filter(|&g| g < sweep.n) else { return (None, queue) };
        let f = |at: usize| f64::from_le_bytes(rec[at..at + 8].try_into().expect("8 bytes"));
        let u = |at: usize| u64::from_le_bytes(rec[at..at + 8].try_into().expect("8 bytes"));
        let v = Vector::<D>::from_fn(|d, _| f(4 + 8 * d));
        if !v.iter().all(|x| x.is_finite()) {
            return (None, queue);
        }
        // SAFETY: between phases nothing else reads or writes the grains
        unsafe {
            *m.vel.add(g) = v;
            *m.last.add(g) = u(4 + 8 * D);
            *m.count.add(g) = u(12 + 8 * D);
            if let Some(f) = flags {
                let w = |at: usize| u32::from_le_bytes(rec[at..at + 4].try_into().expect("4 bytes"));
                let asleep = w(20 + 8 * D);
                if asleep > 1 {
                    return (None, queue);
                }
                *f.asleep.add(g) = asleep as u8;
                *f.slow.add(g) = w(24 + 8 * D);
                *f.hits.add(g) = w(28 + 8 * D);
            }
        }
        if place & WRITE_ONLY == 0 {
            let touching = &sweep.adj[sweep.adj_start[g] as usize..sweep.adj_start[g + 1] as usize];
            queue.extend_from_slice(touching);
            pushed += touching.len() as u64;
        }
    }
    (Some(pushed), queue)
}
