//! Temporaries that must not outlive the process: hidden `.NAME.partial` files, output
//! directories this run created, the study's work directory.
//!
//! Each one is a [`Temporary`] guard: dropping it (every error path, via `?`) removes it, and
//! [`Temporary::keep`] turns it into a result. An interrupt (SIGINT, SIGTERM, SIGHUP) is taken
//! by one signal thread ([`install_interrupt_cleanup`]) that removes every registered temporary
//! and exits. It holds the registry lock from the cleanup to the exit, and every creation of a
//! temporary happens under that lock ([`create`]), so nothing can appear after the cleanup.
//! A SIGKILL cannot be caught: what it leaves has a name the next run recognises as its own.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard};

/// What removing a temporary means.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kind {
    /// A file.
    File,
    /// A directory with everything in it (a work directory only this run writes into).
    Tree,
    /// A directory this run created: removed only if empty (never anything inside it that the
    /// run did not register itself).
    EmptyDir,
}

struct Entry {
    id: u64,
    path: PathBuf,
    kind: Kind,
}

static REGISTRY: Mutex<Vec<Entry>> = Mutex::new(Vec::new());
static NEXT_ID: AtomicU64 = AtomicU64::new(0);
/// What an interrupt should tell the user besides the cleanup (see [`on_interrupt_say`]).
static NOTE: Mutex<Option<String>> = Mutex::new(None);

/// What runs on an interrupt before the process exits, with the signal's name (see
/// [`on_interrupt_run`]).
type Hook = Box<dyn Fn(&str) + Send>;
static HOOK: Mutex<Option<Hook>> = Mutex::new(None);

/// Print `note` if the run is interrupted (e.g. where the finished work is kept).
pub fn on_interrupt_say(note: String) {
    *NOTE.lock().unwrap_or_else(|e| e.into_inner()) = Some(note);
}

/// Run `hook` (given the signal's name, `SIGTERM`) if the process is interrupted, before it
/// exits: `serve` logs its stop there.
pub fn on_interrupt_run(hook: impl Fn(&str) + Send + 'static) {
    *HOOK.lock().unwrap_or_else(|e| e.into_inner()) = Some(Box::new(hook));
}

/// The name of the signals the cleanup handles.
#[cfg(unix)]
fn signal_name(sig: i32) -> &'static str {
    match sig {
        libc::SIGINT => "SIGINT",
        libc::SIGTERM => "SIGTERM",
        libc::SIGHUP => "SIGHUP",
        _ => "a signal",
    }
}

/// The registry, even if a panicking thread poisoned it (the list stays valid).
fn registry() -> MutexGuard<'static, Vec<Entry>> {
    REGISTRY.lock().unwrap_or_else(|e| e.into_inner())
}

fn remove(path: &Path, kind: Kind) {
    let _ = match kind {
        Kind::File => std::fs::remove_file(path),
        Kind::Tree => std::fs::remove_dir_all(path),
        Kind::EmptyDir => std::fs::remove_dir(path),
    };
}

/// A registered temporary: removed when dropped unless kept.
#[must_use = "dropping a Temporary removes it"]
pub struct Temporary {
    id: u64,
    path: PathBuf,
    kind: Kind,
    armed: bool,
}

impl Temporary {
    /// The temporary's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// It became a result (renamed into place, or a directory that now holds results): stop
    /// tracking it without removing anything.
    pub fn keep(mut self) {
        self.armed = false;
        registry().retain(|e| e.id != self.id);
    }
}

impl Drop for Temporary {
    fn drop(&mut self) {
        if self.armed {
            let mut reg = registry();
            remove(&self.path, self.kind);
            reg.retain(|e| e.id != self.id);
        }
    }
}

/// Create a temporary with `make` while holding the registry lock, and register it only if
/// `make` succeeded (a failed creation left nothing of ours to remove).
pub fn create<T>(
    path: &Path,
    kind: Kind,
    make: impl FnOnce(&Path) -> std::io::Result<T>,
) -> std::io::Result<(Temporary, T)> {
    let mut reg = registry();
    let value = make(path)?;
    let id = NEXT_ID.fetch_add(1, Ordering::Relaxed);
    reg.push(Entry {
        id,
        path: path.to_path_buf(),
        kind,
    });
    let guard = Temporary {
        id,
        path: path.to_path_buf(),
        kind,
        armed: true,
    };
    Ok((guard, value))
}

/// `create_dir_all(dir)`, with every directory it created registered as [`Kind::EmptyDir`]
/// (outermost last in the vector, so dropping it in order removes the innermost first).
pub fn create_dirs(dir: &Path) -> std::io::Result<Vec<Temporary>> {
    let mut missing = Vec::new();
    let mut p = Some(dir);
    while let Some(d) = p.filter(|d| !d.as_os_str().is_empty() && !d.exists()) {
        missing.push(d.to_path_buf());
        p = d.parent();
    }
    let mut made = Vec::new();
    for d in missing.iter().rev() {
        let (guard, ()) = create(d, Kind::EmptyDir, |d| match std::fs::create_dir(d) {
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && d.is_dir() => Ok(()),
            r => r,
        })?;
        made.push(guard);
    }
    made.reverse();
    Ok(made)
}

/// Take SIGINT, SIGTERM and SIGHUP on a dedicated thread: remove every registered temporary,
/// then exit with 128 + the signal number, as a shell reports a signal. Call first in `main`,
/// before any other thread exists: the blocked mask is inherited by every thread spawned later,
/// so only the signal thread ever sees these signals.
#[cfg(unix)]
pub fn install_interrupt_cleanup() {
    // SAFETY: sigset_t is plain data filled by sigemptyset/sigaddset; pthread_sigmask and
    // sigwait only read it. No other thread exists yet (see above).
    unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        for s in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
            libc::sigaddset(&mut set, s);
        }
        if libc::pthread_sigmask(libc::SIG_BLOCK, &set, std::ptr::null_mut()) != 0 {
            return;
        }
        let spawned = std::thread::Builder::new()
            .name("interrupt".into())
            .spawn(move || {
                let mut sig: libc::c_int = 0;
                if libc::sigwait(&set, &mut sig) != 0 {
                    return;
                }
                // Held until the process ends: no temporary can be created after this.
                let reg = registry();
                for e in reg.iter().rev() {
                    remove(&e.path, e.kind);
                }
                let name = signal_name(sig);
                if let Some(hook) = HOOK.lock().ok().as_ref().and_then(|h| h.as_ref()) {
                    hook(name);
                }
                if reg.is_empty() {
                    eprintln!("\nstopped by {name}");
                } else {
                    eprintln!("\nstopped by {name}: temporary files removed");
                }
                if let Some(note) = NOTE.lock().ok().and_then(|n| n.clone()) {
                    eprintln!("{note}");
                }
                std::process::exit(128 + sig);
            });
        if spawned.is_err() {
            // No signal thread: restore the default behaviour rather than ignore Ctrl-C.
            libc::pthread_sigmask(libc::SIG_UNBLOCK, &set, std::ptr::null_mut());
        }
    }
}

/// Without Unix signals there is nothing to install: the guards still clean every error path.
#[cfg(not(unix))]
pub fn install_interrupt_cleanup() {}
