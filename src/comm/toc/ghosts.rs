//! The ghost refresh of the time-of-contact step across ranks: the owners' position,
//! velocity, last collision and count (with the resting solve the gas acceleration, with
//! sleeping the flags and slow steps) to the ranks that hold them as ghosts.

use super::RankToc;
use crate::comm::{Comm, CommError, get_f64s, put_f64s};
use crate::space::Vector;

/// Bytes per ghost in a refresh: position and velocity (`D` each), last collision and count;
/// with the resting solver the gas acceleration too (its contacts' bias and impact speed).
const fn refresh_len(d: usize, resting: bool) -> usize {
    16 * d + 16 + if resting { 8 * d } else { 0 }
}

impl<const D: usize> RankToc<D> {
    /// With sleeping, after an exchange: every ghost's sleep flag and slow steps, its owner's.
    pub(super) fn sleep_ghosts(&mut self, comm: &impl Comm) -> Result<(), CommError> {
        let Some((asleep, slow)) = self.sweeps.sleep_state_mut() else { return Ok(()) };
        let [down, up, from_below, from_above] = &mut self.bufs;
        let (to_below, to_above) = self.x.ghost_sends();
        down.clear();
        up.clear();
        put_sleep(asleep, slow, to_below, down);
        put_sleep(asleep, slow, to_above, up);
        comm.shift(down, up, from_below, from_above)?;
        let [below, above] = self.x.ghost_counts();
        let owned = self.local.owned;
        let rank = comm.rank();
        for (bytes, first, count, from) in
            [(&*from_below, owned, below, rank.wrapping_sub(1)), (&*from_above, owned + below, above, rank + 1)]
        {
            get_sleep(bytes, &mut asleep[first..first + count], &mut slow[first..first + count])
                .ok_or(CommError::Malformed { from, what: "the ghosts' sleep states" })?;
        }
        Ok(())
    }

    /// Send the owned grains' positions, velocities, last collisions and counts to the ranks
    /// that hold them as ghosts, and take the neighbours' into this rank's ghosts.
    pub(super) fn refresh(&mut self, comm: &impl Comm) -> Result<(), CommError> {
        let rank = comm.rank();
        let [down, up, from_below, from_above] = &mut self.bufs;
        let (to_below, to_above) = self.x.ghost_sends();
        let g = &mut self.local.grains;
        let resting = self.sweeps.resting().is_some();
        for (list, out) in [(to_below, &mut *down), (to_above, &mut *up)] {
            out.clear();
            for &i in list {
                let i = i as usize;
                put_f64s(g.pos[i].as_slice(), out);
                put_f64s(g.vel[i].as_slice(), out);
                out.extend_from_slice(&g.last_collision[i].to_le_bytes());
                out.extend_from_slice(&g.collisions[i].to_le_bytes());
                if resting {
                    put_f64s(g.accel[i].as_slice(), out);
                }
            }
        }
        if let Some((asleep, slow)) = self.sweeps.sleep_state_mut() {
            put_sleep(asleep, slow, to_below, down);
            put_sleep(asleep, slow, to_above, up);
        }
        comm.shift(down, up, from_below, from_above)?;
        self.traffic.refresh_bytes += (down.len() + up.len()) as u64;
        let [below, above] = self.x.ghost_counts();
        let owned = self.local.owned;
        let per = refresh_len(D, resting);
        let sleeping = self.sweeps.asleep().is_some();
        for (bytes, first, count, from) in
            [(&*from_below, owned, below, rank.wrapping_sub(1)), (&*from_above, owned + below, above, rank + 1)]
        {
            let flags = if sleeping { 5 * count } else { 0 };
            if bytes.len() != count * per + flags {
                return Err(CommError::Malformed { from, what: "a ghost refresh of the wrong length" });
            }
            let (bytes, flags) = bytes.split_at(count * per);
            if let Some((asleep, slow)) = self.sweeps.sleep_state_mut() {
                get_sleep(flags, &mut asleep[first..first + count], &mut slow[first..first + count])
                    .ok_or(CommError::Malformed { from, what: "a ghost refresh's sleep states" })?;
            }
            for (k, rec) in bytes.chunks_exact(per).enumerate() {
                let s = first + k;
                let (mut x, mut v) = (Vector::<D>::zeros(), Vector::<D>::zeros());
                get_f64s(&rec[..8 * D], x.as_mut_slice());
                get_f64s(&rec[8 * D..16 * D], v.as_mut_slice());
                let u = |at: usize| u64::from_le_bytes(rec[at..at + 8].try_into().expect("8 bytes"));
                (g.pos[s], g.vel[s]) = (x, v);
                g.last_collision[s] = u(16 * D);
                g.collisions[s] = u(16 * D + 8);
                if resting {
                    get_f64s(&rec[16 * D + 16..24 * D + 16], g.accel[s].as_mut_slice());
                }
            }
        }
        Ok(())
    }
}

/// Append the sleep flags, then the slow steps, of the grains `list` (a ghost list).
fn put_sleep(asleep: &[u8], slow: &[u32], list: &[u32], out: &mut Vec<u8>) {
    out.extend(list.iter().map(|&i| asleep[i as usize]));
    for &i in list {
        out.extend_from_slice(&slow[i as usize].to_le_bytes());
    }
}

/// Read [`put_sleep`]'s bytes into the ghosts' `asleep` and `slow` (`None`: malformed).
fn get_sleep(bytes: &[u8], asleep: &mut [u8], slow: &mut [u32]) -> Option<()> {
    let n = asleep.len();
    if bytes.len() != 5 * n || bytes[..n].iter().any(|&a| a > 1) {
        return None;
    }
    asleep.copy_from_slice(&bytes[..n]);
    for (w, b) in slow.iter_mut().zip(bytes[n..].chunks_exact(4)) {
        *w = u32::from_le_bytes(b.try_into().expect("4 bytes"));
    }
    Some(())
}
