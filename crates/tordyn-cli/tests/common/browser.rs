//! Headless Chromium for the browser tests (the study report, the `serve` monitoring page),
//! driven over the DevTools protocol on a pipe (`--remote-debugging-pipe`: commands in on fd 3,
//! answers and events out on fd 4, each message JSON ended by a NUL byte).
//!
//! Why by hand: a pipe needs no port, no WebSocket client and no Node.js; the whole protocol
//! the tests need is five commands. Chromium comes from Debian's package, installed by
//! `scripts/install-chromium.sh` when missing, so the test command works on a fresh machine.
//!
//! ```ignore
//! let mut page = Browser::launch()?.open("file:///.../index.html")?;
//! let broken: f64 = page.eval("[...document.images].filter(i => !i.naturalWidth).length")?...;
//! assert!(page.console_errors().is_empty());
//! ```

use serde_json::{json, Value};
use std::fs::File;
use std::io::{BufRead, BufReader, Write};
use std::os::fd::{FromRawFd, IntoRawFd, OwnedFd};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{channel, Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

/// How long one DevTools command may take before the test fails: generous, a first start of
/// Chromium on a loaded 2-core machine takes a few seconds.
const COMMAND_TIMEOUT: Duration = Duration::from_secs(60);

/// Where no Chromium can be had on this machine (`scripts/install-chromium.sh` exits 3: no
/// apt, no registry), a browser test skips with its message, unless
/// `TORDYN_REQUIRE_BROWSER=1` (CI's `.ci/run` sets it) makes that a failure.
pub const CANNOT: i32 = 3;

/// The path of a headless-capable Chromium: `$TORDYN_CHROMIUM`, one on PATH, or Debian's package
/// fetched without root into the project's cache (`scripts/install-chromium.sh`). `Ok(None)`:
/// none can be had here, and the test should skip (it has printed why).
pub fn chromium() -> Result<Option<PathBuf>, String> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scripts/install-chromium.sh");
    let out = Command::new("bash")
        .arg(&script)
        .stderr(Stdio::inherit())
        .output()
        .map_err(|e| format!("run {}: {e}", script.display()))?;
    if out.status.code() == Some(CANNOT) && std::env::var_os("TORDYN_REQUIRE_BROWSER").is_none() {
        eprintln!(
            "skipped: no Chromium (see the message above); set TORDYN_CHROMIUM to run the \
             browser tests"
        );
        return Ok(None);
    }
    if !out.status.success() {
        return Err(format!("{} failed ({})", script.display(), out.status));
    }
    let path = String::from_utf8_lossy(&out.stdout).trim().to_string();
    Ok(Some(PathBuf::from(path)))
}

/// One headless Chromium with one page attached.
pub struct Browser {
    child: Child,
    commands: File,
    messages: Receiver<Value>,
    next_id: u64,
    session: String,
    /// Every event received so far (console calls, exceptions, log entries, ...).
    events: Vec<Value>,
    profile: PathBuf,
}

fn pipe() -> Result<(OwnedFd, OwnedFd), String> {
    let mut fds = [0; 2];
    // Close-on-exec: the child gets only the copies dup2 puts on fds 3 and 4.
    // SAFETY: `fds` is a valid array of two ints for pipe2(2) to fill.
    if unsafe { libc::pipe2(fds.as_mut_ptr(), libc::O_CLOEXEC) } != 0 {
        return Err(format!("pipe: {}", std::io::Error::last_os_error()));
    }
    // SAFETY: pipe(2) succeeded, so both descriptors are open and owned by nobody else.
    Ok(unsafe { (OwnedFd::from_raw_fd(fds[0]), OwnedFd::from_raw_fd(fds[1])) })
}

impl Browser {
    /// Start Chromium headless with a fresh profile and attach to a blank page; `Ok(None)`
    /// where this machine can have no Chromium ([`chromium`]: the test skips).
    pub fn launch() -> Result<Option<Browser>, String> {
        let Some(exe) = chromium()? else {
            return Ok(None);
        };
        Self::launch_exe(&exe).map(Some)
    }

    fn launch_exe(exe: &Path) -> Result<Browser, String> {
        let profile = fresh_profile()?;
        let (to_browser_read, to_browser_write) = pipe()?;
        let (from_browser_read, from_browser_write) = pipe()?;
        let (read_fd, write_fd) = (
            to_browser_read.into_raw_fd(),
            from_browser_write.into_raw_fd(),
        );
        let mut command = Command::new(exe);
        command
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--hide-scrollbars",
                "--remote-debugging-pipe",
                "--window-size=1280,900",
            ])
            .arg(format!("--user-data-dir={}", profile.display()))
            .arg("about:blank")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null());
        // SAFETY: only async-signal-safe calls (fcntl, dup2) between fork and exec.
        unsafe {
            command.pre_exec(move || {
                // Move both ends above 4 first, so that neither dup2 overwrites the other.
                let read_high = libc::fcntl(read_fd, libc::F_DUPFD, 10);
                let write_high = libc::fcntl(write_fd, libc::F_DUPFD, 10);
                if read_high < 0
                    || write_high < 0
                    || libc::dup2(read_high, 3) < 0
                    || libc::dup2(write_high, 4) < 0
                {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
        let child = command
            .spawn()
            .map_err(|e| format!("start {}: {e}", exe.display()));
        // SAFETY: the two raw descriptors came from into_raw_fd above and are closed once here,
        // in the parent; the child has its own copies on fds 3 and 4.
        unsafe {
            libc::close(read_fd);
            libc::close(write_fd);
        }
        let child = child?;
        let (sender, messages) = channel();
        let reader = File::from(from_browser_read);
        std::thread::spawn(move || {
            let mut reader = BufReader::new(reader);
            let mut message = Vec::new();
            loop {
                message.clear();
                match reader.read_until(0, &mut message) {
                    Ok(0) | Err(_) => break,
                    Ok(_) => {
                        if message.last() == Some(&0) {
                            message.pop();
                        }
                        if let Ok(value) = serde_json::from_slice::<Value>(&message) {
                            if sender.send(value).is_err() {
                                break;
                            }
                        }
                    }
                }
            }
        });
        let mut browser = Browser {
            child,
            commands: File::from(to_browser_write),
            messages,
            next_id: 0,
            session: String::new(),
            events: Vec::new(),
            profile,
        };
        let target = browser.call("Target.createTarget", json!({ "url": "about:blank" }))?;
        let target_id = target["targetId"].clone();
        let attached = browser.call(
            "Target.attachToTarget",
            json!({ "targetId": target_id, "flatten": true }),
        )?;
        browser.session = attached["sessionId"]
            .as_str()
            .ok_or("attachToTarget gave no sessionId")?
            .to_string();
        for domain in ["Page.enable", "Runtime.enable", "Log.enable"] {
            browser.call(domain, json!({}))?;
        }
        Ok(browser)
    }

    /// Send one command (to the attached page once there is one) and wait for its answer.
    pub fn call(&mut self, method: &str, params: Value) -> Result<Value, String> {
        self.next_id += 1;
        let id = self.next_id;
        let mut message = json!({ "id": id, "method": method, "params": params });
        if !self.session.is_empty() {
            message["sessionId"] = json!(self.session);
        }
        let mut bytes = serde_json::to_vec(&message).map_err(|e| e.to_string())?;
        bytes.push(0);
        self.commands
            .write_all(&bytes)
            .map_err(|e| format!("send {method} to Chromium: {e}"))?;
        let deadline = Instant::now() + COMMAND_TIMEOUT;
        loop {
            let message = self.receive(deadline, method)?;
            if message["id"].as_u64() == Some(id) {
                if let Some(error) = message.get("error") {
                    return Err(format!("{method}: {error}"));
                }
                return Ok(message["result"].clone());
            }
        }
    }

    fn receive(&mut self, deadline: Instant, waiting_for: &str) -> Result<Value, String> {
        let left = deadline.saturating_duration_since(Instant::now());
        match self.messages.recv_timeout(left) {
            Ok(message) => {
                if message.get("method").is_some() {
                    self.events.push(message.clone());
                }
                Ok(message)
            }
            Err(RecvTimeoutError::Timeout) => Err(format!("Chromium: no {waiting_for} in time")),
            Err(RecvTimeoutError::Disconnected) => {
                Err(format!("Chromium exited while waiting for {waiting_for}"))
            }
        }
    }

    /// Load `url` and wait for its load event (images and scripts loaded).
    pub fn open(mut self, url: &str) -> Result<Browser, String> {
        let seen = self.events.len();
        self.call("Page.navigate", json!({ "url": url }))?;
        let deadline = Instant::now() + COMMAND_TIMEOUT;
        while !self.events[seen..]
            .iter()
            .any(|e| e["method"] == "Page.loadEventFired")
        {
            self.receive(deadline, "Page.loadEventFired")?;
        }
        Ok(self)
    }

    /// Evaluate a JavaScript expression in the page (promises awaited) and return its value.
    pub fn eval(&mut self, expression: &str) -> Result<Value, String> {
        let result = self.call(
            "Runtime.evaluate",
            json!({ "expression": expression, "returnByValue": true, "awaitPromise": true }),
        )?;
        if let Some(exception) = result.get("exceptionDetails") {
            return Err(format!("`{expression}` threw: {exception}"));
        }
        Ok(result["result"]["value"].clone())
    }

    /// Evaluate `condition` until it is `true` (a live page filling in), at most `timeout`.
    pub fn wait_until(&mut self, condition: &str, timeout: Duration) -> Result<(), String> {
        let deadline = Instant::now() + timeout;
        loop {
            if self.eval(condition)? == json!(true) {
                return Ok(());
            }
            if Instant::now() > deadline {
                return Err(format!("`{condition}` not true within {timeout:?}"));
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Console errors, uncaught exceptions and failed loads the page reported so far.
    pub fn console_errors(&self) -> Vec<String> {
        self.events
            .iter()
            .filter_map(|e| match e["method"].as_str()? {
                "Runtime.exceptionThrown" => Some(e["params"]["exceptionDetails"].to_string()),
                "Runtime.consoleAPICalled" if e["params"]["type"] == "error" => {
                    Some(e["params"]["args"].to_string())
                }
                "Log.entryAdded" if e["params"]["entry"]["level"] == "error" => {
                    Some(e["params"]["entry"]["text"].to_string())
                }
                _ => None,
            })
            .collect()
    }

    /// A PNG of the whole page (beyond the window), written to `path`.
    pub fn screenshot(&mut self, path: &Path) -> Result<(), String> {
        let shot = self.call(
            "Page.captureScreenshot",
            json!({ "format": "png", "captureBeyondViewport": true }),
        )?;
        let data = shot["data"]
            .as_str()
            .ok_or("captureScreenshot gave no data")?;
        let png = decode_base64(data)?;
        std::fs::write(path, png).map_err(|e| format!("write {}: {e}", path.display()))
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_dir_all(&self.profile);
    }
}

/// A new, empty profile directory of this browser alone. Created, not just named: a directory
/// two browsers share makes the second hand its page to the first and exit (Chromium's
/// process singleton), and a per-module counter is not unique where several test modules
/// include this file into one binary.
fn fresh_profile() -> Result<PathBuf, String> {
    let base = std::env::temp_dir();
    for n in 0..10_000 {
        let dir = base.join(format!("tordyn-chromium-{}-{n}", std::process::id()));
        match std::fs::create_dir(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(format!("create {}: {e}", dir.display())),
        }
    }
    Err(format!("no free profile directory in {}", base.display()))
}

/// Standard base64 (RFC 4648, with padding), as DevTools sends binary data.
fn decode_base64(text: &str) -> Result<Vec<u8>, String> {
    fn value(c: u8) -> Option<u32> {
        match c {
            b'A'..=b'Z' => Some(u32::from(c - b'A')),
            b'a'..=b'z' => Some(u32::from(c - b'a') + 26),
            b'0'..=b'9' => Some(u32::from(c - b'0') + 52),
            b'+' => Some(62),
            b'/' => Some(63),
            _ => None,
        }
    }
    let bytes: Vec<u8> = text.bytes().filter(|c| !c.is_ascii_whitespace()).collect();
    let mut out = Vec::with_capacity(bytes.len() / 4 * 3);
    for chunk in bytes.chunks(4) {
        let pad = chunk.iter().filter(|&&c| c == b'=').count();
        let mut word = 0u32;
        for (k, &c) in chunk.iter().enumerate() {
            let v = if c == b'=' {
                0
            } else {
                value(c).ok_or_else(|| format!("bad base64 byte {c}"))?
            };
            word |= v << (18 - 6 * k);
        }
        let decoded = [(word >> 16) as u8, (word >> 8) as u8, word as u8];
        out.extend_from_slice(&decoded[..3 - pad.min(2)]);
    }
    Ok(out)
}
