//! `sensor_msgs/msg/PointCloud2` on `/umr/points`: the robot's view of the scene, which a
//! policy driver turns into an observation.
//!
//! Read: fields `x`, `y`, `z` (FLOAT32, datatype 7) and optionally `rgb` or `rgba` (a FLOAT32 or
//! UINT32 whose bytes are `0x00RRGGBB`, PCL's packing), little-endian, `point_step` bytes per
//! point, `width × height` points, `data` base64 as rosbridge sends `uint8[]` in JSON (an array
//! of numbers is accepted too). Points with a non-finite coordinate are dropped, as PCL's
//! `is_dense = false` allows. Everything else is refused naming the field.

use base64::Engine as _;
use serde_json::{Value, json};

use super::json_fields::{Field, FieldError};
use super::messages::Header;

/// `PointField` datatype FLOAT32.
const FLOAT32: u64 = 7;
/// `PointField` datatype UINT32.
const UINT32: u64 = 6;

/// A cloud read from a `PointCloud2`.
#[derive(Debug, Clone, PartialEq)]
pub struct PointCloud {
    /// Its header (`frame_id`: the frame of the points).
    pub header: Header,
    /// The points (finite ones only).
    pub points: Vec<[f32; 3]>,
    /// Their colours, when the cloud has an `rgb` field.
    pub colors: Option<Vec<[u8; 3]>>,
}

fn field_offset(fields: &[Field<'_>], name: &str) -> Result<Option<(usize, u64)>, FieldError> {
    for f in fields {
        if f.get("name").str()? == name {
            let offset = f.get("offset").u64()?;
            let datatype = f.get("datatype").u64()?;
            let count = f.get("count").i64_in(0, i64::MAX, 1)?;
            if count > 1 {
                return Err(f.get("count").error("must be 1 (one value per point)"));
            }
            return Ok(Some((
                usize::try_from(offset).unwrap_or(usize::MAX),
                datatype,
            )));
        }
    }
    Ok(None)
}

fn data_bytes(field: &Field<'_>) -> Result<Vec<u8>, FieldError> {
    match field.value() {
        Some(Value::String(text)) => base64::engine::general_purpose::STANDARD
            .decode(text)
            .map_err(|e| field.error(format!("is not valid base64: {e}"))),
        Some(Value::Array(_)) => field
            .items()?
            .iter()
            .map(|item| {
                let v = item.u64()?;
                u8::try_from(v).map_err(|_| item.error(format!("must be a byte, not {v}")))
            })
            .collect(),
        Some(_) => Err(field.error("must be a base64 string or an array of bytes")),
        None => Err(field.error("is missing")),
    }
}

fn f32_at(bytes: &[u8], at: usize) -> f32 {
    let mut word = [0_u8; 4];
    word.copy_from_slice(&bytes[at..at + 4]);
    f32::from_le_bytes(word)
}

impl PointCloud {
    /// Read a `PointCloud2` message.
    ///
    /// # Errors
    /// A missing or mistyped field, big-endian data, a field outside `point_step`, or `data`
    /// shorter than `width × height × point_step`, each naming the field.
    pub fn read(msg: &Field<'_>) -> Result<Self, FieldError> {
        msg.object()?;
        let header = Header::read(&msg.get("header"))?;
        if msg.get("is_bigendian").is_present() && msg.get("is_bigendian").bool()? {
            return Err(msg
                .get("is_bigendian")
                .error("must be false: only little-endian clouds are read"));
        }
        let width = usize::try_from(msg.get("width").u64()?).unwrap_or(usize::MAX);
        let height = usize::try_from(msg.get("height").i64_in(0, i64::MAX, 1)?).unwrap_or(0);
        let step_field = msg.get("point_step");
        let step = usize::try_from(step_field.u64()?).unwrap_or(usize::MAX);
        let fields_field = msg.get("fields");
        let fields = fields_field.items()?;
        let mut xyz = [0_usize; 3];
        for (slot, name) in xyz.iter_mut().zip(["x", "y", "z"]) {
            match field_offset(&fields, name)? {
                Some((offset, FLOAT32)) if offset + 4 <= step => *slot = offset,
                Some((offset, FLOAT32)) => {
                    return Err(fields_field.error(format!(
                        "field {name} at offset {offset} does not fit point_step {step}"
                    )));
                }
                Some((_, datatype)) => {
                    return Err(fields_field.error(format!(
                        "field {name} must be FLOAT32 (datatype 7), not datatype {datatype}"
                    )));
                }
                None => return Err(fields_field.error(format!("has no field {name}"))),
            }
        }
        let rgb = match field_offset(&fields, "rgb")?.or(field_offset(&fields, "rgba")?) {
            Some((offset, FLOAT32 | UINT32)) if offset + 4 <= step => Some(offset),
            Some((offset, datatype)) => {
                return Err(fields_field.error(format!(
                    "field rgb (offset {offset}, datatype {datatype}) must be a FLOAT32 or UINT32 within point_step {step}"
                )));
            }
            None => None,
        };
        let data_field = msg.get("data");
        let bytes = data_bytes(&data_field)?;
        let count = width.saturating_mul(height);
        let needed = count.saturating_mul(step);
        if bytes.len() < needed {
            return Err(data_field.error(format!(
                "has {} bytes, fewer than width × height × point_step = {count} × {step}",
                bytes.len()
            )));
        }
        let mut points = Vec::with_capacity(count);
        let mut colors = rgb.map(|_| Vec::with_capacity(count));
        for i in 0..count {
            let base = i * step;
            let p = xyz.map(|o| f32_at(&bytes, base + o));
            if !p.iter().all(|v| v.is_finite()) {
                continue;
            }
            points.push(p);
            if let (Some(offset), Some(colors)) = (rgb, colors.as_mut()) {
                let at = base + offset;
                colors.push([bytes[at + 2], bytes[at + 1], bytes[at]]);
            }
        }
        Ok(Self {
            header,
            points,
            colors,
        })
    }

    /// A `PointCloud2` message: x y z FLOAT32 and, with colours, rgb packed in a UINT32
    /// (`0x00RRGGBB`), 16 bytes a point, `data` base64.
    #[must_use]
    pub fn to_json(&self) -> Value {
        let mut bytes = Vec::with_capacity(self.points.len() * 16);
        for (i, p) in self.points.iter().enumerate() {
            for v in p {
                bytes.extend_from_slice(&v.to_le_bytes());
            }
            let [r, g, b] = self
                .colors
                .as_ref()
                .and_then(|c| c.get(i))
                .copied()
                .unwrap_or([0; 3]);
            bytes.extend_from_slice(&[b, g, r, 0]);
        }
        let field = |name: &str, offset: u32, datatype: u64| json!({"name": name, "offset": offset, "datatype": datatype, "count": 1});
        let mut fields = vec![
            field("x", 0, FLOAT32),
            field("y", 4, FLOAT32),
            field("z", 8, FLOAT32),
        ];
        if self.colors.is_some() {
            fields.push(field("rgb", 12, UINT32));
        }
        json!({
            "header": self.header.to_json(),
            "height": 1,
            "width": self.points.len(),
            "fields": fields,
            "is_bigendian": false,
            "point_step": 16,
            "row_step": 16 * self.points.len(),
            "data": base64::engine::general_purpose::STANDARD.encode(&bytes),
            "is_dense": true,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::messages::Stamp;

    fn cloud() -> PointCloud {
        PointCloud {
            header: Header {
                stamp: Stamp { seconds: 3.5 },
                frame_id: "world".into(),
            },
            points: vec![[0.1, -0.2, 0.9], [0.0, 0.5, 1.25]],
            colors: Some(vec![[255, 0, 10], [1, 2, 3]]),
        }
    }

    #[test]
    fn a_cloud_round_trips_and_non_finite_points_are_dropped() {
        let original = cloud();
        let json = original.to_json();
        assert_eq!(
            PointCloud::read(&Field::root("msg", &json)).unwrap(),
            original
        );
        let mut with_nan = original.clone();
        with_nan.points.insert(1, [f32::NAN, 0.0, 0.0]);
        with_nan.colors.as_mut().unwrap().insert(1, [9, 9, 9]);
        let read = PointCloud::read(&Field::root("msg", &with_nan.to_json())).unwrap();
        assert_eq!(read, original);
    }

    #[test]
    fn bad_clouds_are_refused_naming_the_field() {
        let good = cloud().to_json();
        let refused = |edit: &dyn Fn(&mut Value)| {
            let mut msg = good.clone();
            edit(&mut msg);
            PointCloud::read(&Field::root("msg", &msg))
                .unwrap_err()
                .to_string()
        };
        let short = refused(&|m| m["width"] = json!(3));
        assert!(
            short.contains("msg.data") && short.contains("fewer"),
            "{short}"
        );
        let no_z = refused(&|m| {
            m["fields"].as_array_mut().unwrap().remove(2);
        });
        assert!(no_z.contains("has no field z"), "{no_z}");
        let not_base64 = refused(&|m| m["data"] = json!("%%%"));
        assert!(not_base64.contains("base64"), "{not_base64}");
        let big_endian = refused(&|m| m["is_bigendian"] = json!(true));
        assert!(big_endian.contains("little-endian"), "{big_endian}");
        let float64 = refused(&|m| m["fields"][0]["datatype"] = json!(8));
        assert!(float64.contains("FLOAT32"), "{float64}");
    }

    #[test]
    fn pcl_float_packed_rgb_and_byte_arrays_are_read() {
        // PCL packs rgb into the bytes of a float; the bytes are what matter.
        let mut msg = cloud().to_json();
        msg["fields"][3]["datatype"] = json!(FLOAT32);
        let bytes = base64::engine::general_purpose::STANDARD
            .decode(msg["data"].as_str().unwrap())
            .unwrap();
        msg["data"] = json!(bytes);
        let read = PointCloud::read(&Field::root("msg", &msg)).unwrap();
        assert_eq!(read, cloud());
    }
}
