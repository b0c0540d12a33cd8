//! The assembled pressure system in its sparse form (sprs CSR, `docs/model.md` (M14)).
//!
//! 1. The PCG's own product (`SystemMatrix::row_dot`, block by block) and sprs's CSR product
//!    (`sprs::prod::mul_acc_mat_vec_csr` from `y = 0`) give the same vector, bit for bit, on a
//!    bed-like state in 2D and 3D with several blocks: the kernel the PCG keeps (faster, see
//!    `benches/pressure_step.rs`, group `matvec`) is the same arithmetic.
//! 2. `M` is symmetric, its Dirichlet rows are identity rows, and the Matrix Market file it
//!    writes reads back to the same matrix, every bit.

use grainflow::domain::Domain;
use grainflow::gas::pressure::SystemMatrix;
use grainflow::gas::{Gas, GasConfig, NodeRegion, Source};
use grainflow::rng::Rng;
use grainflow::space::Vector;

fn bed_gas<const D: usize>(size: Vector<D>) -> Gas<D> {
    let domain = Domain::new(size, [false; D]);
    let injection = vec![Source::constant(NodeRegion::BottomRow, 5.0)];
    let cfg = GasConfig { peclet: 2e-4, injection, block_nodes: 100, ..Default::default() };
    let mut gas = Gas::<D>::try_new(&domain, &cfg).unwrap();
    let mut rng = Rng::new(42);
    let h = 0.5 * size[D - 1];
    gas.set_solid_fraction(|x| if x[D - 1] < h { 0.5 } else { 0.1 } + 0.05 * (2.0 * rng.uniform() - 1.0));
    gas
}

fn products_agree<const D: usize>(size: Vector<D>) {
    let gas = bed_gas(size);
    for theta in [1.0, 0.5] {
        let m = SystemMatrix::assembled(gas.system(), 1e-3, theta);
        assert!(m.starts.len() > 3, "several blocks");
        let mut rng = Rng::new(7);
        let x: Vec<f64> = (0..m.n).map(|_| 2.0 * rng.uniform() - 1.0).collect();
        let mut ours = vec![0.0; m.n];
        m.mul(&x, &mut ours);
        let mut theirs = vec![0.0; m.n];
        sprs::prod::mul_acc_mat_vec_csr(m.csr().view(), &x[..], &mut theirs[..]);
        let differ = ours.iter().zip(&theirs).filter(|(a, b)| a.to_bits() != b.to_bits()).count();
        assert_eq!(differ, 0, "{D}D θ = {theta}: {differ} of {} rows differ", m.n);
    }
}

#[test]
fn pcg_product_is_sprs_product_2d() {
    products_agree(Vector::<2>::new(30.0, 42.0));
}

#[test]
fn pcg_product_is_sprs_product_3d() {
    products_agree(Vector::<3>::new(12.0, 12.0, 16.0));
}

#[test]
fn symmetric_and_exported_as_matrix_market() {
    let gas = bed_gas(Vector::<2>::new(20.0, 24.0));
    let m = SystemMatrix::assembled(gas.system(), 1e-3, 1.0);
    let csr = m.csr();
    assert_eq!(csr.transpose_view().to_csr(), *csr, "M is symmetric");
    for (k, &dir) in m.dirichlet.iter().enumerate() {
        if dir {
            let row = csr.outer_view(k).unwrap();
            assert_eq!(row.nnz(), 1, "Dirichlet row {k}: the identity");
            assert_eq!(row.get(k), Some(&1.0));
        }
    }
    assert!(m.dirichlet.iter().any(|&d| d), "an open top has Dirichlet rows");
    let path = std::env::temp_dir().join(format!("grainflow_pressure_matrix_{}.mtx", std::process::id()));
    m.write_matrix_market(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.starts_with("%%MatrixMarket matrix coordinate real general"), "{}", &text[..60]);
    let back = sprs::io::read_matrix_market::<f64, usize, _>(&path).unwrap().to_csr::<usize>();
    std::fs::remove_file(&path).ok();
    assert_eq!(back, *csr, "the file holds every bit");
}
