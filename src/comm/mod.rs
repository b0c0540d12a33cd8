//! # Ranks: one scene across processes
//!
//! The box is cut along its vertical axis into one slab per rank ([`RankSlabs`]), the slab
//! faces on lattice cell faces, so that a rank owns the grains and the lattice nodes inside its
//! slab — the blocks of [`crate::decomp`], now owned by processes instead of threads
//! (`docs/model.md` §16). What crosses a face goes through a [`Comm`]:
//!
//! - **migration** ([`exchange::migrate`]): a grain whose centre left the slab moves, with every
//!   field it carries, to the neighbour rank, identified by its global id;
//! - **ghosts** ([`exchange::ghosts`]): copies of the grains within the interaction range of a
//!   face, appended after the owned grains of the neighbour.
//!
//! Every rank keeps its owned grains in ascending id, and ghosts in the order (from below, then
//! from above) each ascending in id: the local order, and so everything computed from it, follows
//! from the state and the slabs, never from the message timing.
//!
//! A [`Comm`] is a rank's view of the others: [`Single`] (one rank), [`local::LocalComm`] (ranks
//! as threads of one process, for tests and studies without an MPI library) and, with the `mpi`
//! feature, `mpi::MpiComm` (one rank per MPI process, `mpirun -n K`).

#[cfg(any(feature = "soft-sphere", feature = "time-of-contact"))]
pub mod collider;
#[cfg(feature = "soft-sphere")]
pub mod dem;
pub mod exact;
pub mod exchange;
pub mod grains;
pub mod grid;
pub mod local;
#[cfg(feature = "mpi")]
pub mod mpi;
pub mod record;
pub mod slabs;
pub mod team;
#[cfg(feature = "time-of-contact")]
pub mod toc;

pub use grid::RankGrid;
pub use slabs::RankSlabs;
pub use team::RankTeam;

/// Why a rank could not go on.
#[derive(Debug, thiserror::Error)]
pub enum CommError {
    /// The decomposition does not fit the box.
    #[error("ranks: {ranks} ranks cannot split {layers} lattice cell layers (at most one rank per layer)")]
    TooManyRanks {
        /// Ranks asked for.
        ranks: usize,
        /// Cell layers along the vertical axis.
        layers: usize,
    },
    /// Fewer lattice blocks than ranks.
    #[error(
        "ranks: {ranks} ranks cannot own {blocks} lattice blocks (at least one block per rank: a smaller gas.block_nodes, or fewer ranks)"
    )]
    TooFewBlocks {
        /// Ranks asked for.
        ranks: usize,
        /// Blocks of the lattice.
        blocks: usize,
    },
    /// A grain crossed more than one slab in one exchange.
    #[error(
        "ranks: grain {id} at height {z} left rank {from} for rank {to}: a grain may cross one slab face per exchange (a smaller step, or fewer ranks)"
    )]
    TooFar {
        /// Global id of the grain.
        id: u32,
        /// Its height.
        z: f64,
        /// The rank it left.
        from: usize,
        /// The rank whose slab holds it.
        to: usize,
    },
    /// A slab (a box, along one axis) is thinner than the interaction range: its ghosts would
    /// come from beyond the face neighbours.
    #[error(
        "ranks: the slab of rank {rank} along axis {axis} is {thickness} thick, less than the interaction range {range} (fewer ranks)"
    )]
    SlabTooThin {
        /// The place of the thinnest slab on its axis (its rank, on slabs).
        rank: usize,
        /// The axis (the vertical, `D − 1`, on slabs).
        axis: usize,
        /// Its thickness.
        thickness: f64,
        /// The interaction range.
        range: f64,
    },
    /// Another rank refused the exchange (its own error says why).
    #[error("ranks: rank {rank} stops because another rank refused the exchange")]
    Elsewhere {
        /// This rank.
        rank: usize,
    },
    /// A message could not be decoded.
    #[error("ranks: a message from rank {from} is malformed: {what}")]
    Malformed {
        /// The sending rank.
        from: usize,
        /// What was wrong.
        what: &'static str,
    },
    /// A peer rank went away.
    #[error("ranks: rank {peer} went away")]
    Disconnected {
        /// The rank that is gone.
        peer: usize,
    },
}

/// One rank's view of the ranks: point-to-point exchange with the slab neighbours and the few
/// collectives a step needs. Reductions that enter the results are never summed by rank (the
/// sum would depend on the rank count): values are gathered and reduced in a fixed order.
pub trait Comm {
    /// This rank, `0..size`.
    fn rank(&self) -> usize;
    /// Number of ranks.
    fn size(&self) -> usize;
    /// Send `down` to rank − 1 and `up` to rank + 1 (nothing where there is no neighbour);
    /// receive into `from_below` what rank − 1 sent up and into `from_above` what rank + 1 sent
    /// down (cleared first; left empty where there is no neighbour): [`Self::shift_along`]
    /// the line of all ranks.
    fn shift(
        &self,
        down: &[u8],
        up: &[u8],
        from_below: &mut Vec<u8>,
        from_above: &mut Vec<u8>,
    ) -> Result<(), CommError> {
        self.shift_along(Line::all(self.rank(), self.size()), down, up, from_below, from_above)
    }
    /// [`Self::shift`] along one line of ranks (an axis of a rank grid, [`grid::RankGrid::line`]):
    /// `down` to the neighbour `line.stride` ranks below, if `line.coord > 0`, `up` to the one
    /// `line.stride` above, if `line.coord + 1 < line.len`. Every rank of the run shifts along
    /// the same axis at once.
    fn shift_along(
        &self,
        line: Line,
        down: &[u8],
        up: &[u8],
        from_below: &mut Vec<u8>,
        from_above: &mut Vec<u8>,
    ) -> Result<(), CommError>;
    /// The largest of every rank's `x` (exact in any order).
    fn max(&self, x: f64) -> Result<f64, CommError>;
    /// Every rank's `bytes`, in rank order, at rank 0 (`None` on the others).
    fn gather(&self, bytes: &[u8]) -> Result<Option<Vec<Vec<u8>>>, CommError>;
    /// Every rank's `bytes`, in rank order, on every rank, into `out` (cleared first): rank
    /// `r`'s part is `out[ends[r] - len..ends[r]]`, from the previous end (`ends` cleared and
    /// filled with one end per rank). No allocation once the buffers have grown: the
    /// collectives of a step (its statistics, the solver's sums) go through it.
    fn all_gather_into(&self, bytes: &[u8], out: &mut Vec<u8>, ends: &mut Vec<usize>) -> Result<(), CommError>;
    /// [`Self::all_gather_into`] when every rank's `bytes` has the same length (a statistic, a
    /// phase's sums): one collective where the general one takes two (the lengths, then the
    /// bytes). A part whose length is not rank 0's is refused as [`CommError::Malformed`]
    /// (the same verdict on every rank; under MPI, the library's own error).
    fn all_gather_equal(&self, bytes: &[u8], out: &mut Vec<u8>, ends: &mut Vec<usize>) -> Result<(), CommError> {
        self.all_gather_into(bytes, out, ends)?;
        let first = ends.first().copied().unwrap_or(0);
        check_lengths(ends, |_| first)
    }
    /// [`Self::all_gather_into`] when every rank knows every part's length, `lens[r]` bytes from
    /// rank `r` (a block share, a hand-over between two runs of blocks): one collective. A part
    /// of another length is refused as [`CommError::Malformed`] (under MPI, this rank's own
    /// part stops it with a panic before the collective).
    fn all_gather_sized(
        &self,
        bytes: &[u8],
        lens: &[usize],
        out: &mut Vec<u8>,
        ends: &mut Vec<usize>,
    ) -> Result<(), CommError> {
        self.all_gather_into(bytes, out, ends)?;
        check_lengths(ends, |r| lens[r])
    }
    /// Every rank's `bytes`, in rank order, on every rank (allocating each part; see
    /// [`Self::all_gather_into`]).
    fn all_gather(&self, bytes: &[u8]) -> Result<Vec<Vec<u8>>, CommError> {
        let (mut out, mut ends) = (Vec::new(), Vec::new());
        self.all_gather_into(bytes, &mut out, &mut ends)?;
        Ok(parts(&out, &ends).map(<[u8]>::to_vec).collect())
    }
}

/// A rank's place on one line of ranks: the ranks `rank − coord·stride, …, rank + (len − 1 −
/// coord)·stride` along one axis of a rank grid, this one the `coord`-th.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Line {
    /// Ranks between two neighbours on the line.
    pub stride: usize,
    /// This rank's place on it, `0..len`.
    pub coord: usize,
    /// Ranks on it.
    pub len: usize,
}

impl Line {
    /// All `size` ranks in rank order, `rank` the `rank`-th.
    pub fn all(rank: usize, size: usize) -> Self {
        Self { stride: 1, coord: rank, len: size }
    }

    /// The neighbours below and above (`None` at the ends), given this rank.
    pub fn neighbours(&self, rank: usize) -> (Option<usize>, Option<usize>) {
        ((self.coord > 0).then(|| rank - self.stride), (self.coord + 1 < self.len).then(|| rank + self.stride))
    }
}

/// Whether `flag` is set on some rank (every rank learns it, before any acts on it).
pub fn agree(comm: &impl Comm, flag: bool) -> Result<bool, CommError> {
    Ok(comm.max(if flag { 1.0 } else { 0.0 })? > 0.0)
}

/// `Err` naming the first rank whose part (ending at `ends[r]`) is not `len(r)` bytes long.
fn check_lengths(ends: &[usize], len: impl Fn(usize) -> usize) -> Result<(), CommError> {
    let mut at = 0;
    for (from, &end) in ends.iter().enumerate() {
        if end - at != len(from) {
            return Err(CommError::Malformed { from, what: "a gathered part of an unexpected length" });
        }
        at = end;
    }
    Ok(())
}

/// The parts of an [`Comm::all_gather_into`], in rank order.
pub fn parts<'a>(out: &'a [u8], ends: &'a [usize]) -> impl Iterator<Item = &'a [u8]> + 'a {
    ends.iter().scan(0, move |from, &end| Some(&out[std::mem::replace(from, end)..end]))
}

/// `values` as little-endian bytes, appended to `out`.
pub fn put_f64s(values: &[f64], out: &mut Vec<u8>) {
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
}

/// The numbers of `bytes` (little-endian) into `out`; false if the lengths do not match.
pub fn get_f64s(bytes: &[u8], out: &mut [f64]) -> bool {
    if bytes.len() != 8 * out.len() {
        return false;
    }
    for (v, b) in out.iter_mut().zip(bytes.chunks_exact(8)) {
        *v = f64::from_le_bytes(b.try_into().expect("8 bytes"));
    }
    true
}

/// The one rank of a run in one process.
#[derive(Clone, Copy, Debug, Default)]
pub struct Single;

impl Comm for Single {
    fn rank(&self) -> usize {
        0
    }
    fn size(&self) -> usize {
        1
    }
    fn shift_along(
        &self,
        _: Line,
        _: &[u8],
        _: &[u8],
        from_below: &mut Vec<u8>,
        from_above: &mut Vec<u8>,
    ) -> Result<(), CommError> {
        from_below.clear();
        from_above.clear();
        Ok(())
    }
    fn max(&self, x: f64) -> Result<f64, CommError> {
        Ok(x)
    }
    fn gather(&self, bytes: &[u8]) -> Result<Option<Vec<Vec<u8>>>, CommError> {
        Ok(Some(vec![bytes.to_vec()]))
    }
    fn all_gather_into(&self, bytes: &[u8], out: &mut Vec<u8>, ends: &mut Vec<usize>) -> Result<(), CommError> {
        out.clear();
        out.extend_from_slice(bytes);
        ends.clear();
        ends.push(out.len());
        Ok(())
    }
}
