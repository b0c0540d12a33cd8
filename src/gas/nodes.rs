//! The node values the outputs read, as numbers: a gas stepped on a team's blocks is current
//! only on the nodes its member owns (and one layer beyond), so the member that writes the
//! outputs and the checkpoints assembles a whole copy from every member's owned nodes
//! (`comm::team`, `docs/model.md` §16.5). The order is fixed: `P`, the fields of the last
//! deposit, the previous level and the backend's warm start.

use super::Gas;
use crate::space::Vector;
use std::ops::Range;

/// Numbers per node of a gas whose backend carries `warm` numbers per node: `P`, the
/// deposit's volume and momentum, the uncut and cut `φs`, `φ`, `κ/κ0`, `u`, `∇·u`, `∇P`,
/// `∇P/φs`, the previous `P` and the warm start.
const fn node_numbers(d: usize, warm: usize) -> usize {
    8 + 4 * d + warm
}

/// The scalar and vector node fields of `gas`, in the codec's order.
macro_rules! node_fields {
    ($gas:expr, $scalar:ident, $vector:ident) => {{
        let g = $gas;
        $scalar!(g.pressure);
        $scalar!(g.fields.deposit_volume);
        $vector!(g.fields.deposit_momentum);
        $scalar!(g.fields.solid_fraction_raw);
        $scalar!(g.fields.solid_fraction);
        $scalar!(g.fields.porosity);
        $scalar!(g.fields.permeability);
        $vector!(g.fields.velocity);
        $scalar!(g.fields.divergence);
        $vector!(g.fields.pressure_gradient);
        $vector!(g.fields.gradient_over_solid);
        $scalar!(g.previous);
    }};
}

impl<const D: usize> Gas<D> {
    /// Append the values of nodes `nodes` to `out`: each field in turn over the nodes, a vector
    /// field's coordinates node after node (the same numbers per node for every node).
    pub fn put_nodes(&self, nodes: Range<usize>, out: &mut Vec<f64>) {
        macro_rules! scalar {
            ($f:expr) => {
                out.extend_from_slice(&$f[nodes.clone()])
            };
        }
        macro_rules! vector {
            ($f:expr) => {
                out.extend($f[nodes.clone()].iter().flat_map(|v: &Vector<D>| v.iter().copied()))
            };
        }
        node_fields!(self, scalar, vector);
        let warm = self.backend.warm_start();
        if !warm.is_empty() {
            out.extend_from_slice(&warm[nodes]);
        }
    }

    /// Numbers per node of [`Self::put_nodes`].
    fn numbers_per_node(&self) -> usize {
        node_numbers(D, usize::from(!self.backend.warm_start().is_empty()))
    }

    /// Overwrite nodes `nodes` from the values [`Self::put_nodes`] wrote for them; `false`
    /// (nothing written) if `values` is not of their length.
    pub fn set_nodes(&mut self, nodes: Range<usize>, values: &[f64]) -> bool {
        if values.len() != nodes.len() * self.numbers_per_node() || nodes.end > self.grid.len() {
            return false;
        }
        let mut rest = values;
        macro_rules! scalar {
            ($f:expr) => {{
                let (these, more) = rest.split_at(nodes.len());
                $f[nodes.clone()].copy_from_slice(these);
                rest = more;
            }};
        }
        macro_rules! vector {
            ($f:expr) => {{
                let (these, more) = rest.split_at(nodes.len() * D);
                for (v, c) in $f[nodes.clone()].iter_mut().zip(these.chunks_exact(D)) {
                    v.copy_from_slice(c);
                }
                rest = more;
            }};
        }
        node_fields!(&mut *self, scalar, vector);
        let warm = self.backend.warm_start_mut();
        if !warm.is_empty() {
            warm[nodes].copy_from_slice(rest);
        }
        true
    }

    /// Take the ledger, the last step's statistics and the warm start's scalars of `other`
    /// (the same on every member of a team).
    pub fn copy_ledger(&mut self, other: &Gas<D>) {
        self.balance = other.balance;
        self.last = other.last;
        self.backend.copy_warm_scalars(&other.backend);
    }
}

#[cfg(test)]
mod tests {
    use crate::domain::Domain;
    use crate::gas::{Gas, GasConfig};
    use crate::space::Vector;

    fn gas() -> Gas<2> {
        let domain = Domain::new(Vector::<2>::new(6.0, 8.0), [false, false]);
        Gas::try_new(&domain, &GasConfig::default()).expect("a lattice")
    }

    /// Every node value goes through the codec: a copy assembled from two node ranges is the
    /// original, field by field, bit for bit.
    #[test]
    fn two_ranges_assemble_the_whole_gas() {
        let mut a = gas();
        a.set_solid_fraction(|x| 0.3 + 0.05 * x[0] - 0.01 * x[1]);
        a.set_pressure(|x| x[1] * (8.0 - x[1]) + 0.1 * x[0]);
        let n = a.grid().len();
        let mut b = gas();
        let (mut lo, mut hi) = (Vec::new(), Vec::new());
        a.put_nodes(0..n / 3, &mut lo);
        a.put_nodes(n / 3..n, &mut hi);
        assert_eq!(lo.len() + hi.len(), n * a.numbers_per_node());
        assert!(b.set_nodes(n / 3..n, &hi) && b.set_nodes(0..n / 3, &lo));
        assert!(!b.set_nodes(0..n / 3, &hi), "a range of another length is refused");
        let (fa, fb) = (a.fields(), b.fields());
        assert_eq!(a.pressure(), b.pressure());
        for (x, y) in [
            (&fa.solid_fraction_raw, &fb.solid_fraction_raw),
            (&fa.solid_fraction, &fb.solid_fraction),
            (&fa.porosity, &fb.porosity),
            (&fa.permeability, &fb.permeability),
            (&fa.divergence, &fb.divergence),
        ] {
            assert_eq!(x, y);
        }
        for (x, y) in
            [(&fa.pressure_gradient, &fb.pressure_gradient), (&fa.gradient_over_solid, &fb.gradient_over_solid)]
        {
            assert_eq!(x, y);
        }
        assert!(fa.pressure_gradient.iter().any(|v| v.norm() > 0.0), "a field that is not all zero");
    }
}
