//! Grains from a CSV file: a header naming the columns, then one grain per line.
//!
//! Required columns: `x, y` (2D) or `x, y, z` (3D) and `r` or `radius`. Optional: `vx, vy[, vz]`,
//! `tag` and `id` (read and ignored: grains are numbered in file order). The last position
//! axis is vertical. Grains must lie inside the box and must not overlap each other (or a
//! wall) by more than [`CSV_OVERLAP`] of the smaller diameter. A run's own grains CSV (`output.grains_csv`,
//! `grains/grains_NNNN.csv`) has exactly these columns and loads as it was written.

use super::error::SceneError;
use crate::domain::Domain;
use crate::grains::Grains;
use crate::neighbors::CellList;
use crate::space::Vector;

/// Largest overlap accepted in a CSV, as a fraction of the smaller diameter: above the
/// overlaps a run leaves in its own state (time-of-contact ~1e-4, soft-sphere ≲ 1e-3 at the
/// default stiffness), far below grains placed on top of each other by mistake.
pub const CSV_OVERLAP: f64 = 1e-2;

const AXES: [&str; 3] = ["x", "y", "z"];
const VAXES: [&str; 3] = ["vx", "vy", "vz"];

/// Grains from CSV text (`init = "csv"`): a header naming the columns (`x`, `y`[, `z`], `r` or
/// `radius`, optional velocities, `tag`, `id`), one grain per line; each inside the box and
/// overlapping none by more than [`CSV_OVERLAP`] of a diameter. Returns the grains (ids in file
/// order) and the file line of each.
pub fn read<const D: usize>(path: &str, text: &str, domain: &Domain<D>) -> Result<(Grains<D>, Vec<usize>), SceneError> {
    let err = |line: usize, reason: String| SceneError::Csv { path: path.into(), line, reason };
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let (hl, header) =
        lines.next().ok_or_else(|| err(1, "the file is empty; expected a header line such as `x,y,r`".into()))?;
    // a UTF-8 byte-order mark (as some spreadsheets write) is no part of the first column's name
    let header = header.strip_prefix('\u{feff}').unwrap_or(header);
    // `radius` (the name the outputs use) is the same column as `r`
    let cols: Vec<String> = header
        .split(',')
        .map(|s| s.trim().to_lowercase())
        .map(|c| if c == "radius" { "r".to_string() } else { c })
        .collect();
    let allowed: Vec<&str> = AXES[..D].iter().chain(&VAXES[..D]).copied().chain(["r", "tag", "id"]).collect();
    for (k, c) in cols.iter().enumerate() {
        if !allowed.contains(&c.as_str()) {
            return Err(err(
                hl + 1,
                format!("unknown column `{c}`; a {D}D grains CSV has the columns {}", allowed.join(", ")),
            ));
        }
        if cols[..k].contains(c) {
            let also = if c == "r" { " (`r` and `radius` name the same column)" } else { "" };
            return Err(err(hl + 1, format!("column `{c}` appears twice{also}")));
        }
    }
    let find = |name: &str| cols.iter().position(|c| c == name);
    let mut pos_col = [0usize; D];
    for (k, c) in pos_col.iter_mut().enumerate() {
        *c = find(AXES[k]).ok_or_else(|| {
            err(
                hl + 1,
                format!("missing column `{}`; a {D}D scene needs columns {} and r", AXES[k], AXES[..D].join(", ")),
            )
        })?;
    }
    let r_col = find("r").ok_or_else(|| err(hl + 1, "missing column `r` or `radius`".into()))?;
    let mut vel_col = [None; D];
    for (k, c) in vel_col.iter_mut().enumerate() {
        *c = find(VAXES[k]);
    }
    let tag_col = find("tag");
    let mut grains = Grains::with_capacity(1024);
    let mut line_of = Vec::new();
    for (ln, line) in lines {
        let f: Vec<&str> = line.split(',').map(|s| s.trim()).collect();
        if f.len() != cols.len() {
            return Err(err(ln + 1, format!("{} fields, the header has {}", f.len(), cols.len())));
        }
        let num = |c: usize| -> Result<f64, SceneError> {
            let v: f64 =
                f[c].parse().map_err(|_| err(ln + 1, format!("column `{}` = `{}` is not a number", cols[c], f[c])))?;
            if !v.is_finite() {
                return Err(err(ln + 1, format!("column `{}` = {} is not finite", cols[c], f[c])));
            }
            Ok(v)
        };
        let mut x = Vector::<D>::zeros();
        let mut v = Vector::<D>::zeros();
        for k in 0..D {
            x[k] = num(pos_col[k])?;
            if let Some(c) = vel_col[k] {
                v[k] = num(c)?;
            }
        }
        let r = num(r_col)?;
        if r <= 0.0 {
            return Err(err(ln + 1, format!("radius r = {r}; must be > 0")));
        }
        let tag = match tag_col {
            Some(c) => f[c]
                .parse::<u32>()
                .map_err(|_| err(ln + 1, format!("column `tag` = `{}` must be a non-negative integer", f[c])))?,
            None => 0,
        };
        if let Some(why) = outside(&x, r, domain) {
            return Err(err(ln + 1, why));
        }
        grains.push(x, v, r, tag);
        line_of.push(ln + 1);
    }
    if grains.is_empty() {
        return Err(err(hl + 1, "no grains after the header".into()));
    }
    if let Some((i, j, ov)) = worst_overlap(&grains, domain) {
        return Err(err(
            line_of[j],
            format!(
                "grain overlaps the grain on line {} by {ov:.3e} of the smaller diameter (allowed ≤ {CSV_OVERLAP:e})",
                line_of[i]
            ),
        ));
    }
    Ok((grains, line_of))
}

/// Why a grain at `x` of radius `r` is no grain of the box, if it is not: its centre outside
/// a periodic axis, or its edge beyond a wall by more than [`CSV_OVERLAP`] of its diameter (a
/// run's own state may press a grain into a wall by as much as into a neighbour).
pub(crate) fn outside<const D: usize>(x: &Vector<D>, r: f64, domain: &Domain<D>) -> Option<String> {
    let slack = CSV_OVERLAP * 2.0 * r;
    let inside = (0..D).all(|k| {
        if domain.periodic[k] {
            x[k] >= 0.0 && x[k] < domain.size[k]
        } else {
            x[k] - r >= -slack && x[k] + r <= domain.size[k] + slack
        }
    });
    (!inside).then(|| {
        format!("grain at {} with radius {r} is outside the box {}", show(x.as_slice()), show(domain.size.as_slice()))
    })
}

/// The pair `(i, j)`, `i < j`, that overlaps most, by more than [`CSV_OVERLAP`] of the smaller
/// diameter, and that overlap (`None`: no pair overlaps so much), found with a cell list.
pub(crate) fn worst_overlap<const D: usize>(grains: &Grains<D>, domain: &Domain<D>) -> Option<(usize, usize, f64)> {
    let mut cells = CellList::<D>::new();
    cells.build(domain, &grains.pos, 2.0 * grains.max_radius());
    let mut bad: Option<(usize, usize, f64)> = None;
    cells.for_each_candidate(domain, |i, j| {
        let (i, j) = (i as usize, j as usize);
        let s = grains.radius[i] + grains.radius[j];
        let d = domain.delta(&grains.pos[i], &grains.pos[j]).norm();
        let ov = (s - d) / (2.0 * grains.radius[i].min(grains.radius[j]));
        if ov > CSV_OVERLAP && bad.is_none_or(|b| ov > b.2) {
            bad = Some((i.min(j), i.max(j), ov));
        }
    });
    bad
}

fn show(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| x.to_string()).collect();
    format!("({})", parts.join(", "))
}

/// The grains as CSV in the columns [`read`] takes: `x, y[, z], radius, vx, vy[, vz], tag, id`,
/// every number in its shortest round-trip form (reading it back gives the same bits), in the
/// order of the grains' ids (storage order changes with the cell sort; ids do not).
pub fn write<const D: usize>(grains: &Grains<D>) -> String {
    use std::fmt::Write as _;
    let mut s: Vec<&str> = AXES[..D].to_vec();
    s.push("radius");
    s.extend(&VAXES[..D]);
    s.extend(["tag", "id"]);
    let mut out = s.join(",") + "\n";
    let order = grains.id_order();
    for i in order {
        for k in 0..D {
            let _ = write!(out, "{:?},", grains.pos[i][k]);
        }
        let _ = write!(out, "{:?}", grains.radius[i]);
        for k in 0..D {
            let _ = write!(out, ",{:?}", grains.vel[i][k]);
        }
        let _ = writeln!(out, ",{},{}", grains.tag[i], grains.id[i]);
    }
    out
}
