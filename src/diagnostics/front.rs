//! The detachment front of a falling packing (granular Rayleigh–Taylor instability, issue 20;
//! Vinningland et al., PRL 99, 048001 (2007); Vinningland et al. 2012, Family–Vicsek scaling).
//!
//! **Front.** On the pressure lattice (nodes `x_i = i l`, `z_j = j l`), column `i` is scanned
//! from the lid down: the packing is entered at the first node with `φs ≥ φ*`, and the front is
//! where the column next drops below `φ*`, linearly interpolated between the two nodes:
//!
//! ```text
//! h_i = z_j + l (φ* − φ_j) / (φ_{j+1} − φ_j),   φ_{j+1} ≥ φ* > φ_j
//! ```
//!
//! (`h_i = 0` where the packing reaches the floor or the column is dilute throughout). In 3D
//! the front is averaged over the thin axis, `h(x) = ⟨h(x, y)⟩_y`.
//!
//! **Spectrum.** Over the `N` columns `i = 0 … N−1` (the last wall node left out, so that a
//! front of whole periods over `L = N l` is periodic in the sample),
//! `P(k) = |Σ_i (h_i − h̄) e^{−2πi k i / N}|² / N`, `k = 1 … N/2`. The dominant wavelength is
//! `λ* = L / argmax_k P(k)`; the spectral mean wavelength `λ̄ = L Σ P / Σ k P`.
//!
//! **Fingers.** Runs of consecutive columns with `h_i < h̄ − w/2` (`w` the rms of `h`), counted
//! only when `w > l/4` (a front rougher than a quarter lattice constant).
//!
//! **Lateral density.** `ρ(x, t)`: per column the mean `φs` within ±2 l of the front's mean
//! height (a band moving with the front, where the grains detach; Vinningland et al. 2012
//! measure the density difference between two points a horizontal distance apart).
//!
//! **Family–Vicsek scaling** of the front's displacement `δh(x, t) = h(x, t) − h(x, 0)` (and
//! likewise of `δρ = ρ(x, t) − ρ(x, 0)`):
//! width `W(t) = rms_x(δh − ⟨δh⟩)`, height–height correlation
//! `C(Δx, t) = rms_x[δh(x + Δx, t) − δh(x, t)]`, and
//!
//! ```text
//! C(Δx, t) = Δx^α f(t / Δx^z),   f(u) ~ u^β (u ≪ 1), const (u ≫ 1),   z = α / β
//! ```
//!
//! fitted as three power laws by least squares on logarithms (slope and its standard error):
//! β from `W(t)` over the growth (from the first record to the time `W` first reaches 90 % of
//! its largest value), α from `C(Δx, t_s)` at that saturation time over `l ≤ Δx ≤ L/4` and
//! `Δx ≤ λ̄(t_s)/2` (below the pattern's correlation length; at least three Δx), and z
//! from the crossover times `t×(Δx)` (the first time `C(Δx, t)` reaches 80 % of its largest
//! value, linear between the bracketing records; only where that level is reached before
//! 80 % of the run and held at its end — a plateau) over the same Δx. `z = α/β` is given beside it with the propagated error.

use crate::gas::Gas;
use crate::grains::Grains;
use serde::Serialize;

/// The front heights per column of a lattice field `phi` with `nx` columns and `nz` rows
/// (`phi[i + nx j]`, node spacing `l`), at threshold `phi_star`.
pub fn front_from_field(phi: &[f64], nx: usize, nz: usize, l: f64, phi_star: f64) -> Vec<f64> {
    (0..nx)
        .map(|i| {
            let at = |j: usize| phi[i + nx * j];
            let mut inside = false;
            for j in (0..nz).rev() {
                let p = at(j);
                if !inside {
                    inside = p >= phi_star;
                } else if p < phi_star {
                    let above = at(j + 1);
                    return j as f64 * l + l * (phi_star - p) / (above - p);
                }
            }
            0.0
        })
        .collect()
}

/// The lateral density along the front: per column, the mean `φs` of the rows within
/// `band` of the height `centre` (`|z_j − centre| ≤ band`).
pub fn band_density(phi: &[f64], nx: usize, nz: usize, l: f64, centre: f64, band: f64) -> Vec<f64> {
    (0..nx)
        .map(|i| {
            let (mut s, mut n) = (0.0, 0usize);
            for j in 0..nz {
                if (j as f64 * l - centre).abs() <= band {
                    s += phi[i + nx * j];
                    n += 1;
                }
            }
            if n > 0 { s / n as f64 } else { 0.0 }
        })
        .collect()
}

/// Half-height of the band [`front_and_density`] averages the lateral density over (in l).
pub const DENSITY_BAND: f64 = 2.0;

/// The front of a gas scene's solid fraction: one height per column along the first axis (3D:
/// averaged over the second axis).
pub fn front<const D: usize>(gas: &Gas<D>, phi_star: f64) -> Vec<f64> {
    front_and_density(gas, phi_star).0
}

/// The front and the lateral density `ρ(x)`: per column the mean `φs` within
/// ±[`DENSITY_BAND`] l of the front's mean height `h̄` (a band that moves with the front, where
/// grains detach; 3D: averaged over the second axis).
pub fn front_and_density<const D: usize>(gas: &Gas<D>, phi_star: f64) -> (Vec<f64>, Vec<f64>) {
    let grid = gas.grid();
    let n = grid.nodes();
    let (nx, nz) = (n[0], n[D - 1]);
    let l = grid.lattice();
    let phi = gas.solid_fraction();
    let ny = if D == 3 { n[1] } else { 1 };
    let mut acc = vec![0.0; nx];
    let mut fields = Vec::with_capacity(ny);
    for y in 0..ny {
        let mut f = vec![0.0; nx * nz];
        for j in 0..nz {
            for (i, v) in f[nx * j..nx * (j + 1)].iter_mut().enumerate() {
                let mut c = [0usize; D];
                c[0] = i;
                if D == 3 {
                    c[1] = y;
                }
                c[D - 1] = j;
                *v = phi[grid.index(c)];
            }
        }
        for (a, h) in acc.iter_mut().zip(front_from_field(&f, nx, nz, l, phi_star)) {
            *a += h / ny as f64;
        }
        fields.push(f);
    }
    let centre = acc.iter().sum::<f64>() / nx as f64;
    let mut rho = vec![0.0; nx];
    for f in &fields {
        for (r, v) in rho.iter_mut().zip(band_density(f, nx, nz, l, centre, DENSITY_BAND * l)) {
            *r += v / ny as f64;
        }
    }
    (acc, rho)
}

/// Power spectrum `P(k)`, `k = 1 … N/2`, of `h` without its last sample (see the module docs).
pub fn spectrum(h: &[f64]) -> Vec<f64> {
    let n = h.len().saturating_sub(1).max(1);
    let mean = h[..n].iter().sum::<f64>() / n as f64;
    (1..=n / 2)
        .map(|k| {
            let (mut re, mut im) = (0.0, 0.0);
            for (i, v) in h[..n].iter().enumerate() {
                let a = -2.0 * std::f64::consts::PI * (k * i) as f64 / n as f64;
                re += (v - mean) * a.cos();
                im += (v - mean) * a.sin();
            }
            (re * re + im * im) / n as f64
        })
        .collect()
}

/// Front statistics of one record.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct FrontStats {
    /// Mean front height `⟨h⟩`.
    pub mean: f64,
    /// Its r.m.s. width `W = ⟨(h − ⟨h⟩)²⟩^½`.
    pub rms: f64,
    /// `λ* = L / argmax P(k)` (NaN for a flat front).
    pub wavelength: f64,
    /// `λ̄ = L Σ P / Σ k P`.
    pub mean_wavelength: f64,
    /// Fingers: the front's local maxima above its mean.
    pub fingers: usize,
}

/// Statistics of the front `h` sampled at spacing `l`.
pub fn stats(h: &[f64], l: f64) -> FrontStats {
    let n = h.len().saturating_sub(1).max(1);
    let len = n as f64 * l;
    let mean = h.iter().sum::<f64>() / h.len().max(1) as f64;
    let rms = (h.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / h.len().max(1) as f64).sqrt();
    let p = spectrum(h);
    let total: f64 = p.iter().sum();
    let (mut wavelength, mut mean_wavelength) = (f64::NAN, f64::NAN);
    if total > 0.0 {
        let kmax = p.iter().enumerate().fold((0, -1.0), |b, (k, &v)| if v > b.1 { (k, v) } else { b }).0 + 1;
        wavelength = len / kmax as f64;
        let moment: f64 = p.iter().enumerate().map(|(k, v)| (k + 1) as f64 * v).sum();
        mean_wavelength = len * total / moment;
    }
    let mut fingers = 0;
    if rms > 0.25 * l {
        let mut below = false;
        for v in h {
            let b = *v < mean - 0.5 * rms;
            if b && !below {
                fingers += 1;
            }
            below = b;
        }
    }
    FrontStats { mean, rms, wavelength, mean_wavelength, fingers }
}

/// Mass-weighted mean vertical velocity of the grains (the packing's fall rate; negative down).
pub fn fall_velocity<const D: usize>(grains: &Grains<D>) -> f64 {
    let m: f64 = grains.mass.iter().sum();
    if m == 0.0 {
        return 0.0;
    }
    grains.vel.iter().zip(&grains.mass).map(|(v, mi)| v[D - 1] * mi).sum::<f64>() / m
}

/// Columns `series.csv` gains with `output.front`.
pub const SERIES_COLUMNS: &str = ",front_mean,front_rms,front_wavelength,front_mean_wavelength,fingers,fall_velocity";

/// The `series.csv` fields of one record (leading comma), and the front itself.
pub fn series_fields<const D: usize>(gas: &Gas<D>, grains: &Grains<D>, phi_star: f64) -> (String, Vec<f64>, Vec<f64>) {
    let (h, rho) = front_and_density(gas, phi_star);
    let s = stats(&h, gas.grid().lattice());
    let f = |v: f64| if v.is_finite() { format!("{v:.6e}") } else { String::new() };
    (
        format!(
            ",{},{},{},{},{},{:.6e}",
            f(s.mean),
            f(s.rms),
            f(s.wavelength),
            f(s.mean_wavelength),
            s.fingers,
            fall_velocity(grains)
        ),
        h,
        rho,
    )
}

/// Rows of `front.csv` (`t,x,h,rho`) for one record (header written by the caller).
pub fn csv_rows(t: f64, h: &[f64], rho: &[f64], l: f64) -> String {
    let mut s = String::new();
    for (i, (v, r)) in h.iter().zip(rho).enumerate() {
        s.push_str(&format!("{t:.9e},{:.6e},{v:.9e},{r:.9e}\n", i as f64 * l));
    }
    s
}

/// The header of `front.csv`: time, column position, front height, lateral density.
pub const CSV_HEADER: &str = "t,x,h,rho";

/// A least-squares line `y = a + b x`: slope `b`, its standard error, intercept `a`, points.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Fit {
    /// Slope `b`.
    pub slope: f64,
    /// Standard error of the slope.
    pub stderr: f64,
    /// Intercept `a`.
    pub intercept: f64,
    /// Points fitted.
    pub points: usize,
}

/// Ordinary least squares of `y` on `x`; the slope's standard error
/// `s_b = sqrt(Σ r² / (n − 2) / Σ (x − x̄)²)` (NaN with fewer than three points).
pub fn line_fit(x: &[f64], y: &[f64]) -> Option<Fit> {
    let pts: Vec<(f64, f64)> =
        x.iter().zip(y).filter(|(a, b)| a.is_finite() && b.is_finite()).map(|(a, b)| (*a, *b)).collect();
    let n = pts.len();
    if n < 2 {
        return None;
    }
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n as f64;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n as f64;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    if sxx == 0.0 {
        return None;
    }
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let b = sxy / sxx;
    let a = my - b * mx;
    let rss: f64 = pts.iter().map(|p| (p.1 - a - b * p.0).powi(2)).sum();
    let stderr = if n > 2 { (rss / (n - 2) as f64 / sxx).sqrt() } else { f64::NAN };
    Some(Fit { slope: b, stderr, intercept: a, points: n })
}

/// A power law `y ∝ x^p` fitted on logarithms (positive points only).
pub fn power_fit(x: &[f64], y: &[f64]) -> Option<Fit> {
    let (lx, ly): (Vec<f64>, Vec<f64>) =
        x.iter().zip(y).filter(|(a, b)| **a > 0.0 && **b > 0.0).map(|(a, b)| (a.ln(), b.ln())).unzip();
    line_fit(&lx, &ly)
}

/// The three Family–Vicsek exponents with their standard errors.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FamilyVicsek {
    /// Growth exponent β: `W ∝ t^β` before saturation.
    pub beta: Option<Fit>,
    /// Roughness (Hurst) exponent α: `C(Δx, t_s) ∝ Δx^α`.
    pub alpha: Option<Fit>,
    /// Dynamic exponent z: `t×(Δx) ∝ Δx^z`.
    pub z: Option<Fit>,
    /// `α/β` and its propagated standard error.
    pub z_from_ratio: Option<(f64, f64)>,
    /// Saturation time `t_s` (first time W ≥ 0.9 max W).
    pub t_saturation: f64,
}

/// Family–Vicsek fit from `W(t)` (`w[n]` at `times[n]`, `times[0]` the reference state) and
/// `C(Δx, t)` (`c[n][m]` at `dxs[m]`); see the module docs for the windows.
pub fn family_vicsek(times: &[f64], dxs: &[f64], w: &[f64], c: &[Vec<f64>]) -> FamilyVicsek {
    family_vicsek_below(times, dxs, w, c, f64::INFINITY)
}

/// [`family_vicsek`] with α and z fitted over `Δx ≤ dx_max` only (at least the three smallest
/// Δx): the scaling range below the pattern's correlation length — the summary takes half the
/// front's mean wavelength at the saturation time, beyond which `C(Δx)` is flat or falls.
pub fn family_vicsek_below(times: &[f64], dxs: &[f64], w: &[f64], c: &[Vec<f64>], dx_max: f64) -> FamilyVicsek {
    let keep = dxs.iter().filter(|&&d| d <= dx_max).count().max(3).min(dxs.len());
    let dxs = &dxs[..keep];
    let c: Vec<Vec<f64>> = c.iter().map(|r| r[..keep].to_vec()).collect();
    let c = &c[..];
    let wmax = w.iter().copied().fold(0.0, f64::max);
    let ns = w.iter().position(|&v| v >= 0.9 * wmax).unwrap_or(w.len().saturating_sub(1));
    let t0 = times.first().copied().unwrap_or(0.0);
    let tt: Vec<f64> = times.iter().map(|t| t - t0).collect();
    let beta = power_fit(&tt[1..=ns.max(1).min(tt.len() - 1)], &w[1..=ns.max(1).min(w.len() - 1)]);
    let alpha = power_fit(dxs, &c[ns]);
    let t_end = tt.last().copied().unwrap_or(0.0);
    let cross: Vec<f64> = (0..dxs.len())
        .map(|m| {
            let cmax = c.iter().map(|r| r[m]).fold(0.0, f64::max);
            let thr = 0.8 * cmax;
            // a crossover needs a plateau: the level reached before 80 % of the run and held
            // at its end; where C still grows, no crossover is read
            if c.last().is_none_or(|r| r[m] < thr) {
                return f64::NAN;
            }
            let t = match c.iter().position(|r| r[m] >= thr) {
                // linear between the records that bracket the crossing
                Some(n) if n > 0 && c[n][m] > c[n - 1][m] => {
                    tt[n - 1] + (tt[n] - tt[n - 1]) * (thr - c[n - 1][m]) / (c[n][m] - c[n - 1][m])
                }
                Some(n) => tt[n],
                None => f64::NAN,
            };
            if t <= 0.8 * t_end { t } else { f64::NAN }
        })
        .collect();
    let z = power_fit(dxs, &cross);
    let z_from_ratio = match (alpha, beta) {
        (Some(a), Some(b)) if b.slope != 0.0 => {
            let r = a.slope / b.slope;
            Some((r, r.abs() * ((a.stderr / a.slope).powi(2) + (b.stderr / b.slope).powi(2)).sqrt()))
        }
        _ => None,
    };
    FamilyVicsek { beta, alpha, z, z_from_ratio, t_saturation: tt[ns] }
}

/// `W(t)` and `C(Δx, t)` of the displacement `δh = h(t) − h(0)` of a front history
/// (`fronts[n]` at record n, spacing `l`), at `Δx = l, 2l, …` up to a quarter of the width.
pub fn roughness(fronts: &[Vec<f64>], l: f64) -> (Vec<f64>, Vec<f64>, Vec<Vec<f64>>) {
    let n = fronts.first().map_or(0, Vec::len);
    let maxlag = (n.saturating_sub(1) / 4).max(1);
    let dxs: Vec<f64> = (1..=maxlag).map(|m| m as f64 * l).collect();
    let mut w = Vec::new();
    let mut c = Vec::new();
    for f in fronts {
        let d: Vec<f64> = f.iter().zip(&fronts[0]).map(|(a, b)| a - b).collect();
        let mean = d.iter().sum::<f64>() / n as f64;
        w.push((d.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64).sqrt());
        c.push(
            (1..=maxlag)
                .map(|m| {
                    let s: f64 = (0..n - m).map(|i| (d[i + m] - d[i]).powi(2)).sum();
                    (s / (n - m) as f64).sqrt()
                })
                .collect(),
        );
    }
    (dxs, w, c)
}

/// A front history read back from `front.csv`: times and fronts (a time written twice, by a
/// resumed run, keeps its last rows).
pub fn read_history(text: &str) -> History {
    let table = crate::table::Table::parse(text);
    let (t, x, h) = match (table.column("t"), table.column("x"), table.column("h")) {
        (Ok(t), Ok(x), Ok(h)) => (t, x, h),
        _ => return History::default(),
    };
    let rho = table.column("rho").unwrap_or_else(|_| vec![f64::NAN; t.len()]);
    let mut out = History::default();
    for k in 0..t.len() {
        if x[k] == 0.0 {
            if let Some(n) = out.times.iter().position(|&v| v == t[k]) {
                out.times.truncate(n);
                out.fronts.truncate(n);
                out.density.truncate(n);
            }
            out.times.push(t[k]);
            out.fronts.push(Vec::new());
            out.density.push(Vec::new());
        }
        if let (Some(f), Some(r)) = (out.fronts.last_mut(), out.density.last_mut()) {
            f.push(h[k]);
            r.push(rho[k]);
        }
    }
    out.l = if x.len() > 1 { x[1] - x[0] } else { 1.0 };
    out
}

/// A front history: record times, the front and the lateral density per record, the spacing.
#[derive(Clone, Debug, Default)]
pub struct History {
    /// Record times.
    pub times: Vec<f64>,
    /// The front height per column, per record.
    pub fronts: Vec<Vec<f64>>,
    /// The lateral density per column, per record.
    pub density: Vec<Vec<f64>>,
    /// The column spacing.
    pub l: f64,
}

/// The largest Δx of the scaling range: half the front's mean wavelength `λ̄` at the time the
/// width `w` first reaches 90 % of its largest value.
pub fn scaling_range(w: &[f64], st: &[FrontStats]) -> f64 {
    let wmax = w.iter().copied().fold(0.0, f64::max);
    let ns = w.iter().position(|&v| v >= 0.9 * wmax).unwrap_or(0);
    let lam = st.get(ns).map_or(f64::NAN, |s| s.mean_wavelength);
    if lam.is_finite() { 0.5 * lam } else { f64::INFINITY }
}

/// The `front` section of `summary.json` from the text of `front.csv`.
pub fn summary(text: &str) -> serde_json::Value {
    let History { times, fronts, density, l } = read_history(text);
    if fronts.len() < 3 {
        return serde_json::json!({ "records": fronts.len() });
    }
    let st: Vec<FrontStats> = fronts.iter().map(|f| stats(f, l)).collect();
    let (dxs, w, c) = roughness(&fronts, l);
    let (dxs_r, w_r, c_r) = roughness(&density, l);
    let fv = family_vicsek_below(&times, &dxs, &w, &c, scaling_range(&w, &st));
    let fv_r = family_vicsek_below(&times, &dxs_r, &w_r, &c_r, scaling_range(&w_r, &st));
    let dur = times[times.len() - 1] - times[0];
    let fall_rate = if dur > 0.0 { (st[st.len() - 1].mean - st[0].mean) / dur } else { 0.0 };
    serde_json::json!({
        "records": fronts.len(),
        "front_fall_rate": fall_rate,
        "t": times,
        "wavelength": st.iter().map(|s| s.wavelength).collect::<Vec<_>>(),
        "mean_wavelength": st.iter().map(|s| s.mean_wavelength).collect::<Vec<_>>(),
        "fingers": st.iter().map(|s| s.fingers).collect::<Vec<_>>(),
        "width": w,
        "family_vicsek": fv,
        "density_width": w_r,
        "density_family_vicsek": fv_r,
    })
}
