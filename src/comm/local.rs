//! Ranks as threads of one process: the [`Comm`] of tests and studies that need no MPI
//! library. Each rank runs the same closure on its own thread; neighbours talk through
//! channels, collectives meet at a barrier. A rank that stops (returns, fails or panics) leaves
//! the barrier: the others' next collective fails with [`CommError::Disconnected`] instead of
//! waiting for it forever.

use std::sync::mpsc::{Receiver, Sender, channel};
use std::sync::{Arc, Condvar, Mutex, PoisonError};

use super::{Comm, CommError, Line};

/// The slots the collectives meet in.
struct Meeting {
    gate: Mutex<Gate>,
    turn: Condvar,
    values: Mutex<Vec<f64>>,
    parts: Mutex<Vec<Vec<u8>>>,
}

/// The barrier's state: ranks arrived at this round, the round, the first rank that left.
struct Gate {
    arrived: usize,
    round: u64,
    gone: Option<usize>,
}

impl Meeting {
    /// Wait until all `ranks` ranks have arrived; `Err` if one has left the run before.
    fn wait(&self, ranks: usize) -> Result<(), CommError> {
        let mut g = self.gate.lock().unwrap_or_else(PoisonError::into_inner);
        if let Some(peer) = g.gone {
            return Err(CommError::Disconnected { peer });
        }
        let round = g.round;
        g.arrived += 1;
        if g.arrived == ranks {
            g.arrived = 0;
            g.round += 1;
            self.turn.notify_all();
            return Ok(());
        }
        while g.round == round && g.gone.is_none() {
            g = self.turn.wait(g).unwrap_or_else(PoisonError::into_inner);
        }
        match g.gone {
            Some(peer) if g.round == round => Err(CommError::Disconnected { peer }),
            _ => Ok(()),
        }
    }

    /// Rank `rank` stops taking part: the ranks waiting now, and any that wait later, fail.
    fn leave(&self, rank: usize) {
        let mut g = self.gate.lock().unwrap_or_else(PoisonError::into_inner);
        g.gone.get_or_insert(rank);
        self.turn.notify_all();
    }
}

/// The sending end of a link to a neighbour: messages go out in buffers the neighbour sent back.
struct Out {
    data: Sender<Vec<u8>>,
    spare: Receiver<Vec<u8>>,
}

/// The receiving end: each message is swapped into the caller's buffer, whose old allocation
/// goes back to the sender — once the buffers have grown, a shift allocates nothing.
struct In {
    data: Receiver<Vec<u8>>,
    back: Sender<Vec<u8>>,
}

/// One link direction: its two ends.
fn link() -> (Out, In) {
    let (data_tx, data_rx) = channel();
    let (back_tx, back_rx) = channel();
    (Out { data: data_tx, spare: back_rx }, In { data: data_rx, back: back_tx })
}

/// One rank of [`LocalComm::run`].
pub struct LocalComm {
    rank: usize,
    size: usize,
    /// The link to each other rank (`None` for this one), for the shifts along any line.
    to: Vec<Option<Out>>,
    /// The link from each other rank.
    from: Vec<Option<In>>,
    meeting: Arc<Meeting>,
}

impl LocalComm {
    /// Run `f` on `ranks` ranks, each on its own thread; the results in rank order.
    pub fn run<R: Send>(ranks: usize, f: impl Fn(LocalComm) -> R + Sync) -> Vec<R> {
        let ranks = ranks.max(1);
        let meeting = Arc::new(Meeting {
            gate: Mutex::new(Gate { arrived: 0, round: 0, gone: None }),
            turn: Condvar::new(),
            values: Mutex::new(vec![0.0; ranks]),
            parts: Mutex::new(vec![Vec::new(); ranks]),
        });
        // one channel from every rank to every other (a shift along a line of a rank grid
        // talks to the ranks a stride away)
        let mut to: Vec<Vec<Option<Out>>> = (0..ranks).map(|_| (0..ranks).map(|_| None).collect()).collect();
        let mut from: Vec<Vec<Option<In>>> = (0..ranks).map(|_| (0..ranks).map(|_| None).collect()).collect();
        for a in 0..ranks {
            for b in (0..ranks).filter(|&b| b != a) {
                let (out, inp) = link();
                to[a][b] = Some(out);
                from[b][a] = Some(inp);
            }
        }
        let comms: Vec<LocalComm> = to
            .into_iter()
            .zip(from)
            .enumerate()
            .map(|(r, (to, from))| LocalComm { rank: r, size: ranks, to, from, meeting: Arc::clone(&meeting) })
            .collect();
        std::thread::scope(|s| {
            let handles: Vec<_> = comms.into_iter().map(|c| s.spawn(|| f(c))).collect();
            handles.into_iter().map(|h| h.join().expect("a rank thread panicked")).collect()
        })
    }
}

impl Drop for LocalComm {
    /// A rank that is done (or failed, or panicked) leaves the collectives.
    fn drop(&mut self) {
        self.meeting.leave(self.rank);
    }
}

fn send(to: Option<&Out>, bytes: &[u8], peer: usize) -> Result<(), CommError> {
    if let Some(out) = to {
        let mut v = out.spare.try_recv().unwrap_or_default();
        v.clear();
        v.extend_from_slice(bytes);
        out.data.send(v).map_err(|_| CommError::Disconnected { peer })?;
    }
    Ok(())
}

fn recv(from: Option<&In>, into: &mut Vec<u8>, peer: usize) -> Result<(), CommError> {
    into.clear();
    if let Some(inp) = from {
        let mut v = inp.data.recv().map_err(|_| CommError::Disconnected { peer })?;
        std::mem::swap(into, &mut v);
        // the sender's next message goes out in this allocation (a sender gone: nothing to do)
        let _ = inp.back.send(v);
    }
    Ok(())
}

impl Comm for LocalComm {
    fn rank(&self) -> usize {
        self.rank
    }
    fn size(&self) -> usize {
        self.size
    }
    fn shift_along(
        &self,
        line: Line,
        down: &[u8],
        up: &[u8],
        from_below: &mut Vec<u8>,
        from_above: &mut Vec<u8>,
    ) -> Result<(), CommError> {
        let (below, above) = line.neighbours(self.rank);
        let to = |p: Option<usize>| p.and_then(|p| self.to[p].as_ref());
        let from = |p: Option<usize>| p.and_then(|p| self.from[p].as_ref());
        send(to(below), down, below.unwrap_or(usize::MAX))?;
        send(to(above), up, above.unwrap_or(usize::MAX))?;
        recv(from(below), from_below, below.unwrap_or(usize::MAX))?;
        recv(from(above), from_above, above.unwrap_or(usize::MAX))
    }
    fn max(&self, x: f64) -> Result<f64, CommError> {
        let m = &self.meeting;
        m.values.lock().expect("no rank panics holding the slots")[self.rank] = x;
        m.wait(self.size)?;
        let out = m
            .values
            .lock()
            .expect("no rank panics holding the slots")
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        m.wait(self.size)?;
        Ok(out)
    }
    fn gather(&self, bytes: &[u8]) -> Result<Option<Vec<Vec<u8>>>, CommError> {
        let m = &self.meeting;
        m.parts.lock().expect("no rank panics holding the slots")[self.rank] = bytes.to_vec();
        m.wait(self.size)?;
        let out =
            (self.rank == 0).then(|| std::mem::take(&mut *m.parts.lock().expect("no rank panics holding the slots")));
        if self.rank == 0 {
            m.parts.lock().expect("no rank panics holding the slots").resize(self.size, Vec::new());
        }
        m.wait(self.size)?;
        Ok(out)
    }
    fn all_gather_into(&self, bytes: &[u8], out: &mut Vec<u8>, ends: &mut Vec<usize>) -> Result<(), CommError> {
        let m = &self.meeting;
        {
            // each rank's slot keeps its buffer from one call to the next
            let mut parts = m.parts.lock().expect("no rank panics holding the slots");
            parts[self.rank].clear();
            parts[self.rank].extend_from_slice(bytes);
        }
        m.wait(self.size)?;
        out.clear();
        ends.clear();
        for p in m.parts.lock().expect("no rank panics holding the slots").iter() {
            out.extend_from_slice(p);
            ends.push(out.len());
        }
        m.wait(self.size)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::LocalComm;
    use crate::comm::{Comm, CommError, parts};

    /// A rank that stops before a collective (here it returns; a failure or a panic drops its
    /// comm the same way) makes the others' collective fail, naming it, instead of hanging.
    #[test]
    fn a_rank_that_stops_fails_the_others_collective_instead_of_hanging() {
        let out = LocalComm::run(3, |c| {
            let first = c.max(c.rank() as f64).unwrap();
            (c.rank() != 1).then(|| (first, c.max(0.0).err()))
        });
        assert!(out[1].is_none());
        for o in [&out[0], &out[2]] {
            let (first, second) = o.as_ref().unwrap();
            assert_eq!(*first, 2.0, "the collective before it completes");
            assert!(matches!(second, Some(CommError::Disconnected { peer: 1 })), "{second:?}");
        }
    }

    /// The gathers of known lengths return every rank's part in rank order, and refuse a part
    /// of another length, naming its rank, on every rank.
    #[test]
    fn a_gather_of_known_lengths_refuses_a_part_of_another_length() {
        let out = LocalComm::run(3, |c| {
            let r = c.rank();
            let mine = vec![r as u8; r + 1];
            let (mut all, mut ends) = (Vec::new(), Vec::new());
            c.all_gather_sized(&mine, &[1, 2, 3], &mut all, &mut ends).unwrap();
            let sized: Vec<Vec<u8>> = parts(&all, &ends).map(<[u8]>::to_vec).collect();
            let unequal = c.all_gather_equal(&mine, &mut all, &mut ends).err();
            let wrong = c.all_gather_sized(&mine, &[1, 2, 2], &mut all, &mut ends).err();
            (sized, unequal, wrong)
        });
        for (sized, unequal, wrong) in out {
            assert_eq!(sized, [vec![0], vec![1, 1], vec![2, 2, 2]]);
            assert!(matches!(unequal, Some(CommError::Malformed { from: 1, .. })), "{unequal:?}");
            assert!(matches!(wrong, Some(CommError::Malformed { from: 2, .. })), "{wrong:?}");
        }
    }
}
