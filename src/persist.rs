//! A small, explicit binary codec for the state a checkpoint holds.
//!
//! Every persisted type says field by field what it writes ([`Codec`] for values,
//! `save_state`/`load_state` methods for the structs that are rebuilt from the scene and then
//! overwritten). Numbers are written as their little-endian bit patterns (`f64::to_bits`), so a
//! restored state is bit-identical, NaNs and signed zeros included. Nothing here allocates in
//! the step loop: checkpoints are written between steps only.
//!
//! Why not serde + a binary format: the state holds `[T; D]` arrays with a const-generic `D`
//! (which serde cannot derive for) and backend internals whose scratch buffers must *not* be
//! written; listing the fields by hand keeps the on-disk contract visible in review.

use crate::space::Vector;

/// A failure to decode a checkpoint payload.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    #[error("the data ends early: {need} more bytes wanted at byte {at} of {len}")]
    Truncated { at: usize, need: usize, len: usize },
    #[error("{0}")]
    Invalid(String),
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
}

impl<'a> Decoder<'a> {
    pub fn new(buf: &'a [u8]) -> Self {
        Self { buf, pos: 0 }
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
    /// Read a value into `slot`.
    pub fn into<T: Codec>(&mut self, slot: &mut T) -> Result<(), DecodeError> {
        *slot = T::decode(self)?;
        Ok(())
    }
}

/// A value written and read back bit for bit.
pub trait Codec: Sized {
    fn encode(&self, e: &mut Encoder);
    fn decode(d: &mut Decoder<'_>) -> Result<Self, DecodeError>;
}

macro_rules! int_codec {
    ($($t:ty),*) => {$(
        impl Codec for $t {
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
    fn encode(&self, e: &mut Encoder) {
        (*self as u64).encode(e)
    }
    fn decode(d: &mut Decoder<'_>) -> Result<Self, DecodeError> {
        let v = u64::decode(d)?;
        usize::try_from(v).map_err(|_| DecodeError::Invalid(format!("length {v} does not fit this machine")))
    }
}

impl Codec for f64 {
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
    fn encode(&self, e: &mut Encoder) {
        self.len().encode(e);
        for v in self {
            v.encode(e);
        }
    }
    fn decode(d: &mut Decoder<'_>) -> Result<Self, DecodeError> {
        let n = usize::decode(d)?;
        // every element takes at least one byte: a corrupt length cannot allocate wildly
        if n > d.remaining() {
            return Err(DecodeError::Truncated { at: d.position(), need: n, len: d.position() + d.remaining() });
        }
        (0..n).map(|_| T::decode(d)).collect()
    }
}

impl<T: Codec, const N: usize> Codec for [T; N] {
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

/// Write the named fields of `$s` (`save`) or read them back in the same order (`load`).
#[macro_export]
macro_rules! persist_fields {
    (save $e:expr, $s:expr; $($f:ident),* $(,)?) => {{ $( $crate::persist::Codec::encode(&$s.$f, $e); )* }};
    (load $d:expr, $s:expr; $($f:ident),* $(,)?) => {{ $( $d.into(&mut $s.$f)?; )* }};
}
