//! The study's output directory: it owns only the files its manifest lists.
//!
//! `DIR/.tordyn-study-manifest.json` lists every file a study wrote into DIR (paths relative to
//! DIR) and the tool version. A study writes into a new DIR, or an existing one that holds
//! nothing but its manifest, the files listed there and the study's own leftovers; anything
//! else is the user's, and the study refuses (exit 2, naming it) before any step runs. The
//! steps write into the work directory `DIR/.tordyn-study-work/`; only when all succeeded do
//! their files replace the listed ones. The work directory is removed on every error and on an
//! interrupt; one left by a SIGKILL carries a marker file and is removed by the next study.

use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::{Deserialize, Serialize};

use crate::output::temporary::{self, Kind, Temporary};
use crate::InputError;

/// The manifest's file name inside DIR.
pub const MANIFEST: &str = ".tordyn-study-manifest.json";
/// The work directory's name inside DIR.
const WORK: &str = ".tordyn-study-work";
/// The marker file inside the work directory that makes a leftover recognisably ours.
const MARKER: &str = "TORDYN-STUDY-WORK";

/// The manifest's contents.
#[derive(Debug, Serialize, Deserialize)]
struct Manifest {
    /// Always "tordyn study".
    written_by: String,
    /// The tordyn version that wrote the files.
    version: String,
    /// The files the study wrote, relative to DIR with `/` separators, sorted.
    files: Vec<String>,
}

impl Manifest {
    fn new(files: Vec<String>) -> Self {
        Manifest {
            written_by: "tordyn study".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            files,
        }
    }
}

/// An output directory ready for the steps.
pub struct OutDir {
    out: PathBuf,
    work: Temporary,
    /// The files of the previous study (from its manifest).
    previous: Vec<String>,
    /// Directories created for DIR: removed again if the study fails.
    created: Vec<Temporary>,
}

/// Every path below `dir` that is a file, symlink or empty directory, relative, with `/`.
fn entries(
    dir: &Path,
    prefix: &str,
    out: &mut Vec<(String, PathBuf, bool)>,
) -> std::io::Result<()> {
    for e in std::fs::read_dir(dir)? {
        let e = e?;
        let name = e.file_name().to_string_lossy().into_owned();
        let rel = if prefix.is_empty() {
            name
        } else {
            format!("{prefix}/{name}")
        };
        let kind = e.file_type()?;
        if kind.is_dir() {
            let before = out.len();
            entries(&e.path(), &rel, out)?;
            if out.len() == before {
                out.push((rel, e.path(), true));
            }
        } else {
            out.push((rel, e.path(), false));
        }
    }
    Ok(())
}

/// Whether `path` is a study work directory (ours: it has the marker, or is empty because an
/// interrupt came before the marker was written).
fn is_work_dir(path: &Path) -> bool {
    path.is_dir()
        && (path.join(MARKER).is_file()
            || std::fs::read_dir(path).is_ok_and(|mut d| d.next().is_none()))
}

/// The process id in the work directory's marker, if that process still runs (Linux: it has
/// a `/proc` entry; elsewhere a leftover is taken as dead).
fn running_study(work: &Path) -> Option<u32> {
    let text = std::fs::read_to_string(work.join(MARKER)).ok()?;
    let pid: u32 = text
        .split_whitespace()
        .find_map(|w| w.trim_end_matches(';').parse().ok())?;
    (pid != std::process::id() && Path::new(&format!("/proc/{pid}")).exists()).then_some(pid)
}

fn read_manifest(path: &Path) -> anyhow::Result<Option<Manifest>> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(InputError(format!("cannot read {}: {e}", path.display())).into()),
    };
    let m: Manifest = serde_json::from_str(&text).map_err(|e| {
        InputError(format!(
            "{}:{}:{}: not a tordyn study manifest ({e}); it is not the study's: move it or \
             choose another --out",
            path.display(),
            e.line(),
            e.column()
        ))
    })?;
    if m.written_by != "tordyn study" {
        return Err(InputError(format!(
            "{}: written by `{}`, not by tordyn study: move it or choose another --out",
            path.display(),
            m.written_by
        ))
        .into());
    }
    Ok(Some(m))
}

/// Check `out` before any step runs and create the work directory. Refused (exit 2) when
/// `out` is not a directory or holds a file the study did not write.
pub fn prepare(out: &Path) -> anyhow::Result<OutDir> {
    if out.exists() && !out.is_dir() {
        return Err(InputError(format!(
            "--out {} exists and is not a directory: the study writes a directory of results",
            out.display()
        ))
        .into());
    }
    let mut previous = Vec::new();
    if out.is_dir() {
        let manifest = read_manifest(&out.join(MANIFEST))?;
        previous = manifest.map(|m| m.files).unwrap_or_default();
        let work = out.join(WORK);
        if let Some(pid) = running_study(&work) {
            return Err(InputError(format!(
                "another study (process {pid}) is writing into {}: wait for it or choose another --out",
                out.display()
            ))
            .into());
        }
        if is_work_dir(&work) {
            // A leftover of a killed study: ours, and of no use.
            std::fs::remove_dir_all(&work)
                .with_context(|| format!("cannot remove {}", work.display()))?;
        }
        let mut found = Vec::new();
        entries(out, "", &mut found).with_context(|| format!("cannot read {}", out.display()))?;
        found.sort();
        let ours = |rel: &str| {
            rel == MANIFEST
                || rel == format!(".{MANIFEST}.partial")
                || previous.iter().any(|p| p == rel)
        };
        let foreign: Vec<&str> = found
            .iter()
            .filter(|(rel, path, empty_dir)| {
                // A listed name that is now a directory (or symlink) is not what we wrote.
                let plain = std::fs::symlink_metadata(path).is_ok_and(|m| m.is_file());
                *empty_dir || !plain || !ours(rel)
            })
            .map(|(rel, _, _)| rel.as_str())
            .collect();
        if !foreign.is_empty() {
            let shown: Vec<&str> = foreign.iter().take(8).copied().collect();
            let more = foreign.len().saturating_sub(shown.len());
            return Err(InputError(format!(
                "--out {} holds files the study did not write: {}{}; the study writes only into \
                 a new or empty directory or one an earlier study wrote (listed in its {MANIFEST}): \
                 move them or choose another --out",
                out.display(),
                shown.join(", "),
                if more > 0 { format!(" and {more} more") } else { String::new() }
            ))
            .into());
        }
    }
    let created =
        temporary::create_dirs(out).with_context(|| format!("cannot create {}", out.display()))?;
    let (work, ()) = temporary::create(&out.join(WORK), Kind::Tree, |p| {
        std::fs::create_dir(p)?;
        std::fs::write(
            p.join(MARKER),
            format!(
                "work directory of `tordyn study`, process {}; safe to delete when it no longer runs\n",
                std::process::id()
            ),
        )
    })
    .with_context(|| format!("cannot create {}", out.join(WORK).display()))?;
    Ok(OutDir {
        out: out.to_path_buf(),
        work,
        previous,
        created,
    })
}

impl OutDir {
    /// Where the steps write (the final paths are mapped here by `output::stage`).
    pub fn work(&self) -> &Path {
        self.work.path()
    }

    /// Every step succeeded: the work directory's files replace the previous study's. The
    /// manifest first lists both sets, so a kill midway leaves only listed files.
    pub fn commit(self) -> anyhow::Result<()> {
        let mut found = Vec::new();
        entries(self.work(), "", &mut found)?;
        let mut new: Vec<String> = found
            .into_iter()
            .filter(|(rel, _, empty_dir)| !empty_dir && rel != MARKER)
            .map(|(rel, _, _)| rel)
            .collect();
        new.sort();
        let mut union: Vec<String> = new.iter().chain(&self.previous).cloned().collect();
        union.sort();
        union.dedup();
        let manifest = self.out.join(MANIFEST);
        let write_manifest = |files: Vec<String>| -> anyhow::Result<()> {
            let text = serde_json::to_string_pretty(&Manifest::new(files))?;
            crate::output::write_all_to(&manifest, format!("{text}\n"))
        };
        write_manifest(union)?;
        for rel in &new {
            let target = self.out.join(rel);
            if let Some(parent) = target.parent() {
                std::fs::create_dir_all(parent)
                    .with_context(|| format!("cannot create {}", parent.display()))?;
            }
            std::fs::rename(self.work().join(rel), &target)
                .with_context(|| format!("cannot move results to {}", target.display()))?;
        }
        for rel in self.previous.iter().filter(|p| !new.contains(p)) {
            let old = self.out.join(rel);
            let _ = std::fs::remove_file(&old);
            // Its directories, if now empty (remove_dir refuses a non-empty one).
            let mut dir = old.parent();
            while let Some(d) = dir.filter(|d| *d != self.out) {
                if std::fs::remove_dir(d).is_err() {
                    break;
                }
                dir = d.parent();
            }
        }
        write_manifest(new)?;
        self.created.into_iter().for_each(Temporary::keep);
        // Dropping `self.work` removes the (now empty) work directory.
        Ok(())
    }
}
