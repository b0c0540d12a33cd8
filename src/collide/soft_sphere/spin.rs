//! Rotation, written once for both dimensions.
//!
//! Angular velocity and torque are stored as 3-vectors ([`Spin`]) in 2D and 3D alike: a
//! `D`-vector is lifted into 3D with zero padding, so in 2D only the `z` component of a spin is
//! ever non-zero (`ω × r` and `r × F` of in-plane vectors stay in the plane / along `z`), and in
//! 3D the lift is the identity. The moment of inertia of a uniform `D`-ball about a diameter is
//! `I = 2/(D+2) m R²` (disc `½ m R²`, sphere `⅖ m R²`).

use crate::space::Vector;
use nalgebra::Vector3;

/// Angular velocity or torque.
pub type Spin = Vector3<f64>;

/// Zero-padded embedding of a `D`-vector in 3D.
#[inline(always)]
pub fn lift<const D: usize>(v: &Vector<D>) -> Spin {
    Spin::from_fn(|k, _| if k < D { v[k] } else { 0.0 })
}

/// Projection of a 3-vector on the first `D` axes.
#[inline(always)]
pub fn lower<const D: usize>(v: &Spin) -> Vector<D> {
    Vector::<D>::from_fn(|k, _| v[k])
}

/// `ω × r`.
#[inline(always)]
pub fn spin_cross<const D: usize>(w: &Spin, r: &Vector<D>) -> Vector<D> {
    lower::<D>(&w.cross(&lift(r)))
}

/// `r × F`.
#[inline(always)]
pub fn moment<const D: usize>(r: &Vector<D>, f: &Vector<D>) -> Spin {
    lift(r).cross(&lift(f))
}

/// `I / (m R²) = 2 / (D + 2)` for a uniform ball in `D` dimensions.
#[inline(always)]
pub const fn inertia_factor<const D: usize>() -> f64 {
    2.0 / (D as f64 + 2.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Vector2, Vector3};

    #[test]
    fn planar_cross_products() {
        let w = Spin::new(0.0, 0.0, 2.0);
        let r = Vector2::new(1.0, 0.0);
        assert_eq!(spin_cross::<2>(&w, &r), Vector2::new(0.0, 2.0));
        assert_eq!(moment::<2>(&r, &Vector2::new(0.0, 3.0)), Spin::new(0.0, 0.0, 3.0));
        let r3 = Vector3::new(0.0, 1.0, 0.0);
        assert_eq!(spin_cross::<3>(&w, &r3), Vector3::new(-2.0, 0.0, 0.0));
        assert_eq!(inertia_factor::<2>(), 0.5);
        assert_eq!(inertia_factor::<3>(), 0.4);
    }
}
