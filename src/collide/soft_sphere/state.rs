//! The soft-sphere backend's checkpoint state: what is saved, and the checks a restored state
//! passes before the unchecked kernels may trust it (see [`crate::persist`]).

use super::{BlockOut, SoftSphere};
use crate::grains::Grains;

impl<const D: usize> SoftSphere<D> {
    crate::persist::persisted!(
        outs,
        force,
        vpred,
        inv_mass,
        torque,
        omega,
        wpred,
        inv_inertia,
        wall_hist,
        wall_touch,
        wall_damp,
        ids,
        ready,
        min_mass,
        max_radius,
        wall_impulse,
        wall_time,
        reorders
    );

    /// Checkpoint: the pair list (tangential history), the forces of the last sub-step (reused
    /// by the first half-kick), spins, wall history, the wall dashpots (Hertz: per contact),
    /// cached per-grain constants and counters.
    /// and the per-block results (their count is the block count of the list). Not written:
    /// `perm` and `scratch_*` (overwritten before every use).
    pub(crate) fn save_state(&self, e: &mut crate::persist::Encoder) {
        self.list.save_state(e);
        self.save_fields(e);
    }
    /// Restore, checked against the scene's grain count (see [`crate::persist`]): the kernels
    /// read these arrays through raw pointers, so every length and every index of the list is
    /// checked before the state is kept; a refused load leaves the backend as built.
    pub(crate) fn load_state(
        &mut self,
        d: &mut crate::persist::Decoder<'_>,
    ) -> Result<(), crate::persist::DecodeError> {
        use crate::persist::{DecodeError, check_finite, check_len};
        let n = d.grains("the soft-sphere state")?;
        let mut s = self.clone();
        s.list.load_state(d)?;
        s.load_fields(d)?;
        let fr = s.friction_on();
        let per_grain = |what, len: usize, needed: bool| -> Result<(), DecodeError> {
            if needed || len != 0 { check_len(what, len, n) } else { Ok(()) }
        };
        // the state the kernels run on without preparing first (see `step`)
        let live = s.ready && s.ids.len() == n;
        // `prepare` carries spins and wall history over by identity
        let carried = fr && s.ids.len() == n;
        per_grain("the soft-sphere identities", s.ids.len(), false)?;
        per_grain("the soft-sphere spins", s.omega.len(), live && fr || carried)?;
        per_grain("the soft-sphere wall history", s.wall_hist.len(), live && fr || carried)?;
        per_grain("the soft-sphere forces", s.force.len(), live)?;
        per_grain("the soft-sphere predicted velocities", s.vpred.len(), live)?;
        per_grain("the soft-sphere inverse masses", s.inv_mass.len(), live)?;
        per_grain("the soft-sphere wall contact flags", s.wall_touch.len(), live)?;
        per_grain("the soft-sphere wall dashpots", s.wall_damp.len(), live)?;
        per_grain("the soft-sphere torques", s.torque.len(), live && fr)?;
        per_grain("the soft-sphere predicted spins", s.wpred.len(), live && fr)?;
        per_grain("the soft-sphere inverse inertias", s.inv_inertia.len(), live && fr)?;
        if live {
            if s.list.start.len() != n + 1 {
                return Err(DecodeError::Value {
                    what: "the soft-sphere pair list",
                    reason: "not built for these grains".into(),
                });
            }
            check_len("the soft-sphere block results", s.outs.len(), s.list.num_blocks())?;
            if fr {
                check_len("the soft-sphere tangential history", s.list.hist.len(), s.list.nbr.len())?;
            }
        }
        check_finite("the soft-sphere cached extremes", [s.min_mass, s.max_radius].iter())?;
        check_finite("the soft-sphere wall dashpots", s.wall_damp.iter().flatten())?;
        *self = s;
        Ok(())
    }

    /// The cached extremes and identities against the restored grains (a wrong lightest mass
    /// would size the sub-step: a zero one never ends a step).
    pub fn check_loaded(&self, grains: &Grains<D>) -> Result<(), crate::persist::DecodeError> {
        if !(self.ready && self.ids.len() == grains.len()) {
            return Ok(());
        }
        let m = grains.mass.iter().copied().fold(f64::INFINITY, f64::min);
        let bad = |what, reason: String| Err(crate::persist::DecodeError::Value { what, reason });
        if m.to_bits() != self.min_mass.to_bits() || grains.max_radius().to_bits() != self.max_radius.to_bits() {
            return bad(
                "the soft-sphere cached extremes",
                "they are not the grains' lightest mass and largest radius".into(),
            );
        }
        if self.ids != grains.id {
            return bad("the soft-sphere identities", "they are not the grains' order".into());
        }
        if let Some(i) = (0..grains.len()).find(|&i| {
            let e = (self.inv_mass[i] * grains.mass[i] - 1.0).abs();
            e.is_nan() || e >= 1e-12
        }) {
            return bad("the soft-sphere inverse masses", format!("grain {i}'s is not the inverse of its mass"));
        }
        Ok(())
    }
}

impl<const D: usize> BlockOut<D> {
    crate::persist::persisted!(contacts, max_overlap, wall, far, probe);
}

impl<const D: usize> crate::persist::Codec for BlockOut<D> {
    fn encode(&self, e: &mut crate::persist::Encoder) {
        self.save_fields(e);
        // the largest speed², no longer kept: its slot in the checkpoint format
        crate::persist::Codec::encode(&0.0f64, e);
    }
    fn decode(d: &mut crate::persist::Decoder<'_>) -> Result<Self, crate::persist::DecodeError> {
        let mut o = Self::default();
        o.load_fields(d)?;
        let _vmax2: f64 = d.get()?;
        Ok(o)
    }
}
