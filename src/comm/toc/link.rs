//! The sweeps' phase exchanges of the time-of-contact step across ranks, through a [`Comm`].

use crate::collide::time_of_contact::ranked::PhaseLink;
use crate::comm::grains::RankError;
use crate::comm::{Comm, CommError};
use std::time::Instant;

/// The sweeps' exchanges through a [`Comm`], counted and timed.
pub(super) struct Link<'a, C> {
    pub(super) comm: &'a C,
    pub(super) bufs: &'a mut (Vec<u8>, Vec<u8>, Vec<usize>),
    pub(super) bytes: u64,
    pub(super) phases: u64,
    pub(super) waited: f64,
}

impl<C: Comm> PhaseLink for Link<'_, C> {
    type Error = RankError;

    fn shift(
        &mut self,
        down: &[u8],
        up: &[u8],
        from_below: &mut Vec<u8>,
        from_above: &mut Vec<u8>,
    ) -> Result<(), RankError> {
        let t = Instant::now();
        self.comm.shift(down, up, from_below, from_above)?;
        self.waited += t.elapsed().as_secs_f64();
        self.bytes += (down.len() + up.len()) as u64;
        self.phases += 1;
        Ok(())
    }

    fn sum(&mut self, local: [u64; 2]) -> Result<[u64; 2], RankError> {
        let t = Instant::now();
        let (mine, all, ends) = &mut *self.bufs;
        mine.clear();
        for x in local {
            mine.extend_from_slice(&x.to_le_bytes());
        }
        self.comm.all_gather_equal(mine, all, ends)?;
        let mut total = [0u64; 2];
        for (from, p) in crate::comm::parts(all, ends).enumerate() {
            if p.len() != 16 {
                return Err(CommError::Malformed { from, what: "a phase's sums" }.into());
            }
            for (t, b) in total.iter_mut().zip(p.chunks_exact(8)) {
                *t += u64::from_le_bytes(b.try_into().expect("8 bytes"));
            }
        }
        self.waited += t.elapsed().as_secs_f64();
        Ok(total)
    }

    fn malformed(&self, above: bool) -> RankError {
        let r = self.comm.rank();
        let from = if above { r + 1 } else { r.wrapping_sub(1) };
        CommError::Malformed { from, what: "a sweep phase's changed grains" }.into()
    }
}
