//! Decoding an `.npy` file's data into an [`NpyArray`]: either byte order, C or Fortran order,
//! every supported dtype, into C-order native values.

use super::header::{NpyHeader, split_npy};
use super::{ArrayData, NpyArray, NpyError};

macro_rules! decode_numeric {
    ($t:ty, $data:expr, $le:expr) => {{
        const N: usize = std::mem::size_of::<$t>();
        let mut buf = [0u8; N];
        if $le {
            $data
                .chunks_exact(N)
                .map(|c| {
                    buf.copy_from_slice(c);
                    <$t>::from_le_bytes(buf)
                })
                .collect::<Vec<$t>>()
        } else {
            $data
                .chunks_exact(N)
                .map(|c| {
                    buf.copy_from_slice(c);
                    <$t>::from_be_bytes(buf)
                })
                .collect::<Vec<$t>>()
        }
    }};
}

/// Reorder Fortran-order (column-major) elements into C order.
fn fortran_to_c<T: Copy>(values: Vec<T>, shape: &[usize], group: usize) -> Vec<T> {
    if shape.len() < 2 {
        return values;
    }
    let rank = shape.len();
    let mut f_strides = vec![group; rank];
    for i in 1..rank {
        f_strides[i] = f_strides[i - 1] * shape[i - 1];
    }
    let mut out = Vec::with_capacity(values.len());
    let mut index = vec![0usize; rank];
    let total: usize = shape.iter().product();
    for _ in 0..total {
        let offset: usize = index.iter().zip(&f_strides).map(|(i, s)| i * s).sum();
        out.extend_from_slice(&values[offset..offset + group]);
        for d in (0..rank).rev() {
            index[d] += 1;
            if index[d] < shape[d] {
                break;
            }
            index[d] = 0;
        }
    }
    out
}

/// Parse one `.npy` file from bytes.
pub fn parse_npy(bytes: &[u8]) -> Result<NpyArray, NpyError> {
    let (header, data) = split_npy(bytes)?;
    decode_npy_data(&header, data)
}

/// Decode raw array bytes laid out as `header` says (dtype, byte order, C or Fortran order,
/// shape) — an `.npy` file's data, or a zarr chunk's. `data` must hold exactly the shape's
/// elements.
pub fn decode_npy_data(header: &NpyHeader, data: &[u8]) -> Result<NpyArray, NpyError> {
    let le = header.little_endian;
    let shape = header.shape.clone();
    let f = header.fortran_order;
    macro_rules! arr {
        ($variant:ident, $t:ty) => {{
            let v = decode_numeric!($t, data, le);
            ArrayData::$variant(if f { fortran_to_c(v, &shape, 1) } else { v })
        }};
    }
    let array = match (header.kind, header.size) {
        ('b', 1) => {
            let v: Vec<bool> = data.iter().map(|&b| b != 0).collect();
            ArrayData::Bool(if f { fortran_to_c(v, &shape, 1) } else { v })
        }
        ('i', 1) => arr!(I8, i8),
        ('i', 2) => arr!(I16, i16),
        ('i', 4) => arr!(I32, i32),
        ('i', 8) => arr!(I64, i64),
        ('u', 1) => ArrayData::U8(if f {
            fortran_to_c(data.to_vec(), &shape, 1)
        } else {
            data.to_vec()
        }),
        ('u', 2) => arr!(U16, u16),
        ('u', 4) => arr!(U32, u32),
        ('u', 8) => arr!(U64, u64),
        ('f', 2) => arr!(F16, u16),
        ('f', 4) => arr!(F32, f32),
        ('f', 8) => arr!(F64, f64),
        ('U', width) if width > 0 => {
            let v = decode_numeric!(u32, data, le);
            ArrayData::Unicode {
                width,
                units: if f { fortran_to_c(v, &shape, width) } else { v },
            }
        }
        ('S', width) if width > 0 => ArrayData::Bytes {
            width,
            bytes: if f {
                fortran_to_c(data.to_vec(), &shape, width)
            } else {
                data.to_vec()
            },
        },
        (k, s) => return Err(NpyError::UnsupportedDtype(format!("{k}{s}"))),
    };
    Ok(NpyArray { shape, data: array })
}
