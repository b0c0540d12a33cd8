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
//!
//! Binary data ([`Encoding::Base64`], [`Encoding::Appended`], optionally zlib-compressed) is
//! the same bits in VTK's binary layout (`header_type="UInt64"`): 8 + 8 bytes per `f64`
//! value, a fraction of the ASCII size.
//!
//! Layout, ready for a run cut into processes: output `K` is an index file `vtk/grains_K.pvtp`
//! (`vtk/grid_K.pvti`: PPolyData / PImageData, the arrays declared once, the whole extent) that
//! lists its pieces `vtk/grains_K_pPPPP.vtp` (`vtk/grid_K_pPPPP.vti`), each a complete file with
//! one `<Piece>` of its own point count or extent. One process writes piece `p0000` alone; K
//! processes would each write theirs and one the index, with no name changing. The `.pvd`
//! collections list the pieces, each as its `part` (`part="0"` today; K entries per time with
//! K pieces), not the index files: a PVD reader gathers the parts of a time step itself
//! (ParaView's, pyvista's), and pyvista (0.49) has no `.pvtp` reader at all. The index files
//! are what VTK's parallel readers (`vtkXMLPPolyDataReader`, `vtkXMLPImageDataReader`) and
//! ParaView's file dialog open: one data set per output whatever the number of pieces.

use crate::gas::Gas;
use crate::grains::Grains;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

pub use crate::checkpoint::Collection;

impl Collection {
    /// Write the collection (the whole file, replaced atomically by a rename).
    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        let mut s = String::from(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"1.0\" byte_order=\"LittleEndian\">\n  <Collection>\n",
        );
        for (t, f) in &self.entries {
            let part = piece_of(f).unwrap_or(0);
            let _ = writeln!(s, "    <DataSet timestep=\"{t}\" group=\"\" part=\"{part}\" file=\"{f}\"/>");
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

/// How the data arrays of a `.vtp`/`.vti` are stored (`output.vtk_format`, `output.vtk_compress`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    /// Text, every `f64` in its shortest round-trip form (the default).
    Ascii,
    /// Inline binary, base64-encoded, in each `DataArray` element.
    Base64,
    /// Raw binary after the XML, in one `AppendedData` section (smallest, fastest).
    Appended,
}

/// The layout of the VTK files of a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Format {
    /// How the arrays are written.
    pub encoding: Encoding,
    /// zlib-compress binary data (VTK's `vtkZLibDataCompressor`, blocks of 32 KiB).
    pub compress: bool,
}

impl Default for Format {
    fn default() -> Self {
        Self { encoding: Encoding::Ascii, compress: false }
    }
}

impl Format {
    /// From the scene's `output.vtk_format` and `output.vtk_compress` (validated).
    pub fn of(spec: &crate::scene::SceneSpec) -> Format {
        Format {
            encoding: match spec.output.vtk_format {
                crate::scene::VtkFormat::Ascii => Encoding::Ascii,
                crate::scene::VtkFormat::Base64 => Encoding::Base64,
                crate::scene::VtkFormat::Appended => Encoding::Appended,
            },
            compress: spec.output.vtk_compress,
        }
    }
}

/// Uncompressed bytes per zlib block (VTK's default).
pub(crate) const BLOCK: usize = 1 << 15;

/// The document being written: the XML text and, for [`Encoding::Appended`], the bytes of
/// the appended section.
struct Doc {
    xml: String,
    appended: Vec<u8>,
    format: Format,
    /// `(type, name, components)` of every array written, for the index file.
    decls: Vec<(&'static str, String, usize)>,
}

impl Doc {
    fn new(format: Format, kind: &str) -> Doc {
        let mut xml = format!(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"{kind}\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\""
        );
        if format.compress && format.encoding != Encoding::Ascii {
            xml.push_str(" compressor=\"vtkZLibDataCompressor\"");
        }
        xml.push_str(">\n");
        Doc { xml, appended: Vec::new(), format, decls: Vec::new() }
    }

    /// The header and data of one binary array: `[nbytes] data` or, compressed,
    /// `[nblocks, block, last block, compressed sizes…] blocks`; as one byte string for
    /// appended data and as two base64 strings (header, then data) inline, as VTK writes them.
    fn binary(&self, raw: &[u8]) -> (Vec<u8>, Vec<u8>) {
        if !self.format.compress {
            return ((raw.len() as u64).to_le_bytes().to_vec(), raw.to_vec());
        }
        let blocks: Vec<&[u8]> = raw.chunks(BLOCK).collect();
        let mut header = Vec::with_capacity(8 * (3 + blocks.len()));
        let last = blocks.last().map(|b| b.len()).unwrap_or(0);
        for v in [blocks.len(), BLOCK, if last == BLOCK { 0 } else { last }] {
            header.extend_from_slice(&(v as u64).to_le_bytes());
        }
        let mut data = Vec::new();
        for b in &blocks {
            let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
            let _ = z.write_all(b);
            let c = z.finish().unwrap_or_default();
            header.extend_from_slice(&(c.len() as u64).to_le_bytes());
            data.extend_from_slice(&c);
        }
        (header, data)
    }

    /// One `DataArray`: `ty` its VTK type, `raw` its little-endian bytes, `text` its ASCII form.
    fn array(&mut self, ty: &'static str, name: &str, comps: usize, raw: Vec<u8>, text: impl FnOnce() -> String) {
        self.decls.push((ty, name.to_string(), comps));
        let _ = write!(self.xml, "        <DataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{comps}\"");
        match self.format.encoding {
            Encoding::Ascii => {
                let _ = write!(self.xml, " format=\"ascii\">{}\n        </DataArray>\n", text());
            }
            Encoding::Base64 => {
                let (h, d) = self.binary(&raw);
                let body = if self.format.compress { base64(&h) + &base64(&d) } else { base64(&[h, d].concat()) };
                let _ = writeln!(self.xml, " format=\"binary\">\n          {body}\n        </DataArray>");
            }
            Encoding::Appended => {
                let (h, d) = self.binary(&raw);
                let _ = writeln!(self.xml, " format=\"appended\" offset=\"{}\"/>", self.appended.len());
                self.appended.extend_from_slice(&h);
                self.appended.extend_from_slice(&d);
            }
        }
    }

    fn f64s(&mut self, name: &str, comps: usize, values: impl Iterator<Item = f64> + Clone) {
        let raw = values.clone().flat_map(f64::to_le_bytes).collect();
        self.array("Float64", name, comps, raw, || {
            let mut s = String::new();
            for (i, v) in values.enumerate() {
                s.push_str(if i % (6 * comps.max(1)) == 0 { "\n          " } else { " " });
                let _ = write!(s, "{v:?}");
            }
            s
        });
    }

    fn i64s(&mut self, name: &str, values: impl Iterator<Item = i64> + Clone) {
        let raw = values.clone().flat_map(i64::to_le_bytes).collect();
        self.array("Int64", name, 1, raw, || {
            let mut s = String::new();
            for (i, v) in values.enumerate() {
                s.push_str(if i % 16 == 0 { "\n          " } else { " " });
                let _ = write!(s, "{v}");
            }
            s
        });
    }

    /// Close the document (`tail`: the closing tags of the data set) and write it; returns the
    /// declarations of its arrays.
    fn finish(mut self, path: &Path, tail: &str) -> std::io::Result<Decls> {
        self.xml.push_str(tail);
        let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
        f.write_all(self.xml.as_bytes())?;
        if self.format.encoding == Encoding::Appended {
            f.write_all(b"  <AppendedData encoding=\"raw\">\n   _")?;
            f.write_all(&self.appended)?;
            f.write_all(b"\n  </AppendedData>\n")?;
        }
        f.write_all(b"</VTKFile>\n")?;
        f.flush()?;
        Ok(Decls(self.decls))
    }
}

/// The arrays of a written piece (`type`, `name`, components), for its index file.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Decls(Vec<(&'static str, String, usize)>);

impl Decls {
    fn write(&self, s: &mut String, skip: &[&str]) {
        for (ty, name, comps) in self.0.iter().filter(|d| !skip.contains(&d.1.as_str())) {
            let _ = writeln!(s, "      <PDataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{comps}\"/>");
        }
    }
}

/// The name of piece `p` of output `k` (`stem` `grains` or `grid`, `ext` `vtp` or `vti`),
/// relative to the run directory.
pub fn piece_name(stem: &str, k: u64, p: usize, ext: &str) -> String {
    format!("vtk/{stem}_{k:04}_p{p:04}.{ext}")
}

/// The name of output `k`'s index file (`ext` `pvtp` or `pvti`), relative to the run directory.
pub fn index_name(stem: &str, k: u64, ext: &str) -> String {
    format!("vtk/{stem}_{k:04}.{ext}")
}

/// The piece number of a piece file's name (`…_p0003.vtp` → 3); `None` for a name without one
/// (a run's single file before the index files).
pub fn piece_of(name: &str) -> Option<usize> {
    let stem = name.rsplit_once('.')?.0;
    let (_, p) = stem.rsplit_once("_p")?;
    if p.len() == 4 && p.bytes().all(|c| c.is_ascii_digit()) { p.parse().ok() } else { None }
}

/// The index file that lists a piece (`vtk/grains_K_p0000.vtp` → `vtk/grains_K.pvtp`); `None`
/// for a name without a piece number.
pub fn index_of(piece: &str) -> Option<String> {
    piece_of(piece)?;
    let (stem, ext) = piece.rsplit_once('.')?;
    Some(format!("{}.p{ext}", &stem[..stem.len() - 6]))
}

fn file_name(rel: &str) -> &str {
    rel.rsplit('/').next().unwrap_or(rel)
}

fn write_atomic(path: &Path, text: &str) -> std::io::Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text)?;
    std::fs::rename(&tmp, path)
}

/// Output `k`'s grains: the piece `vtk/grains_K_p0000.vtp` and its index `vtk/grains_K.pvtp`
/// under `out`; returns the piece's name relative to `out` (for the `.pvd`).
pub fn write_grains_output<const D: usize>(
    out: &Path,
    k: u64,
    grains: &Grains<D>,
    t: f64,
    format: Format,
) -> std::io::Result<String> {
    let (piece, index) = (piece_name("grains", k, 0, "vtp"), index_name("grains", k, "pvtp"));
    let decls = write_grains(&out.join(&piece), grains, t, format)?;
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"PPolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n  <PPolyData GhostLevel=\"0\">\n",
    );
    time_field(&mut s, t);
    s.push_str("    <PPointData Scalars=\"radius\" Vectors=\"velocity\">\n");
    decls.write(&mut s, &["position", "connectivity", "offsets"]);
    s.push_str("    </PPointData>\n    <PPoints>\n");
    let only_position: Vec<_> = decls.0.iter().filter(|d| d.1 == "position").cloned().collect();
    Decls(only_position).write(&mut s, &[]);
    let _ = writeln!(s, "    </PPoints>\n    <Piece Source=\"{}\"/>\n  </PPolyData>\n</VTKFile>", file_name(&piece));
    write_atomic(&out.join(&index), &s)?;
    Ok(piece)
}

/// Output `k`'s grid: the piece `vtk/grid_K_p0000.vti` and its index `vtk/grid_K.pvti` under
/// `out`; returns the piece's name relative to `out`.
pub fn write_grid_output<const D: usize>(
    out: &Path,
    k: u64,
    gas: &Gas<D>,
    t: f64,
    format: Format,
) -> std::io::Result<String> {
    let (piece, index) = (piece_name("grid", k, 0, "vti"), index_name("grid", k, "pvti"));
    let decls = write_grid(&out.join(&piece), gas, t, format)?;
    let (extent, l) = grid_extent(gas);
    let mut s = format!(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"PImageData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n  <PImageData WholeExtent=\"{extent}\" GhostLevel=\"0\" Origin=\"0 0 0\" Spacing=\"{l:?} {l:?} {l:?}\">\n"
    );
    time_field(&mut s, t);
    s.push_str("    <PPointData Scalars=\"pressure\" Vectors=\"pressure_gradient\">\n");
    decls.write(&mut s, &[]);
    let _ = writeln!(
        s,
        "    </PPointData>\n    <Piece Extent=\"{extent}\" Source=\"{}\"/>\n  </PImageData>\n</VTKFile>",
        file_name(&piece)
    );
    write_atomic(&out.join(&index), &s)?;
    Ok(piece)
}

/// The whole extent of the grid (`"0 nx 0 ny 0 nz"`, node indices) and its lattice spacing.
fn grid_extent<const D: usize>(gas: &Gas<D>) -> (String, f64) {
    let nodes = gas.grid().nodes();
    let mut ext = [0usize; 3];
    for k in 0..D.min(3) {
        ext[k] = nodes[k] - 1;
    }
    (format!("0 {} 0 {} 0 {}", ext[0], ext[1], ext[2]), gas.grid().lattice())
}

/// Standard base64 with padding (RFC 4648), as VTK's readers expect it.
pub fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n = (c[0] as u32) << 16 | (*c.get(1).unwrap_or(&0) as u32) << 8 | *c.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            if k <= c.len() {
                s.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

fn time_field(s: &mut String, t: f64) {
    let _ = writeln!(
        s,
        "    <FieldData>\n      <DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" format=\"ascii\">{t:?}</DataArray>\n    </FieldData>"
    );
}

/// Grains as VTK PolyData: one vertex per grain with `radius`, `velocity`, `tag`, `id`,
/// `collisions` and `pressure_acceleration` (the gas acceleration of eq. 17) as point data.
pub fn write_grains<const D: usize>(path: &Path, grains: &Grains<D>, t: f64, format: Format) -> std::io::Result<Decls> {
    let n = grains.len();
    let mut doc = Doc::new(format, "PolyData");
    doc.xml.push_str("  <PolyData>\n");
    time_field(&mut doc.xml, t);
    let _ = writeln!(
        doc.xml,
        "    <Piece NumberOfPoints=\"{n}\" NumberOfVerts=\"{n}\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">"
    );
    doc.xml.push_str("      <PointData Scalars=\"radius\" Vectors=\"velocity\">\n");
    doc.f64s("radius", 1, grains.radius.iter().copied());
    doc.f64s("velocity", 3, grains.vel.iter().flat_map(xyz));
    doc.i64s("tag", grains.tag.iter().map(|&v| v as i64));
    doc.i64s("id", grains.id.iter().map(|&v| v as i64));
    doc.i64s("collisions", grains.collisions.iter().map(|&v| v as i64));
    doc.f64s("pressure_acceleration", 3, grains.accel.iter().flat_map(xyz));
    doc.xml.push_str("      </PointData>\n      <Points>\n");
    doc.f64s("position", 3, grains.pos.iter().flat_map(xyz));
    doc.xml.push_str("      </Points>\n      <Verts>\n");
    doc.i64s("connectivity", 0..n as i64);
    doc.i64s("offsets", 1..=n as i64);
    doc.finish(path, "      </Verts>\n    </Piece>\n  </PolyData>\n")
}

/// The pressure grid as VTK ImageData (node `k` at `k·l`): `solid_fraction` (uncut φs),
/// `solid_fraction_cut`, `pressure` P, `permeability` κ/κ0, `grain_velocity` u and
/// `pressure_gradient` ∇P, all from the last step.
pub fn write_grid<const D: usize>(path: &Path, gas: &Gas<D>, t: f64, format: Format) -> std::io::Result<Decls> {
    let (extent, l) = grid_extent(gas);
    let f = gas.fields();
    let mut doc = Doc::new(format, "ImageData");
    let _ = writeln!(doc.xml, "  <ImageData WholeExtent=\"{extent}\" Origin=\"0 0 0\" Spacing=\"{l:?} {l:?} {l:?}\">");
    time_field(&mut doc.xml, t);
    let _ = writeln!(doc.xml, "    <Piece Extent=\"{extent}\">");
    doc.xml.push_str("      <PointData Scalars=\"pressure\" Vectors=\"pressure_gradient\">\n");
    doc.f64s("solid_fraction", 1, f.solid_fraction_raw.iter().copied());
    doc.f64s("solid_fraction_cut", 1, f.solid_fraction.iter().copied());
    doc.f64s("pressure", 1, gas.pressure().iter().copied());
    doc.f64s("permeability", 1, f.permeability.iter().copied());
    doc.f64s("grain_velocity", 3, f.velocity.iter().flat_map(xyz));
    doc.f64s("pressure_gradient", 3, f.pressure_gradient.iter().flat_map(xyz));
    doc.finish(path, "      </PointData>\n    </Piece>\n  </ImageData>\n")
}
