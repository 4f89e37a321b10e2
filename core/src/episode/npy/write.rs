//! Encoding an [`NpyArray`] as a little-endian C-order `.npy` file, version 1.0 (2.0 when the
//! header needs it), byte-identical to numpy's `np.save` for the same array.

use super::NpyArray;
use super::array::ArrayData;
use super::header::MAGIC;

/// Serialise an array as a little-endian C-order `.npy` file, appending to `out`.
pub fn write_npy(array: &NpyArray, out: &mut Vec<u8>) {
    let shape = match array.shape.len() {
        0 => "()".to_string(),
        1 => format!("({},)", array.shape[0]),
        _ => format!(
            "({})",
            array
                .shape
                .iter()
                .map(ToString::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let dict = format!(
        "{{'descr': '{}', 'fortran_order': False, 'shape': {shape}, }}",
        array.data.descr()
    );
    // Pad so that magic + version + length + header (with '\n') is a multiple of 64.
    let v1_total = (10 + dict.len() + 1).div_ceil(64) * 64;
    let (major, prefix) = if u16::try_from(v1_total - 10).is_ok() {
        (1u8, 10)
    } else {
        (2u8, 12)
    };
    let total = (prefix + dict.len() + 1).div_ceil(64) * 64;
    let header_len = total - prefix;
    out.reserve(total + array.data.len() * 8);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[major, 0]);
    if major == 1 {
        out.extend_from_slice(&(header_len as u16).to_le_bytes());
    } else {
        out.extend_from_slice(&(header_len as u32).to_le_bytes());
    }
    out.extend_from_slice(dict.as_bytes());
    out.resize(out.len() + header_len - dict.len() - 1, b' ');
    out.push(b'\n');
    macro_rules! put {
        ($v:expr) => {
            for x in $v {
                out.extend_from_slice(&x.to_le_bytes());
            }
        };
    }
    match &array.data {
        ArrayData::Bool(v) => out.extend(v.iter().map(|&b| u8::from(b))),
        ArrayData::I8(v) => put!(v),
        ArrayData::I16(v) => put!(v),
        ArrayData::I32(v) => put!(v),
        ArrayData::I64(v) => put!(v),
        ArrayData::U8(v) => out.extend_from_slice(v),
        ArrayData::U16(v) | ArrayData::F16(v) => put!(v),
        ArrayData::U32(v) => put!(v),
        ArrayData::U64(v) => put!(v),
        ArrayData::F32(v) => put!(v),
        ArrayData::F64(v) => put!(v),
        ArrayData::Unicode { units, .. } => put!(units),
        ArrayData::Bytes { bytes, .. } => out.extend_from_slice(bytes),
    }
}
