//! Zarr v2 arrays (what `zarr<3` writes, and DP3 and `DemoGen` use): a store of keys — a
//! directory, or a zip of one as `zarr.ZipStore` or the browser's upload writes it — where
//! array `a/b` has its metadata in `a/b/.zarray` (JSON: `shape`, `chunks`, `dtype`,
//! `compressor`, `fill_value`, `order`, `filters`, `dimension_separator`) and its chunks in
//! `a/b/i.j.k` (or `i/j/k`). A chunk holds `chunks` elements in C order, edge chunks too; a
//! missing chunk is all `fill_value`. Chunks are raw or Blosc ([`super::blosc`]); other codecs
//! and filters are refused by name.

use std::borrow::Cow;
use std::path::Path;

use serde_json::Value;

use super::bad;
use super::blosc;
use super::store::KeyStore;
use crate::episode::npy::{ArrayData, NpyArray, NpyHeader, decode_npy_data};
use crate::error::EpisodeErrorKind;

/// The largest array (and chunk) read, 16 GiB: a corrupt shape allocates nothing.
const MAX_ARRAY_BYTES: u64 = 1 << 34;

/// Whether a zip archive's entry names are a zarr group's (a `.zgroup` or `.zarray` anywhere).
#[must_use]
pub fn zip_names_are_zarr<'n>(mut names: impl Iterator<Item = &'n str>) -> bool {
    names.any(|n| n.ends_with(".zgroup") || n.ends_with(".zarray"))
}

/// The key that marks a zarr group's root in a zip (the shallowest wins).
pub const ZARR_MARKERS: [&str; 2] = [".zgroup", ".zarray"];

/// Whether `dir` is a zarr v2 group or array.
#[must_use]
pub fn dir_is_zarr(dir: &Path) -> bool {
    dir.join(".zgroup").is_file() || dir.join(".zarray").is_file()
}

/// An array's metadata (`.zarray`).
#[derive(Debug, Clone, PartialEq)]
pub struct ZarrMeta {
    /// The array's path in the store (`data/point_cloud`).
    pub path: String,
    /// Its shape.
    pub shape: Vec<usize>,
    /// Its chunk shape.
    pub chunks: Vec<usize>,
    /// Its dtype as numpy spells it (`<f4`).
    pub dtype: String,
    header: NpyHeader,
    blosc: bool,
    fill: Option<f64>,
    separator: char,
}

fn usizes(path: &str, meta: &Value, field: &str) -> Result<Vec<usize>, EpisodeErrorKind> {
    meta.get(field)
        .and_then(Value::as_array)
        .and_then(|values| {
            values
                .iter()
                .map(|v| v.as_u64().and_then(|v| usize::try_from(v).ok()))
                .collect::<Option<Vec<_>>>()
        })
        .ok_or_else(|| {
            bad(
                path,
                format!("`.zarray` field `{field}` is not a list of sizes"),
            )
        })
}

fn parse_dtype(path: &str, dtype: &str) -> Result<NpyHeader, EpisodeErrorKind> {
    let unsupported = || bad(path, format!("dtype `{dtype}` is not a numeric dtype"));
    let mut chars = dtype.chars();
    let order = chars.next().ok_or_else(unsupported)?;
    let kind = chars.next().ok_or_else(unsupported)?;
    let size: usize = chars.as_str().parse().map_err(|_| unsupported())?;
    if !matches!(order, '<' | '>' | '|') || !matches!(kind, 'b' | 'i' | 'u' | 'f') {
        return Err(unsupported());
    }
    Ok(NpyHeader {
        little_endian: order != '>',
        kind,
        size,
        fortran_order: false,
        shape: Vec::new(),
    })
}

impl ZarrMeta {
    /// Read and check `path/.zarray`.
    pub fn open(store: &KeyStore<'_>, path: &str) -> Result<Self, EpisodeErrorKind> {
        let key = format!("{path}/.zarray");
        let bytes = store
            .get(&key)?
            .ok_or_else(|| bad(path, "missing (no `.zarray`)"))?;
        let meta: Value = serde_json::from_slice(&bytes)
            .map_err(|e| bad(path, format!("`.zarray` is not JSON: {e}")))?;
        if meta.get("zarr_format").and_then(Value::as_u64) != Some(2) {
            return Err(bad(path, "`.zarray` field `zarr_format` is not 2"));
        }
        let shape = usizes(path, &meta, "shape")?;
        let chunks = usizes(path, &meta, "chunks")?;
        if chunks.len() != shape.len() || chunks.contains(&0) {
            return Err(bad(
                path,
                format!("`.zarray` chunks {chunks:?} do not fit shape {shape:?}"),
            ));
        }
        let dtype = meta
            .get("dtype")
            .and_then(Value::as_str)
            .ok_or_else(|| bad(path, "`.zarray` field `dtype` is not a string"))?
            .to_owned();
        let header = parse_dtype(path, &dtype)?;
        if meta.get("order").and_then(Value::as_str) == Some("F") {
            return Err(bad(
                path,
                "`.zarray` field `order` is \"F\"; only C-order chunks are read",
            ));
        }
        if meta.get("filters").is_some_and(|f| !f.is_null()) {
            return Err(bad(
                path,
                format!(
                    "`.zarray` field `filters` is {}; arrays with filters are not read",
                    meta["filters"]
                ),
            ));
        }
        let blosc = match meta.get("compressor") {
            None | Some(Value::Null) => false,
            Some(c) if c.get("id").and_then(Value::as_str) == Some("blosc") => true,
            Some(c) => {
                return Err(bad(
                    path,
                    format!(
                        "`.zarray` compressor {} is not read; use numcodecs.Blosc or none",
                        c.get("id").unwrap_or(c)
                    ),
                ));
            }
        };
        let fill = meta.get("fill_value").and_then(Value::as_f64);
        let separator = match meta.get("dimension_separator").and_then(Value::as_str) {
            None | Some(".") => '.',
            Some("/") => '/',
            Some(other) => {
                return Err(bad(
                    path,
                    format!("`.zarray` field `dimension_separator` is {other:?}"),
                ));
            }
        };
        Ok(Self {
            path: path.to_owned(),
            shape,
            chunks,
            dtype,
            header,
            blosc,
            fill,
            separator,
        })
    }

    /// The number of chunks along each dimension.
    fn grid(&self) -> Vec<usize> {
        self.shape
            .iter()
            .zip(&self.chunks)
            .map(|(s, c)| s.div_ceil(*c))
            .collect()
    }

    /// Read the whole array, C order.
    pub fn read(&self, store: &KeyStore<'_>) -> Result<NpyArray, EpisodeErrorKind> {
        self.read_rows(store, 0..self.shape.first().copied().unwrap_or(1))
    }

    /// Read rows `rows` of the first dimension (the whole array for a 0-d one), C order: only
    /// the chunks that hold them are decoded.
    pub fn read_rows(
        &self,
        store: &KeyStore<'_>,
        rows: std::ops::Range<usize>,
    ) -> Result<NpyArray, EpisodeErrorKind> {
        let item = self.header.size;
        let rank = self.shape.len();
        let mut shape = self.shape.clone();
        if rank > 0 {
            if rows.end > self.shape[0] || rows.start > rows.end {
                return Err(bad(
                    &self.path,
                    format!("rows {rows:?} are outside its {} rows", self.shape[0]),
                ));
            }
            shape[0] = rows.len();
        }
        let total = checked_bytes(&shape, item).ok_or_else(|| {
            bad(
                &self.path,
                format!("shape {shape:?} of {} is larger than 16 GiB", self.dtype),
            )
        })? / item.max(1);
        let chunk_bytes = checked_bytes(&self.chunks, item).ok_or_else(|| {
            bad(
                &self.path,
                format!("chunks {:?} are too large", self.chunks),
            )
        })?;
        let mut out = vec![0u8; total * item];
        if let Some(fill) = self.fill.filter(|f| *f != 0.0) {
            let one = self.fill_bytes(fill);
            out.chunks_exact_mut(item)
                .for_each(|e| e.copy_from_slice(&one));
        }
        let grid = self.grid();
        let (first, last) = if rank == 0 {
            (0, 1)
        } else {
            (
                rows.start / self.chunks[0],
                rows.end.div_ceil(self.chunks[0]),
            )
        };
        let mut wanted = Vec::new();
        let mut index = vec![0usize; rank];
        loop {
            if rank == 0 || (first..last).contains(&index[0]) {
                wanted.push(index.clone());
            }
            if !advance(&mut index, &grid) {
                break;
            }
        }
        // Decoding is most of a read: the chunks in parallel (with the `parallel` feature),
        // copied into place in order.
        let decode = |index: &Vec<usize>| -> Result<Option<Vec<u8>>, EpisodeErrorKind> {
            let key = self.chunk_key(index);
            match store.get(&key)? {
                Some(raw) => Ok(Some(
                    self.decode_chunk(&key, &raw, chunk_bytes)?.into_owned(),
                )),
                None => Ok(None),
            }
        };
        #[cfg(feature = "parallel")]
        let decoded: Vec<_> = {
            use rayon::prelude::*;
            wanted.par_iter().map(decode).collect()
        };
        #[cfg(not(feature = "parallel"))]
        let decoded: Vec<_> = wanted.iter().map(decode).collect();
        for (index, data) in wanted.iter().zip(decoded) {
            if let Some(data) = data? {
                self.copy_chunk(index, &data, &rows, &shape, &mut out);
            }
        }
        let mut header = self.header.clone();
        header.shape.clone_from(&shape);
        let array = decode_npy_data(&header, &out).map_err(|error| EpisodeErrorKind::Npy {
            key: self.path.clone(),
            error,
        })?;
        Ok(NpyArray { shape, ..array })
    }

    fn chunk_key(&self, index: &[usize]) -> String {
        let parts: Vec<String> = if index.is_empty() {
            vec!["0".into()]
        } else {
            index.iter().map(usize::to_string).collect()
        };
        format!("{}/{}", self.path, parts.join(&self.separator.to_string()))
    }

    fn fill_bytes(&self, fill: f64) -> Vec<u8> {
        let NpyHeader {
            kind,
            size,
            little_endian,
            ..
        } = self.header;
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let le: Vec<u8> = match (kind, size) {
            ('f', 4) => (fill as f32).to_le_bytes().to_vec(),
            ('f', 8) => fill.to_le_bytes().to_vec(),
            ('i' | 'u' | 'b', n) => (fill as i64).to_le_bytes()[..n.min(8)].to_vec(),
            (_, n) => vec![0; n],
        };
        if little_endian {
            le
        } else {
            le.into_iter().rev().collect()
        }
    }

    fn decode_chunk<'b>(
        &self,
        key: &str,
        raw: &'b [u8],
        expected: usize,
    ) -> Result<Cow<'b, [u8]>, EpisodeErrorKind> {
        let data = if self.blosc {
            // The header's size first, so that a corrupt one allocates nothing.
            let declared = blosc::decoded_len(raw).map_err(|e| bad(key, format!("chunk: {e}")))?;
            if declared != expected {
                return Err(bad(
                    key,
                    format!(
                        "chunk declares {declared} bytes, its shape {:?} of {} needs {expected}",
                        self.chunks, self.dtype
                    ),
                ));
            }
            Cow::Owned(blosc::decode(raw).map_err(|e| bad(key, format!("chunk: {e}")))?)
        } else {
            Cow::Borrowed(raw)
        };
        if data.len() != expected {
            return Err(bad(
                key,
                format!(
                    "chunk holds {} bytes, its shape {:?} of {} needs {expected}",
                    data.len(),
                    self.chunks,
                    self.dtype
                ),
            ));
        }
        Ok(data)
    }

    /// Copy the part of chunk `index` (its bytes `data`) inside `rows` into `out` (shape
    /// `shape`, rows starting at `rows.start`).
    fn copy_chunk(
        &self,
        index: &[usize],
        data: &[u8],
        rows: &std::ops::Range<usize>,
        shape: &[usize],
        out: &mut [u8],
    ) {
        let item = self.header.size;
        let rank = self.shape.len();
        if rank == 0 {
            out.copy_from_slice(&data[..item]);
            return;
        }
        // The chunk's origin and extent in the array, clipped to the array and to `rows`.
        let origin: Vec<usize> = index.iter().zip(&self.chunks).map(|(i, c)| i * c).collect();
        let mut lo = vec![0usize; rank];
        let mut hi: Vec<usize> = (0..rank)
            .map(|d| self.chunks[d].min(self.shape[d] - origin[d]))
            .collect();
        lo[0] = rows.start.saturating_sub(origin[0]);
        hi[0] = hi[0].min(rows.end - origin[0]);
        if lo[0] >= hi[0] {
            return;
        }
        // Copy runs along the last dimension.
        let run = (hi[rank - 1] - lo[rank - 1]) * item;
        let mut at = lo.clone();
        loop {
            let src: usize = (0..rank).fold(0, |acc, d| acc * self.chunks[d] + at[d]);
            let dst: usize = (0..rank).fold(0, |acc, d| {
                let position = origin[d] + at[d] - if d == 0 { rows.start } else { 0 };
                acc * shape[d] + position
            });
            out[dst * item..dst * item + run].copy_from_slice(&data[src * item..src * item + run]);
            // Next run: advance every dimension but the last.
            let mut d = rank - 1;
            loop {
                if d == 0 {
                    return;
                }
                d -= 1;
                at[d] += 1;
                if at[d] < hi[d] {
                    break;
                }
                at[d] = lo[d];
            }
        }
    }
}

/// The bytes of an array of `dims` elements of `item` bytes, `None` past [`MAX_ARRAY_BYTES`].
fn checked_bytes(dims: &[usize], item: usize) -> Option<usize> {
    dims.iter()
        .try_fold(item, |acc, d| acc.checked_mul(*d))
        .filter(|bytes| u64::try_from(*bytes).is_ok_and(|b| b <= MAX_ARRAY_BYTES))
}

/// Advance a multi-index in C order; `false` after the last.
fn advance(index: &mut [usize], grid: &[usize]) -> bool {
    for d in (0..index.len()).rev() {
        index[d] += 1;
        if index[d] < grid[d] {
            return true;
        }
        index[d] = 0;
    }
    false
}

/// The values of a numeric array as `f64`, or an error naming it.
pub fn float_rows(path: &str, array: &NpyArray) -> Result<Vec<f64>, EpisodeErrorKind> {
    if matches!(array.data, ArrayData::Bool(_)) {
        return Err(bad(path, "is boolean, not numeric"));
    }
    array
        .data
        .to_f64_vec()
        .ok_or_else(|| bad(path, format!("dtype {} is not numeric", array.data.descr())))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn store(entries: &[(&str, Vec<u8>)]) -> KeyStore<'static> {
        KeyStore::Zip(
            entries
                .iter()
                .map(|(k, v)| ((*k).to_owned(), Cow::Owned(v.clone())))
                .collect(),
        )
    }

    fn meta(shape: &str, chunks: &str, fill: &str) -> Vec<u8> {
        format!(
            r#"{{"zarr_format":2,"shape":{shape},"chunks":{chunks},"dtype":"<i4","compressor":null,"fill_value":{fill},"order":"C","filters":null}}"#
        )
        .into_bytes()
    }

    fn chunk(values: &[i32]) -> Vec<u8> {
        values.iter().flat_map(|v| v.to_le_bytes()).collect()
    }

    #[test]
    fn edge_chunks_missing_chunks_and_row_ranges_assemble_in_c_order() {
        // A 5 x 3 array in 2 x 2 chunks; chunk (1, 1) is missing (fill 9).
        let value = |r: i32, c: i32| r * 10 + c;
        let mut entries = vec![("a/.zarray", meta("[5, 3]", "[2, 2]", "9"))];
        let mut keys = Vec::new();
        for (i, j) in [(0, 0), (0, 1), (1, 0), (2, 0), (2, 1)] {
            let mut values = Vec::new();
            for r in 0..2 {
                for c in 0..2 {
                    values.push(value(i * 2 + r, j * 2 + c));
                }
            }
            keys.push((format!("a/{i}.{j}"), chunk(&values)));
        }
        let keys: Vec<(String, Vec<u8>)> = keys;
        for (k, v) in &keys {
            entries.push((k.as_str(), v.clone()));
        }
        let store = store(&entries);
        let meta = ZarrMeta::open(&store, "a").unwrap();
        let whole = meta.read(&store).unwrap();
        assert_eq!(whole.shape, [5, 3]);
        let ArrayData::I32(v) = whole.data else {
            panic!("dtype")
        };
        let expected: Vec<i32> = (0..5)
            .flat_map(|r| (0..3).map(move |c| (r, c)))
            .map(|(r, c)| {
                if (2..4).contains(&r) && c == 2 {
                    9
                } else {
                    value(r, c)
                }
            })
            .collect();
        assert_eq!(v, expected);
        let rows = meta.read_rows(&store, 1..4).unwrap();
        assert_eq!(rows.shape, [3, 3]);
        let ArrayData::I32(v) = rows.data else {
            panic!("dtype")
        };
        assert_eq!(v, expected[3..12]);
    }

    #[test]
    fn bad_metadata_and_short_chunks_name_the_array() {
        let store = store(&[
            ("a/.zarray", meta("[4]", "[2]", "0")),
            ("a/0", chunk(&[1])),
            ("b/.zarray", b"{".to_vec()),
        ]);
        let meta = ZarrMeta::open(&store, "a").unwrap();
        let message = meta.read(&store).unwrap_err().to_string();
        assert!(
            message.contains("a/0") && message.contains("needs 8"),
            "{message}"
        );
        let message = ZarrMeta::open(&store, "b").unwrap_err().to_string();
        assert!(
            message.contains("`b`") && message.contains("JSON"),
            "{message}"
        );
        let message = ZarrMeta::open(&store, "c").unwrap_err().to_string();
        assert!(message.contains("missing"), "{message}");
    }
}
