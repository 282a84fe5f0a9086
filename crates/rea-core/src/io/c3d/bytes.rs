//! Number encodings of the three C3D processor types, and a bounds-checked view of the file.
//!
//! | processor | code | integers | floats |
//! |---|---|---|---|
//! | Intel | 84 | little-endian | IEEE 754, little-endian |
//! | DEC (VAX) | 85 | little-endian | VAX F_floating: the two 16-bit halves swapped and the value 4x the IEEE reading |
//! | MIPS (SGI) | 86 | big-endian | IEEE 754, big-endian |

use std::path::Path;

use crate::error::{Error, Result};

/// Size of a C3D block, bytes.
pub(crate) const BLOCK: usize = 512;

/// The processor type of a C3D file (byte 4 of the parameter section): how its integers and
/// floats are encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Processor {
    /// Intel (code 84): little-endian IEEE floats. What the writer uses by default.
    #[default]
    Intel,
    /// DEC VAX (code 85): little-endian integers, VAX F_floating floats.
    Dec,
    /// SGI/MIPS (code 86): big-endian integers and IEEE floats.
    Mips,
}

impl Processor {
    /// The processor for a parameter-section code (84, 85, 86).
    pub fn from_code(code: u8) -> Option<Self> {
        match code {
            84 => Some(Self::Intel),
            85 => Some(Self::Dec),
            86 => Some(Self::Mips),
            _ => None,
        }
    }

    /// The parameter-section code (84, 85, 86).
    pub fn code(self) -> u8 {
        match self {
            Self::Intel => 84,
            Self::Dec => 85,
            Self::Mips => 86,
        }
    }

    pub(crate) fn i16(self, b: [u8; 2]) -> i16 {
        match self {
            Self::Mips => i16::from_be_bytes(b),
            _ => i16::from_le_bytes(b),
        }
    }

    pub(crate) fn u16(self, b: [u8; 2]) -> u16 {
        match self {
            Self::Mips => u16::from_be_bytes(b),
            _ => u16::from_le_bytes(b),
        }
    }

    /// A 4-byte float of this processor, exactly, as `f64`.
    pub(crate) fn f32(self, b: [u8; 4]) -> f64 {
        match self {
            Self::Intel => f64::from(f32::from_le_bytes(b)),
            Self::Mips => f64::from(f32::from_be_bytes(b)),
            Self::Dec => dec_to_f64(b),
        }
    }

    pub(crate) fn put_i16(self, out: &mut Vec<u8>, v: i16) {
        match self {
            Self::Mips => out.extend_from_slice(&v.to_be_bytes()),
            _ => out.extend_from_slice(&v.to_le_bytes()),
        }
    }

    pub(crate) fn put_u16(self, out: &mut Vec<u8>, v: u16) {
        match self {
            Self::Mips => out.extend_from_slice(&v.to_be_bytes()),
            _ => out.extend_from_slice(&v.to_le_bytes()),
        }
    }

    /// Appends `v` rounded to a 4-byte float of this processor. Values beyond the float
    /// range saturate to the largest finite float (IEEE `f32::MAX`; the VAX range is
    /// smaller at the top, ~1.7e38, and has no infinities or NaN: NaN is written as 0).
    pub(crate) fn put_f32(self, out: &mut Vec<u8>, v: f64) {
        let f = v as f32; // rounds to nearest; out of range -> inf
        match self {
            Self::Intel => out.extend_from_slice(&f.to_le_bytes()),
            Self::Mips => out.extend_from_slice(&f.to_be_bytes()),
            Self::Dec => out.extend_from_slice(&f32_to_dec(f)),
        }
    }
}

/// VAX F_floating (as stored in a DEC C3D file) to `f64`, exactly.
///
/// The 32-bit VAX word is sign (1), exponent (8, bias 128), fraction (23, hidden leading 1
/// after the binary point): value = 0.1f x 2^(e-128) = 1.f x 2^(e-129). In memory the
/// half-word holding sign and exponent comes first. An exponent of 0 is zero (with the
/// sign bit set, the VAX "reserved operand": NaN here).
pub(crate) fn dec_to_f64(b: [u8; 4]) -> f64 {
    let bits = u32::from_le_bytes([b[2], b[3], b[0], b[1]]);
    let sign = if bits >> 31 == 1 { -1.0 } else { 1.0 };
    let exp = ((bits >> 23) & 0xff) as i32;
    let frac = bits & 0x7f_ffff;
    if exp == 0 {
        return if sign < 0.0 { f64::NAN } else { 0.0 };
    }
    let mantissa = 1.0 + f64::from(frac) / f64::from(1u32 << 23);
    sign * mantissa * 2f64.powi(exp - 129)
}

/// An IEEE `f32` as VAX F_floating bytes in DEC C3D order (inverse of [`dec_to_f64`] for
/// every value VAX can hold). IEEE subnormals and zero become 0; NaN becomes 0; values
/// beyond the VAX range (|v| >= 2^127) saturate to the largest VAX float.
pub(crate) fn f32_to_dec(f: f32) -> [u8; 4] {
    let bits = f.to_bits();
    let sign = bits & 0x8000_0000;
    let exp = (bits >> 23) & 0xff;
    let frac = bits & 0x7f_ffff;
    let vax = if f.is_nan() || exp == 0 {
        0
    } else if exp + 2 > 0xff {
        sign | 0x7fff_ffff // largest VAX magnitude, keeps the sign
    } else {
        sign | ((exp + 2) << 23) | frac
    };
    let le = vax.to_le_bytes();
    [le[2], le[3], le[0], le[1]]
}

/// A bounds-checked view of a whole C3D file. Every read names the byte range it wanted,
/// so a truncated file gives an error with the block and byte, never a panic.
pub(crate) struct Bytes<'a> {
    pub(crate) data: &'a [u8],
    pub(crate) path: &'a Path,
}

impl<'a> Bytes<'a> {
    pub(crate) fn len(&self) -> usize {
        self.data.len()
    }

    /// A parse error at byte `offset` of the file: line = 512-byte block (1-based),
    /// column = byte within the block (1-based).
    pub(crate) fn err_at(&self, offset: usize, msg: impl Into<String>) -> Error {
        Error::parse(
            self.path,
            offset / BLOCK + 1,
            offset % BLOCK + 1,
            msg.into(),
        )
    }

    /// `len` bytes from `offset`; `what` names them in the error.
    pub(crate) fn get(&self, offset: usize, len: usize, what: &str) -> Result<&'a [u8]> {
        offset
            .checked_add(len)
            .and_then(|end| self.data.get(offset..end))
            .ok_or_else(|| {
                self.err_at(
                    offset.min(self.data.len()),
                    format!(
                        "file truncated: {what} needs bytes {}..{} but the file has {} bytes",
                        offset,
                        offset.saturating_add(len),
                        self.data.len()
                    ),
                )
            })
    }

    pub(crate) fn u8(&self, offset: usize, what: &str) -> Result<u8> {
        Ok(self.get(offset, 1, what)?.first().copied().unwrap_or(0))
    }

    pub(crate) fn arr2(&self, offset: usize, what: &str) -> Result<[u8; 2]> {
        let s = self.get(offset, 2, what)?;
        Ok([s[0], s[1]])
    }

    pub(crate) fn arr4(&self, offset: usize, what: &str) -> Result<[u8; 4]> {
        let s = self.get(offset, 4, what)?;
        Ok([s[0], s[1], s[2], s[3]])
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn dec_floats_round_trip_and_match_known_encodings() {
        // 1.0 in VAX F: exponent 129, fraction 0 -> word 0x40800000, stored halves swapped.
        assert_eq!(f32_to_dec(1.0), [0x80, 0x40, 0x00, 0x00]);
        assert_eq!(dec_to_f64([0x80, 0x40, 0x00, 0x00]), 1.0);
        assert_eq!(dec_to_f64([0x80, 0xc0, 0x00, 0x00]), -1.0);
        assert_eq!(dec_to_f64([0, 0, 0, 0]), 0.0);
        for v in [
            0.5f32,
            -1234.5678,
            3.0e-38,
            1.0e38,
            f32::MIN_POSITIVE,
            7.0,
            -0.1,
        ] {
            assert_eq!(dec_to_f64(f32_to_dec(v)), f64::from(v), "{v}");
        }
        assert_eq!(dec_to_f64(f32_to_dec(0.0)), 0.0);
        assert_eq!(dec_to_f64(f32_to_dec(f32::NAN)), 0.0);
        // Beyond the VAX range: saturates, keeps the sign.
        assert!(dec_to_f64(f32_to_dec(f32::MAX)) > 1.0e38);
        assert!(dec_to_f64(f32_to_dec(-f32::MAX)) < -1.0e38);
        // The VAX reserved operand (sign set, exponent 0) is NaN.
        assert!(dec_to_f64([0x00, 0x80, 0x00, 0x00]).is_nan());
    }

    #[test]
    fn processors_encode_what_they_decode() {
        for p in [Processor::Intel, Processor::Dec, Processor::Mips] {
            let mut out = Vec::new();
            p.put_i16(&mut out, -12345);
            p.put_u16(&mut out, 54321);
            p.put_f32(&mut out, 1.25e3);
            assert_eq!(p.i16([out[0], out[1]]), -12345);
            assert_eq!(p.u16([out[2], out[3]]), 54321);
            assert_eq!(p.f32([out[4], out[5], out[6], out[7]]), 1250.0);
            assert_eq!(Processor::from_code(p.code()), Some(p));
        }
        assert_eq!(Processor::from_code(83), None);
    }
}
