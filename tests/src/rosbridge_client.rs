//! A blocking rosbridge v2 client for the robot link's tests: send operations, wait for the
//! message that matches, call services. A failure here is a failed test, so it panics.

#![allow(
    clippy::unwrap_used,
    clippy::missing_panics_doc,
    clippy::must_use_candidate,
    clippy::needless_pass_by_value
)]

use std::net::TcpStream;
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};
use umr_core::robot::topics;

/// A blocking rosbridge client for the tests.
pub struct Raw {
    /// The socket.
    pub ws: WebSocket<MaybeTlsStream<TcpStream>>,
    /// Every message read so far.
    pub seen: Vec<Value>,
}

impl Raw {
    /// Connect to `url` (reads time out after 5 ms, so waits can poll).
    pub fn connect(url: &str) -> Self {
        let (mut ws, _) = tungstenite::connect(url).unwrap();
        if let MaybeTlsStream::Plain(s) = ws.get_mut() {
            s.set_read_timeout(Some(Duration::from_millis(5))).unwrap();
        }
        Self {
            ws,
            seen: Vec::new(),
        }
    }

    /// Send an operation.
    pub fn send(&mut self, v: &Value) {
        self.send_text(&v.to_string());
    }

    /// Send raw text (malformed on purpose, say).
    pub fn send_text(&mut self, text: &str) {
        self.ws.send(Message::text(text)).unwrap();
    }

    /// Read until `pred` matches a message or `timeout` passes; `None` also when closed.
    pub fn wait(&mut self, timeout: Duration, pred: impl Fn(&Value) -> bool) -> Option<Value> {
        let start = Instant::now();
        while start.elapsed() < timeout {
            match self.ws.read() {
                Ok(Message::Text(t)) => {
                    let v: Value = serde_json::from_str(t.as_str()).unwrap();
                    self.seen.push(v.clone());
                    if pred(&v) {
                        return Some(v);
                    }
                }
                Ok(_) => {}
                Err(tungstenite::Error::Io(e))
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) => {}
                Err(_) => return None,
            }
        }
        None
    }

    /// The first `status` whose text contains `needle`, within 3 s.
    pub fn status_containing(&mut self, needle: &str) -> Option<String> {
        let needle = needle.to_owned();
        self.wait(Duration::from_secs(3), |v| {
            v["op"] == "status" && v["msg"].as_str().is_some_and(|m| m.contains(&needle))
        })
        .map(|v| v["msg"].as_str().unwrap_or_default().to_owned())
    }

    /// Call `service` with `args` and wait for its `service_response`.
    pub fn call(&mut self, service: &str, args: Value) -> Value {
        let id = format!("call_{service}");
        self.send(&json!({"op": "call_service", "service": service, "args": args, "id": id}));
        self.wait(Duration::from_secs(3), |v| {
            v["op"] == "service_response" && v["id"] == id.as_str()
        })
        .unwrap_or_else(|| panic!("no answer from {service}"))
    }

    /// Publish one heartbeat.
    pub fn beat(&mut self) {
        self.send(&json!({"op": "publish", "topic": topics::HEARTBEAT, "msg": {"data": 1}}));
    }

    /// Publish `msg` on `topic`.
    pub fn publish(&mut self, topic: &str, msg: Value) {
        self.send(&json!({"op": "publish", "topic": topic, "msg": msg}));
    }

    /// Whether the connection is still answered.
    pub fn alive(&mut self) -> bool {
        self.send(&json!({"op": "call_service", "service": topics::GET_TIME, "id": "alive"}));
        self.wait(Duration::from_secs(3), |v| v["id"] == "alive")
            .is_some()
    }
}
