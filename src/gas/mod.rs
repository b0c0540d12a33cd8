//! # The gas: a Darcy pressure field on a coarse lattice (paper §II A, C; eqs. 1, 8, 13–17)
//!
//! The gas is not resolved between grains. Its pressure deviation `P` (units of `P0`) lives on
//! the nodes of a lattice of constant `l` ([`grid`]) and obeys, nondimensionally (eq. 8),
//!
//! ```text
//!   φ ∂P/∂t = Pe⁻¹ ∇·(κ ∇P) - ∇·u + q,        κ/κ0 = (1 - φs)³ / φs²   (eq. 1)
//! ```
//!
//! with the solid fraction `φs`, porosity `φ`, and grain velocity `u` deposited from the grains
//! by the halo (eqs. 13–16, [`halo`], [`fields`]); the gas pushes the grains with the
//! acceleration `-(Fr Pe)⁻¹ (∇P/φs)|_i` interpolated back by the same halo (eqs. 10, 17).
//!
//! ## Map
//! - [`grid`] — nodes `x_k = k l` including wall nodes; control volumes (half cells on walls).
//! - [`halo`] — the hat `s(x - x_k)` and its deposit/interpolation loops over the `2^D` corners.
//! - [`fields`] — `φs` (cut and uncut), `φ`, `κ`, `u`, `∇·u` (flux form), `∇P` at nodes.
//! - [`boundary`] — walls, the open or closed top, injection and removal regions.
//! - [`system`] — eq. 8 integrated over control volumes, `C dP/dt = -A P + S` (SPD).
//! - [`pressure`] — the backends behind [`pressure::PressureSolver`]: explicit (sub-stepping
//!   forward Euler), implicit (θ-scheme + MIC(0)-PCG), direct (θ-scheme + sparse Cholesky).
//! - [`Gas`] — the façade the coupled time loop calls: [`Gas::deposit`], [`Gas::try_step`],
//!   [`Gas::grain_acceleration`], [`Gas::balance`].
//!
//! Every stage runs block by block over the lattice's decomposition ([`crate::decomp::Slabs`],
//! `GasConfig::block_nodes`), on as many threads as the pool has, with the same bits for any
//! number of them (`paper/parallel.md`).
//!
//! ## Decisions (see each module for the argument)
//! - Storage `φ` uses the uncut solid fraction; `κ`, `u` and the drag use the cut one.
//! - Face permeability: harmonic mean of the node values.
//! - `∇P` at a wall node: one-sided difference for the normal component (the alternative,
//!   zero, reproduces the paper's stationary bottom layer).
//! - Injection: a total rate shared by control volume over the region's non-Dirichlet nodes.
//! - Halo at walls: eq. 13, then each wall node pooled with its inner neighbour, so that a
//!   settled bed deposits a uniform `φs` on wall nodes too (issue 15; [`halo`]).
//!
//! ## Measured (details and tables in `paper/pressure.md`)
//! Spatial order 2.00 (2D and 3D, varying κ); BE order 0.99, CN 2.00; ledger residual ≤ 1e-13
//! (closed box) and ≤ 4e-16 (coupled, moving grains); one step on the 61 × 85 bed at Pe = 2e-4,
//! Δt = 1e-3 with coefficients changing each step: implicit BE 0.28 ms (MIC(0)-PCG at a tolerance of
//! 1e-8 in the bench, the default being 1e-6; ~7 iterations), explicit 2.6 ms (150 sub-steps), direct 2.2 ms.
//!
//! ## The gas ledger ([`GasBalance`])
//! Per step, summed over unknown nodes: `stored = Σ c_k (P^{n+1}_k - P^n_k)` with the storage
//! `c_k = ΔV_k φ_k` of the step (the new level: fields are deposited before the step),
//! `injected`/`removed` the exact source volumes of the step, `displaced = -Δt Σ ΔV (∇·u)`
//! (grain volume flowing into the unknown nodes, zero to round-off in a walled box),
//! `left` the discrete flux into the Dirichlet nodes. The discrete scheme satisfies
//! `stored + removed + left = injected + displaced` exactly; the residual is round-off.

#![allow(clippy::needless_range_loop)] // index loops over nodes and axes read like the equations

pub mod boundary;
mod error;
pub mod fields;
pub mod grid;
pub mod halo;
mod nodes;
pub mod pressure;
mod step;
pub mod system;

use crate::decomp::Slabs;
use crate::decomp::exec;
use crate::decomp::team::Team;
use crate::domain::Domain;
use crate::grains::Grains;
use crate::space::Vector;

pub use boundary::{NodeRegion, Source, TopBoundary};
pub use error::GasError;
pub use fields::{FaceMean, FieldConfig, Fields, GasFlux, StoragePorosity, WallGradient};
pub use grid::Grid;
pub use halo::WallDeposit;
pub use pressure::{PressureBackend, PressureSolver, PressureStats, SolverConfig};
pub use system::PressureSystem;

use boundary::ResolvedSource;

/// Lattices with fewer nodes than this take their pressure step on the calling thread
/// ([`exec::serial_below`]): a PCG iteration there is a few µs of work per region, less than
/// waking the pool's workers costs, so two threads were slower than one on the 61 × 85
/// lattice of Fig. 5 (`paper/scaling.md`). The blocks and sums are unchanged, so are the bits.
pub const PRESSURE_FORK_MIN_NODES: usize = 16_384;

/// Configuration of the gas.
#[derive(Clone, Debug, PartialEq)]
pub struct GasConfig {
    /// Péclet number `Pe = ρg g l / P0` (paper: 2e-4).
    pub peclet: f64,
    /// Solid-fraction cutoff `φmin` (paper: 0.25).
    pub phi_min: f64,
    /// Lattice constant `l` (the length unit: 1).
    pub lattice: f64,
    /// Open (`P = 0`) or closed top.
    pub top: TopBoundary,
    /// Pressure backend.
    pub solver: SolverConfig,
    /// Gas injection sources.
    pub injection: Vec<Source>,
    /// Gas removal sinks (rates are positive numbers: the volume removed per unit time).
    pub removal: Vec<Source>,
    /// Cap on the cut solid fraction (guard, default 0.9).
    pub phi_s_max: f64,
    /// Face permeability mean (default harmonic).
    pub face_mean: FaceMean,
    /// Which `φs` the storage uses (default uncut).
    pub storage: StoragePorosity,
    /// `∇P` at wall nodes (default one-sided).
    pub wall_gradient: WallGradient,
    /// Halo at walls (default: pooled wall nodes).
    pub wall_deposit: WallDeposit,
    /// The gas flux of the Darcy term (default: the model as written; [`GasFlux::Eq18`]: the
    /// paper's eq. 18 reading, settling at eq. 20).
    pub flux: GasFlux,
    /// Nodes per block of the lattice's decomposition (default [`crate::decomp::BLOCK_NODES`];
    /// whole layers). Fixes the parallel work units, the order of every reduction and the
    /// blocks of the block preconditioner, never the number of threads.
    pub block_nodes: usize,
    /// Lattices with fewer nodes take the pressure step on the calling thread (default
    /// [`PRESSURE_FORK_MIN_NODES`]; the bits do not depend on it).
    pub parallel_min_nodes: usize,
}

impl Default for GasConfig {
    /// The paper's gas: `Pe = 2e-4`, `φmin = 0.25`, `l = 1`, open top, backward Euler +
    /// MIC(0)-PCG at relative tolerance `1e-6`, no sources.
    fn default() -> Self {
        Self {
            peclet: 2e-4,
            phi_min: 0.25,
            lattice: 1.0,
            top: TopBoundary::Open,
            solver: SolverConfig::default(),
            injection: Vec::new(),
            removal: Vec::new(),
            phi_s_max: 0.9,
            face_mean: FaceMean::Harmonic,
            storage: StoragePorosity::Uncut,
            wall_gradient: WallGradient::OneSided,
            wall_deposit: WallDeposit::Pooled,
            flux: GasFlux::Model,
            block_nodes: crate::decomp::BLOCK_NODES,
            parallel_min_nodes: PRESSURE_FORK_MIN_NODES,
        }
    }
}

/// The cumulative gas ledger (volumes at `P0`, nondimensional).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GasBalance {
    /// `Σ_steps Σ_k ΔV_k φ_k (P^{n+1}_k - P^n_k)` over unknown nodes.
    pub stored: f64,
    /// Gas injected by the sources (and by extra source fields).
    pub injected: f64,
    /// Gas removed by the sinks.
    pub removed: f64,
    /// Gas that left through the open top (discrete flux into the Dirichlet nodes).
    pub left: f64,
    /// Gas displaced by the grains into the unknown nodes, `-Σ_steps Δt Σ_k ΔV_k (∇·u)_k`.
    pub displaced: f64,
    /// Number of steps taken.
    pub steps: u64,
    /// Gross turnover `Σ_steps [Σ_k |c_k (P^{n+1}_k - P^n_k)| + Δt Σ_k |S_k| + |outflow|]`: the
    /// sum of the magnitudes of the ledger's terms, the scale of its round-off.
    pub turnover: f64,
}

impl GasBalance {
    /// `stored + removed + left - injected - displaced`: zero up to round-off.
    pub fn residual(&self) -> f64 {
        self.stored + self.removed + self.left - self.injected - self.displaced
    }

    /// `|residual|` relative to the largest ledger entry or the gross turnover, whichever is
    /// larger. The turnover matters when the net entries cancel: in a large box of nearly
    /// still grains `stored` is a sum of 10⁵–10⁶ terms of both signs whose net is 10⁻⁸ of their
    /// magnitudes, and the round-off of that sum, ~1e-16 of the magnitudes, measured against
    /// the net alone read as a broken ledger (stress suite, 10⁶ grains: 7e-10).
    pub fn relative_residual(&self) -> f64 {
        let scale = [self.stored, self.injected, self.removed, self.left, self.displaced, self.turnover]
            .iter()
            .fold(0.0f64, |a, b| a.max(b.abs()));
        if scale == 0.0 { 0.0 } else { self.residual().abs() / scale }
    }
}

/// The gas: lattice, fields, pressure and its backend.
#[derive(Debug)]
pub struct Gas<const D: usize> {
    cfg: GasConfig,
    fields_cfg: FieldConfig,
    grid: Grid<D>,
    fields: Fields<D>,
    system: PressureSystem<D>,
    backend: PressureBackend<D>,
    pressure: Vec<f64>,
    previous: Vec<f64>,
    injection: Vec<ResolvedSource>,
    removal: Vec<ResolvedSource>,
    balance: GasBalance,
    last: PressureStats,
    /// The lattice's blocks (a copy is in the system).
    slabs: Slabs,
    /// The blocks whose node fields, coefficients and gradient this process forms (all but in
    /// a rank run, [`Self::compute_blocks`]).
    active: std::ops::Range<usize>,
    /// Each grain's halo cell and block from the last [`Self::deposit`] (a workspace, not state).
    work: halo::DepositWork<D>,
    /// The wall-node pairs pooled by the deposit (empty unless the wall deposit pools).
    wall_pairs: Vec<[u32; 2]>,
    /// `∇P/φs` through the adjoint of the pooling (what the grains read when it pools).
    drag_pooled: Vec<Vector<D>>,
}

impl<const D: usize> Gas<D> {
    /// Build the gas on `domain` with `cfg`. The fields start gas-only (`φs = 0`, cut to
    /// `φmin`), `P = 0`.
    pub fn try_new(domain: &Domain<D>, cfg: &GasConfig) -> Result<Self, GasError> {
        const { crate::space::assert_supported::<D>() };
        check_positive("peclet", cfg.peclet)?;
        if !(cfg.phi_min > 0.0 && cfg.phi_min < 1.0) {
            return Err(GasError::InvalidParameter {
                name: "phi_min",
                value: cfg.phi_min,
                reason: "must lie in (0, 1)",
            });
        }
        if !(cfg.phi_s_max >= cfg.phi_min && cfg.phi_s_max < 1.0) {
            return Err(GasError::InvalidParameter {
                name: "phi_s_max",
                value: cfg.phi_s_max,
                reason: "must lie in [phi_min, 1)",
            });
        }
        let grid = Grid::try_new(domain, cfg.lattice)?;
        let dirichlet = boundary::dirichlet_mask(&grid, cfg.top);
        let resolve = |list: &[Source], what| -> Result<Vec<ResolvedSource>, GasError> {
            list.iter().enumerate().map(|(i, s)| ResolvedSource::try_new(&grid, s, &dirichlet, what, i)).collect()
        };
        let injection = resolve(&cfg.injection, "injection")?;
        let removal = resolve(&cfg.removal, "removal")?;
        let fields_cfg = FieldConfig {
            phi_min: cfg.phi_min,
            phi_s_max: cfg.phi_s_max,
            storage: cfg.storage,
            wall_gradient: cfg.wall_gradient,
            flux: cfg.flux,
        };
        let n = grid.len();
        let slabs = Slabs::new(&grid.nodes(), grid.periodic()[D - 1], cfg.block_nodes);
        let mut fields = Fields::new(n);
        let active = 0..slabs.len();
        fields.update_from_deposit(&grid, &fields_cfg, &slabs, &active);
        let mut system = PressureSystem::new(&grid, dirichlet, slabs.clone());
        system.update_coefficients(&grid, &fields, (cfg.peclet, cfg.face_mean), &active);
        let backend = PressureBackend::try_new(&cfg.solver, &system)?;
        let wall_pairs = if cfg.wall_deposit.pools() { halo::wall_pairs(&grid) } else { Vec::new() };
        let drag_pooled = if wall_pairs.is_empty() { Vec::new() } else { vec![Vector::zeros(); n] };
        Ok(Self {
            cfg: cfg.clone(),
            fields_cfg,
            grid,
            fields,
            system,
            backend,
            pressure: vec![0.0; n],
            previous: vec![0.0; n],
            injection,
            removal,
            balance: GasBalance::default(),
            last: PressureStats::default(),
            slabs,
            active,
            work: halo::DepositWork::default(),
            wall_pairs,
            drag_pooled,
        })
    }

    /// The gas without grains (`φs = 0` everywhere, cut to `φmin`).
    pub fn gas_only(domain: &Domain<D>, cfg: &GasConfig) -> Result<Self, GasError> {
        Self::try_new(domain, cfg)
    }

    /// Deposit the grains: `φs`, `φ`, `κ`, `u`, `∇·u` (eqs. 1, 13–16) and the coefficients of
    /// eq. 8.
    pub fn deposit(&mut self, grains: &Grains<D>) {
        self.deposit_sums(grains);
        self.finish_deposit();
    }

    /// [`Self::deposit`] on the blocks `team` owns, from `grains`: the grains whose lattice
    /// cells those blocks own, followed by the ghosts of at least the top cell row below them
    /// (`comm::exchange::ghosts` with a range of a lattice cell or more). The node sums one
    /// layer beyond the owned blocks come from their owners before the fields are formed, so
    /// the owned nodes get the bits of a deposit of all grains in the same order.
    pub fn deposit_on<T: Team>(&mut self, team: &T, grains: &Grains<D>) {
        self.deposit_shared(grains, |slabs, volume, momentum| {
            let (starts, layer) = (slabs.node_starts(), slabs.layer());
            team.halo(starts, layer, 1, volume);
            team.halo(starts, layer, D, momentum);
        });
    }

    /// [`Self::deposit`] with the node sums handed on by `share` before the fields are formed:
    /// `share(blocks, volume, momentum)` (the momentum flat, `D` numbers per node) makes them
    /// complete wherever the fields will be read — on a rank, its own blocks and one node
    /// layer beyond ([`Self::deposit_on`]: from the neighbours' blocks; across two partitions
    /// of the blocks, `comm::RankTeam::redistribute`).
    pub fn deposit_shared(&mut self, grains: &Grains<D>, share: impl FnOnce(&Slabs, &mut [f64], &mut [f64])) {
        self.deposit_sums(grains);
        let momentum = crate::space::flatten_mut(&mut self.fields.deposit_momentum);
        share(&self.slabs, &mut self.fields.deposit_volume, momentum);
        self.finish_deposit();
    }

    /// Hand on the node field eq. 17 interpolates (`∇P/φs`, pooled at the walls if the deposit
    /// pools; flat, `D` numbers per node) by `share(blocks, field)`: after
    /// [`Self::try_step_on`] it is current on the team's blocks and one node layer beyond.
    pub fn share_drag(&mut self, share: impl FnOnce(&Slabs, &mut [f64])) {
        let drag =
            if self.wall_pairs.is_empty() { &mut self.fields.gradient_over_solid } else { &mut self.drag_pooled };
        share(&self.slabs, crate::space::flatten_mut(drag));
    }

    /// The blocks of the lattice (the decomposition every parallel stage runs over).
    pub fn slabs(&self) -> &Slabs {
        &self.slabs
    }

    /// Form the node fields, the coefficients of eq. 8 and `∇P` on the blocks `blocks` only
    /// (a rank's own blocks and one either side, whose node layer next to them it reads); the
    /// other nodes keep whatever they held. All blocks unless this was called.
    pub fn compute_blocks(&mut self, blocks: std::ops::Range<usize>) {
        self.active = blocks.start.min(self.slabs.len())..blocks.end.min(self.slabs.len());
    }

    /// The node sums of the deposit (eqs. 15–16 before division), pooled at the walls.
    fn deposit_sums(&mut self, grains: &Grains<D>) {
        halo::deposit(
            &self.grid,
            &self.slabs,
            self.cfg.wall_deposit,
            &grains.pos,
            &grains.vel,
            &grains.radius,
            &grains.mass,
            &mut self.fields.deposit_volume,
            &mut self.fields.deposit_momentum,
            &mut self.work,
        );
        halo::pool_walls(&self.wall_pairs, &mut self.fields.deposit_volume);
        halo::pool_walls(&self.wall_pairs, &mut self.fields.deposit_momentum);
    }

    /// The fields and coefficients from the node sums.
    fn finish_deposit(&mut self) {
        self.fields.update_from_deposit(&self.grid, &self.fields_cfg, &self.slabs, &self.active);
        self.refresh_drag();
        self.refresh_coefficients();
    }

    /// The pooled copy of `∇P/φs` (see [`halo::pool_walls_adjoint`]); nothing unless pooling.
    fn refresh_drag(&mut self) {
        if !self.wall_pairs.is_empty() {
            self.drag_pooled.copy_from_slice(&self.fields.gradient_over_solid);
            halo::pool_walls_adjoint(&self.wall_pairs, &mut self.drag_pooled);
        }
    }

    /// The node field eq. 17 interpolates to the grains: `∇P/φs`, through the adjoint of the
    /// wall pooling if the deposit pools.
    fn drag(&self) -> &[Vector<D>] {
        if self.wall_pairs.is_empty() { &self.fields.gradient_over_solid } else { &self.drag_pooled }
    }

    /// Prescribe the uncut solid fraction node by node (grain velocity zero); for gas-only
    /// studies and manufactured solutions.
    pub fn set_solid_fraction(&mut self, mut phi_s: impl FnMut(&Vector<D>) -> f64) {
        for k in 0..self.grid.len() {
            self.fields.solid_fraction_raw[k] = phi_s(&self.grid.position(k));
        }
        self.fields.deposit_momentum.fill(Vector::zeros());
        self.fields.update_from_solid_fraction(&self.grid, &self.fields_cfg, &self.slabs);
        self.refresh_drag();
        self.refresh_coefficients();
    }

    /// Set the pressure node by node (Dirichlet nodes keep `P = 0`). Does not touch the ledger.
    pub fn set_pressure(&mut self, mut p: impl FnMut(&Vector<D>) -> f64) {
        for k in 0..self.grid.len() {
            self.pressure[k] = if self.system.dirichlet[k] { 0.0 } else { p(&self.grid.position(k)) };
        }
        self.update_gradient();
    }

    /// Set `P` node by node from `p` (a saved field on the same lattice; `init = "state"`),
    /// zero on the Dirichlet nodes of this scene's boundary.
    pub fn set_pressure_values(&mut self, p: &[f64]) {
        assert_eq!(p.len(), self.grid.len(), "a pressure field of another lattice");
        for (k, &v) in p.iter().enumerate() {
            self.pressure[k] = if self.system.dirichlet[k] { 0.0 } else { v };
        }
        self.previous.copy_from_slice(&self.pressure);
        self.update_gradient();
    }

    fn refresh_coefficients(&mut self) {
        let (pe, mean) = (self.cfg.peclet, self.cfg.face_mean);
        self.system.update_coefficients(&self.grid, &self.fields, (pe, mean), &self.active);
    }

    /// Advance `P` from `t` to `t + dt` with the configured sources.
    pub fn try_step(&mut self, t: f64, dt: f64) -> Result<PressureStats, GasError> {
        exec::serial_below(self.grid.len(), self.cfg.parallel_min_nodes, || self.try_step_inner(t, dt, None))
    }

    /// As [`Self::try_step`], plus a source density field `q_k` (volume per unit volume and
    /// time, step mean; for θ-schemes pass `θ q(t+dt) + (1-θ) q(t)` to keep the order).
    pub fn try_step_with_source(&mut self, t: f64, dt: f64, q: &[f64]) -> Result<PressureStats, GasError> {
        if q.len() != self.grid.len() {
            return Err(GasError::SourceLength { got: q.len(), expected: self.grid.len() });
        }
        exec::serial_below(self.grid.len(), self.cfg.parallel_min_nodes, || self.try_step_inner(t, dt, Some(q)))
    }

    /// [`Self::try_step`] on the blocks `team` owns (after [`Self::deposit_on`]): the implicit
    /// backend with a block preconditioner; on return the pressure and the field that eq. 17
    /// interpolates are current on the owned nodes and one layer beyond, the ledger the same on
    /// every member.
    pub fn try_step_on<T: Team>(&mut self, team: &T, t: f64, dt: f64) -> Result<PressureStats, GasError> {
        exec::serial_below(self.grid.len(), self.cfg.parallel_min_nodes, || self.try_step_team(team, t, dt, None))
    }

    fn try_step_inner(&mut self, t: f64, dt: f64, extra: Option<&[f64]>) -> Result<PressureStats, GasError> {
        self.try_step_team(&crate::decomp::team::Threads, t, dt, extra)
    }

    fn update_gradient(&mut self) {
        self.fields.update_gradient(
            &self.grid,
            &self.pressure,
            &self.system.dirichlet,
            self.cfg.wall_gradient,
            &self.slabs,
            &self.active,
        );
        self.refresh_drag();
    }

    /// `grains.accel[i] = -(Fr Pe)⁻¹ Σ_k s(x_i - x_k) (∇P/φs)_k` (eqs. 10, 17; cut `φs`), each
    /// grain located afresh on the lattice.
    pub fn grain_acceleration(&self, grains: &mut Grains<D>, froude: f64) {
        let scale = -1.0 / (froude * self.cfg.peclet);
        let drag = self.drag();
        let locator = halo::Locator::new(&self.grid, self.cfg.wall_deposit);
        let (pos, radius) = (&grains.pos, &grains.radius);
        let mut chunks = Vec::new();
        crate::decomp::chunk_starts(pos.len(), crate::decomp::GRAIN_CHUNK, &mut chunks);
        exec::for_each(&chunks, &mut grains.accel[..], &|c, accel: &mut [Vector<D>]| {
            for (a, i) in accel.iter_mut().zip(chunks[c]..) {
                *a = locator.grain_cell(&pos[i], radius[i]).interpolate(drag) * scale;
            }
        });
    }

    /// As [`Self::grain_acceleration`], reusing the halo cells of the last [`Self::deposit`]:
    /// the coupled step's path (deposit → pressure → acceleration), where the grains have not
    /// moved, nor been reordered, since the deposit. Falls back to locating the grains afresh
    /// if their number changed.
    pub fn grain_acceleration_deposited(&self, grains: &mut Grains<D>, froude: f64) {
        if !self.work.holds(grains.len()) {
            return self.grain_acceleration(grains, froude);
        }
        let scale = -1.0 / (froude * self.cfg.peclet);
        let drag = self.drag();
        let (chunks, cells) = (self.work.chunks(), &self.work.cells);
        exec::for_each(chunks, &mut grains.accel[..], &|c, accel: &mut [Vector<D>]| {
            for (a, cell) in accel.iter_mut().zip(&cells[chunks[c]..chunks[c + 1]]) {
                *a = cell.interpolate(drag) * scale;
            }
        });
    }

    /// Node pressures `P_k` (deviation from `P0`, units of `P0`).
    pub fn pressure(&self) -> &[f64] {
        &self.pressure
    }

    /// Cut solid fraction `φs,k`.
    pub fn solid_fraction(&self) -> &[f64] {
        &self.fields.solid_fraction
    }

    /// All node fields.
    pub fn fields(&self) -> &Fields<D> {
        &self.fields
    }

    /// The lattice.
    pub fn grid(&self) -> &Grid<D> {
        &self.grid
    }

    /// The integrated system of eq. 8 (coefficients of the last deposit, sources of the last step).
    pub fn system(&self) -> &PressureSystem<D> {
        &self.system
    }

    /// The configuration it was built with.
    pub fn config(&self) -> &GasConfig {
        &self.cfg
    }

    /// The cumulative gas ledger.
    pub fn balance(&self) -> GasBalance {
        self.balance
    }

    /// Statistics of the last step.
    pub fn last_stats(&self) -> PressureStats {
        self.last
    }

    /// `Σ_k ΔV_k φ_k P_k` over unknown nodes (the stored gas at the current storage).
    pub fn stored_gas(&self) -> f64 {
        (0..self.grid.len())
            .filter(|&k| !self.system.dirichlet[k])
            .map(|k| self.system.storage[k] * self.pressure[k])
            .sum()
    }
}

fn check_positive(name: &'static str, v: f64) -> Result<(), GasError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(GasError::InvalidParameter { name, value: v, reason: "must be finite and positive" })
    }
}

impl GasBalance {
    crate::persist::persisted!(stored, injected, removed, left, displaced, turnover, steps);
}
crate::persist::codec_by_fields!(GasBalance);

impl<const D: usize> Gas<D> {
    crate::persist::persisted!(pressure, previous, balance);

    /// Checkpoint: pressure, the previous level, the ledger and the backend's warm start. The
    /// node fields are not written: every step deposits them afresh from the grains.
    pub(crate) fn save_state(&self, e: &mut crate::persist::Encoder) {
        self.save_fields(e);
        self.backend.save_state(e);
    }
    pub(crate) fn load_state(
        &mut self,
        d: &mut crate::persist::Decoder<'_>,
    ) -> Result<(), crate::persist::DecodeError> {
        let n = self.grid.len();
        self.load_fields_checked(d, |g, d| {
            crate::persist::check_len("the pressure field", g.pressure.len(), n)?;
            crate::persist::check_len("the previous pressure level", g.previous.len(), n)?;
            crate::persist::check_finite("the pressure field", g.pressure.iter().chain(&g.previous))?;
            g.backend.load_state(d)
        })?;
        self.update_gradient();
        Ok(())
    }
}
