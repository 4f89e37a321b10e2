//! The in-memory array: a shape and its C-order data, one variant per supported dtype.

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

    /// The elements at point indices `indices` of an array of shape `(T, N, ...)`, in every
    /// frame: shape `(T, indices.len(), ...)`, dtype kept. `None` for an array of fewer than
    /// two dimensions, a string dtype, or an index `≥ N`.
    ///
    /// ```
    /// use umr_core::episode::npy::{ArrayData, NpyArray};
    /// let a = NpyArray { shape: vec![2, 3], data: ArrayData::I32(vec![0, 1, 2, 10, 11, 12]) };
    /// let b = a.select_points(&[2, 0]).unwrap();
    /// assert_eq!(b.shape, vec![2, 2]);
    /// assert_eq!(b.data, ArrayData::I32(vec![2, 0, 12, 10]));
    /// ```
    #[must_use]
    pub fn select_points(&self, indices: &[usize]) -> Option<Self> {
        self.select_points_by(indices.len(), |_| indices)
    }

    /// Keep, in frame `f`, the points `per_frame[f]` (every list as long, one per frame):
    /// shape `(T, len, ...)`, dtype kept. `None` as for [`Self::select_points`], or when the
    /// lists are not one per frame of equal length.
    ///
    /// ```
    /// use umr_core::episode::npy::{ArrayData, NpyArray};
    /// let a = NpyArray { shape: vec![2, 3], data: ArrayData::I32(vec![0, 1, 2, 10, 11, 12]) };
    /// let b = a.select_points_per_frame(&[vec![1], vec![2]]).unwrap();
    /// assert_eq!(b.data, ArrayData::I32(vec![1, 12]));
    /// ```
    #[must_use]
    pub fn select_points_per_frame(&self, per_frame: &[Vec<usize>]) -> Option<Self> {
        let len = per_frame.first().map_or(0, Vec::len);
        if per_frame.len() != *self.shape.first()? || per_frame.iter().any(|k| k.len() != len) {
            return None;
        }
        self.select_points_by(len, |f| &per_frame[f])
    }

    /// Keep, in frame `f`, the `len` points `indices_of(f)`: the one gather behind
    /// [`Self::select_points`] and [`Self::select_points_per_frame`]. `None` as for those.
    #[must_use]
    pub fn select_points_by<'a>(
        &self,
        len: usize,
        indices_of: impl Fn(usize) -> &'a [usize],
    ) -> Option<Self> {
        let (&frames, &points) = (self.shape.first()?, self.shape.get(1)?);
        if (0..frames).any(|f| indices_of(f).iter().any(|&i| i >= points))
            || self.data.len() != self.element_count()
        {
            return None;
        }
        let group: usize = self.shape[2..].iter().product();
        let order: Vec<usize> = (0..frames)
            .flat_map(|f| {
                indices_of(f)
                    .iter()
                    .flat_map(move |&i| (0..group).map(move |g| (f * points + i) * group + g))
            })
            .collect();
        macro_rules! g {
            ($v:expr, $variant:ident) => {
                ArrayData::$variant(order.iter().map(|&k| $v[k]).collect())
            };
        }
        let data = match &self.data {
            ArrayData::Bool(v) => g!(v, Bool),
            ArrayData::I8(v) => g!(v, I8),
            ArrayData::I16(v) => g!(v, I16),
            ArrayData::I32(v) => g!(v, I32),
            ArrayData::I64(v) => g!(v, I64),
            ArrayData::U8(v) => g!(v, U8),
            ArrayData::U16(v) => g!(v, U16),
            ArrayData::U32(v) => g!(v, U32),
            ArrayData::U64(v) => g!(v, U64),
            ArrayData::F16(v) => g!(v, F16),
            ArrayData::F32(v) => g!(v, F32),
            ArrayData::F64(v) => g!(v, F64),
            ArrayData::Unicode { .. } | ArrayData::Bytes { .. } => return None,
        };
        let mut shape = self.shape.clone();
        shape[1] = len;
        Some(Self { shape, data })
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
