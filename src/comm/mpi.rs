//! One rank per MPI process (`mpirun -n K`), on rsmpi (feature `mpi`).
//!
//! The neighbour shift along a line of ranks pairs the ranks across each face in two rounds
//! (faces `2k | 2k+1`, then `2k+1 | 2k+2` of the line); in each pair the lower rank sends first and the upper receives first, so that
//! blocking sends of any size cannot deadlock.

use mpi::topology::SimpleCommunicator;
use mpi::traits::*;

use super::{Comm, CommError, Line};

/// The world communicator of an initialised MPI [`mpi::environment::Universe`].
pub struct MpiComm {
    world: SimpleCommunicator,
    /// The counts and displacements of the variable all-gather (grown once).
    varcount: std::cell::RefCell<(Vec<i32>, Vec<i32>)>,
}

impl MpiComm {
    /// The world of `universe` (keep the universe alive while this is used: dropping it
    /// finalises MPI).
    pub fn new(universe: &mpi::environment::Universe) -> Self {
        Self { world: universe.world(), varcount: Default::default() }
    }
}

impl MpiComm {
    /// Exchange with the rank above (`up` to it, its message to `from_above`) or below.
    fn pair(&self, other: usize, send: &[u8], into: &mut Vec<u8>, send_first: bool) {
        let p = self.world.process_at_rank(other as i32);
        // into the caller's buffer: probe the length, grow it if need be (no allocation once
        // it has grown), receive the matched message
        let receive = |into: &mut Vec<u8>| {
            let (msg, status) = p.matched_probe();
            into.resize(status.count(u8::equivalent_datatype()) as usize, 0);
            msg.matched_receive_into(&mut into[..]);
        };
        if send_first {
            p.send(send);
            receive(into);
        } else {
            receive(into);
            p.send(send);
        }
    }
}

impl Comm for MpiComm {
    fn rank(&self) -> usize {
        self.world.rank() as usize
    }
    fn size(&self) -> usize {
        self.world.size() as usize
    }
    fn shift_along(
        &self,
        line: Line,
        down: &[u8],
        up: &[u8],
        from_below: &mut Vec<u8>,
        from_above: &mut Vec<u8>,
    ) -> Result<(), CommError> {
        let (r, c) = (self.rank(), line.coord);
        from_below.clear();
        from_above.clear();
        for round in 0..2 {
            // this round's face above c (if c is the lower rank of a pair) or below (upper rank)
            if c % 2 == round && c + 1 < line.len {
                self.pair(r + line.stride, up, from_above, true);
            } else if c % 2 != round && c > 0 {
                self.pair(r - line.stride, down, from_below, false);
            }
        }
        Ok(())
    }
    fn max(&self, x: f64) -> Result<f64, CommError> {
        let mut out = x;
        self.world.all_reduce_into(&x, &mut out, mpi::collective::SystemOperation::max());
        Ok(out)
    }
    fn gather(&self, bytes: &[u8]) -> Result<Option<Vec<Vec<u8>>>, CommError> {
        if self.rank() != 0 {
            self.world.process_at_rank(0).send(bytes);
            return Ok(None);
        }
        let mut parts = vec![bytes.to_vec()];
        for r in 1..self.size() {
            parts.push(self.world.process_at_rank(r as i32).receive_vec::<u8>().0);
        }
        Ok(Some(parts))
    }
    fn all_gather_into(&self, bytes: &[u8], out: &mut Vec<u8>, ends: &mut Vec<usize>) -> Result<(), CommError> {
        let k = self.size();
        let mine = bytes.len() as i32;
        let mut w = self.varcount.borrow_mut();
        let (counts, displs) = &mut *w;
        counts.resize(k, 0);
        self.world.all_gather_into(&mine, &mut counts[..]);
        displs.clear();
        displs.extend(counts.iter().scan(0, |at, &c| Some(std::mem::replace(at, *at + c))));
        out.clear();
        out.resize(counts.iter().sum::<i32>() as usize, 0);
        {
            let mut partition = mpi::datatype::PartitionMut::new(&mut out[..], &counts[..], &displs[..]);
            self.world.all_gather_varcount_into(bytes, &mut partition);
        }
        ends.clear();
        ends.extend((0..k).map(|r| (displs[r] + counts[r]) as usize));
        Ok(())
    }

    fn all_gather_equal(&self, bytes: &[u8], out: &mut Vec<u8>, ends: &mut Vec<usize>) -> Result<(), CommError> {
        let (k, len) = (self.size(), bytes.len());
        out.clear();
        out.resize(k * len, 0);
        if len > 0 {
            self.world.all_gather_into(bytes, &mut out[..]);
        }
        ends.clear();
        ends.extend((1..=k).map(|r| r * len));
        Ok(())
    }

    fn all_gather_sized(
        &self,
        bytes: &[u8],
        lens: &[usize],
        out: &mut Vec<u8>,
        ends: &mut Vec<usize>,
    ) -> Result<(), CommError> {
        let me = self.rank();
        if bytes.len() != lens[me] {
            // every rank computes the same lengths: a mismatch is this rank's own error, and the
            // collective below would leave the others waiting or truncate their parts
            panic!("rank {me} gathers {} bytes where every rank expects {}", bytes.len(), lens[me]);
        }
        let mut w = self.varcount.borrow_mut();
        let (counts, displs) = &mut *w;
        counts.clear();
        counts.extend(lens.iter().map(|&l| i32::try_from(l).expect("a gathered part under 2 GiB")));
        displs.clear();
        displs.extend(counts.iter().scan(0, |at, &c| Some(std::mem::replace(at, *at + c))));
        out.clear();
        out.resize(lens.iter().sum(), 0);
        {
            let mut partition = mpi::datatype::PartitionMut::new(&mut out[..], &counts[..], &displs[..]);
            self.world.all_gather_varcount_into(bytes, &mut partition);
        }
        ends.clear();
        ends.extend(lens.iter().scan(0, |at, &l| {
            *at += l;
            Some(*at)
        }));
        Ok(())
    }
}
