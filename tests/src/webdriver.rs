//! A small W3C `WebDriver` client over plain HTTP/1.1 for the browser test: it starts
//! `chromedriver` on a free port, opens one Chromium session with the given flags, and offers
//! the few commands the test needs (navigate, run a script, screenshot, click, key press, set a
//! file input). Errors are strings that name the command and what the driver said.

use std::io::{Read as _, Write as _};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{Value, json};

/// The W3C element key in element references.
const ELEMENT_KEY: &str = "element-6066-11e4-a52f-4a5d-8b33-23f1ac0e2a16";

/// A chromedriver process with one open session.
pub struct WebDriver {
    port: u16,
    session: String,
    child: Child,
    profile_dir: PathBuf,
}

/// One HTTP exchange with the driver; returns the `value` of its JSON answer.
fn request(port: u16, method: &str, path: &str, body: Option<&Value>) -> Result<Value, String> {
    let body = body.map(Value::to_string).unwrap_or_default();
    let mut stream = TcpStream::connect(("127.0.0.1", port))
        .map_err(|e| format!("{method} {path}: cannot reach chromedriver: {e}"))?;
    stream
        .set_read_timeout(Some(Duration::from_mins(5)))
        .map_err(|e| e.to_string())?;
    write!(
        stream,
        "{method} {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nContent-Type: application/json\r\n\
         Content-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    )
    .map_err(|e| format!("{method} {path}: {e}"))?;
    let (status, payload) =
        read_response(&mut stream).map_err(|e| format!("{method} {path}: {e}"))?;
    let answer: Value = serde_json::from_slice(&payload).map_err(|e| {
        format!(
            "{method} {path}: not JSON ({e}): {}",
            String::from_utf8_lossy(&payload)
        )
    })?;
    let value = answer.get("value").cloned().unwrap_or(Value::Null);
    // A failed command answers with an HTTP error status and `{error, message}` in its value;
    // a script's own value may have an `error` key too, so only the status tells them apart.
    if status >= 400 {
        let error = value
            .get("error")
            .and_then(Value::as_str)
            .unwrap_or("error");
        let message = value.get("message").and_then(Value::as_str).unwrap_or("");
        return Err(format!(
            "{method} {path}: HTTP {status}: {error}: {message}"
        ));
    }
    Ok(value)
}

/// Read one HTTP response: its status and its body, by `Content-Length`, chunked, or to the end
/// of the stream (chromedriver keeps connections open, so reading to the end alone would hang).
fn read_response(stream: &mut TcpStream) -> Result<(u16, Vec<u8>), String> {
    let mut raw = Vec::new();
    let mut buffer = vec![0u8; 64 * 1024];
    let split = loop {
        if let Some(split) = raw.windows(4).position(|w| w == b"\r\n\r\n") {
            break split;
        }
        let n = stream.read(&mut buffer).map_err(|e| e.to_string())?;
        if n == 0 {
            return Err("the connection closed before the headers ended".into());
        }
        raw.extend_from_slice(&buffer[..n]);
    };
    let head = String::from_utf8_lossy(&raw[..split]).to_ascii_lowercase();
    let status: u16 = head
        .split_whitespace()
        .nth(1)
        .and_then(|code| code.parse().ok())
        .ok_or_else(|| format!("no HTTP status in {head:?}"))?;
    let mut body = raw[split + 4..].to_vec();
    let header = |name: &str| {
        head.lines()
            .find_map(|line| line.strip_prefix(name).map(|v| v.trim().to_string()))
    };
    if let Some(length) = header("content-length:") {
        let length: usize = length
            .parse()
            .map_err(|_| format!("bad Content-Length {length}"))?;
        while body.len() < length {
            let n = stream.read(&mut buffer).map_err(|e| e.to_string())?;
            if n == 0 {
                return Err(format!("body ended at {} of {length} bytes", body.len()));
            }
            body.extend_from_slice(&buffer[..n]);
        }
        body.truncate(length);
        return Ok((status, body));
    }
    if header("transfer-encoding:").is_some_and(|v| v.contains("chunked")) {
        loop {
            if let Some(decoded) = dechunk(&body) {
                return Ok((status, decoded));
            }
            let n = stream.read(&mut buffer).map_err(|e| e.to_string())?;
            if n == 0 {
                return Err("the chunked body ended early".into());
            }
            body.extend_from_slice(&buffer[..n]);
        }
    }
    stream.read_to_end(&mut body).map_err(|e| e.to_string())?;
    Ok((status, body))
}

fn dechunk(mut data: &[u8]) -> Option<Vec<u8>> {
    let mut out = Vec::new();
    loop {
        let line_end = data.windows(2).position(|w| w == b"\r\n")?;
        let size_text = std::str::from_utf8(&data[..line_end]).ok()?;
        let size = usize::from_str_radix(size_text.split(';').next()?.trim(), 16).ok()?;
        data = &data[line_end + 2..];
        if size == 0 {
            return Some(out);
        }
        out.extend_from_slice(data.get(..size)?);
        data = data.get(size + 2..)?;
    }
}

/// Decode standard base64 (the screenshot encoding).
#[must_use]
pub fn base64_decode(text: &str) -> Option<Vec<u8>> {
    let value = |c: u8| -> Option<u32> {
        Some(u32::from(match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => return None,
        }))
    };
    let bytes: Vec<u8> = text
        .bytes()
        .filter(|c| !c.is_ascii_whitespace() && *c != b'=')
        .collect();
    let mut out = Vec::with_capacity(bytes.len() * 3 / 4);
    for chunk in bytes.chunks(4) {
        let mut acc = 0u32;
        for (i, &c) in chunk.iter().enumerate() {
            acc |= value(c)? << (18 - 6 * i);
        }
        let [_, b0, b1, b2] = acc.to_be_bytes();
        out.push(b0);
        if chunk.len() > 2 {
            out.push(b1);
        }
        if chunk.len() > 3 {
            out.push(b2);
        }
    }
    Some(out)
}

fn free_port() -> Result<u16, String> {
    let listener = std::net::TcpListener::bind(("127.0.0.1", 0)).map_err(|e| e.to_string())?;
    listener
        .local_addr()
        .map(|a| a.port())
        .map_err(|e| e.to_string())
}

impl WebDriver {
    /// Start `chromedriver` and open a session of the Chromium at `chromium` with `args`
    /// (a fresh `--user-data-dir` is added).
    pub fn start(chromedriver: &Path, chromium: &Path, args: &[&str]) -> Result<Self, String> {
        let port = free_port()?;
        let child = Command::new(chromedriver)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .map_err(|e| format!("cannot start {}: {e}", chromedriver.display()))?;
        let profile_dir =
            std::env::temp_dir().join(format!("umr-browser-test-{}-{port}", std::process::id()));
        let mut driver = Self {
            port,
            session: String::new(),
            child,
            profile_dir,
        };
        let started = Instant::now();
        while request(port, "GET", "/status", None)
            .ok()
            .and_then(|v| v.get("ready").and_then(Value::as_bool))
            != Some(true)
        {
            if started.elapsed() > Duration::from_secs(30) {
                return Err("chromedriver did not become ready within 30 s".into());
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        let mut all_args: Vec<String> = args.iter().map(ToString::to_string).collect();
        all_args.push(format!("--user-data-dir={}", driver.profile_dir.display()));
        let capabilities = json!({
            "capabilities": {
                "alwaysMatch": {
                    "browserName": "chrome",
                    "goog:chromeOptions": {
                        "binary": chromium.display().to_string(),
                        "args": all_args,
                    },
                    "goog:loggingPrefs": { "browser": "ALL" },
                }
            }
        });
        let session = request(port, "POST", "/session", Some(&capabilities))?;
        driver.session = session
            .get("sessionId")
            .and_then(Value::as_str)
            .ok_or("the new session has no sessionId")?
            .to_string();
        Ok(driver)
    }

    fn call(&self, method: &str, command: &str, body: Option<&Value>) -> Result<Value, String> {
        request(
            self.port,
            method,
            &format!("/session/{}{command}", self.session),
            body,
        )
    }

    /// Load `url`.
    pub fn navigate(&self, url: &str) -> Result<(), String> {
        self.call("POST", "/url", Some(&json!({ "url": url })))
            .map(drop)
    }

    /// Run `script` (a function body; `arguments` holds `args`) and return its value.
    pub fn execute(&self, script: &str, args: &[Value]) -> Result<Value, String> {
        self.call(
            "POST",
            "/execute/sync",
            Some(&json!({ "script": script, "args": args })),
        )
    }

    /// A PNG screenshot of the viewport.
    pub fn screenshot_png(&self) -> Result<Vec<u8>, String> {
        let value = self.call("GET", "/screenshot", None)?;
        value
            .as_str()
            .and_then(base64_decode)
            .ok_or_else(|| "the screenshot is not base64".to_string())
    }

    /// The first element matching a CSS selector.
    pub fn find(&self, css: &str) -> Result<String, String> {
        let value = self.call(
            "POST",
            "/element",
            Some(&json!({ "using": "css selector", "value": css })),
        )?;
        value
            .get(ELEMENT_KEY)
            .or_else(|| value.as_object().and_then(|o| o.values().next()))
            .and_then(Value::as_str)
            .map(ToString::to_string)
            .ok_or_else(|| format!("no element for {css}: {value}"))
    }

    /// Set the files of an `<input type="file">` (what the user picks).
    pub fn set_file(&self, element: &str, file: &Path) -> Result<(), String> {
        self.call(
            "POST",
            &format!("/element/{element}/value"),
            Some(&json!({ "text": file.display().to_string() })),
        )
        .map(drop)
    }

    /// Left click at viewport CSS pixel (x, y).
    pub fn click_at(&self, x: f64, y: f64) -> Result<(), String> {
        let actions = json!({ "actions": [{
            "type": "pointer", "id": "mouse", "parameters": { "pointerType": "mouse" },
            "actions": [
                { "type": "pointerMove", "duration": 0, "origin": "viewport",
                  "x": x.round() as i64, "y": y.round() as i64 },
                { "type": "pointerDown", "button": 0 },
                { "type": "pause", "duration": 50 },
                { "type": "pointerUp", "button": 0 }
            ]
        }]});
        self.call("POST", "/actions", Some(&actions)).map(drop)
    }

    /// Press and release one key (a `WebDriver` key code such as `"\u{E014}"`, Arrow Right).
    pub fn press_key(&self, key: &str) -> Result<(), String> {
        let actions = json!({ "actions": [{
            "type": "key", "id": "keyboard",
            "actions": [
                { "type": "keyDown", "value": key },
                { "type": "pause", "duration": 50 },
                { "type": "keyUp", "value": key }
            ]
        }]});
        self.call("POST", "/actions", Some(&actions))?;
        self.call("DELETE", "/actions", None).map(drop)
    }

    /// The browser console so far (chromedriver's log endpoint), one message per line.
    #[must_use]
    pub fn console(&self) -> String {
        self.call("POST", "/se/log", Some(&json!({ "type": "browser" })))
            .ok()
            .and_then(|v| v.as_array().cloned())
            .unwrap_or_default()
            .iter()
            .filter_map(|e| e.get("message").and_then(Value::as_str))
            .collect::<Vec<_>>()
            .join("\n")
    }
}

impl Drop for WebDriver {
    fn drop(&mut self) {
        if !self.session.is_empty() {
            let _ = self.call("DELETE", "", None);
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_dir_all(&self.profile_dir);
    }
}

#[cfg(test)]
mod tests {
    use super::{base64_decode, dechunk};

    #[test]
    fn base64_and_chunked_decoding() {
        assert_eq!(base64_decode("aGVsbG8=").as_deref(), Some(&b"hello"[..]));
        assert_eq!(base64_decode("aGk=").as_deref(), Some(&b"hi"[..]));
        assert_eq!(base64_decode("YWJj").as_deref(), Some(&b"abc"[..]));
        assert_eq!(base64_decode("a*=="), None);
        assert_eq!(
            dechunk(b"3\r\nabc\r\n2\r\nde\r\n0\r\n\r\n").as_deref(),
            Some(&b"abcde"[..])
        );
    }
}
