//! Reading rosbridge JSON field by field, so that every refusal names the field it is about
//! (`msg.points[3].transforms[0].translation.x`) and says what was wrong with it.
//!
//! JSON has no NaN or infinity, but Python's `json` (rosbridge, roslibpy) writes them as the bare
//! words `NaN`, `Infinity` and `-Infinity`. [`parse_lenient`] turns those words (outside strings)
//! into the strings `"NaN"`, `"Infinity"`, `"-Infinity"`, so that such a message still parses and
//! [`Field::f64`] can refuse the value by name instead of the whole message failing as malformed.

use serde_json::{Map, Value};

/// A field that could not be read: its path and what was wrong.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{path}: {problem}")]
pub struct FieldError {
    /// Where, e.g. `msg.pose.position.x`.
    pub path: String,
    /// What, e.g. `is NaN` or `missing`.
    pub problem: String,
}

/// Parse JSON text, accepting Python's bare `NaN`, `Infinity` and `-Infinity` as strings.
///
/// ```
/// use umr_core::robot::json_fields::parse_lenient;
/// let v = parse_lenient(r#"{"x": NaN, "s": "NaN is fine here", "y": -Infinity}"#).unwrap();
/// assert_eq!(v["x"], "NaN");
/// assert_eq!(v["y"], "-Infinity");
/// assert_eq!(v["s"], "NaN is fine here");
/// ```
///
/// # Errors
/// The JSON parser's error (with line and column) when the text is not JSON even so.
pub fn parse_lenient(text: &str) -> Result<Value, serde_json::Error> {
    match serde_json::from_str(text) {
        Ok(value) => Ok(value),
        Err(first) => {
            let quoted = quote_non_finite(text);
            if quoted.len() == text.len() {
                return Err(first);
            }
            serde_json::from_str(&quoted).map_err(|_| first)
        }
    }
}

/// `text` with each bare `NaN`, `Infinity`, `-Infinity` outside strings put in quotes.
fn quote_non_finite(text: &str) -> String {
    let mut out = String::with_capacity(text.len() + 8);
    let mut in_string = false;
    let mut escaped = false;
    let mut rest = text;
    while let Some(c) = rest.chars().next() {
        if in_string {
            out.push(c);
            if escaped {
                escaped = false;
            } else if c == '\\' {
                escaped = true;
            } else if c == '"' {
                in_string = false;
            }
            rest = &rest[c.len_utf8()..];
            continue;
        }
        if c == '"' {
            in_string = true;
            out.push(c);
            rest = &rest[1..];
            continue;
        }
        let word = ["-Infinity", "Infinity", "NaN"]
            .into_iter()
            .find(|w| rest.starts_with(w));
        if let Some(word) = word {
            out.push('"');
            out.push_str(word);
            out.push('"');
            rest = &rest[word.len()..];
        } else {
            out.push(c);
            rest = &rest[c.len_utf8()..];
        }
    }
    out
}

/// A JSON value at a named path.
#[derive(Debug, Clone, Copy)]
pub struct Field<'a> {
    value: Option<&'a Value>,
    parent: Option<&'a Field<'a>>,
    name: Name<'a>,
}

#[derive(Debug, Clone, Copy)]
enum Name<'a> {
    Key(&'a str),
    Index(usize),
}

impl<'a> Field<'a> {
    /// The root value, named `name` (e.g. `msg` or `args`).
    #[must_use]
    pub fn root(name: &'a str, value: &'a Value) -> Self {
        Self {
            value: Some(value),
            parent: None,
            name: Name::Key(name),
        }
    }

    /// The field's path, e.g. `msg.points[2].time_from_start.sec`.
    #[must_use]
    pub fn path(&self) -> String {
        let mut parts = Vec::new();
        let mut field = Some(self);
        while let Some(f) = field {
            parts.push(f.name);
            field = f.parent;
        }
        let mut path = String::new();
        for (i, name) in parts.iter().rev().enumerate() {
            match name {
                Name::Key(k) if i == 0 => path.push_str(k),
                Name::Key(k) => {
                    path.push('.');
                    path.push_str(k);
                }
                Name::Index(j) => {
                    path.push('[');
                    path.push_str(&j.to_string());
                    path.push(']');
                }
            }
        }
        path
    }

    /// An error about this field.
    #[must_use]
    pub fn error(&self, problem: impl Into<String>) -> FieldError {
        FieldError {
            path: self.path(),
            problem: problem.into(),
        }
    }

    /// Whether the field is present (and not `null`).
    #[must_use]
    pub fn is_present(&self) -> bool {
        self.value.is_some_and(|v| !v.is_null())
    }

    /// The raw value, if present.
    #[must_use]
    pub fn value(&self) -> Option<&'a Value> {
        self.value.filter(|v| !v.is_null())
    }

    /// The member `key` of this object (absent when this is absent or has no such member).
    #[must_use]
    pub fn get(&'a self, key: &'a str) -> Field<'a> {
        Field {
            value: self.value.and_then(|v| v.get(key)),
            parent: Some(self),
            name: Name::Key(key),
        }
    }

    /// This field as an object.
    ///
    /// # Errors
    /// When it is missing or not an object.
    pub fn object(&self) -> Result<&'a Map<String, Value>, FieldError> {
        match self.value() {
            Some(Value::Object(map)) => Ok(map),
            Some(other) => Err(self.error(format!("must be an object, not {}", kind(other)))),
            None => Err(self.error("is missing")),
        }
    }

    /// The elements of this array, each as a named field; a missing array is empty.
    ///
    /// # Errors
    /// When it is present and not an array.
    pub fn items(&'a self) -> Result<Vec<Field<'a>>, FieldError> {
        match self.value() {
            None => Ok(Vec::new()),
            Some(Value::Array(items)) => Ok(items
                .iter()
                .enumerate()
                .map(|(i, v)| Field {
                    value: Some(v),
                    parent: Some(self),
                    name: Name::Index(i),
                })
                .collect()),
            Some(other) => Err(self.error(format!("must be an array, not {}", kind(other)))),
        }
    }

    /// A finite number.
    ///
    /// # Errors
    /// When missing, not a number, or NaN / infinite (written as Python does).
    pub fn f64(&self) -> Result<f64, FieldError> {
        match self.value() {
            Some(Value::Number(n)) => match n.as_f64() {
                Some(x) if x.is_finite() => Ok(x),
                _ => Err(self.error(format!("{n} is not a finite number"))),
            },
            Some(Value::String(s)) if matches!(s.as_str(), "NaN" | "Infinity" | "-Infinity") => {
                Err(self.error(format!("is {s}; only finite numbers are accepted")))
            }
            Some(other) => Err(self.error(format!("must be a number, not {}", kind(other)))),
            None => Err(self.error("is missing")),
        }
    }

    /// A finite number, `default` when missing.
    ///
    /// # Errors
    /// When present and not a finite number.
    pub fn f64_or(&self, default: f64) -> Result<f64, FieldError> {
        if self.is_present() {
            self.f64()
        } else {
            Ok(default)
        }
    }

    /// An integer within `[min, max]`, `default` when missing.
    ///
    /// # Errors
    /// When present and not an integer in range.
    pub fn i64_in(&self, min: i64, max: i64, default: i64) -> Result<i64, FieldError> {
        match self.value() {
            None => Ok(default),
            Some(Value::Number(n)) => match n.as_i64() {
                Some(x) if (min..=max).contains(&x) => Ok(x),
                _ => Err(self.error(format!("must be an integer in {min}..={max}, not {n}"))),
            },
            Some(other) => Err(self.error(format!("must be an integer, not {}", kind(other)))),
        }
    }

    /// An unsigned 64-bit integer.
    ///
    /// # Errors
    /// When missing or not a non-negative integer.
    pub fn u64(&self) -> Result<u64, FieldError> {
        match self.value() {
            Some(Value::Number(n)) => n
                .as_u64()
                .ok_or_else(|| self.error(format!("must be a non-negative integer, not {n}"))),
            Some(other) => Err(self.error(format!("must be an integer, not {}", kind(other)))),
            None => Err(self.error("is missing")),
        }
    }

    /// A boolean.
    ///
    /// # Errors
    /// When missing or not a boolean.
    pub fn bool(&self) -> Result<bool, FieldError> {
        match self.value() {
            Some(Value::Bool(b)) => Ok(*b),
            Some(other) => Err(self.error(format!("must be true or false, not {}", kind(other)))),
            None => Err(self.error("is missing")),
        }
    }

    /// A string.
    ///
    /// # Errors
    /// When missing or not a string.
    pub fn str(&self) -> Result<&'a str, FieldError> {
        match self.value() {
            Some(Value::String(s)) => Ok(s),
            Some(other) => Err(self.error(format!("must be a string, not {}", kind(other)))),
            None => Err(self.error("is missing")),
        }
    }

    /// A string, `None` when missing.
    ///
    /// # Errors
    /// When present and not a string.
    pub fn opt_str(&self) -> Result<Option<&'a str>, FieldError> {
        if self.is_present() {
            self.str().map(Some)
        } else {
            Ok(None)
        }
    }
}

/// The JSON kind of a value, for messages.
fn kind(value: &Value) -> &'static str {
    match value {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_name_nested_fields_and_indices() {
        let v = parse_lenient(r#"{"points": [{"x": 1}, {"x": NaN}]}"#).unwrap();
        let root = Field::root("msg", &v);
        let points = root.get("points");
        let items = points.items().unwrap();
        assert!((items[0].get("x").f64().unwrap() - 1.0).abs() < 1e-15);
        let err = items[1].get("x").f64().unwrap_err();
        assert_eq!(err.path, "msg.points[1].x");
        assert!(err.problem.contains("NaN"), "{err}");
        let missing = items[0].get("y").f64().unwrap_err();
        assert_eq!(missing.to_string(), "msg.points[0].y: is missing");
    }

    #[test]
    fn escaped_quotes_do_not_confuse_the_nan_pass() {
        let v = parse_lenient(r#"{"s": "a \"NaN\" b", "x": Infinity}"#).unwrap();
        assert_eq!(v["s"], "a \"NaN\" b");
        assert_eq!(v["x"], "Infinity");
        assert!(parse_lenient("{not json").is_err());
    }

    #[test]
    fn wrong_kinds_are_named() {
        let v = serde_json::json!({"a": "text", "b": [1], "c": 3.5});
        let root = Field::root("msg", &v);
        assert!(
            root.get("a")
                .f64()
                .unwrap_err()
                .problem
                .contains("a string")
        );
        assert!(root.get("c").items().unwrap_err().problem.contains("array"));
        assert!(root.get("c").u64().is_err());
        assert_eq!(root.get("z").items().unwrap().len(), 0);
        assert_eq!(root.get("c").i64_in(0, 5, 1).unwrap_err().path, "msg.c");
    }
}
