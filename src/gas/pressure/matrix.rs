//! The θ-scheme matrix `M = C/Δt + θ A` in CSR form, with a sparsity fixed at construction.
//!
//! Row `k` of an unknown holds `c_k/Δt + θ Σ_{f ∋ k} T_f` on the diagonal and `-θ T_f` for each
//! face to another unknown; a Dirichlet row is the identity and no unknown row refers to a
//! Dirichlet column (they hold `P = 0`), so `M` is symmetric positive definite (the rows are the
//! control-volume integrals of eq. 8). Columns are sorted within each row. Re-assembly writes
//! the values in place: each stored entry remembers the face it comes from.
//!
//! The right-hand side is `b = C P^n / Δt - (1-θ) A P^n + S` on unknowns and `0` on Dirichlet
//! rows.
//!
//! Rows are numbered like the nodes, so the rows of a block of the lattice's decomposition
//! ([`crate::decomp::Slabs`]) are one contiguous range: assembly, the right-hand side and the
//! product run block by block, each block writing its own rows (and reading the ghost layers
//! of `x` in the product).

use std::path::Path;

use sprs::CsMat;

use crate::decomp::exec;
use crate::decomp::team::{Team, Threads};
use crate::gas::system::PressureSystem;

/// Where a stored entry of `M` comes from: the transmissibility of a face, or the diagonal
/// of a row (storage over `Δt` plus the row's conductances; 1 on a Dirichlet row).
#[derive(Clone, Copy, Debug)]
enum Entry {
    Face(u32),
    Diagonal(u32),
}

/// The assembled θ-scheme matrix `M = C/Δt + θ A` of eq. 8 (`docs/model.md` (M14)): a
/// [`sprs::CsMat`] in CSR form, the one sparse form the implicit (PCG) and direct (Cholesky)
/// backends share and [`SystemMatrix::write_matrix_market`] exports.
#[derive(Clone, Debug)]
pub struct SystemMatrix {
    /// Rows (= columns): the lattice's nodes.
    pub n: usize,
    /// `M` in CSR, columns sorted within each row.
    csr: CsMat<f64>,
    /// Position of the diagonal entry of each row.
    pub diag: Vec<usize>,
    /// Where each stored entry comes from.
    entry: Vec<Entry>,
    /// Stored-entry boundaries of the blocks (`row_ptr` at the blocks' row boundaries).
    entry_starts: Vec<usize>,
    /// `A P^n` workspace for the right-hand side.
    work: Vec<f64>,
    /// Row boundaries of the blocks (the node boundaries of the system's slabs).
    pub starts: Vec<usize>,
    /// Dirichlet rows (identity rows: no unknown row refers to them).
    pub dirichlet: Vec<bool>,
    /// Rows per node layer (the stride of the vertical axis).
    pub layer: usize,
}

impl SystemMatrix {
    /// The sparsity of `M` for the faces of `system` (values zero until [`Self::assemble`]).
    pub fn new<const D: usize>(system: &PressureSystem<D>) -> Self {
        let n = system.len();
        let mut rows: Vec<Vec<(usize, Entry)>> = (0..n).map(|k| vec![(k, Entry::Diagonal(k as u32))]).collect();
        for (f, face) in system.faces().iter().enumerate() {
            let (a, b) = (face.lower as usize, face.upper as usize);
            if !system.dirichlet[a] && !system.dirichlet[b] {
                rows[a].push((b, Entry::Face(f as u32)));
                rows[b].push((a, Entry::Face(f as u32)));
            }
        }
        let mut row_ptr = Vec::with_capacity(n + 1);
        let mut col = Vec::new();
        let mut entry = Vec::new();
        let mut diag = Vec::with_capacity(n);
        row_ptr.push(0);
        for mut r in rows {
            r.sort_unstable_by_key(|e| e.0);
            for (c, f) in r {
                if let Entry::Diagonal(_) = f {
                    diag.push(col.len());
                }
                col.push(c);
                entry.push(f);
            }
            row_ptr.push(col.len());
        }
        let nnz = col.len();
        let starts = system.slabs().node_starts().to_vec();
        let entry_starts = starts.iter().map(|&k| row_ptr[k]).collect();
        let csr = CsMat::new((n, n), row_ptr, col, vec![0.0; nnz]);
        let dirichlet = system.dirichlet.clone();
        let layer = system.slabs().layer();
        Self { n, csr, diag, entry, entry_starts, work: vec![0.0; n], starts, dirichlet, layer }
    }

    /// `M = C/Δt + θ A` for the current coefficients of `system` (those of the last deposit:
    /// the matrix the next step of a θ-scheme backend solves), for inspection; the backends
    /// keep their own, re-assembled only when the coefficients or `Δt` change.
    ///
    /// ```
    /// use grainflow::domain::Domain;
    /// use grainflow::gas::pressure::SystemMatrix;
    /// use grainflow::gas::{Gas, GasConfig};
    /// use grainflow::space::Vector;
    ///
    /// let domain = Domain::new(Vector::<2>::new(4.0, 6.0), [false; 2]);
    /// let gas = Gas::<2>::try_new(&domain, &GasConfig::default())?;
    /// let m = SystemMatrix::assembled(gas.system(), 1e-3, 1.0);
    /// assert_eq!(m.csr().rows(), gas.grid().len());
    /// assert_eq!(m.csr().transpose_view().to_csr(), *m.csr(), "symmetric");
    /// let path = std::env::temp_dir().join("grainflow_doc_pressure.mtx");
    /// m.write_matrix_market(&path)?;
    /// let back = sprs::io::read_matrix_market::<f64, usize, _>(&path)?.to_csr::<usize>();
    /// assert_eq!(back, *m.csr(), "the file holds every bit");
    /// # std::fs::remove_file(&path).ok();
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn assembled<const D: usize>(system: &PressureSystem<D>, dt: f64, theta: f64) -> Self {
        let mut m = Self::new(system);
        m.assemble(system, dt, theta);
        m
    }

    /// `M` as a sprs CSR matrix.
    pub fn csr(&self) -> &CsMat<f64> {
        &self.csr
    }

    /// Row pointers of the CSR form (`n + 1`).
    #[inline(always)]
    pub fn row_ptr(&self) -> &[usize] {
        self.csr.indptr().into_raw_storage()
    }

    /// Column of each stored entry.
    #[inline(always)]
    pub fn col(&self) -> &[usize] {
        self.csr.indices()
    }

    /// Value of each stored entry.
    #[inline(always)]
    pub fn val(&self) -> &[f64] {
        self.csr.data()
    }

    /// Write `M = C/Δt + θ A` into the fixed sparsity.
    pub fn assemble<const D: usize>(&mut self, system: &PressureSystem<D>, dt: f64, theta: f64) {
        self.assemble_on(&Threads, system, dt, theta)
    }

    /// [`Self::assemble`], the rows of the blocks `team` owns.
    pub fn assemble_on<T: Team, const D: usize>(&mut self, team: &T, system: &PressureSystem<D>, dt: f64, theta: f64) {
        let (starts, entry) = (&self.entry_starts, &self.entry);
        team.for_each(starts, self.csr.data_mut(), &|b, val: &mut [f64]| {
            for (v, e) in val.iter_mut().zip(&entry[starts[b]..]) {
                *v = match *e {
                    Entry::Face(f) => -theta * system.transmissibility[f as usize],
                    Entry::Diagonal(k) if system.dirichlet[k as usize] => 1.0,
                    Entry::Diagonal(k) => system.storage[k as usize] / dt + theta * system.conductance_sum[k as usize],
                };
            }
        });
    }

    /// `b = C P^n / Δt - (1-θ) A P^n + S` (0 on Dirichlet rows).
    pub fn rhs<const D: usize>(&mut self, system: &PressureSystem<D>, p: &[f64], dt: f64, theta: f64, b: &mut [f64]) {
        self.rhs_on(&Threads, system, p, (dt, theta), b)
    }

    /// [`Self::rhs`], the rows of the blocks `team` owns.
    pub fn rhs_on<T: Team, const D: usize>(
        &mut self,
        team: &T,
        system: &PressureSystem<D>,
        p: &[f64],
        (dt, theta): (f64, f64),
        b: &mut [f64],
    ) {
        // backward Euler (θ = 1) has no explicit part: `A P^n` is not needed
        let explicit = theta < 1.0;
        if explicit {
            system.apply(p, &mut self.work);
        }
        let (starts, work) = (&self.starts, &self.work);
        team.for_each(starts, b, &|blk, b: &mut [f64]| {
            for (bk, k) in b.iter_mut().zip(starts[blk]..) {
                let old = system.storage[k] * p[k] / dt;
                let old = if explicit { old - (1.0 - theta) * work[k] } else { old };
                *bk = if system.dirichlet[k] { 0.0 } else { old + system.source[k] };
            }
        });
    }

    /// Row `i` of `M x` (the PCG's product; the same sums, in the same order, as sprs's CSR
    /// product [`sprs::prod::mul_acc_mat_vec_csr`] from `y = 0`).
    #[inline(always)]
    pub fn row_dot(&self, i: usize, x: &[f64]) -> f64 {
        let ptr = self.row_ptr();
        let (a, b) = (ptr[i], ptr[i + 1]);
        let mut s = 0.0;
        for (v, &c) in self.val()[a..b].iter().zip(&self.col()[a..b]) {
            s += v * x[c];
        }
        s
    }

    /// `y = M x`, block by block.
    #[inline]
    pub fn mul(&self, x: &[f64], y: &mut [f64]) {
        let starts = &self.starts;
        exec::for_each(starts, y, &|b, y: &mut [f64]| {
            for (yi, i) in y.iter_mut().zip(starts[b]..) {
                *yi = self.row_dot(i, x);
            }
        });
    }

    /// Write `M` to `path` in the Matrix Market coordinate format (`real general`, 1-based
    /// indices, full precision): for inspection with any sparse-matrix tool
    /// (`scipy.io.mmread`, Octave's `mmread`, …).
    pub fn write_matrix_market(&self, path: impl AsRef<Path>) -> std::io::Result<()> {
        sprs::io::write_matrix_market(path, &self.csr)
    }
}

/// The θ-scheme shell the implicit and direct backends share (`docs/model.md` (M14)): the
/// matrix, re-assembled only when the coefficients ([`PressureSystem::version`]) or `Δt`
/// change, the right-hand side, `P^n` kept for the conservation shift, and the explicit
/// stability limit reported with the step. Each backend brings its own solve of `M P^{n+1} = b`.
#[derive(Clone, Debug)]
pub(crate) struct ThetaScheme {
    /// θ: 1 backward Euler, ½ Crank–Nicolson.
    pub(crate) theta: f64,
    pub(crate) matrix: SystemMatrix,
    /// The right-hand side `b` of the step.
    pub(crate) b: Vec<f64>,
    /// `P^n`, the level the step started from.
    pub(crate) p_old: Vec<f64>,
    /// `(version, Δt)` the matrix is assembled (and factored) for; `None`: not yet, or a
    /// factorization failed.
    pub(crate) assembled: Option<(u64, f64)>,
    /// The explicit backend's stability limit for these coefficients (reported, not used).
    pub(crate) limit: f64,
}

impl ThetaScheme {
    pub(crate) fn new<const D: usize>(theta: f64, system: &PressureSystem<D>) -> Self {
        let matrix = SystemMatrix::new(system);
        let n = matrix.n;
        Self { theta, matrix, b: vec![0.0; n], p_old: vec![0.0; n], assembled: None, limit: f64::INFINITY }
    }

    /// Start a step of `Δt` from `p = P^n`: re-assemble `M` if the coefficients or `Δt`
    /// changed and hand it to `factor` (the backend's preconditioner or factorization), then
    /// form `b` and keep `P^n`. Returns whether `M` was re-assembled.
    #[cfg_attr(not(feature = "direct"), allow(dead_code))]
    pub(crate) fn begin<const D: usize, E>(
        &mut self,
        system: &PressureSystem<D>,
        p: &[f64],
        dt: f64,
        factor: impl FnOnce(&SystemMatrix) -> Result<(), E>,
    ) -> Result<bool, E> {
        self.begin_on(&Threads, system, p, dt, factor)
    }

    /// [`Self::begin`] on the rows of the blocks `team` owns (the limit the smallest over the
    /// members).
    pub(crate) fn begin_on<T: Team, const D: usize, E>(
        &mut self,
        team: &T,
        system: &PressureSystem<D>,
        p: &[f64],
        dt: f64,
        factor: impl FnOnce(&SystemMatrix) -> Result<(), E>,
    ) -> Result<bool, E> {
        let key = (system.version, dt);
        let refactored = self.assembled != Some(key);
        if refactored {
            self.assembled = None;
            self.matrix.assemble_on(team, system, dt, self.theta);
            factor(&self.matrix)?;
            self.assembled = Some(key);
            self.limit = system.explicit_limit_on(team);
        }
        self.matrix.rhs_on(team, system, p, (dt, self.theta), &mut self.b);
        self.p_old.copy_from_slice(p);
        Ok(refactored)
    }

    /// Finish the step: the conservation shift of `p = P^{n+1}` (`docs/model.md` (M15)).
    /// Returns `(δ, outflow volume of the step)`.
    #[cfg_attr(not(feature = "direct"), allow(dead_code))]
    pub(crate) fn conserve<const D: usize>(&self, system: &PressureSystem<D>, p: &mut [f64], dt: f64) -> (f64, f64) {
        super::conserve(system, &self.p_old, p, dt, self.theta)
    }
}
