//! What can go wrong in the gas: [`GasError`].

/// Everything that can go wrong in the gas.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GasError {
    /// A parameter outside its range.
    #[error("gas.{name} = {value}: {reason}")]
    InvalidParameter {
        /// The key (under `gas.`).
        name: &'static str,
        /// Its value.
        value: f64,
        /// What is allowed.
        reason: &'static str,
    },
    /// The box is not a whole number of lattice cells along an axis (§2).
    #[error("box length {length} along axis {axis} is not a multiple of the lattice constant {lattice}")]
    LatticeMismatch {
        /// The axis.
        axis: usize,
        /// The box length along it.
        length: f64,
        /// The lattice constant `l`.
        lattice: f64,
    },
    /// A periodic axis too short for the stencil.
    #[error("periodic axis {axis} has {nodes} nodes; at least 3 are needed")]
    PeriodicTooShort {
        /// The axis.
        axis: usize,
        /// Its nodes.
        nodes: usize,
    },
    /// A node region outside the lattice or empty.
    #[error("bad node region: {0}")]
    BadRegion(String),
    /// An injection or removal source that cannot be used.
    #[error("gas.{what}[{index}]: {reason}")]
    BadSource {
        /// `injection` or `removal`.
        what: &'static str,
        /// The source's index in its list.
        index: usize,
        /// Why.
        reason: &'static str,
    },
    #[error(
        "explicit pressure step dt = {dt:.3e} exceeds the stability limit {limit:.3e} (min φΔV/ΣT) and would need \
         {needed} sub-steps, more than max_substeps = {cap}; shorten dt, raise max_substeps or use the implicit backend"
    )]
    /// The explicit backend would need more sub-steps than allowed (§6).
    ExplicitSubstepCap {
        /// The step asked for.
        dt: f64,
        /// The stability limit `min φΔV/ΣT`.
        limit: f64,
        /// Sub-steps it would take.
        needed: usize,
        /// `max_substeps`.
        cap: usize,
    },
    #[error(
        "PCG did not converge: relative residual {residual:.3e} after {iterations} iterations (tolerance {tolerance:.1e})"
    )]
    /// The PCG stopped at its iteration cap above the tolerance.
    NotConverged {
        /// Iterations taken.
        iterations: usize,
        /// `‖r‖/‖b‖` reached.
        residual: f64,
        /// The tolerance asked for.
        tolerance: f64,
    },
    /// The direct backend's factorization failed.
    #[error("sparse Cholesky failed: {0}")]
    Factorization(String),
    /// A backend whose cargo feature is off.
    #[error("the {backend} pressure backend needs the cargo feature `{feature}`")]
    BackendDisabled {
        /// The backend.
        backend: &'static str,
        /// The feature it needs.
        feature: &'static str,
    },
    /// A part of the gas step that runs in one process only was asked to run across ranks.
    #[error("{what} cannot run across ranks (block_mic0 or jacobi with the implicit backend can)")]
    NotDistributable {
        /// What cannot.
        what: &'static str,
    },
    /// A step that is not finite and positive.
    #[error("time step dt = {0} must be finite and positive")]
    BadTimeStep(f64),
    /// A source density field of the wrong length.
    #[error("source field has {got} entries, the grid has {expected} nodes")]
    SourceLength {
        /// Its entries.
        got: usize,
        /// The grid's nodes.
        expected: usize,
    },
}
