//! VTK XML output for ParaView: grains as PolyData (`.vtp`), the pressure grid as ImageData
//! (`.vti`), and `.pvd` collections that carry the simulation time of every file.
//!
//! Written by hand rather than with a writer crate: the two formats needed here are a few dozen
//! lines of XML each, and the maintained Rust option (`vtkio`) has had no stable release since
//! 0.6 (2021; 0.7 is an alpha with a changed API), pulls in `nom`/`quick-xml` and does not
//! write `.pvd` collections at all. The files are VTK XML 1.0, `ascii` data arrays, with every
//! `f64` printed in Rust's shortest round-trip form, so a reader gets back exactly the bits the
//! run held. They are read back by VTK's own XML readers (the ones ParaView uses) in
//! `tests/vtk_output.rs`.
//!
//! Layout: in 3D points are `(x, y, z)` with `z` vertical; in 2D points are `(x, z, 0)` (the
//! vertical axis on the screen's y) and the grid is an image one node thick. Vectors are
//! written with 3 components (zero-padded in 2D). Output happens between output intervals
//! only, never in the step loop.

use crate::gas::Gas;
use crate::grains::Grains;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

/// A `.pvd` collection: `(time, file name relative to the .pvd)` per step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Collection {
    pub entries: Vec<(f64, String)>,
}

impl crate::persist::Codec for Collection {
    fn encode(&self, e: &mut crate::persist::Encoder) {
        self.entries.encode(e);
    }
    fn decode(d: &mut crate::persist::Decoder<'_>) -> Result<Self, crate::persist::DecodeError> {
        Ok(Self { entries: d.get()? })
    }
}

impl Collection {
    /// Write the collection (the whole file, replaced atomically by a rename).
    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        let mut s = String::from(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"1.0\" byte_order=\"LittleEndian\">\n  <Collection>\n",
        );
        for (t, f) in &self.entries {
            let _ = writeln!(s, "    <DataSet timestep=\"{t}\" group=\"\" part=\"0\" file=\"{f}\"/>");
        }
        s.push_str("  </Collection>\n</VTKFile>\n");
        let tmp = path.with_extension("pvd.tmp");
        std::fs::write(&tmp, s)?;
        std::fs::rename(&tmp, path)
    }
}

/// The 3-component point of a `D`-vector (2D: `(x, z, 0)`).
fn xyz<const D: usize>(v: &crate::space::Vector<D>) -> [f64; 3] {
    let mut p = [0.0; 3];
    for k in 0..D.min(3) {
        p[k] = v[k];
    }
    p
}

fn array_f64(s: &mut String, name: &str, comps: usize, values: impl Iterator<Item = f64>) {
    let _ = write!(
        s,
        "        <DataArray type=\"Float64\" Name=\"{name}\" NumberOfComponents=\"{comps}\" format=\"ascii\">"
    );
    for (i, v) in values.enumerate() {
        if i % (6 * comps.max(1)) == 0 {
            s.push_str("\n          ");
        } else {
            s.push(' ');
        }
        let _ = write!(s, "{v:?}");
    }
    s.push_str("\n        </DataArray>\n");
}

fn array_int<T: std::fmt::Display>(s: &mut String, ty: &str, name: &str, values: impl Iterator<Item = T>) {
    let _ = write!(s, "        <DataArray type=\"{ty}\" Name=\"{name}\" format=\"ascii\">");
    for (i, v) in values.enumerate() {
        s.push_str(if i % 16 == 0 { "\n          " } else { " " });
        let _ = write!(s, "{v}");
    }
    s.push_str("\n        </DataArray>\n");
}

fn time_field(s: &mut String, t: f64) {
    let _ = writeln!(
        s,
        "    <FieldData>\n      <DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" format=\"ascii\">{t:?}</DataArray>\n    </FieldData>"
    );
}

fn write_file(path: &Path, s: &str) -> std::io::Result<()> {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    f.write_all(s.as_bytes())?;
    f.flush()
}

/// Grains as VTK PolyData: one vertex per grain with `radius`, `velocity`, `tag`, `id`,
/// `collisions` and `pressure_acceleration` (the gas acceleration of eq. 17) as point data.
pub fn write_grains<const D: usize>(path: &Path, grains: &Grains<D>, t: f64) -> std::io::Result<()> {
    let n = grains.len();
    let mut s = String::with_capacity(n * 200 + 1024);
    s.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n  <PolyData>\n");
    time_field(&mut s, t);
    let _ = writeln!(
        s,
        "    <Piece NumberOfPoints=\"{n}\" NumberOfVerts=\"{n}\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">"
    );
    s.push_str("      <PointData Scalars=\"radius\" Vectors=\"velocity\">\n");
    array_f64(&mut s, "radius", 1, grains.radius.iter().copied());
    array_f64(&mut s, "velocity", 3, grains.vel.iter().flat_map(xyz));
    array_int(&mut s, "Int64", "tag", grains.tag.iter());
    array_int(&mut s, "Int64", "id", grains.id.iter());
    array_int(&mut s, "Int64", "collisions", grains.collisions.iter());
    array_f64(&mut s, "pressure_acceleration", 3, grains.accel.iter().flat_map(xyz));
    s.push_str("      </PointData>\n      <Points>\n");
    array_f64(&mut s, "position", 3, grains.pos.iter().flat_map(xyz));
    s.push_str("      </Points>\n      <Verts>\n");
    array_int(&mut s, "Int64", "connectivity", 0..n);
    array_int(&mut s, "Int64", "offsets", 1..=n);
    s.push_str("      </Verts>\n    </Piece>\n  </PolyData>\n</VTKFile>\n");
    write_file(path, &s)
}

/// The pressure grid as VTK ImageData (node `k` at `k·l`): `solid_fraction` (uncut φs),
/// `solid_fraction_cut`, `pressure` P, `permeability` κ/κ0, `grain_velocity` u and
/// `pressure_gradient` ∇P, all from the last step.
pub fn write_grid<const D: usize>(path: &Path, gas: &Gas<D>, t: f64) -> std::io::Result<()> {
    let grid = gas.grid();
    let nodes = grid.nodes();
    let l = grid.lattice();
    let mut ext = [0usize; 3];
    for k in 0..D.min(3) {
        ext[k] = nodes[k] - 1;
    }
    let extent = format!("0 {} 0 {} 0 {}", ext[0], ext[1], ext[2]);
    let f = gas.fields();
    let mut s = String::with_capacity(grid.len() * 120 + 1024);
    s.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"ImageData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n");
    let _ = writeln!(s, "  <ImageData WholeExtent=\"{extent}\" Origin=\"0 0 0\" Spacing=\"{l:?} {l:?} {l:?}\">");
    time_field(&mut s, t);
    let _ = writeln!(s, "    <Piece Extent=\"{extent}\">");
    s.push_str("      <PointData Scalars=\"pressure\" Vectors=\"pressure_gradient\">\n");
    array_f64(&mut s, "solid_fraction", 1, f.solid_fraction_raw.iter().copied());
    array_f64(&mut s, "solid_fraction_cut", 1, f.solid_fraction.iter().copied());
    array_f64(&mut s, "pressure", 1, gas.pressure().iter().copied());
    array_f64(&mut s, "permeability", 1, f.permeability.iter().copied());
    array_f64(&mut s, "grain_velocity", 3, f.velocity.iter().flat_map(xyz));
    array_f64(&mut s, "pressure_gradient", 3, f.pressure_gradient.iter().flat_map(xyz));
    s.push_str("      </PointData>\n    </Piece>\n  </ImageData>\n</VTKFile>\n");
    write_file(path, &s)
}
