//! An exact sum of floating-point numbers, rounded once: the same bits in any order and any
//! grouping (`docs/model.md` §16, "Sums whose order the ranks' boxes set").
//!
//! Most sums of a run across ranks are made rank-count independent by their order: each term
//! has one owner, and the terms are folded in an order fixed by the geometry (the blocks' tree,
//! ascending id). A sum over the grains a rank's *box* holds — the floor's impulse, once ranks
//! also cut the box across — has no such order: which grains a rank sums together depends on
//! where its box edges fall. [`ExactSum`] keeps the sum exact (a fixed-point number of 2 176 bits
//! spanning every `f64`, in 32-bit digits held in `i64` so that carries wait), so partial sums
//! merge exactly and the one rounding at the end, to nearest with ties to even, is a function of
//! the terms alone.

/// Digits of 32 bits: bit 0 of digit 0 is `2⁻¹⁰⁷⁴` (the least subnormal); 68 digits reach past
/// `2¹⁰²⁴` with room for the carries of 2⁹ maximal terms before the top digit could overflow.
const DIGITS: usize = 68;

/// Terms added between two carry propagations: each adds below `2³²` to a digit, which holds
/// `2⁶³`.
const BETWEEN_CARRIES: u32 = 1 << 30;

/// An exact sum of `f64` terms (see the module). Adding is a few integer operations; the value
/// is rounded only by [`Self::value`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ExactSum {
    digits: [i64; DIGITS],
    /// Terms since the last carry propagation.
    pending: u32,
    /// A term was infinite or NaN: the value is NaN (a run stops on it before it matters).
    non_finite: bool,
}

impl Default for ExactSum {
    fn default() -> Self {
        Self { digits: [0; DIGITS], pending: 0, non_finite: false }
    }
}

impl ExactSum {
    /// Zero.
    pub fn new() -> Self {
        Self::default()
    }

    /// Back to zero.
    pub fn clear(&mut self) {
        *self = Self::default();
    }

    /// Add `x` exactly.
    #[inline]
    pub fn add(&mut self, x: f64) {
        if !x.is_finite() {
            self.non_finite = true;
            return;
        }
        let bits = x.to_bits();
        let field = ((bits >> 52) & 0x7ff) as u32;
        let fraction = bits & ((1u64 << 52) - 1);
        // x = ±m·2^(e − 1074), e the bit offset of m's lowest bit above 2⁻¹⁰⁷⁴
        let (m, e) = if field == 0 { (fraction, 0) } else { (fraction | (1u64 << 52), field - 1) };
        if m == 0 {
            return;
        }
        let (k, s) = ((e / 32) as usize, e % 32);
        let wide = u128::from(m) << s;
        let sign = if bits >> 63 == 1 { -1 } else { 1 };
        for (j, d) in self.digits[k..k + 3].iter_mut().enumerate() {
            *d += sign * ((wide >> (32 * j)) & 0xffff_ffff) as i64;
        }
        self.pending += 1;
        if self.pending == BETWEEN_CARRIES {
            self.carry();
        }
    }

    /// Add another sum exactly.
    pub fn merge(&mut self, other: &ExactSum) {
        self.carry();
        let mut o = other.clone();
        o.carry();
        for (d, e) in self.digits.iter_mut().zip(o.digits) {
            *d += e;
        }
        self.non_finite |= other.non_finite;
        self.carry();
    }

    /// Every digit but the top one into `0..2³²`, the carries moved up (the value unchanged).
    fn carry(&mut self) {
        for k in 0..DIGITS - 1 {
            let c = self.digits[k] >> 32;
            self.digits[k] -= c << 32;
            self.digits[k + 1] += c;
        }
        self.pending = 0;
    }

    /// The sum rounded to the nearest `f64` (ties to even); infinite past the largest, NaN if a
    /// term was not finite.
    pub fn value(&self) -> f64 {
        if self.non_finite {
            return f64::NAN;
        }
        let mut d = self.clone();
        d.carry();
        // below the top digit every digit is non-negative: the sign is the top digit's
        let negative = d.digits[DIGITS - 1] < 0;
        if negative {
            for x in &mut d.digits {
                *x = -*x;
            }
            d.carry();
        }
        let Some(k) = d.digits.iter().rposition(|&x| x != 0) else { return 0.0 };
        let lo = k.saturating_sub(2);
        // the top three digits as one number w, its bit 0 at absolute bit 32·lo
        let w = (lo..=k).rev().fold(0u128, |w, j| (w << 32) | d.digits[j] as u128);
        let sticky = d.digits[..lo].iter().any(|&x| x != 0);
        let p = 32 * lo as u32 + (127 - w.leading_zeros()); // the leading bit's absolute place
        let magnitude = if p <= 52 {
            // exactly a subnormal or the least normal binade: its bits are the integer itself
            f64::from_bits(w as u64)
        } else {
            let s = p - 52 - 32 * lo as u32; // ≥ 1: a leading digit holds at least bit 32
            let (mut m, rest, half) = ((w >> s) as u64, w & ((1u128 << s) - 1), 1u128 << (s - 1));
            if rest > half || (rest == half && (sticky || m & 1 == 1)) {
                m += 1;
            }
            let mut field = u64::from(p) - 51;
            if m == 1 << 53 {
                (m, field) = (1 << 52, field + 1);
            }
            if field >= 0x7ff { f64::INFINITY } else { f64::from_bits((field << 52) | (m - (1 << 52))) }
        };
        if negative { -magnitude } else { magnitude }
    }

    /// Append the sum to `out` (the span of its non-zero digits after the carries: a few words
    /// for a sum of similar terms), for [`Self::merge_bytes`] on another rank.
    pub fn put(&self, out: &mut Vec<u8>) {
        let mut d = self.clone();
        d.carry();
        let first = d.digits.iter().position(|&x| x != 0).unwrap_or(0);
        let last = d.digits.iter().rposition(|&x| x != 0).map_or(0, |k| k + 1);
        out.push(u8::from(d.non_finite));
        out.push(first as u8);
        out.push(last.max(first) as u8);
        for x in &d.digits[first..last.max(first)] {
            out.extend_from_slice(&x.to_le_bytes());
        }
    }

    /// Merge a sum [`Self::put`] wrote; the bytes read, or `None` if they are not one.
    pub fn merge_bytes(&mut self, bytes: &[u8]) -> Option<usize> {
        let head = bytes.get(..3)?;
        let (flag, first, last, rest) = (head[0], head[1] as usize, head[2] as usize, &bytes[3..]);
        if flag > 1 || first > last || last > DIGITS || rest.len() < 8 * (last - first) {
            return None;
        }
        let mut o = ExactSum { non_finite: flag == 1, ..Default::default() };
        for (d, b) in o.digits[first..last].iter_mut().zip(rest.chunks_exact(8)) {
            *d = i64::from_le_bytes(b.try_into().expect("8 bytes"));
        }
        self.merge(&o);
        Some(3 + 8 * (last - first))
    }
}

#[cfg(test)]
mod tests {
    use super::ExactSum;

    fn sum(xs: &[f64]) -> f64 {
        let mut s = ExactSum::new();
        xs.iter().for_each(|&x| s.add(x));
        s.value()
    }

    /// Where the exact sum is an `f64`, it is that number; where it is not, it is rounded to the
    /// nearest with ties to even — including the cases a running sum gets wrong.
    #[test]
    fn the_sum_is_exact_and_rounded_once() {
        assert_eq!(sum(&[]), 0.0);
        assert_eq!(sum(&[0.1, 0.2]), 0.1 + 0.2);
        assert_eq!(sum(&[1e300, 1.0, -1e300]), 1.0);
        assert_eq!(sum(&[1.0, 1e-16, 1e-16, 1e-16, 1e-16]), 1.0 + 2.0 * f64::EPSILON, "a running sum gives 1");
        let u = f64::EPSILON / 2.0; // half an ulp of 1
        assert_eq!(sum(&[1.0, u]), 1.0, "a tie goes to the even neighbour");
        assert_eq!(sum(&[1.0 + 2.0 * u, u]), 1.0 + 4.0 * u, "a tie goes to the even neighbour");
        assert_eq!(sum(&[1.0, u, u * 1e-30]), 1.0 + 2.0 * u, "past the tie rounds up");
        assert_eq!(sum(&[1.0, u, u]), 1.0 + 2.0 * u);
        assert_eq!(sum(&[-1.0, -u, -u * 1e-30]), -1.0 - 2.0 * u);
        assert_eq!(sum(&[3.5, -7.25]), -3.75);
        assert_eq!(sum(&[f64::MAX, f64::MAX, -f64::MAX]), f64::MAX, "no overflow on the way");
        assert_eq!(sum(&[f64::MAX, f64::MAX]), f64::INFINITY);
        let tiny = f64::from_bits(1);
        assert_eq!(sum(&[tiny, tiny, tiny]), f64::from_bits(3), "subnormals exactly");
        assert_eq!(sum(&[f64::MIN_POSITIVE, -tiny]), f64::from_bits((1 << 52) - 1));
        assert_eq!(sum(&[-0.0]), 0.0);
        assert!(sum(&[1.0, f64::NAN]).is_nan() && sum(&[f64::INFINITY]).is_nan());
        // integers below 2⁵³: exact whatever the order, and a running sum agrees
        let ints: Vec<f64> = (0..5000).map(|k| ((k * 7919) % 10007) as f64 - 5000.0).collect();
        assert_eq!(sum(&ints), ints.iter().sum::<f64>());
    }

    /// The same terms in any order and split among any number of partial sums, merged directly
    /// or through their bytes, give the same bits; a running sum does not.
    #[test]
    fn any_order_and_grouping_gives_the_same_bits() {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        let xs: Vec<f64> = (0..3000)
            .map(|_| {
                let (a, b) = (next(), next());
                let mag = 10f64.powi((a % 40) as i32 - 20);
                (b as f64 / u64::MAX as f64 - 0.5) * mag
            })
            .collect();
        let reference = sum(&xs);
        let mut running = Vec::new();
        for parts in [1, 2, 3, 7] {
            let mut order: Vec<usize> = (0..xs.len()).collect();
            for i in (1..order.len()).rev() {
                order.swap(i, (next() % (i as u64 + 1)) as usize);
            }
            let mut partial = vec![ExactSum::new(); parts];
            for (n, &i) in order.iter().enumerate() {
                partial[n % parts].add(xs[i]);
            }
            let mut bytes = Vec::new();
            partial.iter().for_each(|p| p.put(&mut bytes));
            let (mut direct, mut wire, mut at) = (ExactSum::new(), ExactSum::new(), 0);
            for p in &partial {
                direct.merge(p);
                at += wire.merge_bytes(&bytes[at..]).expect("a sum's bytes");
            }
            assert_eq!(at, bytes.len());
            assert_eq!(direct.value().to_bits(), reference.to_bits());
            assert_eq!(wire.value().to_bits(), reference.to_bits());
            running.push(order.iter().map(|&i| xs[i]).sum::<f64>().to_bits());
        }
        assert!(running.iter().any(|&r| r != running[0]), "the terms are ones whose running sums differ");
        assert!(ExactSum::new().merge_bytes(&[2, 0, 0]).is_none() && ExactSum::new().merge_bytes(&[0, 1]).is_none());
    }
}
