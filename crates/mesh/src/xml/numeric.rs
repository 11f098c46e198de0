//! Bulk conversion of packed binary numbers (any VTK/netCDF scalar type, either byte order) to
//! `f64` and `i64`, in parallel for large arrays.

use rayon::prelude::*;

/// The scalar types of VTK XML `DataArray`s and netCDF-3 variables.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F32,
    F64,
}

impl Scalar {
    /// Bytes per value.
    pub fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::I64 | Scalar::U64 | Scalar::F64 => 8,
        }
    }

    /// The type named by a VTK XML `type` attribute (including the pre-2003 names).
    pub fn from_vtk(name: &str) -> Option<Scalar> {
        Some(match name {
            "Int8" | "Char" => Scalar::I8,
            "UInt8" | "UnsignedChar" => Scalar::U8,
            "Int16" | "Short" => Scalar::I16,
            "UInt16" | "UnsignedShort" => Scalar::U16,
            "Int32" | "Int" => Scalar::I32,
            "UInt32" | "UnsignedInt" => Scalar::U32,
            "Int64" | "Long" | "LongLong" | "IdType" => Scalar::I64,
            "UInt64" | "UnsignedLong" | "UnsignedLongLong" => Scalar::U64,
            "Float32" | "Float" => Scalar::F32,
            "Float64" | "Double" => Scalar::F64,
            _ => return None,
        })
    }

    /// The VTK XML name of this type.
    pub fn vtk_name(self) -> &'static str {
        match self {
            Scalar::I8 => "Int8",
            Scalar::U8 => "UInt8",
            Scalar::I16 => "Int16",
            Scalar::U16 => "UInt16",
            Scalar::I32 => "Int32",
            Scalar::U32 => "UInt32",
            Scalar::I64 => "Int64",
            Scalar::U64 => "UInt64",
            Scalar::F32 => "Float32",
            Scalar::F64 => "Float64",
        }
    }

    /// Whether this is an integer type.
    pub fn is_integer(self) -> bool {
        !matches!(self, Scalar::F32 | Scalar::F64)
    }
}

/// Arrays shorter than this many values are converted on the calling thread.
const PARALLEL_MIN: usize = 1 << 16;

fn convert<const N: usize, T: Send>(
    bytes: &[u8],
    f: impl Fn([u8; N]) -> T + Sync + Send,
) -> Vec<T> {
    let one = |c: &[u8]| {
        let mut a = [0u8; N];
        a.copy_from_slice(c);
        f(a)
    };
    if bytes.len() / N >= PARALLEL_MIN {
        bytes.par_chunks_exact(N).map(one).collect()
    } else {
        bytes.chunks_exact(N).map(one).collect()
    }
}

macro_rules! dispatch {
    ($bytes:expr, $ty:expr, $big:expr, $out:ty, $cast:expr) => {{
        macro_rules! arm {
            ($t:ty, $n:literal) => {
                if $big {
                    convert::<$n, $out>($bytes, |a| $cast(<$t>::from_be_bytes(a)))
                } else {
                    convert::<$n, $out>($bytes, |a| $cast(<$t>::from_le_bytes(a)))
                }
            };
        }
        match $ty {
            Scalar::I8 => arm!(i8, 1),
            Scalar::U8 => arm!(u8, 1),
            Scalar::I16 => arm!(i16, 2),
            Scalar::U16 => arm!(u16, 2),
            Scalar::I32 => arm!(i32, 4),
            Scalar::U32 => arm!(u32, 4),
            Scalar::I64 => arm!(i64, 8),
            Scalar::U64 => arm!(u64, 8),
            Scalar::F32 => arm!(f32, 4),
            Scalar::F64 => arm!(f64, 8),
        }
    }};
}

/// Converts packed values to `f64` (64-bit integers beyond 2^53 round).
pub fn to_f64(bytes: &[u8], ty: Scalar, big_endian: bool) -> Vec<f64> {
    dispatch!(bytes, ty, big_endian, f64, |v| v as f64)
}

/// Converts packed integer values to `i64`. Floats convert only when they hold integers;
/// any value that does not fit (or a UInt64 above `i64::MAX`) becomes `i64::MIN`, which the
/// callers reject as an out-of-range index.
pub fn to_i64(bytes: &[u8], ty: Scalar, big_endian: bool) -> Vec<i64> {
    fn from_float(v: f64) -> i64 {
        if v.fract() == 0.0 && v.abs() < 9.0e15 {
            v as i64
        } else {
            i64::MIN
        }
    }
    match ty {
        Scalar::U64 => dispatch!(bytes, Scalar::U64, big_endian, i64, |v| {
            i64::try_from(v as u64).unwrap_or(i64::MIN)
        }),
        Scalar::F32 | Scalar::F64 => to_f64(bytes, ty, big_endian)
            .into_iter()
            .map(from_float)
            .collect(),
        _ => dispatch!(bytes, ty, big_endian, i64, |v| v as i64),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn converts_both_byte_orders() {
        let v: Vec<u8> = [1.5f32, -2.0]
            .iter()
            .flat_map(|x| x.to_be_bytes())
            .collect();
        assert_eq!(to_f64(&v, Scalar::F32, true), vec![1.5, -2.0]);
        let w: Vec<u8> = [7u16, 65535].iter().flat_map(|x| x.to_le_bytes()).collect();
        assert_eq!(to_i64(&w, Scalar::U16, false), vec![7, 65535]);
        let big: Vec<u8> = u64::MAX.to_le_bytes().to_vec();
        assert_eq!(to_i64(&big, Scalar::U64, false), vec![i64::MIN]);
    }
}
