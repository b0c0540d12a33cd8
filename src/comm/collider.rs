//! The grain step across ranks, whichever collision backend the scene runs: the rank-side
//! twin of [`crate::collide::Collider`], one `match` per step (never per grain).

#[cfg(feature = "soft-sphere")]
use super::dem::RankDem;
use super::exchange::Local;
use super::grains::{DemTimes, DemTraffic, RankError};
#[cfg(feature = "time-of-contact")]
use super::toc::RankToc;
use super::{Comm, CommError};
use crate::collide::StepStats;
use crate::domain::Domain;
use crate::grains::Grains;

/// One rank's share of a run's grains and its collision backend.
#[derive(Clone, Debug)]
pub enum RankCollider<const D: usize> {
    /// Soft spheres ([`RankDem`]).
    #[cfg(feature = "soft-sphere")]
    SoftSphere(Box<RankDem<D>>),
    /// Time of contact ([`RankToc`]).
    #[cfg(feature = "time-of-contact")]
    TimeOfContact(Box<RankToc<D>>),
}

/// `$body` with `$c` bound to the backend, whichever it is.
macro_rules! each {
    ($self:expr, $c:ident => $body:expr) => {
        match $self {
            #[cfg(feature = "soft-sphere")]
            RankCollider::SoftSphere($c) => $body,
            #[cfg(feature = "time-of-contact")]
            RankCollider::TimeOfContact($c) => $body,
        }
    };
}

impl<const D: usize> RankCollider<D> {
    /// Before a gas step's deposit: every grain owned by the rank whose slab holds its key,
    /// the ghosts' state that of their owners (the first call sets the backend up for steps of
    /// `dt`).
    pub fn exchange_for_gas(&mut self, comm: &impl Comm, domain: &Domain<D>, dt: f64) -> Result<(), RankError> {
        let _ = dt;
        match self {
            #[cfg(feature = "soft-sphere")]
            RankCollider::SoftSphere(c) => c.exchange_for_gas(comm, domain, dt),
            #[cfg(feature = "time-of-contact")]
            RankCollider::TimeOfContact(c) => c.exchange_for_gas(comm, domain),
        }
    }

    /// The node layers beyond this rank's blocks (of node spacing `cell`) the drag must be
    /// current on for [`Self::gas_accelerations`]: one for the owned grains' cells (the soft
    /// spheres), as far as the ghosts' cells reach for the time of contact, whose ghosts then
    /// fly with their owners ([`RankToc::drag_layers`]).
    pub fn drag_layers(&self, cell: f64) -> usize {
        let _ = cell;
        match self {
            #[cfg(feature = "soft-sphere")]
            RankCollider::SoftSphere(_) => 1,
            #[cfg(feature = "time-of-contact")]
            RankCollider::TimeOfContact(c) => c.drag_layers(cell),
        }
    }

    /// The grains' accelerations from the gas after its step on this rank's blocks (the
    /// owned ones', and the time of contact's ghosts' too: [`RankToc::gas_accelerations`]).
    pub fn gas_accelerations(&mut self, gas: &crate::gas::Gas<D>, froude: f64) {
        each!(self, c => c.gas_accelerations(gas, froude))
    }

    /// One step `dt` (step number `step`), its statistics agreed by every rank.
    pub fn step(
        &mut self,
        comm: &impl Comm,
        domain: &Domain<D>,
        gravity: f64,
        dt: f64,
        step: u64,
    ) -> Result<StepStats, RankError> {
        each!(self, c => c.step(comm, domain, gravity, dt, step))
    }

    /// Every rank's owned grains at rank 0, in ascending id (`None` elsewhere).
    pub fn gather(&self, comm: &impl Comm) -> Result<Option<Grains<D>>, CommError> {
        each!(self, c => c.gather(comm))
    }

    /// This rank's grains: the owned ones first (ascending id), then the ghosts.
    pub fn local(&self) -> &Local<D> {
        each!(self, c => c.local())
    }

    /// The contact state a checkpoint carries, gathered at rank 0 (`None` elsewhere): the soft
    /// spheres' keyed rows; the time of contact's resting impulses keyed by ids (nothing under
    /// the paper's rules alone: the contacts are rebuilt from the grains).
    pub fn contact_records(&self, comm: &impl Comm) -> Result<Option<Vec<u8>>, CommError> {
        each!(self, c => c.contact_records(comm))
    }

    /// Continue from a checkpoint's [`Self::contact_records`] (a scene of `grains` grains).
    pub fn resume_from(&mut self, records: Vec<u8>, grains: usize) -> Result<(), RankError> {
        let _ = (&records, grains);
        match self {
            #[cfg(feature = "soft-sphere")]
            RankCollider::SoftSphere(c) => c.resume_from(records),
            #[cfg(feature = "time-of-contact")]
            RankCollider::TimeOfContact(c) => c.resume_from(&records, grains)?,
        }
        Ok(())
    }

    /// The exchanges so far.
    pub fn traffic(&self) -> DemTraffic {
        each!(self, c => c.traffic())
    }

    /// The ranks' boxes.
    pub fn grid(&self) -> &super::RankGrid<D> {
        each!(self, c => c.grid())
    }

    /// Where the time of the steps so far went.
    pub fn times(&self) -> DemTimes {
        each!(self, c => c.times())
    }
}
