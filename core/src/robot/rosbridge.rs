//! The rosbridge v2 protocol's operations (what `rosbridge_server`, roslibjs and roslibpy
//! speak), parsed from and written to JSON text; no I/O.
//!
//! Every operation is a JSON object with an `op` and an optional `id` echoed in answers.
//! Supported: `advertise`, `unadvertise`, `publish`, `subscribe` (`throttle_rate` in ms,
//! `queue_length`, default 100), `unsubscribe`, `call_service`, `advertise_service`,
//! `unadvertise_service`, `service_response`, `set_level`, `status` and `auth`. Fragmentation
//! (`fragment`, `fragment_size`) and compression other than `"none"` parse as
//! [`Op::Unsupported`], which a server answers with a `status` error instead of ignoring.

use serde_json::{Map, Value, json};

use super::json_fields::{Field, FieldError, parse_lenient};

/// The default `queue_length` of a subscription (messages kept for a slow consumer).
pub const DEFAULT_QUEUE_LENGTH: usize = 100;
/// The largest `queue_length` accepted (bounded memory per subscription).
pub const MAX_QUEUE_LENGTH: usize = 10_000;
const MAX_QUEUE_LENGTH_I64: i64 = 10_000;
const DEFAULT_QUEUE_LENGTH_I64: i64 = 100;

/// A `status` level, in rosbridge's order: `none` < `error` < `warning` < `info`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    /// Nothing is reported.
    None,
    /// Errors only (rosbridge's default).
    Error,
    /// Errors and warnings.
    Warning,
    /// Everything.
    Info,
}

impl Level {
    /// The protocol word.
    #[must_use]
    pub fn as_str(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Error => "error",
            Self::Warning => "warning",
            Self::Info => "info",
        }
    }

    fn parse(field: &Field<'_>) -> Result<Self, FieldError> {
        match field.str()? {
            "none" => Ok(Self::None),
            "error" => Ok(Self::Error),
            "warning" => Ok(Self::Warning),
            "info" => Ok(Self::Info),
            other => Err(field.error(format!(
                "must be one of none, error, warning, info, not {other:?}"
            ))),
        }
    }
}

/// One rosbridge v2 operation.
#[derive(Debug, Clone, PartialEq)]
pub enum Op {
    /// `advertise`: the client will publish `topic` of `msg_type`.
    Advertise {
        /// `id`.
        id: Option<String>,
        /// `topic`.
        topic: String,
        /// `type`, e.g. `geometry_msgs/msg/PoseStamped`.
        msg_type: String,
    },
    /// `unadvertise`.
    Unadvertise {
        /// `id`.
        id: Option<String>,
        /// `topic`.
        topic: String,
    },
    /// `publish`.
    Publish {
        /// `id`.
        id: Option<String>,
        /// `topic`.
        topic: String,
        /// `msg`, kept as JSON for the relay.
        msg: Value,
    },
    /// `subscribe`.
    Subscribe {
        /// `id` (a client may hold several subscriptions to one topic under different ids).
        id: Option<String>,
        /// `topic`.
        topic: String,
        /// `type`, optional.
        msg_type: Option<String>,
        /// `throttle_rate`: the least time between two messages sent, ms (0: no limit).
        throttle_rate_ms: u64,
        /// `queue_length`: messages kept while the client is behind, oldest dropped first.
        queue_length: usize,
    },
    /// `unsubscribe` (all of the client's subscriptions to `topic` when `id` is absent).
    Unsubscribe {
        /// `id`.
        id: Option<String>,
        /// `topic`.
        topic: String,
    },
    /// `call_service`.
    CallService {
        /// `id`, echoed in the `service_response`.
        id: Option<String>,
        /// `service`.
        service: String,
        /// `args` as an object (an absent or empty list is an empty object).
        args: Value,
    },
    /// `advertise_service`: the client will answer calls of `service`.
    AdvertiseService {
        /// `id`.
        id: Option<String>,
        /// `service`.
        service: String,
        /// `type`.
        service_type: String,
    },
    /// `unadvertise_service`.
    UnadvertiseService {
        /// `id`.
        id: Option<String>,
        /// `service`.
        service: String,
    },
    /// `service_response`.
    ServiceResponse {
        /// `id` of the call answered.
        id: Option<String>,
        /// `service`.
        service: String,
        /// `values`.
        values: Value,
        /// `result`: whether the call succeeded.
        result: bool,
    },
    /// `set_level`: which `status` messages the client wants.
    SetLevel {
        /// `id`.
        id: Option<String>,
        /// `level`.
        level: Level,
    },
    /// `status`.
    Status {
        /// `id` of the operation it is about.
        id: Option<String>,
        /// `level`.
        level: Level,
        /// `msg`.
        msg: String,
    },
    /// `auth` (rosauth's fields; this project compares `mac` with the server's token).
    Auth {
        /// `mac`.
        mac: String,
    },
    /// A valid request the project does not implement (fragments, compression): answered
    /// with a `status` error.
    Unsupported {
        /// `id`.
        id: Option<String>,
        /// The `op`.
        op: String,
        /// Why.
        reason: String,
    },
}

/// An operation that could not be parsed: the `op` and `id` when known, and why.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}{reason}", op.as_deref().map(|o| format!("op {o:?}: ")).unwrap_or_default())]
pub struct ProtocolError {
    /// The `op`, when it could be read.
    pub op: Option<String>,
    /// The `id`, when it could be read.
    pub id: Option<String>,
    /// What was wrong, naming the field.
    pub reason: String,
}

impl Op {
    /// Parse one WebSocket text message.
    ///
    /// ```
    /// use umr_core::robot::rosbridge::Op;
    /// let op = Op::parse(r#"{"op":"subscribe","topic":"/umr/ee_state","throttle_rate":50}"#).unwrap();
    /// assert!(matches!(op, Op::Subscribe { throttle_rate_ms: 50, queue_length: 100, .. }));
    /// let err = Op::parse(r#"{"op":"publish","msg":{}}"#).unwrap_err();
    /// assert_eq!(err.to_string(), "op \"publish\": topic: is missing");
    /// ```
    ///
    /// # Errors
    /// Text that is not a JSON object, an unknown `op`, or a missing or mistyped field.
    pub fn parse(text: &str) -> Result<Self, ProtocolError> {
        let value = parse_lenient(text).map_err(|e| ProtocolError {
            op: None,
            id: None,
            reason: format!("malformed JSON: {e}"),
        })?;
        Self::from_value(&value)
    }

    /// Parse an already decoded operation.
    ///
    /// # Errors
    /// As [`Op::parse`].
    pub fn from_value(value: &Value) -> Result<Self, ProtocolError> {
        let Value::Object(map) = value else {
            return Err(ProtocolError {
                op: None,
                id: None,
                reason: "an operation must be a JSON object".into(),
            });
        };
        let id = match map.get("id") {
            None | Some(Value::Null) => None,
            Some(Value::String(s)) => Some(s.clone()),
            Some(other) => Some(other.to_string()),
        };
        let op = match map.get("op") {
            Some(Value::String(s)) => s.clone(),
            _ => {
                return Err(ProtocolError {
                    op: None,
                    id,
                    reason: "op: is missing or not a string".into(),
                });
            }
        };
        let fail = |e: FieldError| ProtocolError {
            op: Some(op.clone()),
            id: id.clone(),
            reason: e.to_string(),
        };
        parse_op(&op, id.clone(), map).map_err(fail)
    }

    /// The operation as JSON text.
    #[must_use]
    pub fn to_text(&self) -> String {
        self.to_value().to_string()
    }

    /// The operation as JSON.
    #[must_use]
    pub fn to_value(&self) -> Value {
        let mut v = match self {
            Self::Advertise {
                topic, msg_type, ..
            } => {
                json!({"op": "advertise", "topic": topic, "type": msg_type})
            }
            Self::Unadvertise { topic, .. } => json!({"op": "unadvertise", "topic": topic}),
            Self::Publish { topic, msg, .. } => {
                json!({"op": "publish", "topic": topic, "msg": msg})
            }
            Self::Subscribe {
                topic,
                msg_type,
                throttle_rate_ms,
                queue_length,
                ..
            } => {
                let mut v = json!({"op": "subscribe", "topic": topic,
                    "throttle_rate": throttle_rate_ms, "queue_length": queue_length});
                if let Some(t) = msg_type {
                    v["type"] = json!(t);
                }
                v
            }
            Self::Unsubscribe { topic, .. } => json!({"op": "unsubscribe", "topic": topic}),
            Self::CallService { service, args, .. } => {
                json!({"op": "call_service", "service": service, "args": args})
            }
            Self::AdvertiseService {
                service,
                service_type,
                ..
            } => json!({"op": "advertise_service", "service": service, "type": service_type}),
            Self::UnadvertiseService { service, .. } => {
                json!({"op": "unadvertise_service", "service": service})
            }
            Self::ServiceResponse {
                service,
                values,
                result,
                ..
            } => {
                json!({"op": "service_response", "service": service, "values": values, "result": result})
            }
            Self::SetLevel { level, .. } => json!({"op": "set_level", "level": level.as_str()}),
            Self::Status { level, msg, .. } => {
                json!({"op": "status", "level": level.as_str(), "msg": msg})
            }
            Self::Auth { mac } => json!({"op": "auth", "mac": mac, "client": "", "dest": "",
                "rand": "", "t": 0, "level": "user", "end": 0}),
            Self::Unsupported { op, .. } => json!({"op": op}),
        };
        if let Some(id) = self.id() {
            v["id"] = json!(id);
        }
        v
    }

    /// The operation's `id`.
    #[must_use]
    pub fn id(&self) -> Option<&str> {
        match self {
            Self::Advertise { id, .. }
            | Self::Unadvertise { id, .. }
            | Self::Publish { id, .. }
            | Self::Subscribe { id, .. }
            | Self::Unsubscribe { id, .. }
            | Self::CallService { id, .. }
            | Self::AdvertiseService { id, .. }
            | Self::UnadvertiseService { id, .. }
            | Self::ServiceResponse { id, .. }
            | Self::SetLevel { id, .. }
            | Self::Status { id, .. }
            | Self::Unsupported { id, .. } => id.as_deref(),
            Self::Auth { .. } => None,
        }
    }

    /// A `status` message about operation `id`.
    #[must_use]
    pub fn status(level: Level, id: Option<&str>, msg: impl Into<String>) -> Self {
        Self::Status {
            id: id.map(str::to_owned),
            level,
            msg: msg.into(),
        }
    }
}

// One flat arm per operation of the protocol; splitting it would scatter the table.
#[allow(clippy::too_many_lines)]
fn parse_op(op: &str, id: Option<String>, map: &Map<String, Value>) -> Result<Op, FieldError> {
    let root_value = Value::Object(map.clone());
    let root = Field::root("", &root_value);
    let name = |key: &'static str| -> Result<String, FieldError> {
        let f = root.get(key);
        let s = f.str().map_err(|e| FieldError {
            path: key.to_owned(),
            problem: e.problem,
        })?;
        if s.is_empty() {
            return Err(FieldError {
                path: key.to_owned(),
                problem: "must not be empty".into(),
            });
        }
        Ok(s.to_owned())
    };
    let rename = |e: FieldError| FieldError {
        path: e.path.trim_start_matches('.').to_owned(),
        problem: e.problem,
    };
    let unsupported = |reason: &str| Op::Unsupported {
        id: id.clone(),
        op: op.to_owned(),
        reason: reason.to_owned(),
    };
    let fragment_or_compression = || -> Option<&'static str> {
        if root.get("fragment_size").is_present() {
            return Some("fragment_size: fragmentation is not supported; send whole messages");
        }
        match map.get("compression").and_then(Value::as_str) {
            None | Some("none" | "") => None,
            Some(_) => Some("compression: only \"none\" is supported"),
        }
    };
    Ok(match op {
        "advertise" => Op::Advertise {
            topic: name("topic")?,
            msg_type: name("type")?,
            id,
        },
        "unadvertise" => Op::Unadvertise {
            topic: name("topic")?,
            id,
        },
        "publish" => {
            let topic = name("topic")?;
            let msg = map.get("msg").cloned().unwrap_or(Value::Object(Map::new()));
            if !msg.is_object() {
                return Err(FieldError {
                    path: "msg".into(),
                    problem: "must be an object".into(),
                });
            }
            Op::Publish { id, topic, msg }
        }
        "subscribe" => {
            if let Some(reason) = fragment_or_compression() {
                return Ok(unsupported(reason));
            }
            let topic = name("topic")?;
            let msg_type = root
                .get("type")
                .opt_str()
                .map_err(rename)?
                .map(str::to_owned);
            let throttle = root
                .get("throttle_rate")
                .i64_in(0, 3_600_000, 0)
                .map_err(rename)?;
            let queue = root
                .get("queue_length")
                .i64_in(0, MAX_QUEUE_LENGTH_I64, DEFAULT_QUEUE_LENGTH_I64)
                .map_err(rename)?;
            Op::Subscribe {
                id,
                topic,
                msg_type,
                throttle_rate_ms: throttle.unsigned_abs(),
                // 0 (roslibpy's default: "unset") gets the default bound; nothing is unbounded.
                queue_length: match usize::try_from(queue) {
                    Ok(0) | Err(_) => DEFAULT_QUEUE_LENGTH,
                    Ok(n) => n,
                },
            }
        }
        "unsubscribe" => Op::Unsubscribe {
            topic: name("topic")?,
            id,
        },
        "call_service" => {
            if let Some(reason) = fragment_or_compression() {
                return Ok(unsupported(reason));
            }
            let service = name("service")?;
            let args = match map.get("args") {
                None | Some(Value::Null) => Value::Object(Map::new()),
                Some(Value::Array(a)) if a.is_empty() => Value::Object(Map::new()),
                Some(v @ Value::Object(_)) => v.clone(),
                Some(_) => {
                    return Err(FieldError {
                        path: "args".into(),
                        problem: "must be an object of the request's fields".into(),
                    });
                }
            };
            Op::CallService { id, service, args }
        }
        "advertise_service" => Op::AdvertiseService {
            service: name("service")?,
            service_type: name("type")?,
            id,
        },
        "unadvertise_service" => Op::UnadvertiseService {
            service: name("service")?,
            id,
        },
        "service_response" => Op::ServiceResponse {
            service: name("service")?,
            values: map
                .get("values")
                .cloned()
                .unwrap_or(Value::Object(Map::new())),
            result: match map.get("result") {
                None => true,
                Some(_) => root.get("result").bool().map_err(rename)?,
            },
            id,
        },
        "set_level" => Op::SetLevel {
            level: Level::parse(&root.get("level")).map_err(rename)?,
            id,
        },
        "status" => Op::Status {
            level: Level::parse(&root.get("level")).map_err(rename)?,
            msg: root
                .get("msg")
                .opt_str()
                .map_err(rename)?
                .unwrap_or_default()
                .to_owned(),
            id,
        },
        "auth" => Op::Auth {
            mac: root.get("mac").str().map_err(rename)?.to_owned(),
        },
        "fragment" => unsupported("fragments are not supported; send whole messages"),
        "png" | "cbor" | "cbor-raw" => unsupported("compressed messages are not supported"),
        other => {
            return Err(FieldError {
                path: "op".into(),
                problem: format!("unknown operation {other:?}"),
            });
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_operation_round_trips_through_json() {
        let ops = [
            Op::Advertise {
                id: Some("a1".into()),
                topic: "/t".into(),
                msg_type: "std_msgs/msg/Bool".into(),
            },
            Op::Unadvertise {
                id: None,
                topic: "/t".into(),
            },
            Op::Publish {
                id: None,
                topic: "/t".into(),
                msg: json!({"data": true}),
            },
            Op::Subscribe {
                id: Some("s".into()),
                topic: "/t".into(),
                msg_type: Some("std_msgs/msg/Bool".into()),
                throttle_rate_ms: 20,
                queue_length: 5,
            },
            Op::Unsubscribe {
                id: Some("s".into()),
                topic: "/t".into(),
            },
            Op::CallService {
                id: Some("c".into()),
                service: "/umr/arm".into(),
                args: json!({"data": true}),
            },
            Op::AdvertiseService {
                id: None,
                service: "/s".into(),
                service_type: "std_srvs/srv/Trigger".into(),
            },
            Op::UnadvertiseService {
                id: None,
                service: "/s".into(),
            },
            Op::ServiceResponse {
                id: Some("c".into()),
                service: "/s".into(),
                values: json!({"success": true}),
                result: true,
            },
            Op::SetLevel {
                id: None,
                level: Level::Info,
            },
            Op::status(Level::Warning, Some("x"), "careful"),
            Op::Auth {
                mac: "secret".into(),
            },
        ];
        for op in ops {
            assert_eq!(Op::parse(&op.to_text()).unwrap(), op, "{}", op.to_text());
        }
    }

    #[test]
    fn fragments_and_compression_are_refused_not_ignored() {
        for text in [
            r#"{"op":"fragment","id":"f","data":"x","num":0,"total":2}"#,
            r#"{"op":"subscribe","topic":"/t","compression":"png"}"#,
            r#"{"op":"subscribe","topic":"/t","fragment_size":100}"#,
            r#"{"op":"call_service","service":"/s","fragment_size":10}"#,
        ] {
            assert!(
                matches!(Op::parse(text).unwrap(), Op::Unsupported { .. }),
                "{text}"
            );
        }
        assert!(matches!(
            Op::parse(r#"{"op":"subscribe","topic":"/t","compression":"none"}"#).unwrap(),
            Op::Subscribe { .. }
        ));
    }

    #[test]
    fn malformed_operations_are_named() {
        let e = Op::parse("{\"op\": \"publish\", ").unwrap_err();
        assert!(e.reason.starts_with("malformed JSON"), "{e}");
        let e = Op::parse(r#"{"op":"teleport","id":"7"}"#).unwrap_err();
        assert_eq!(
            (e.id.as_deref(), e.reason.as_str()),
            (Some("7"), "op: unknown operation \"teleport\"")
        );
        let e = Op::parse(r#"{"op":"subscribe","topic":"/t","queue_length":-3}"#).unwrap_err();
        assert!(e.reason.starts_with("queue_length"), "{e}");
        let e = Op::parse(r#"{"op":"call_service","service":"/s","args":[1,2]}"#).unwrap_err();
        assert!(e.reason.starts_with("args"), "{e}");
        assert!(Op::parse("[1]").is_err());
        assert!(Op::parse(r#"{"op":"set_level","level":"loud"}"#).is_err());
    }
}
