//! `Domain<D>`: the axis-aligned box `[0, L_0] × … × [0, L_{D-1}]`.
//!
//! Every face is a smooth wall of infinite mass unless its axis is periodic; only horizontal
//! axes (all but the last) may be periodic. Gravity points along `-e_{D-1}`.

use crate::space::Vector;

/// The box: its lengths and which horizontal axes are periodic.
#[derive(Clone, Debug, PartialEq)]
pub struct Domain<const D: usize> {
    /// Box lengths `L_d`.
    pub size: Vector<D>,
    /// `periodic[d]`: axis `d` wraps around instead of having walls.
    pub periodic: [bool; D],
}

impl<const D: usize> Domain<D> {
    /// The box `[0, L_0] × … × [0, L_{D-1}]`, walls or periodic per axis (only horizontal axes
    /// may be periodic).
    ///
    /// ```
    /// use grainflow::domain::Domain;
    /// use grainflow::space::Vector;
    /// let d = Domain::<2>::new(Vector::<2>::new(10.0, 5.0), [true, false]);
    /// // minimum image across the periodic axis 0
    /// let sep = d.delta(&Vector::<2>::new(0.5, 1.0), &Vector::<2>::new(9.5, 1.0));
    /// assert_eq!(sep[0], -1.0);
    /// assert_eq!(d.measure(), 50.0);
    /// ```
    pub fn new(size: Vector<D>, periodic: [bool; D]) -> Self {
        Self { size, periodic }
    }

    /// Box measure Π L_d.
    pub fn measure(&self) -> f64 {
        self.size.iter().product()
    }

    /// Minimum-image separation `b - a`.
    #[inline(always)]
    pub fn delta(&self, a: &Vector<D>, b: &Vector<D>) -> Vector<D> {
        let mut d = b - a;
        for k in 0..D {
            if self.periodic[k] {
                let l = self.size[k];
                if d[k] > 0.5 * l {
                    d[k] -= l;
                } else if d[k] < -0.5 * l {
                    d[k] += l;
                }
            }
        }
        d
    }

    /// Map a position back into the box along periodic axes.
    #[inline(always)]
    pub fn wrap(&self, x: &mut Vector<D>) {
        for k in 0..D {
            if self.periodic[k] {
                let l = self.size[k];
                if x[k] < 0.0 {
                    x[k] += l;
                } else if x[k] >= l {
                    x[k] -= l;
                }
            }
        }
    }

    /// True if a grain of radius `r` at `x` lies inside the box (walls respected).
    pub fn contains(&self, x: &Vector<D>, r: f64) -> bool {
        (0..D).all(|k| {
            if self.periodic[k] {
                x[k] >= 0.0 && x[k] < self.size[k]
            } else {
                x[k] - r >= -1e-12 && x[k] + r <= self.size[k] + 1e-12
            }
        })
    }
}
