//! One frame as a PLY point cloud: binary little-endian PLY 1.0 with one vertex per point,
//! `x y z` (float), `red green blue` (uchar) when the episode has colours, and every per-point
//! layer as a vertex property of its own name and type (`foreground`, `labels`, the cues...).
//! PLY has 8-, 16- and 32-bit integers and 32- and 64-bit floats: a layer of 64-bit integers
//! is written as `int` when every value of the frame fits, else as `double`; booleans as
//! `uchar`, half floats as `float`. The frame's end-effector pose and gripper go in comments.

use std::fmt::Write as _;

use super::model::{Episode, LayerKind};
use super::npy::ArrayData;
use crate::error::EpisodeErrorKind;

/// A property column of the written frame.
enum Column {
    F32(Vec<f32>),
    F64(Vec<f64>),
    I8(Vec<i8>),
    U8(Vec<u8>),
    I16(Vec<i16>),
    U16(Vec<u16>),
    I32(Vec<i32>),
    U32(Vec<u32>),
}

impl Column {
    fn type_name(&self) -> &'static str {
        match self {
            Self::F32(_) => "float",
            Self::F64(_) => "double",
            Self::I8(_) => "char",
            Self::U8(_) => "uchar",
            Self::I16(_) => "short",
            Self::U16(_) => "ushort",
            Self::I32(_) => "int",
            Self::U32(_) => "uint",
        }
    }

    fn put(&self, i: usize, out: &mut Vec<u8>) {
        match self {
            Self::F32(v) => out.extend_from_slice(&v[i].to_le_bytes()),
            Self::F64(v) => out.extend_from_slice(&v[i].to_le_bytes()),
            Self::I8(v) => out.extend_from_slice(&v[i].to_le_bytes()),
            Self::U8(v) => out.push(v[i]),
            Self::I16(v) => out.extend_from_slice(&v[i].to_le_bytes()),
            Self::U16(v) => out.extend_from_slice(&v[i].to_le_bytes()),
            Self::I32(v) => out.extend_from_slice(&v[i].to_le_bytes()),
            Self::U32(v) => out.extend_from_slice(&v[i].to_le_bytes()),
        }
    }
}

/// The values of frame `t` of a (T, N) array as a column, or `None` for a string dtype.
fn column(data: &ArrayData, t: usize, n: usize) -> Option<Column> {
    let range = t * n..(t + 1) * n;
    let wide = |v: Vec<i64>| match v.iter().map(|&x| i32::try_from(x)).collect() {
        Ok(narrow) => Column::I32(narrow),
        #[allow(clippy::cast_precision_loss)]
        Err(_) => Column::F64(v.iter().map(|&x| x as f64).collect()),
    };
    Some(match data {
        ArrayData::Bool(v) => Column::U8(v[range].iter().map(|&b| u8::from(b)).collect()),
        ArrayData::I8(v) => Column::I8(v[range].to_vec()),
        ArrayData::U8(v) => Column::U8(v[range].to_vec()),
        ArrayData::I16(v) => Column::I16(v[range].to_vec()),
        ArrayData::U16(v) => Column::U16(v[range].to_vec()),
        ArrayData::I32(v) => Column::I32(v[range].to_vec()),
        ArrayData::U32(v) => Column::U32(v[range].to_vec()),
        ArrayData::I64(v) => wide(v[range].to_vec()),
        #[allow(clippy::cast_possible_wrap)]
        ArrayData::U64(v) => match v[range.clone()].iter().map(|&x| i64::try_from(x)).collect() {
            Ok(signed) => wide(signed),
            #[allow(clippy::cast_precision_loss)]
            Err(_) => Column::F64(v[range].iter().map(|&x| x as f64).collect()),
        },
        ArrayData::F16(v) => Column::F32(
            v[range]
                .iter()
                .map(|&bits| super::npy::f16_to_f32(bits))
                .collect(),
        ),
        ArrayData::F32(v) => Column::F32(v[range].to_vec()),
        ArrayData::F64(v) => Column::F64(v[range].to_vec()),
        ArrayData::Unicode { .. } | ArrayData::Bytes { .. } => return None,
    })
}

/// A layer name as a PLY property name (no spaces; the format splits on them).
fn property_name(name: &str) -> String {
    name.chars()
        .map(|c| if c.is_ascii_graphic() { c } else { '_' })
        .collect()
}

/// Frame `t` of `episode` as PLY bytes.
///
/// # Errors
/// [`EpisodeErrorKind::BadArray`] when `t` is past the last frame.
pub fn frame_ply(episode: &Episode, t: usize) -> Result<Vec<u8>, EpisodeErrorKind> {
    if t >= episode.frames() {
        return Err(EpisodeErrorKind::BadArray {
            key: "points".into(),
            message: format!(
                "frame {t} is past the last frame {}",
                episode.frames().saturating_sub(1)
            ),
        });
    }
    let n = episode.points_per_frame();
    let points = episode.frame_points(t);
    let colors = episode.frame_colors(t);
    let layers: Vec<(String, Column)> = episode
        .layers()
        .iter()
        .filter(|l| l.kind() == LayerKind::Point)
        .filter_map(|l| Some((property_name(&l.name), column(&l.array.data, t, n)?)))
        .filter(|(name, _)| !["x", "y", "z", "red", "green", "blue"].contains(&name.as_str()))
        .collect();
    let mut header = String::from("ply\nformat binary_little_endian 1.0\n");
    let pose = episode.ee_pose_matrices()[t];
    let _ = writeln!(
        header,
        "comment UMR Studio frame {t} of {}",
        episode.frames()
    );
    let _ = writeln!(
        header,
        "comment time_s {} gripper {}",
        episode.timestamps_s()[t],
        episode.gripper()[t]
    );
    let _ = write!(header, "comment world_from_ee");
    for r in 0..4 {
        for c in 0..4 {
            let _ = write!(header, " {}", pose[(r, c)]);
        }
    }
    let _ = writeln!(header);
    let _ = writeln!(header, "element vertex {n}");
    header.push_str("property float x\nproperty float y\nproperty float z\n");
    if colors.is_some() {
        header.push_str("property uchar red\nproperty uchar green\nproperty uchar blue\n");
    }
    for (name, column) in &layers {
        let _ = writeln!(header, "property {} {name}", column.type_name());
    }
    header.push_str("end_header\n");
    let mut out = header.into_bytes();
    for i in 0..n {
        for v in points[i] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        if let Some(colors) = colors {
            out.extend_from_slice(&colors[i]);
        }
        for (_, column) in &layers {
            column.put(i, &mut out);
        }
    }
    Ok(out)
}
