//! The pieces of the incomplete factorisations of [`super::pcg`]: the (M)IC(0) pivot, the
//! scaled strict triangles, and the fill-in that IC(0) drops (`docs/model.md` §6).

use super::matrix::SystemMatrix;

/// The (M)IC(0) pivot inverse of row `i` (its block starting at row `lo`):
/// `d_i = m_ii - Σ_{j<i} m_ij² / d_j - ω Σ_{dropped} (m_ij / d_j) m_jl`, the unmodified pivot if
/// that is not positive; `inv_d(j)` reads `1/d_j` of a lower neighbour.
#[inline]
pub(super) fn pivot(
    m: &SystemMatrix,
    fill: &[(u32, u32)],
    omega: f64,
    i: usize,
    lo: usize,
    inv_d: impl Fn(usize) -> f64,
) -> f64 {
    let mut plain = m.val()[m.diag[i]];
    for e in m.row_ptr()[i]..m.diag[i] {
        let j = m.col()[e];
        if j >= lo {
            plain -= m.val()[e] * m.val()[e] * inv_d(j);
        }
    }
    let mut dropped = 0.0;
    for &(eij, ejl) in fill {
        let j = m.col()[eij as usize];
        dropped += m.val()[eij as usize] * m.val()[ejl as usize] * inv_d(j);
    }
    let modified = plain - omega * dropped;
    1.0 / if modified > 0.0 { modified } else { plain }
}

/// One strict triangle of the matrix restricted to the preconditioner's blocks, scaled row
/// by row by the pivot inverse.
#[derive(Clone, Debug)]
pub(super) struct Triangle {
    pub(super) ptr: Vec<usize>,
    pub(super) col: Vec<u32>,
    pub(super) val: Vec<f64>,
    /// Position in the matrix of each entry.
    pub(super) src: Vec<u32>,
}

impl Triangle {
    pub(super) fn new(m: &SystemMatrix, blocks: &[usize], upper: bool) -> Self {
        let (mut ptr, mut col, mut src) = (vec![0usize], Vec::new(), Vec::new());
        for blk in 0..blocks.len() - 1 {
            let (lo, hi) = (blocks[blk], blocks[blk + 1]);
            for i in lo..hi {
                let entries: Vec<usize> = if upper {
                    (m.diag[i] + 1..m.row_ptr()[i + 1]).rev().collect()
                } else {
                    (m.row_ptr()[i]..m.diag[i]).collect()
                };
                for e in entries.into_iter().filter(|&e| (lo..hi).contains(&m.col()[e])) {
                    col.push(m.col()[e] as u32);
                    src.push(e as u32);
                }
                ptr.push(col.len());
            }
        }
        let val = vec![0.0; col.len()];
        Self { ptr, col, val, src }
    }
}

/// The fill-in pairs that IC(0) drops inside the blocks, row by row (see `Pcg::fill`).
pub(super) fn dropped_fill(m: &SystemMatrix, blocks: &[usize]) -> (Vec<(u32, u32)>, Vec<usize>) {
    let mut fill = Vec::new();
    let mut ptr = Vec::with_capacity(m.n + 1);
    ptr.push(0);
    for blk in 0..blocks.len() - 1 {
        let inside = blocks[blk]..blocks[blk + 1];
        for i in inside.clone() {
            let row_i = &m.col()[m.row_ptr()[i]..m.row_ptr()[i + 1]];
            for eij in m.row_ptr()[i]..m.diag[i] {
                let j = m.col()[eij];
                if !inside.contains(&j) {
                    continue;
                }
                for ejl in m.diag[j] + 1..m.row_ptr()[j + 1] {
                    let l = m.col()[ejl];
                    if l != i && inside.contains(&l) && row_i.binary_search(&l).is_err() {
                        fill.push((eij as u32, ejl as u32));
                    }
                }
            }
            ptr.push(fill.len());
        }
    }
    (fill, ptr)
}
