//! The `.npy` header: the magic, the version, the header length, and the Python-literal dict
//! of `descr`, `fortran_order` and `shape`; [`split_npy`] checks the data's size against it
//! before anything is allocated.

use super::NpyError;

pub(super) const MAGIC: &[u8] = b"\x93NUMPY";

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

fn quoted_value_after<'a>(header: &'a str, key: &'static str) -> Result<&'a str, NpyError> {
    let pos = header
        .find(&format!("'{key}'"))
        .or_else(|| header.find(&format!("\"{key}\"")))
        .ok_or(NpyError::MissingHeaderKey(key))?;
    let rest = &header[pos + key.len() + 2..];
    let rest = rest
        .trim_start()
        .strip_prefix(':')
        .ok_or(NpyError::MalformedHeader("no `:` after a key"))?
        .trim_start();
    Ok(rest)
}

fn parse_header(text: &str) -> Result<NpyHeader, NpyError> {
    // descr
    let rest = quoted_value_after(text, "descr")?;
    let quote = rest
        .chars()
        .next()
        .ok_or(NpyError::MalformedHeader("empty descr"))?;
    if quote != '\'' && quote != '"' {
        return Err(NpyError::StructuredDtype);
    }
    let end = rest[1..]
        .find(quote)
        .ok_or(NpyError::MalformedHeader("unterminated descr"))?;
    let descr = &rest[1..=end];
    let (order, body) = match descr.chars().next() {
        Some(c @ ('<' | '>' | '|' | '=')) => (c, &descr[1..]),
        _ => ('=', descr),
    };
    let mut chars = body.chars();
    let kind = chars
        .next()
        .ok_or_else(|| NpyError::UnsupportedDtype(descr.to_string()))?;
    let size: usize = chars
        .as_str()
        .parse()
        .map_err(|_| NpyError::UnsupportedDtype(descr.to_string()))?;
    // fortran_order
    let rest = quoted_value_after(text, "fortran_order")?;
    let fortran_order = if rest.starts_with("True") {
        true
    } else if rest.starts_with("False") {
        false
    } else {
        return Err(NpyError::MalformedHeader("fortran_order is not True/False"));
    };
    // shape
    let rest = quoted_value_after(text, "shape")?;
    let inner = rest
        .strip_prefix('(')
        .and_then(|r| r.split_once(')'))
        .map(|(inside, _)| inside)
        .ok_or(NpyError::MalformedHeader("shape is not a tuple"))?;
    let mut shape = Vec::new();
    for part in inner.split(',') {
        let part = part.trim().trim_end_matches('L');
        if part.is_empty() {
            continue;
        }
        shape.push(
            part.parse::<usize>()
                .map_err(|_| NpyError::MalformedShape(inner.to_string()))?,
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

/// Split an `.npy` file into its header and its data, checking that the data has exactly the
/// size the header declares (so nothing is allocated from an untrusted size).
pub fn split_npy(bytes: &[u8]) -> Result<(NpyHeader, &[u8]), NpyError> {
    if bytes.len() < 10 || &bytes[..6] != MAGIC {
        return Err(NpyError::BadMagic);
    }
    let major = bytes[6];
    let (header_len, start): (usize, usize) = match major {
        1 => (usize::from(u16::from_le_bytes([bytes[8], bytes[9]])), 10),
        2 | 3 => {
            if bytes.len() < 12 {
                return Err(NpyError::TruncatedHeader);
            }
            (
                u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
                12,
            )
        }
        v => return Err(NpyError::UnsupportedVersion(v)),
    };
    let header_end = start
        .checked_add(header_len)
        .filter(|&e| e <= bytes.len())
        .ok_or(NpyError::TruncatedHeader)?;
    let text =
        std::str::from_utf8(&bytes[start..header_end]).map_err(|_| NpyError::HeaderNotText)?;
    let header = parse_header(text)?;
    let data = &bytes[header_end..];
    let count = header
        .shape
        .iter()
        .try_fold(1usize, |acc, &d| acc.checked_mul(d))
        .ok_or(NpyError::ShapeOverflow)?;
    let item = match header.kind {
        'U' => header.size.checked_mul(4),
        _ => Some(header.size),
    }
    .ok_or(NpyError::ShapeOverflow)?;
    let expected = count.checked_mul(item).ok_or(NpyError::ShapeOverflow)?;
    if data.len() != expected {
        return Err(NpyError::DataSize {
            shape: header.shape.clone(),
            dtype: format!("{}{}", header.kind, header.size),
            expected,
            found: data.len(),
        });
    }
    Ok((header, data))
}
