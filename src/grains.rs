//! `Grains<D>`: the grains as a structure of arrays.
//!
//! Masses are proportional to grain measure (area in 2D, volume in 3D) with unit material
//! density (`docs/model.md` §7). `accel` holds the per-grain
//! acceleration from the gas, `-Pe⁻¹ (∇P/φs)|_i / Fr` (eq. 10, 17); gravity is added by the
//! collision backend from the scene's Froude number.

use crate::space::{Vector, grain_measure};

/// Sentinel in [`Grains::last_collision`]: the grain has never collided.
pub(crate) const NEVER: u64 = u64::MAX;
/// A tag that a restart takes from the checkpoint: the layer colours of a settled bed follow
/// the settled heights, which a restart does not recompute (`scene::build_for_restart`).
pub(crate) const TAG_FROM_CHECKPOINT: u32 = u32::MAX;

/// The grains, one entry per grain in each array (a slot). Storage is reordered by cell from
/// time to time ([`Self::permute`]): [`Self::id`] is a grain's identity, not its slot.
#[derive(Clone, Debug, Default)]
pub struct Grains<const D: usize> {
    /// Centre positions.
    pub pos: Vec<Vector<D>>,
    /// Velocities.
    pub vel: Vec<Vector<D>>,
    /// Radii.
    pub radius: Vec<f64>,
    /// Mass = grain measure (unit density).
    pub mass: Vec<f64>,
    /// Colour/tag (paper Fig. 3, 5: the layer colour).
    pub tag: Vec<u32>,
    /// Stable identity, preserved when grains are reordered for locality.
    pub id: Vec<u32>,
    /// Acceleration from the gas (zero in a dry scene).
    pub accel: Vec<Vector<D>>,
    /// Step index of the last collision (`NEVER` if none): the time-of-contact rule
    /// (`docs/model.md` §8). The collision backends' bookkeeping; reset it with
    /// [`Self::forget_collisions`].
    pub(crate) last_collision: Vec<u64>,
    /// Number of collisions suffered so far.
    pub collisions: Vec<u64>,
}

impl<const D: usize> Grains<D> {
    /// No grains, room for `n` ([`Self::push`] adds them).
    pub fn with_capacity(n: usize) -> Self {
        Self {
            pos: Vec::with_capacity(n),
            vel: Vec::with_capacity(n),
            radius: Vec::with_capacity(n),
            mass: Vec::with_capacity(n),
            tag: Vec::with_capacity(n),
            id: Vec::with_capacity(n),
            accel: Vec::with_capacity(n),
            last_collision: Vec::with_capacity(n),
            collisions: Vec::with_capacity(n),
        }
    }

    /// The number of grains.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// No grains.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Forget every grain's collision history (the last collision that sets the elastic rule
    /// of `docs/model.md` §8, and the collision counts), as for grains that never collided:
    /// for a state placed into a simulation from outside (then call
    /// [`crate::collide::CollisionBackend::invalidate`]).
    pub fn forget_collisions(&mut self) {
        self.last_collision.fill(NEVER);
        self.collisions.fill(0);
    }

    /// Append a grain; its mass is its measure (`docs/model.md` §7), its id its slot.
    ///
    /// ```
    /// use grainflow::{grains::Grains, space::Vector};
    /// let mut g = Grains::<2>::with_capacity(2);
    /// g.push(Vector::<2>::new(1.0, 1.0), Vector::<2>::new(0.0, -1.0), 0.5, 0);
    /// g.push(Vector::<2>::new(2.0, 1.0), Vector::<2>::zeros(), 0.5, 1);
    /// assert_eq!(g.mass[0], std::f64::consts::PI * 0.25);
    /// assert_eq!(g.kinetic_energy(), 0.5 * g.mass[0]);
    /// assert_eq!(g.id, [0, 1]);
    /// ```
    pub fn push(&mut self, pos: Vector<D>, vel: Vector<D>, radius: f64, tag: u32) {
        let id = self.len() as u32;
        self.pos.push(pos);
        self.vel.push(vel);
        self.radius.push(radius);
        self.mass.push(grain_measure::<D>(radius));
        self.tag.push(tag);
        self.id.push(id);
        self.accel.push(Vector::zeros());
        self.last_collision.push(NEVER);
        self.collisions.push(0);
    }

    /// The largest radius (a max, exact in any order: over the fixed grain chunks, on as many
    /// threads as the pool has; the time-of-contact step asks every step).
    pub fn max_radius(&self) -> f64 {
        let chunk = crate::decomp::GRAIN_CHUNK;
        let r = &self.radius;
        crate::decomp::exec::over_chunks(
            r.len(),
            chunk,
            (),
            &|c, ()| r[c * chunk..((c + 1) * chunk).min(r.len())].iter().copied().fold(0.0, f64::max),
            &f64::max,
        )
    }

    /// The smallest radius (∞ without grains).
    pub fn min_radius(&self) -> f64 {
        self.radius.iter().copied().fold(f64::INFINITY, f64::min)
    }

    /// Total grain measure Σ V_i.
    pub fn total_measure(&self) -> f64 {
        self.mass.iter().sum()
    }

    /// Σ ½ m v².
    pub fn kinetic_energy(&self) -> f64 {
        self.mass.iter().zip(&self.vel).map(|(m, v)| 0.5 * m * v.norm_squared()).sum()
    }

    /// Σ m g z with `g = 1/Fr` (nondimensional, eq. 11).
    pub fn potential_energy(&self, gravity: f64) -> f64 {
        let z = D - 1;
        self.mass.iter().zip(&self.pos).map(|(m, x)| m * gravity * x[z]).sum()
    }

    /// Σ m v.
    pub fn momentum(&self) -> Vector<D> {
        self.mass.iter().zip(&self.vel).fold(Vector::zeros(), |acc, (m, v)| acc + v * *m)
    }

    /// Reorder all arrays by `perm` (new index k holds old grain `perm[k]`), through the
    /// caller's workspace: no allocation once the workspace has grown to the grain count.
    pub fn permute(&mut self, perm: &[u32], work: &mut PermuteWork<D>) {
        permute_into(&mut self.pos, perm, &mut work.vectors);
        permute_into(&mut self.vel, perm, &mut work.vectors);
        permute_into(&mut self.accel, perm, &mut work.vectors);
        permute_into(&mut self.radius, perm, &mut work.reals);
        permute_into(&mut self.mass, perm, &mut work.reals);
        permute_into(&mut self.tag, perm, &mut work.labels);
        permute_into(&mut self.id, perm, &mut work.labels);
        permute_into(&mut self.last_collision, perm, &mut work.counts);
        permute_into(&mut self.collisions, perm, &mut work.counts);
    }

    /// The slots in ascending id (ids are unique: one order).
    pub fn id_order(&self) -> Vec<usize> {
        let mut order: Vec<usize> = (0..self.len()).collect();
        order.sort_unstable_by_key(|&i| self.id[i]);
        order
    }

    /// Put the slots in ascending id (`perm`, `work`: the caller's scratch).
    pub fn sort_by_id(&mut self, perm: &mut Vec<u32>, work: &mut PermuteWork<D>) {
        perm.clear();
        perm.extend(0..self.len() as u32);
        let id = &self.id;
        perm.sort_unstable_by_key(|&i| id[i as usize]);
        self.permute(perm, work);
    }

    /// Check every number is finite; the name of the first bad field otherwise.
    pub fn first_non_finite(&self) -> Option<(usize, &'static str)> {
        for i in 0..self.len() {
            if !self.pos[i].iter().all(|x| x.is_finite()) {
                return Some((i, "position"));
            }
            if !self.vel[i].iter().all(|x| x.is_finite()) {
                return Some((i, "velocity"));
            }
        }
        None
    }
}

impl<const D: usize> Grains<D> {
    crate::persist::persisted!(pos, vel, radius, mass, tag, id, accel, last_collision, collisions);
}

impl<const D: usize> crate::persist::Codec for Grains<D> {
    fn encode(&self, e: &mut crate::persist::Encoder) {
        self.save_fields(e);
    }
    fn decode(d: &mut crate::persist::Decoder<'_>) -> Result<Self, crate::persist::DecodeError> {
        let mut g = Self::default();
        g.load_fields(d)?;
        let n = g.pos.len();
        let lens = [g.vel.len(), g.radius.len(), g.mass.len(), g.tag.len(), g.id.len(), g.accel.len()];
        if lens.iter().chain([g.last_collision.len(), g.collisions.len()].iter()).any(|&l| l != n) {
            return Err(crate::persist::DecodeError::Invalid("grain arrays of different lengths".into()));
        }
        Ok(g)
    }
}

/// Scratch buffers for [`Grains::permute`], one per element type.
#[derive(Clone, Debug, Default)]
pub struct PermuteWork<const D: usize> {
    vectors: Vec<Vector<D>>,
    reals: Vec<f64>,
    labels: Vec<u32>,
    counts: Vec<u64>,
}

/// `v ← v[perm]` through `scratch` (swapped with `v`, so both keep their capacity).
pub fn permute_into<T: Copy>(v: &mut Vec<T>, perm: &[u32], scratch: &mut Vec<T>) {
    scratch.clear();
    scratch.extend(perm.iter().map(|&p| v[p as usize]));
    std::mem::swap(v, scratch);
}
