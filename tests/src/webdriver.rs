//! A small W3C `WebDriver` client for the browser test: it starts `chromedriver` on a free port,
//! opens one Chromium session with the given flags, and offers the few commands the test needs
//! (navigate, run a script, screenshot, click, key press, set a file input). HTTP goes through
//! `ureq`, screenshots are decoded with `base64`; errors name the command and what the driver
//! said.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use base64::Engine as _;
use serde_json::{Value, json};

/// The W3C element key in element references.
const ELEMENT_KEY: &str = "element-6066-11e4-a52f-4a5d-8b33-23f1ac0e2a16";
/// Longest wait for one command (a page load in software rendering can take minutes).
const COMMAND_TIMEOUT: Duration = Duration::from_mins(5);
/// Largest answer read (a screenshot as base64).
const MAX_ANSWER_BYTES: u64 = 256 * 1024 * 1024;

/// What went wrong talking to the driver.
#[derive(Debug, thiserror::Error)]
pub enum WebDriverError {
    /// The HTTP exchange failed.
    #[error("{method} {path}: {source}")]
    Http {
        /// The HTTP method.
        method: &'static str,
        /// The command path.
        path: String,
        /// What ureq said.
        source: Box<ureq::Error>,
    },
    /// The answer is not JSON.
    #[error("{method} {path}: not JSON ({source}): {body}")]
    NotJson {
        /// The HTTP method.
        method: &'static str,
        /// The command path.
        path: String,
        /// The body received.
        body: String,
        /// The parse error.
        source: serde_json::Error,
    },
    /// The driver answered with an error status.
    #[error("{method} {path}: HTTP {status}: {error}: {message}")]
    Command {
        /// The HTTP method.
        method: &'static str,
        /// The command path.
        path: String,
        /// The HTTP status.
        status: u16,
        /// The W3C error code.
        error: String,
        /// Its message.
        message: String,
    },
    /// chromedriver could not be started or did not become ready.
    #[error("{0}")]
    Start(String),
    /// An answer lacks what the command returns.
    #[error("unexpected answer: {0}")]
    Unexpected(String),
}

/// A chromedriver process with one open session.
pub struct WebDriver {
    agent: ureq::Agent,
    port: u16,
    session: String,
    child: Child,
    profile_dir: tempfile::TempDir,
}

/// One HTTP exchange with the driver; returns the `value` of its JSON answer.
fn request(
    agent: &ureq::Agent,
    port: u16,
    method: &'static str,
    path: &str,
    body: Option<&Value>,
) -> Result<Value, WebDriverError> {
    let url = format!("http://127.0.0.1:{port}{path}");
    let http = |source| WebDriverError::Http {
        method,
        path: path.to_string(),
        source: Box::new(source),
    };
    let response = match (method, body) {
        ("GET", _) => agent.get(&url).call(),
        ("DELETE", _) => agent.delete(&url).call(),
        (_, body) => agent
            .post(&url)
            .header("Content-Type", "application/json")
            .send(body.map_or_else(|| "{}".into(), Value::to_string)),
    }
    .map_err(http)?;
    let status = response.status().as_u16();
    let text = response
        .into_body()
        .with_config()
        .limit(MAX_ANSWER_BYTES)
        .read_to_string()
        .map_err(http)?;
    let answer: Value = serde_json::from_str(&text).map_err(|source| WebDriverError::NotJson {
        method,
        path: path.to_string(),
        body: text.clone(),
        source,
    })?;
    let value = answer.get("value").cloned().unwrap_or(Value::Null);
    // A failed command answers with an HTTP error status and `{error, message}` in its value;
    // a script's own value may have an `error` key too, so only the status tells them apart.
    if status >= 400 {
        let field = |key: &str| {
            value
                .get(key)
                .and_then(Value::as_str)
                .unwrap_or("")
                .to_string()
        };
        return Err(WebDriverError::Command {
            method,
            path: path.to_string(),
            status,
            error: field("error"),
            message: field("message"),
        });
    }
    Ok(value)
}

fn free_port() -> Result<u16, WebDriverError> {
    let start = |e: std::io::Error| WebDriverError::Start(format!("no free port: {e}"));
    let listener = std::net::TcpListener::bind(("127.0.0.1", 0)).map_err(start)?;
    Ok(listener.local_addr().map_err(start)?.port())
}

impl WebDriver {
    /// Start `chromedriver` and open a session of the Chromium at `chromium` with `args`
    /// (a fresh `--user-data-dir` is added).
    pub fn start(
        chromedriver: &Path,
        chromium: &Path,
        args: &[&str],
    ) -> Result<Self, WebDriverError> {
        let port = free_port()?;
        let profile_dir = tempfile::Builder::new()
            .prefix("umr-browser-test-")
            .tempdir()
            .map_err(|e| WebDriverError::Start(format!("no profile folder: {e}")))?;
        let child = Command::new(chromedriver)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .map_err(|e| {
                WebDriverError::Start(format!("cannot start {}: {e}", chromedriver.display()))
            })?;
        let agent: ureq::Agent = ureq::Agent::config_builder()
            .timeout_global(Some(COMMAND_TIMEOUT))
            .http_status_as_error(false)
            .build()
            .into();
        let mut driver = Self {
            agent,
            port,
            session: String::new(),
            child,
            profile_dir,
        };
        let started = Instant::now();
        while request(&driver.agent, port, "GET", "/status", None)
            .ok()
            .and_then(|v| v.get("ready").and_then(Value::as_bool))
            != Some(true)
        {
            if started.elapsed() > Duration::from_secs(30) {
                return Err(WebDriverError::Start(
                    "chromedriver did not become ready within 30 s".into(),
                ));
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        let mut all_args: Vec<String> = args.iter().map(ToString::to_string).collect();
        all_args.push(format!(
            "--user-data-dir={}",
            driver.profile_dir.path().display()
        ));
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
        let session = request(&driver.agent, port, "POST", "/session", Some(&capabilities))?;
        driver.session = session
            .get("sessionId")
            .and_then(Value::as_str)
            .ok_or_else(|| WebDriverError::Unexpected(format!("a session without id: {session}")))?
            .to_string();
        Ok(driver)
    }

    fn call(
        &self,
        method: &'static str,
        command: &str,
        body: Option<&Value>,
    ) -> Result<Value, WebDriverError> {
        request(
            &self.agent,
            self.port,
            method,
            &format!("/session/{}{command}", self.session),
            body,
        )
    }

    /// Load `url`.
    pub fn navigate(&self, url: &str) -> Result<(), WebDriverError> {
        self.call("POST", "/url", Some(&json!({ "url": url })))
            .map(drop)
    }

    /// Run `script` (a function body; `arguments` holds `args`) and return its value.
    pub fn execute(&self, script: &str, args: &[Value]) -> Result<Value, WebDriverError> {
        self.call(
            "POST",
            "/execute/sync",
            Some(&json!({ "script": script, "args": args })),
        )
    }

    /// A PNG screenshot of the viewport.
    pub fn screenshot_png(&self) -> Result<Vec<u8>, WebDriverError> {
        let value = self.call("GET", "/screenshot", None)?;
        value
            .as_str()
            .and_then(|text| base64::engine::general_purpose::STANDARD.decode(text).ok())
            .ok_or_else(|| WebDriverError::Unexpected("the screenshot is not base64".into()))
    }

    /// The first element matching a CSS selector.
    pub fn find(&self, css: &str) -> Result<String, WebDriverError> {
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
            .ok_or_else(|| WebDriverError::Unexpected(format!("no element for {css}: {value}")))
    }

    /// Set the files of an `<input type="file">` (what the user picks).
    pub fn set_file(&self, element: &str, file: &Path) -> Result<(), WebDriverError> {
        self.call(
            "POST",
            &format!("/element/{element}/value"),
            Some(&json!({ "text": file.display().to_string() })),
        )
        .map(drop)
    }

    /// Left click at viewport CSS pixel (x, y).
    pub fn click_at(&self, x: f64, y: f64) -> Result<(), WebDriverError> {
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
    pub fn press_key(&self, key: &str) -> Result<(), WebDriverError> {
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
    }
}
