// Each test crate uses a subset of these helpers.
#![allow(dead_code)]

//! Helpers of the binary's end-to-end tests in `files.rs`: running the binary, scratch
//! directories, directory listings, interrupting a run at a chosen moment.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Run the built binary with `args`.
pub fn tordyn(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tordyn"))
        .args(args)
        .output()
        .expect("run tordyn")
}

/// The run's standard error as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The run's standard output as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A file of a defect's test folder `tests/defects/FOLDER/`.
pub fn defect(folder: &str, file: &str) -> String {
    format!(
        "{}/tests/defects/{folder}/{file}",
        env!("CARGO_MANIFEST_DIR")
    )
}

/// A fresh empty directory under the target dir.
pub fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("files-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Every entry below `dir`, relative, sorted (hidden ones included).
pub fn tree(dir: &Path) -> Vec<String> {
    fn walk(dir: &Path, prefix: &str, out: &mut Vec<String>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let e = e.unwrap();
            let rel = format!("{prefix}{}", e.file_name().to_string_lossy());
            if e.file_type().unwrap().is_dir() {
                walk(&e.path(), &format!("{rel}/"), out);
            }
            out.push(rel);
        }
    }
    let mut out = Vec::new();
    walk(dir, "", &mut out);
    out.sort();
    out
}

/// Send `sig` (`-INT`, `-STOP`, ...) to process `pid`.
pub fn signal(pid: u32, sig: &str) {
    let ok = Command::new("kill")
        .args([sig, &pid.to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill {sig} {pid}");
}

/// Start `tordyn args`, wait until `ready()` holds, then stop it (SIGSTOP, so no more
/// progress), interrupt it (SIGINT) and let it handle the interrupt. Returns the exit status.
pub fn interrupt_when(args: &[&str], ready: impl Fn() -> bool) -> std::process::ExitStatus {
    let mut child = Command::new(env!("CARGO_BIN_EXE_tordyn"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while !ready() {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run finished before it could be interrupted"
        );
        assert!(started.elapsed() < Duration::from_secs(60), "never ready");
        std::thread::sleep(Duration::from_millis(1));
    }
    signal(child.id(), "-STOP");
    signal(child.id(), "-INT");
    signal(child.id(), "-CONT");
    child.wait().unwrap()
}

/// A child process killed and reaped when the guard drops, also when the test panics first
/// (a failed assertion must not leave a server running after the test binary ends).
pub struct KillOnDrop(pub std::process::Child);

impl std::ops::Deref for KillOnDrop {
    type Target = std::process::Child;
    fn deref(&self) -> &std::process::Child {
        &self.0
    }
}

impl std::ops::DerefMut for KillOnDrop {
    fn deref_mut(&mut self) -> &mut std::process::Child {
        &mut self.0
    }
}

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        // Already ended or already killed: both errors mean there is nothing left to stop.
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// `tordyn serve ARGS` started (stdout and stderr piped): the child, the address it listens
/// on and its start-up line (read from its stdout, which tells that it is up).
pub fn spawn_serve(args: &[&str]) -> (std::process::Child, String, String) {
    use std::io::BufRead;
    let mut child = Command::new(env!("CARGO_BIN_EXE_tordyn"))
        .arg("serve")
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    std::io::BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let addr = line
        .split(" on ")
        .nth(1)
        .and_then(|r| r.split([';', ' ']).next())
        .unwrap_or_else(|| panic!("no address in {line:?}"))
        .to_string();
    (child, addr, line)
}
