//! One pressure step of the gas (eq. 8 with its sources, M14), on the threads of this process
//! or on the blocks a rank team owns (`docs/model.md` §12, §16).

use super::{Gas, GasError};
use crate::decomp::team::Team;
use crate::gas::pressure::PressureStats;

impl<const D: usize> Gas<D> {
    /// The step of [`Gas::try_step`] (`team`: [`crate::decomp::team::Threads`]) and of
    /// [`Gas::try_step_on`]: the sources and the ledger summed over every block's leaves, the
    /// backend's step, the gradient, and across ranks the ghost layer of the field eq. 17 reads.
    pub(super) fn try_step_team<T: Team>(
        &mut self,
        team: &T,
        t: f64,
        dt: f64,
        extra: Option<&[f64]>,
    ) -> Result<PressureStats, GasError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(GasError::BadTimeStep(dt));
        }
        // S_k = -ΔV (∇·u)_k + sources (step means), block by block.
        let starts = self.slabs.node_starts();
        let (dirichlet, divergence) = (&self.system.dirichlet, &self.fields.divergence);
        let displaced = team.sum(starts, &mut self.system.source[..], &|b, source: &mut [f64]| {
            let mut sum = 0.0;
            for (i, s) in source.iter_mut().enumerate() {
                let k = starts[b] + i;
                *s = if dirichlet[k] { 0.0 } else { -divergence[k] };
                sum += *s;
            }
            sum
        });
        let mut injected = 0.0;
        for src in &self.injection {
            let amount = src.source.amount(t, dt);
            for (&k, &w) in src.nodes.iter().zip(&src.share) {
                self.system.source[k] += amount * w / dt;
            }
            injected += amount;
        }
        if let Some(q) = extra {
            for k in 0..self.grid.len() {
                if !self.system.dirichlet[k] {
                    let s = q[k] * self.grid.control_volume(k);
                    self.system.source[k] += s;
                    injected += s * dt;
                }
            }
        }
        let mut removed = 0.0;
        for src in &self.removal {
            let amount = src.source.amount(t, dt);
            for (&k, &w) in src.nodes.iter().zip(&src.share) {
                self.system.source[k] -= amount * w / dt;
            }
            removed += amount;
        }
        self.previous.copy_from_slice(&self.pressure);
        let stats = self.backend.try_advance_on(team, &self.system, &mut self.pressure, dt)?;
        let (system, pressure, previous) = (&self.system, &self.pressure, &self.previous);
        let [stored, turnover] = team.sums(starts, (), &|b, ()| {
            let (mut stored, mut turnover) = (0.0, 0.0);
            for k in starts[b]..starts[b + 1] {
                if !system.dirichlet[k] {
                    let ds = system.storage[k] * (pressure[k] - previous[k]);
                    stored += ds;
                    turnover += ds.abs() + dt * system.source[k].abs();
                }
            }
            [stored, turnover]
        });
        let turnover = turnover + stats.outflow.abs();
        let b = &mut self.balance;
        b.stored += stored;
        b.injected += injected;
        b.removed += removed;
        b.left += stats.outflow;
        b.displaced += displaced * dt;
        b.steps += 1;
        b.turnover += turnover;
        self.last = stats;
        self.update_gradient();
        if team.members() > 1 {
            // eq. 17 reads the corners of a grain's cell: the layer above the owned blocks too
            let (starts, layer) = (self.slabs.node_starts(), self.slabs.layer());
            let drag =
                if self.wall_pairs.is_empty() { &mut self.fields.gradient_over_solid } else { &mut self.drag_pooled };
            team.halo(starts, layer, D, crate::space::flatten_mut(drag));
        }
        Ok(stats)
    }
}
