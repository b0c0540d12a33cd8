//! A grain as bytes on the wire: every field of [`Grains`], little-endian, so that a grain
//! that migrates arrives with the same bits it left with.

use super::CommError;
use crate::grains::Grains;
use crate::space::Vector;

/// Bytes of one grain record in `D` dimensions: id, tag (4 + 4), radius, mass (8 + 8),
/// position, velocity, gas acceleration (3 D × 8), last collision, collision count (8 + 8).
pub const fn record_len(d: usize) -> usize {
    8 + 16 + 24 * d + 16
}

/// Append grain slot `i` of `g` to `out`.
pub fn push<const D: usize>(g: &Grains<D>, i: usize, out: &mut Vec<u8>) {
    out.extend_from_slice(&g.id[i].to_le_bytes());
    out.extend_from_slice(&g.tag[i].to_le_bytes());
    out.extend_from_slice(&g.radius[i].to_le_bytes());
    out.extend_from_slice(&g.mass[i].to_le_bytes());
    for v in [&g.pos[i], &g.vel[i], &g.accel[i]] {
        for x in v.iter() {
            out.extend_from_slice(&x.to_le_bytes());
        }
    }
    out.extend_from_slice(&g.last_collision[i].to_le_bytes());
    out.extend_from_slice(&g.collisions[i].to_le_bytes());
}

/// Append every record of `bytes` (sent by rank `from`) to `g`.
pub fn extend<const D: usize>(g: &mut Grains<D>, bytes: &[u8], from: usize) -> Result<(), CommError> {
    let len = record_len(D);
    if !bytes.len().is_multiple_of(len) {
        return Err(CommError::Malformed { from, what: "not a whole number of grain records" });
    }
    for rec in bytes.chunks_exact(len) {
        let mut at = 0;
        let mut take = |n: usize| {
            let s = &rec[at..at + n];
            at += n;
            s
        };
        let u32_of = |s: &[u8]| u32::from_le_bytes(s.try_into().expect("4 bytes"));
        let f64_of = |s: &[u8]| f64::from_le_bytes(s.try_into().expect("8 bytes"));
        let u64_of = |s: &[u8]| u64::from_le_bytes(s.try_into().expect("8 bytes"));
        let id = u32_of(take(4));
        let tag = u32_of(take(4));
        let radius = f64_of(take(8));
        let mass = f64_of(take(8));
        let mut vecs = [Vector::<D>::zeros(); 3];
        for v in &mut vecs {
            for x in v.iter_mut() {
                *x = f64_of(take(8));
            }
        }
        let last = u64_of(take(8));
        let count = u64_of(take(8));
        if !(radius > 0.0 && mass > 0.0) || vecs.iter().any(|v| !v.iter().all(|x| x.is_finite())) {
            return Err(CommError::Malformed { from, what: "a grain with a non-positive size or a non-finite state" });
        }
        g.pos.push(vecs[0]);
        g.vel.push(vecs[1]);
        g.accel.push(vecs[2]);
        g.radius.push(radius);
        g.mass.push(mass);
        g.tag.push(tag);
        g.id.push(id);
        g.last_collision.push(last);
        g.collisions.push(count);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_record_round_trips_bit_for_bit() {
        let mut g = Grains::<3>::with_capacity(2);
        g.push(Vector::<3>::new(0.1, 0.2, 1.0 / 3.0), Vector::<3>::new(-0.0, 1e-300, 7.5), 0.21, 4);
        g.accel[0] = Vector::<3>::new(f64::MIN_POSITIVE, -2.0, 0.5);
        g.collisions[0] = 17;
        let mut bytes = Vec::new();
        push(&g, 0, &mut bytes);
        assert_eq!(bytes.len(), record_len(3));
        let mut h = Grains::<3>::default();
        extend(&mut h, &bytes, 1).unwrap();
        assert_eq!(h.pos[0].map(f64::to_bits), g.pos[0].map(f64::to_bits));
        assert_eq!(h.vel[0].map(f64::to_bits), g.vel[0].map(f64::to_bits));
        assert_eq!(h.accel[0], g.accel[0]);
        assert_eq!((h.id[0], h.tag[0], h.collisions[0], h.last_collision[0]), (0, 4, 17, g.last_collision[0]));
        assert_eq!((h.radius[0], h.mass[0]), (g.radius[0], g.mass[0]));
        let err = extend(&mut h, &bytes[..10], 1).unwrap_err();
        assert!(err.to_string().contains("from rank 1 is malformed"), "{err}");
    }
}
