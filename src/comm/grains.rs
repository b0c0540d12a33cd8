//! A rank's grains, whichever collision backend steps them: where the boxes look for a grain
//! ([`RankKey`]), the weights the lattice blocks are shared by, and what a grain step across
//! ranks reports (its errors, its traffic, its times).

use super::CommError;
use crate::collide::CollisionError;
use crate::grains::Grains;

/// Why a step across ranks stopped.
#[derive(Debug, thiserror::Error)]
pub enum RankError {
    /// The exchanges refused or failed.
    #[error(transparent)]
    Comm(#[from] CommError),
    /// The collisions refused the step (an overlap over the limit, a non-finite state).
    #[error(transparent)]
    Collision(#[from] CollisionError),
    /// The soft-sphere configuration is not one the ranks run.
    #[cfg(feature = "soft-sphere")]
    #[error(transparent)]
    Config(#[from] crate::collide::soft_sphere::SoftSphereConfigError),
    /// A checkpoint's resting contacts cannot be held.
    #[cfg(feature = "time-of-contact")]
    #[error("checkpoint: {0}")]
    Contacts(#[from] crate::collide::time_of_contact::ranked::ContactRecordError),
}

/// What the exchanges of the steps so far moved, as seen by this rank.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DemTraffic {
    /// Row builds (each a migration and a ghost exchange).
    pub builds: u64,
    /// Migrations and ghost exchanges that kept the last build's pairs (time of contact).
    pub relinks: u64,
    /// Grains this rank sent away by migration.
    pub migrants: u64,
    /// Ghosts this rank sent at the last build (down and up).
    pub ghosts_sent: [usize; 2],
    /// Bytes sent by the ghost refreshes of every sub-step.
    pub refresh_bytes: u64,
    /// Bytes sent by the builds (grain records and contact states).
    pub build_bytes: u64,
    /// Bytes sent after the phases of the time-of-contact sweeps (the changed grains).
    pub phase_bytes: u64,
    /// Phases of the time-of-contact sweeps (each an exchange and a sum over the ranks).
    pub phases: u64,
    /// Resting contacts handed to a neighbour after a step, by ids (time of contact with
    /// contact dynamics).
    pub handed: u64,
    /// Position corrections of a neighbour's grains sent to it (the same).
    pub pushes: u64,
    /// Of this rank's own grains, those asleep after the last step (time of contact with
    /// sleeping).
    pub sleeping: u64,
}

/// Where this rank's time went, in seconds: the steps in all, and the computation in them (the
/// force and motion passes and the row builds); the rest is the exchanges and the waits for
/// the other ranks.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DemTimes {
    /// Wall time inside the steps.
    pub steps: f64,
    /// Of which computing.
    pub compute: f64,
}

/// Where the boxes look for a grain (`comm::exchange::Key`).
#[derive(Clone, Copy, Debug)]
pub enum RankKey<const D: usize> {
    /// Its centre's height: a dry run.
    Centre,
    /// The height of its halo point (eq. 13): with the gas, the ranks own the lattice cells the
    /// grains deposit into (`docs/model.md` §16).
    Halo(crate::gas::halo::Locator<D>),
}

impl<const D: usize> RankKey<D> {
    /// The key point of grain slot `i` (`comm::exchange::Key`).
    #[inline]
    pub fn point(&self, g: &Grains<D>, i: usize) -> crate::space::Vector<D> {
        match self {
            RankKey::Centre => g.pos[i],
            RankKey::Halo(l) => l.halo_point(&g.pos[i], g.radius[i]),
        }
    }

    /// The key height of grain slot `i`: its key point's vertical coordinate.
    #[inline]
    pub fn height(&self, g: &Grains<D>, i: usize) -> f64 {
        self.point(g, i)[D - 1]
    }
}

/// Grains per block of `gas`'s lattice decomposition, each grain counted in the block that
/// owns the lattice cell of its `key` height: the weights [`super::RankTeam::try_balanced`]
/// shares the blocks by (the same on every rank for the same state).
pub fn block_weights<const D: usize>(gas: &crate::gas::Gas<D>, grains: &Grains<D>, key: &RankKey<D>) -> Vec<u64> {
    let (blocks, cell) = (gas.slabs(), gas.grid().lattice());
    let top = gas.grid().cells()[D - 1] - 1;
    let mut weights = vec![0u64; blocks.len()];
    for i in 0..grains.len() {
        let j = ((key.height(grains, i) / cell).max(0.0) as usize).min(top);
        weights[blocks.block_of_layer(j)] += 1;
    }
    weights
}
