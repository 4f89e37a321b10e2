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

pub mod array;
pub mod header;
pub mod read;
pub mod write;

pub use array::{ArrayData, NpyArray, f16_to_f32};
pub use header::{NpyHeader, split_npy};
pub use read::{decode_npy_data, parse_npy};
pub use write::write_npy;

/// Why an `.npy` file could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum NpyError {
    /// The file does not start with `\x93NUMPY`.
    #[error("not an NPY array (bad magic)")]
    BadMagic,
    /// The header is cut short.
    #[error("truncated NPY header")]
    TruncatedHeader,
    /// A format version other than 1, 2 or 3.
    #[error("unsupported NPY version {0}")]
    UnsupportedVersion(u8),
    /// The header is not UTF-8 text.
    #[error("NPY header is not text")]
    HeaderNotText,
    /// A required header key is absent.
    #[error("NPY header has no `{0}`")]
    MissingHeaderKey(&'static str),
    /// The header is not the Python literal numpy writes.
    #[error("malformed NPY header: {0}")]
    MalformedHeader(&'static str),
    /// A structured (record) dtype.
    #[error("structured (record) dtypes are not supported")]
    StructuredDtype,
    /// A dtype this reader does not know.
    #[error("unsupported dtype `{0}`")]
    UnsupportedDtype(String),
    /// A shape entry that is not a number.
    #[error("malformed NPY shape `({0})`")]
    MalformedShape(String),
    /// The shape's element count or byte size does not fit in memory.
    #[error("NPY shape overflows")]
    ShapeOverflow,
    /// The data is not as long as the header declares.
    #[error(
        "shape {shape:?} of dtype {dtype} needs {expected} bytes of data but the array holds {found}"
    )]
    DataSize {
        /// The declared shape.
        shape: Vec<usize>,
        /// The dtype kind and size, e.g. `f4`.
        dtype: String,
        /// Bytes the shape needs.
        expected: usize,
        /// Bytes present.
        found: usize,
    },
}
