//! A small, explicit binary codec for the state a checkpoint holds.
//!
//! Every persisted type says field by field what it writes, in one list ([`persisted!`] in its
//! `impl` block, which makes both `save_fields` and `load_fields`; [`Codec`] for values,
//! `save_state`/`load_state` methods for the structs that are rebuilt from the scene and then
//! overwritten). Numbers are written as their little-endian bit patterns (`f64::to_bits`), so a
//! restored state is bit-identical, NaNs and signed zeros included. Nothing here allocates in
//! the step loop: checkpoints are written between steps only.
//!
//! Why not serde + a binary format: the state holds `[T; D]` arrays with a const-generic `D`
//! (which serde cannot derive for) and backend internals whose scratch buffers must *not* be
//! written; listing the fields by hand keeps the on-disk contract visible in review.
//!
//! ## Decoding is total
//!
//! A checkpoint's checksum only proves that the bytes are the ones written; a file edited and
//! re-checksummed, or a checkpoint of another build, must still be refused with a typed
//! [`DecodeError`], never a panic (and never undefined behaviour in the unchecked kernels that
//! trust their lists). The pattern every `load_state`/[`Codec::decode`] follows:
//!
//! 1. **Lengths before allocation**: a length prefix larger than the bytes left is refused
//!    before anything is allocated ([`Vec`] and [`String`] do this here).
//! 2. **Sizes from the scene, not from the file**: the state is restored into objects built from
//!    the scene, so the scene fixes how many grains and grid nodes there are. The owner sets
//!    them on the decoder ([`Decoder::set_bounds`], [`Bounds`]) before its parts load; a part
//!    checks every per-grain or per-node array with [`Decoder::expect_len`] or [`check_len`]
//!    (against the length the constructor gave it), and every stored index with
//!    [`check_indices`] or [`check_csr`].
//! 3. **Derived invariants**: a part whose unchecked code relies on a relation between its
//!    arrays (a CSR offset table, a block partition, a permutation) checks that relation in its
//!    `load_state` before keeping the state: it decodes into temporaries and assigns only what
//!    passed (`load_fields_checked` of [`persisted!`] puts the old values back when its check
//!    refuses), so a refused load never leaves a part whose invariants do not hold (and a later
//!    good load restores everything).
//!
//! `tests/checkpoint_fuzz.rs` mutates the checkpoints of three scenes 10 000 times each,
//! recomputes the checksum and demands a typed refusal or a state that steps without panicking.

use crate::space::Vector;

/// A failure to decode a checkpoint payload.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    /// The bytes end before the value does.
    #[error("the data ends early: {need} more bytes wanted at byte {at} of {len}")]
    Truncated {
        /// Where the value starts.
        at: usize,
        /// Bytes it needs.
        need: usize,
        /// Bytes there are.
        len: usize,
    },
    /// An array whose length the scene fixes has another length.
    #[error("{what} holds {found} entries, the scene needs {expected}")]
    Length {
        /// The array.
        what: &'static str,
        /// Its length.
        found: usize,
        /// The scene's.
        expected: usize,
    },
    /// A stored index points outside what it indexes.
    #[error("{what} holds the index {index}, outside 0..{bound}")]
    Index {
        /// The index array.
        what: &'static str,
        /// The index.
        index: u64,
        /// What it must stay under.
        bound: u64,
    },
    /// A value outside what the state can hold (not finite, not ascending, …).
    #[error("{what}: {reason}")]
    Value {
        /// The part.
        what: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The decoder was not told a size the part needs (a programming error in the caller, refused
    /// rather than guessed).
    #[error("cannot check {what}: the scene's {size} is not known to the decoder")]
    Unbounded {
        /// The part.
        what: &'static str,
        /// The size it needs.
        size: &'static str,
    },
    /// A state that does not fit the scene (another backend, a value the scene fixes, …).
    #[error("{0}")]
    Invalid(String),
}

/// Sizes fixed by the scene a state is restored into, set by the owner of the state
/// ([`Decoder::set_bounds`]) so that every part can check its arrays and indices against them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Bounds {
    /// Number of grains.
    pub grains: Option<usize>,
    /// Number of nodes of the pressure grid (gas scenes).
    pub nodes: Option<usize>,
}

/// `Err` unless `found == expected`.
pub fn check_len(what: &'static str, found: usize, expected: usize) -> Result<(), DecodeError> {
    if found == expected { Ok(()) } else { Err(DecodeError::Length { what, found, expected }) }
}

/// `Err` unless every index is `< bound`.
pub fn check_indices<I: Copy + TryInto<u64>>(what: &'static str, idx: &[I], bound: usize) -> Result<(), DecodeError> {
    match idx.iter().map(|&i| i.try_into().unwrap_or(u64::MAX)).find(|&i| i >= bound as u64) {
        Some(index) => Err(DecodeError::Index { what, index, bound: bound as u64 }),
        None => Ok(()),
    }
}

#[cfg_attr(not(any(feature = "time-of-contact", feature = "soft-sphere")), allow(dead_code))]
/// `Err` unless `start` is a CSR offset table of `rows` rows over `items` entries: `rows + 1`
/// offsets, the first 0, non-decreasing, the last `items`.
pub fn check_csr(what: &'static str, start: &[u32], rows: usize, items: usize) -> Result<(), DecodeError> {
    check_len(what, start.len(), rows + 1)?;
    if start[0] != 0 || start.windows(2).any(|w| w[0] > w[1]) || start[rows] as usize != items {
        return Err(DecodeError::Value {
            what,
            reason: format!("not an offset table from 0 to {items} (first {}, last {})", start[0], start[rows]),
        });
    }
    Ok(())
}

/// `Err` unless every value is finite.
pub fn check_finite<'a>(what: &'static str, v: impl IntoIterator<Item = &'a f64>) -> Result<(), DecodeError> {
    if v.into_iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(DecodeError::Value { what, reason: "holds a value that is not finite".into() })
    }
}

/// Appends values to a byte buffer.
#[derive(Default, Debug)]
pub struct Encoder {
    pub buf: Vec<u8>,
}

impl Encoder {
    pub fn new() -> Self {
        Self::default()
    }
    #[inline]
    pub fn bytes(&mut self, b: &[u8]) {
        self.buf.extend_from_slice(b);
    }
    pub fn put<T: Codec>(&mut self, v: &T) {
        v.encode(self);
    }
}

/// Reads values back from a byte slice.
#[derive(Debug)]
pub struct Decoder<'a> {
    buf: &'a [u8],
    pos: usize,
    bounds: Bounds,
}

impl<'a> Decoder<'a> {
    pub fn new(buf: &'a [u8]) -> Self {
        Self { buf, pos: 0, bounds: Bounds::default() }
    }
    /// Tell the parts decoded from here on the sizes the scene fixes.
    pub fn set_bounds(&mut self, bounds: Bounds) {
        self.bounds = bounds;
    }
    /// The scene's grain count (refused if the owner did not set it).
    #[cfg_attr(not(any(feature = "time-of-contact", feature = "soft-sphere")), allow(dead_code))]
    pub fn grains(&self, what: &'static str) -> Result<usize, DecodeError> {
        self.bounds.grains.ok_or(DecodeError::Unbounded { what, size: "grain count" })
    }
    /// The scene's grid node count (refused if the owner did not set it).
    pub fn nodes(&self, what: &'static str) -> Result<usize, DecodeError> {
        self.bounds.nodes.ok_or(DecodeError::Unbounded { what, size: "grid node count" })
    }
    /// Read a vector that must hold exactly `n` values.
    pub fn expect_len<T: Codec>(&mut self, what: &'static str, n: usize) -> Result<Vec<T>, DecodeError> {
        let v: Vec<T> = self.get()?;
        check_len(what, v.len(), n)?;
        Ok(v)
    }
    pub fn position(&self) -> usize {
        self.pos
    }
    pub fn remaining(&self) -> usize {
        self.buf.len() - self.pos
    }
    pub fn take(&mut self, n: usize) -> Result<&'a [u8], DecodeError> {
        if self.remaining() < n {
            return Err(DecodeError::Truncated { at: self.pos, need: n, len: self.buf.len() });
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    pub fn get<T: Codec>(&mut self) -> Result<T, DecodeError> {
        T::decode(self)
    }
}

/// A value written and read back bit for bit.
pub trait Codec: Sized {
    /// The fewest bytes one value takes: a stored element count is checked against the bytes
    /// left before anything is allocated.
    const MIN_BYTES: usize = 1;
    fn encode(&self, e: &mut Encoder);
    fn decode(d: &mut Decoder<'_>) -> Result<Self, DecodeError>;
}

macro_rules! int_codec {
    ($($t:ty),*) => {$(
        impl Codec for $t {
            const MIN_BYTES: usize = std::mem::size_of::<$t>();
            #[inline]
            fn encode(&self, e: &mut Encoder) {
                e.bytes(&self.to_le_bytes());
            }
            #[inline]
            fn decode(d: &mut Decoder<'_>) -> Result<Self, DecodeError> {
                let b = d.take(std::mem::size_of::<$t>())?;
                Ok(<$t>::from_le_bytes(b.try_into().expect("sized")))
            }
        }
    )*};
}
int_codec!(u8, u32, u64, i32, i64);

impl Codec for usize {
    const MIN_BYTES: usize = 8;
    fn encode(&self, e: &mut Encoder) {
        (*self as u64).encode(e)
    }
    fn decode(d: &mut Decoder<'_>) -> Result<Self, DecodeError> {
        let v = u64::decode(d)?;
        usize::try_from(v).map_err(|_| DecodeError::Invalid(format!("length {v} does not fit this machine")))
    }
}

impl Codec for f64 {
    const MIN_BYTES: usize = 8;
    #[inline]
    fn encode(&self, e: &mut Encoder) {
        self.to_bits().encode(e)
    }
    #[inline]
    fn decode(d: &mut Decoder<'_>) -> Result<Self, DecodeError> {
        Ok(f64::from_bits(u64::decode(d)?))
    }
}

impl Codec for bool {
    fn encode(&self, e: &mut Encoder) {
        (*self as u8).encode(e)
    }
    fn decode(d: &mut Decoder<'_>) -> Result<Self, DecodeError> {
        match u8::decode(d)? {
            0 => Ok(false),
            1 => Ok(true),
            v => Err(DecodeError::Invalid(format!("bad boolean byte {v}"))),
        }
    }
}

impl Codec for String {
    const MIN_BYTES: usize = 8;
    fn encode(&self, e: &mut Encoder) {
        self.len().encode(e);
        e.bytes(self.as_bytes());
    }
    fn decode(d: &mut Decoder<'_>) -> Result<Self, DecodeError> {
        let n = usize::decode(d)?;
        let b = d.take(n)?;
        String::from_utf8(b.to_vec()).map_err(|_| DecodeError::Invalid("a text field is not UTF-8".into()))
    }
}

impl<T: Codec> Codec for Vec<T> {
    const MIN_BYTES: usize = 8;
    fn encode(&self, e: &mut Encoder) {
        self.len().encode(e);
        for v in self {
            v.encode(e);
        }
    }
    fn decode(d: &mut Decoder<'_>) -> Result<Self, DecodeError> {
        let n = usize::decode(d)?;
        // every element takes at least `MIN_BYTES`: a corrupt length cannot allocate wildly
        let need = n.saturating_mul(T::MIN_BYTES.max(1));
        if need > d.remaining() {
            return Err(DecodeError::Truncated { at: d.position(), need, len: d.position() + d.remaining() });
        }
        (0..n).map(|_| T::decode(d)).collect()
    }
}

impl<T: Codec, const N: usize> Codec for [T; N] {
    const MIN_BYTES: usize = N * T::MIN_BYTES;
    fn encode(&self, e: &mut Encoder) {
        for v in self {
            v.encode(e);
        }
    }
    fn decode(d: &mut Decoder<'_>) -> Result<Self, DecodeError> {
        let v: Vec<T> = (0..N).map(|_| T::decode(d)).collect::<Result<_, _>>()?;
        Ok(v.try_into().ok().expect("N elements"))
    }
}

impl<const D: usize> Codec for Vector<D> {
    const MIN_BYTES: usize = 8 * D;
    #[inline]
    fn encode(&self, e: &mut Encoder) {
        for x in self.iter() {
            x.encode(e);
        }
    }
    #[inline]
    fn decode(d: &mut Decoder<'_>) -> Result<Self, DecodeError> {
        let mut v = Vector::<D>::zeros();
        for k in 0..D {
            v[k] = f64::decode(d)?;
        }
        Ok(v)
    }
}

impl<A: Codec, B: Codec> Codec for (A, B) {
    const MIN_BYTES: usize = A::MIN_BYTES + B::MIN_BYTES;
    fn encode(&self, e: &mut Encoder) {
        self.0.encode(e);
        self.1.encode(e);
    }
    fn decode(d: &mut Decoder<'_>) -> Result<Self, DecodeError> {
        Ok((A::decode(d)?, B::decode(d)?))
    }
}

impl<T: Codec> Codec for Option<T> {
    fn encode(&self, e: &mut Encoder) {
        match self {
            None => false.encode(e),
            Some(v) => {
                true.encode(e);
                v.encode(e);
            }
        }
    }
    fn decode(d: &mut Decoder<'_>) -> Result<Self, DecodeError> {
        Ok(if bool::decode(d)? { Some(T::decode(d)?) } else { None })
    }
}

/// The one field list of a persisted type. Inside the type's `impl` block,
/// `persisted!(a, b, c);` makes the two halves of its checkpoint from that single list:
/// - `save_fields(&self, e)` writes the fields in the listed order;
/// - `load_fields_checked(&mut self, d, check)` reads them back in the same order into
///   temporaries, puts them in place, runs `check` (which may read on from `d`: the parts that
///   follow), and puts the old values back if it refuses, so a refused load leaves the value as
///   it was (see the module docs);
/// - `load_fields(&mut self, d)`: the same without a check.
///
/// The fields not listed (scratch, what is rebuilt from the scene) are left as they are.
macro_rules! persisted {
    ($($f:ident),+ $(,)?) => {
        /// Write the persisted fields, in their declared order.
        #[inline]
        #[allow(dead_code)]
        pub(crate) fn save_fields(&self, e: &mut $crate::persist::Encoder) {
            $( $crate::persist::Codec::encode(&self.$f, e); )+
        }
        /// Read the persisted fields back, in the order `save_fields` wrote them, and keep them
        /// only if `check` accepts them.
        #[allow(dead_code)]
        pub(crate) fn load_fields_checked<'d>(
            &mut self,
            d: &mut $crate::persist::Decoder<'d>,
            check: impl FnOnce(&mut Self, &mut $crate::persist::Decoder<'d>) -> Result<(), $crate::persist::DecodeError>,
        ) -> Result<(), $crate::persist::DecodeError> {
            $( let $f = $crate::persist::Codec::decode(d)?; )+
            $( let $f = ::std::mem::replace(&mut self.$f, $f); )+
            let checked = check(self, d);
            if checked.is_err() {
                $( self.$f = $f; )+
            }
            checked
        }
        /// Read the persisted fields back, in the order `save_fields` wrote them.
        #[allow(dead_code)]
        pub(crate) fn load_fields(&mut self, d: &mut $crate::persist::Decoder<'_>) -> Result<(), $crate::persist::DecodeError> {
            self.load_fields_checked(d, |_, _| Ok(()))
        }
    };
}
pub(crate) use persisted;

/// [`Codec`] for a value type whose `impl` block declares its fields with [`persisted!`]:
/// encoded field by field, decoded into its `Default`.
macro_rules! codec_by_fields {
    ($($t:ty),+ $(,)?) => {$(
        impl $crate::persist::Codec for $t {
            fn encode(&self, e: &mut $crate::persist::Encoder) {
                self.save_fields(e);
            }
            fn decode(d: &mut $crate::persist::Decoder<'_>) -> Result<Self, $crate::persist::DecodeError> {
                let mut v = <$t>::default();
                v.load_fields(d)?;
                Ok(v)
            }
        }
    )+};
}
pub(crate) use codec_by_fields;
