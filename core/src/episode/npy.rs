//! The NPY array format (versions 1.0, 2.0 and 3.0), as numpy's `np.save` writes it.
//!
//! A file is the magic `\x93NUMPY`, a version, a little-endian header length (u16 in 1.0, u32
//! in 2.0/3.0), a Python-literal header `{'descr': '<f4', 'fortran_order': False, 'shape': (T, N, 3), }`
//! padded with spaces to a multiple of 64 bytes, then the raw data.
//!
//! Reading accepts either byte order and C or Fortran order and returns C-order arrays in native
//! values; the declared size is checked against the data before anything is allocated. Writing
//! produces little-endian C-order version 1.0 (2.0 when the header needs it), byte-identical to
//! numpy for the same array.

/// The data of an array, one variant per supported dtype, in C order.
#[derive(Debug, Clone, PartialEq)]
pub enum ArrayData {
    /// `|b1`
    Bool(Vec<bool>),
    /// `|i1`
    I8(Vec<i8>),
    /// `<i2`
    I16(Vec<i16>),
    /// `<i4`
    I32(Vec<i32>),
    /// `<i8`
    I64(Vec<i64>),
    /// `|u1`
    U8(Vec<u8>),
    /// `<u2`
    U16(Vec<u16>),
    /// `<u4`
    U32(Vec<u32>),
    /// `<u8`
    U64(Vec<u64>),
    /// `<f2`, kept as raw IEEE binary16 bits.
    F16(Vec<u16>),
    /// `<f4`
    F32(Vec<f32>),
    /// `<f8`
    F64(Vec<f64>),
    /// `<U{width}`: UTF-32 code units, `width` per element, zero-padded.
    Unicode {
        /// Code units per element.
        width: usize,
        /// All code units.
        units: Vec<u32>,
    },
    /// `|S{width}`: bytes, `width` per element, zero-padded.
    Bytes {
        /// Bytes per element.
        width: usize,
        /// All bytes.
        bytes: Vec<u8>,
    },
}

/// An n-dimensional array: a shape and its C-order data.
#[derive(Debug, Clone, PartialEq)]
pub struct NpyArray {
    /// Dimensions, outermost first; empty for a 0-d array.
    pub shape: Vec<usize>,
    /// The elements.
    pub data: ArrayData,
}

/// Convert IEEE binary16 bits to `f32` (exact).
#[must_use]
pub fn f16_to_f32(bits: u16) -> f32 {
    let sign = u32::from(bits >> 15) << 31;
    let exp = u32::from((bits >> 10) & 0x1f);
    let mant = u32::from(bits & 0x3ff);
    let out = match (exp, mant) {
        (0, 0) => sign,
        (0, m) => {
            // Subnormal: value = m · 2^-24.
            let v = m as f32 * f32::from_bits(0x3380_0000); // 2^-24
            return if sign == 0 { v } else { -v };
        }
        (0x1f, 0) => sign | 0x7f80_0000,
        (0x1f, m) => sign | 0x7fc0_0000 | (m << 13),
        (e, m) => sign | ((e + 112) << 23) | (m << 13),
    };
    f32::from_bits(out)
}

impl ArrayData {
    /// The numpy dtype string this variant is written with.
    #[must_use]
    pub fn descr(&self) -> String {
        match self {
            Self::Bool(_) => "|b1".into(),
            Self::I8(_) => "|i1".into(),
            Self::I16(_) => "<i2".into(),
            Self::I32(_) => "<i4".into(),
            Self::I64(_) => "<i8".into(),
            Self::U8(_) => "|u1".into(),
            Self::U16(_) => "<u2".into(),
            Self::U32(_) => "<u4".into(),
            Self::U64(_) => "<u8".into(),
            Self::F16(_) => "<f2".into(),
            Self::F32(_) => "<f4".into(),
            Self::F64(_) => "<f8".into(),
            Self::Unicode { width, .. } => format!("<U{width}"),
            Self::Bytes { width, .. } => format!("|S{width}"),
        }
    }

    /// Number of elements.
    #[must_use]
    pub fn len(&self) -> usize {
        match self {
            Self::Bool(v) => v.len(),
            Self::I8(v) => v.len(),
            Self::I16(v) => v.len(),
            Self::I32(v) => v.len(),
            Self::I64(v) => v.len(),
            Self::U8(v) => v.len(),
            Self::U16(v) | Self::F16(v) => v.len(),
            Self::U32(v) => v.len(),
            Self::U64(v) => v.len(),
            Self::F32(v) => v.len(),
            Self::F64(v) => v.len(),
            Self::Unicode { width, units } => units.len().checked_div(*width).unwrap_or(0),
            Self::Bytes { width, bytes } => bytes.len().checked_div(*width).unwrap_or(0),
        }
    }

    /// Whether there are no elements.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Whether the dtype is a number (bool, integer or float).
    #[must_use]
    pub fn is_numeric(&self) -> bool {
        !matches!(self, Self::Unicode { .. } | Self::Bytes { .. })
    }

    /// Element `i` as `f64`, `None` for strings or out of range (64-bit integers may round).
    #[must_use]
    pub fn get_f64(&self, i: usize) -> Option<f64> {
        Some(match self {
            Self::Bool(v) => f64::from(u8::from(*v.get(i)?)),
            Self::I8(v) => f64::from(*v.get(i)?),
            Self::I16(v) => f64::from(*v.get(i)?),
            Self::I32(v) => f64::from(*v.get(i)?),
            Self::I64(v) => *v.get(i)? as f64,
            Self::U8(v) => f64::from(*v.get(i)?),
            Self::U16(v) => f64::from(*v.get(i)?),
            Self::U32(v) => f64::from(*v.get(i)?),
            Self::U64(v) => *v.get(i)? as f64,
            Self::F16(v) => f64::from(f16_to_f32(*v.get(i)?)),
            Self::F32(v) => f64::from(*v.get(i)?),
            Self::F64(v) => *v.get(i)?,
            Self::Unicode { .. } | Self::Bytes { .. } => return None,
        })
    }

    /// All elements as `f64` (numeric dtypes only).
    #[must_use]
    pub fn to_f64_vec(&self) -> Option<Vec<f64>> {
        match self {
            Self::F64(v) => Some(v.clone()),
            Self::F32(v) => Some(v.iter().map(|&x| f64::from(x)).collect()),
            _ if self.is_numeric() => (0..self.len()).map(|i| self.get_f64(i)).collect(),
            _ => None,
        }
    }

    /// The first non-finite element, as `(index, value)`.
    #[must_use]
    pub fn first_non_finite(&self) -> Option<(usize, f64)> {
        match self {
            Self::F16(v) => v
                .iter()
                .position(|&b| (b >> 10) & 0x1f == 0x1f)
                .map(|i| (i, f64::from(f16_to_f32(v[i])))),
            Self::F32(v) => v
                .iter()
                .position(|x| !x.is_finite())
                .map(|i| (i, f64::from(v[i]))),
            Self::F64(v) => v.iter().position(|x| !x.is_finite()).map(|i| (i, v[i])),
            _ => None,
        }
    }
}

impl NpyArray {
    /// A 1-D array.
    #[must_use]
    pub fn vector(data: ArrayData) -> Self {
        Self {
            shape: vec![data.len()],
            data,
        }
    }

    /// Number of elements the shape declares.
    #[must_use]
    pub fn element_count(&self) -> usize {
        self.shape.iter().product()
    }

    /// A 0-d unicode array holding `text`.
    #[must_use]
    pub fn unicode_scalar(text: &str) -> Self {
        let units: Vec<u32> = text.chars().map(u32::from).collect();
        Self {
            shape: Vec::new(),
            data: ArrayData::Unicode {
                width: units.len().max(1),
                units: if units.is_empty() { vec![0] } else { units },
            },
        }
    }

    /// The text of a 0-d (or one-element) string array, trailing NULs removed.
    #[must_use]
    pub fn as_text(&self) -> Option<String> {
        match &self.data {
            ArrayData::Unicode { width, units } if units.len() == *width => Some(
                units
                    .iter()
                    .take_while(|&&u| u != 0)
                    .map(|&u| char::from_u32(u).unwrap_or(char::REPLACEMENT_CHARACTER))
                    .collect(),
            ),
            ArrayData::Bytes { width, bytes } if bytes.len() == *width => {
                let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
                Some(String::from_utf8_lossy(&bytes[..end]).into_owned())
            }
            _ => None,
        }
    }
}

const MAGIC: &[u8] = b"\x93NUMPY";

/// The fields of an NPY header.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NpyHeader {
    /// `false` for big-endian (`>`) data.
    pub little_endian: bool,
    /// The dtype kind: `b`, `i`, `u`, `f`, `U` or `S`.
    pub kind: char,
    /// Item size in bytes (in characters for `U`).
    pub size: usize,
    /// Whether the data is in Fortran (column-major) order.
    pub fortran_order: bool,
    /// The shape.
    pub shape: Vec<usize>,
}

fn quoted_value_after<'a>(header: &'a str, key: &str) -> Result<&'a str, String> {
    let pos = header
        .find(&format!("'{key}'"))
        .or_else(|| header.find(&format!("\"{key}\"")))
        .ok_or_else(|| format!("NPY header has no `{key}`"))?;
    let rest = &header[pos + key.len() + 2..];
    let rest = rest
        .trim_start()
        .strip_prefix(':')
        .ok_or("malformed NPY header")?
        .trim_start();
    Ok(rest)
}

fn parse_header(text: &str) -> Result<NpyHeader, String> {
    // descr
    let rest = quoted_value_after(text, "descr")?;
    let quote = rest
        .chars()
        .next()
        .ok_or("malformed NPY header: empty descr")?;
    if quote != '\'' && quote != '"' {
        return Err("structured (record) dtypes are not supported".into());
    }
    let end = rest[1..]
        .find(quote)
        .ok_or("malformed NPY header: unterminated descr")?;
    let descr = &rest[1..=end];
    let (order, body) = match descr.chars().next() {
        Some(c @ ('<' | '>' | '|' | '=')) => (c, &descr[1..]),
        _ => ('=', descr),
    };
    let mut chars = body.chars();
    let kind = chars
        .next()
        .ok_or_else(|| format!("unsupported dtype `{descr}`"))?;
    let size: usize = chars
        .as_str()
        .parse()
        .map_err(|_| format!("unsupported dtype `{descr}`"))?;
    // fortran_order
    let rest = quoted_value_after(text, "fortran_order")?;
    let fortran_order = if rest.starts_with("True") {
        true
    } else if rest.starts_with("False") {
        false
    } else {
        return Err("malformed NPY header: fortran_order is not True/False".into());
    };
    // shape
    let rest = quoted_value_after(text, "shape")?;
    let inner = rest
        .strip_prefix('(')
        .and_then(|r| r.split_once(')'))
        .map(|(inside, _)| inside)
        .ok_or("malformed NPY header: shape is not a tuple")?;
    let mut shape = Vec::new();
    for part in inner.split(',') {
        let part = part.trim().trim_end_matches('L');
        if part.is_empty() {
            continue;
        }
        shape.push(
            part.parse::<usize>()
                .map_err(|_| format!("malformed NPY shape `({inner})`"))?,
        );
    }
    Ok(NpyHeader {
        little_endian: order != '>',
        kind,
        size,
        fortran_order,
        shape,
    })
}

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

/// Split an `.npy` file into its header and its data, checking that the data has exactly the
/// size the header declares (so nothing is allocated from an untrusted size).
pub fn split_npy(bytes: &[u8]) -> Result<(NpyHeader, &[u8]), String> {
    if bytes.len() < 10 || &bytes[..6] != MAGIC {
        return Err("not an NPY array (bad magic)".into());
    }
    let major = bytes[6];
    let (header_len, start): (usize, usize) = match major {
        1 => (usize::from(u16::from_le_bytes([bytes[8], bytes[9]])), 10),
        2 | 3 => {
            if bytes.len() < 12 {
                return Err("truncated NPY header".into());
            }
            (
                u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
                12,
            )
        }
        v => return Err(format!("unsupported NPY version {v}")),
    };
    let header_end = start
        .checked_add(header_len)
        .filter(|&e| e <= bytes.len())
        .ok_or("truncated NPY header")?;
    let text =
        std::str::from_utf8(&bytes[start..header_end]).map_err(|_| "NPY header is not text")?;
    let header = parse_header(text)?;
    let data = &bytes[header_end..];
    let count = header
        .shape
        .iter()
        .try_fold(1usize, |acc, &d| acc.checked_mul(d))
        .ok_or("NPY shape overflows")?;
    let item = match header.kind {
        'U' => header.size.checked_mul(4),
        _ => Some(header.size),
    }
    .ok_or("NPY item size overflows")?;
    let expected = count.checked_mul(item).ok_or("NPY shape overflows")?;
    if data.len() != expected {
        return Err(format!(
            "shape {:?} of dtype {}{} needs {expected} bytes of data but the array holds {}",
            header.shape,
            header.kind,
            header.size,
            data.len()
        ));
    }
    Ok((header, data))
}

/// Parse one `.npy` file from bytes.
pub fn parse_npy(bytes: &[u8]) -> Result<NpyArray, String> {
    let (header, data) = split_npy(bytes)?;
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
        (k, s) => return Err(format!("unsupported dtype `{k}{s}`")),
    };
    Ok(NpyArray { shape, data: array })
}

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
