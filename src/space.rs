//! The only module that knows the dimension.
//!
//! Everything else in grainflow is generic over `const D: usize` and asks this module for
//! the few facts where 2D and 3D differ: the measure of a grain (πr² or 4/3 πr³), the map
//! from area fraction to volume fraction (paper §II C: `c_2 = 2/3`, `c_3 = 1`), and the
//! name of the vertical axis (the last one). [`assert_supported`] turns any other `D` into a
//! compile-time error at the first use.

use nalgebra::SVector;

/// A point or vector in `D` dimensions.
pub type Vector<const D: usize> = SVector<f64, D>;

/// Compile-time guard: grainflow supports `D = 2` and `D = 3`.
pub const fn assert_supported<const D: usize>() {
    assert!(D == 2 || D == 3, "grainflow supports D = 2 and D = 3 only");
}

/// Index of the vertical axis; gravity points along `-e[VERTICAL]`.
pub const fn vertical<const D: usize>() -> usize {
    D - 1
}

/// Measure of a grain of radius `r`: the disc area πr² in 2D, the sphere volume 4/3 πr³ in 3D
/// (`V_i` of `docs/model.md` (M7)).
///
/// ```
/// use grainflow::space::grain_measure;
/// assert_eq!(grain_measure::<2>(0.5), std::f64::consts::PI * 0.25);
/// assert!((grain_measure::<3>(1.0) - 4.0 / 3.0 * std::f64::consts::PI).abs() < 1e-15);
/// ```
/// Grain masses are proportional to this (`docs/model.md` §7: masses by grain measure).
#[inline(always)]
pub fn grain_measure<const D: usize>(r: f64) -> f64 {
    const { assert_supported::<D>() };
    match D {
        2 => std::f64::consts::PI * r * r,
        _ => 4.0 / 3.0 * std::f64::consts::PI * r * r * r,
    }
}

/// The factor `c_D` mapping the deposited area (2D) or volume (3D) fraction to the volume
/// fraction used by Carman–Kozeny (paper §II C): a 2D packing of discs is read as a slice of
/// a packing of spheres whose volume fraction is 2/3 of the area fraction (`docs/model.md`
/// (M7)).
///
/// ```
/// use grainflow::space::fraction_map;
/// assert_eq!(fraction_map::<2>(), 2.0 / 3.0);
/// assert_eq!(fraction_map::<3>(), 1.0);
/// ```
#[inline(always)]
pub const fn fraction_map<const D: usize>() -> f64 {
    assert_supported::<D>();
    if D == 2 { 2.0 / 3.0 } else { 1.0 }
}

/// Largest fraction (area in 2D, volume in 3D) that the random-mixture generator accepts.
/// Random close packing lies near 0.84 (2D, polydisperse) and 0.64 (3D); the limits leave
/// room for the relaxation to reach overlaps below 1e-9 of a diameter.
pub const fn max_random_fraction<const D: usize>() -> f64 {
    assert_supported::<D>();
    if D == 2 { 0.75 } else { 0.55 }
}

/// Random close packing as the volume fraction the gas reads (after the map [`fraction_map`]):
/// polydisperse discs pack randomly at an area fraction near 0.84 (O'Hern et al., PRE 68,
/// 011306 (2003): 0.84 for the 1 : 1.4 bidisperse mixture; the scenes' diameters span
/// 0.35–0.5, the same ratio), read as `2/3 · 0.84 = 0.56`; spheres at 0.64 (Scott & Kilgour
/// 1969; O'Hern et al.: 0.639). The adaptive dt's gas bound reads `φs` at most at this value
/// (`docs/model.md` (M26)): a node above it is a deposit overshoot, not a packing.
///
/// ```
/// use grainflow::space::random_close_packing;
/// assert!((random_close_packing::<2>() - 0.56).abs() < 1e-15);
/// assert_eq!(random_close_packing::<3>(), 0.64);
/// ```
pub const fn random_close_packing<const D: usize>() -> f64 {
    assert_supported::<D>();
    if D == 2 { 0.84 * fraction_map::<2>() } else { 0.64 }
}

/// Word for the grain measure in messages ("area" or "volume").
pub const fn measure_name<const D: usize>() -> &'static str {
    if D == 2 { "area" } else { "volume" }
}

/// The `2^D` corners of a unit cell as bit masks: bit `d` of `c` set means "upper node along
/// axis d". Used by the halo stencil (eq. 13) and by the cell list.
#[inline(always)]
pub const fn corners<const D: usize>() -> usize {
    1 << D
}

/// Number of cells in the full neighbour stencil, `3^D`.
#[inline(always)]
pub const fn stencil_len<const D: usize>() -> usize {
    let mut n = 1;
    let mut d = 0;
    while d < D {
        n *= 3;
        d += 1;
    }
    n
}

/// Radius of the disc (2D) or sphere (3D) of measure `m`: the inverse of [`grain_measure`];
/// twice it is a void's equivalent diameter.
#[inline]
pub fn radius_of_measure<const D: usize>(m: f64) -> f64 {
    const { assert_supported::<D>() };
    match D {
        2 => (m / std::f64::consts::PI).sqrt(),
        _ => (3.0 * m / (4.0 * std::f64::consts::PI)).cbrt(),
    }
}

/// The coordinates of `v` as one slice of `D · v.len()` numbers, vector after vector (for
/// exchanges that move node fields of vectors as numbers).
pub fn flatten_mut<const D: usize>(v: &mut [Vector<D>]) -> &mut [f64] {
    const { assert!(std::mem::size_of::<Vector<D>>() == D * std::mem::size_of::<f64>()) };
    const { assert!(std::mem::align_of::<Vector<D>>() == std::mem::align_of::<f64>()) };
    // SAFETY: `Vector<D>` is nalgebra's `SMatrix<f64, D, 1>`, a `#[repr(C)]` matrix over the
    // `#[repr(transparent)]` `ArrayStorage<f64, D, 1>` = `[[f64; D]; 1]`: D contiguous f64 with
    // f64 alignment (checked above), so a slice of them is `D · len` contiguous f64.
    unsafe { std::slice::from_raw_parts_mut(v.as_mut_ptr().cast::<f64>(), v.len() * D) }
}
