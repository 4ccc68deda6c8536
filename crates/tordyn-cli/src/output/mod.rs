//! Result files: CSV and JSON renderers, SVG plots, and all-or-nothing writing.
//!
//! Every file reaches its final name by a rename from a hidden temporary `.NAME.partial` in
//! the same directory. The temporaries are [`temporary::Temporary`] guards: an error (disk
//! full, a directory where a file should go) or an interrupt removes every one of them, and
//! directories created for the output are removed again if the write fails. A rerun of the
//! same command replaces its own result names, as a rerun is meant to. A temporary left by a
//! SIGKILL has the name the next write uses and is replaced by it.

pub mod plot;
pub mod temporary;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::Context;
use tordyn_core::modal::ModalAnalysis;

use crate::InputError;
use temporary::Kind;

/// A rendered output file, not yet on disk.
pub struct OutputFile {
    pub name: &'static str,
    pub contents: String,
}

impl OutputFile {
    pub fn new(name: &'static str, contents: String) -> Self {
        OutputFile { name, contents }
    }
}

/// `(final, work)`: writes below `final` go below `work` instead (see [`stage`]).
static STAGE: Mutex<Option<(PathBuf, PathBuf)>> = Mutex::new(None);

/// Until the returned guard is dropped, every write below `final_dir` goes to the same
/// relative path below `work_dir`, while the commands keep printing (and naming in their
/// messages) the final paths. `study` runs its steps this way into a work directory that
/// becomes the result only when every step succeeded.
pub fn stage(final_dir: &Path, work_dir: &Path) -> StageGuard {
    *STAGE.lock().unwrap_or_else(|e| e.into_inner()) =
        Some((final_dir.to_path_buf(), work_dir.to_path_buf()));
    StageGuard
}

/// Ends the redirection of [`stage`] when dropped.
pub struct StageGuard;

impl Drop for StageGuard {
    fn drop(&mut self) {
        *STAGE.lock().unwrap_or_else(|e| e.into_inner()) = None;
    }
}

/// Where a write to `path` really goes (itself unless a [`stage`] covers it).
pub fn staged(path: &Path) -> PathBuf {
    let stage = STAGE.lock().unwrap_or_else(|e| e.into_inner());
    match stage
        .as_ref()
        .and_then(|(f, w)| Some((path.strip_prefix(f).ok()?, w)))
    {
        Some((rest, work)) => work.join(rest),
        None => path.to_path_buf(),
    }
}

/// Create the output directory `dir` (and its missing parents): the guards remove what was
/// created unless kept. An existing non-directory at `dir` is the user's mistake: exit 2.
pub fn create_output_dir(dir: &Path) -> anyhow::Result<Vec<temporary::Temporary>> {
    if dir.exists() && !dir.is_dir() {
        return Err(InputError(format!(
            "--out {} exists and is not a directory",
            dir.display()
        ))
        .into());
    }
    temporary::create_dirs(dir)
        .with_context(|| format!("cannot create output directory {}", dir.display()))
}

/// Write `contents` to the hidden temporary beside `target`; the guard removes it unless kept.
fn write_temporary(target: &Path, contents: &str) -> anyhow::Result<temporary::Temporary> {
    let name = target
        .file_name()
        .context("output path has no file name")?
        .to_string_lossy();
    let tmp = target.with_file_name(format!(".{name}.partial"));
    let (guard, mut file) = temporary::create(&tmp, Kind::File, |p| std::fs::File::create(p))
        .with_context(|| format!("cannot write {}", tmp.display()))?;
    file.write_all(contents.as_bytes())
        .and_then(|()| file.flush())
        .with_context(|| format!("cannot write {}", tmp.display()))?;
    Ok(guard)
}

/// A directory where a result file should go: refused before anything is written, so the
/// renames cannot fail halfway for that reason.
fn refuse_directory(target: &Path) -> anyhow::Result<()> {
    if target.is_dir() {
        anyhow::bail!(
            "cannot write {}: a directory of that name is in the way",
            target.display()
        );
    }
    Ok(())
}

/// Write all files into `dir` (created if needed): every file goes to a temporary first, and
/// only when all are written are they renamed into place; on any error every temporary (and
/// any directory created for them) is removed.
pub fn write_all(dir: &Path, files: &[OutputFile]) -> anyhow::Result<()> {
    let dir = staged(dir);
    for f in files {
        refuse_directory(&dir.join(f.name))?;
    }
    let created = create_output_dir(&dir)?;
    let mut written = Vec::new();
    for f in files {
        let target = dir.join(f.name);
        written.push((write_temporary(&target, &f.contents)?, target));
    }
    for (tmp, target) in written {
        std::fs::rename(tmp.path(), &target)
            .with_context(|| format!("cannot write {}", target.display()))?;
        tmp.keep();
    }
    created.into_iter().for_each(temporary::Temporary::keep);
    Ok(())
}

/// Write one file atomically (temporary name, then rename; the temporary is removed on error).
pub fn write_all_to(path: &Path, contents: &str) -> anyhow::Result<()> {
    let path = staged(path);
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    refuse_directory(&path)?;
    let created = create_output_dir(dir)?;
    let tmp = write_temporary(&path, contents)?;
    std::fs::rename(tmp.path(), &path)
        .with_context(|| format!("cannot write {}", path.display()))?;
    tmp.keep();
    created.into_iter().for_each(temporary::Temporary::keep);
    Ok(())
}

pub fn csv_string(
    write: impl FnOnce(&mut csv::Writer<Vec<u8>>) -> csv::Result<()>,
) -> anyhow::Result<String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    write(&mut w)?;
    Ok(String::from_utf8(w.into_inner().context("csv buffer")?)?)
}

fn opt(v: Option<f64>) -> String {
    v.map_or(String::new(), |x| format!("{x:.9e}"))
}

/// One row per mode.
pub fn modes_csv(modal: &ModalAnalysis) -> anyhow::Result<String> {
    csv_string(|w| {
        w.write_record([
            "mode",
            "frequency_hz",
            "rigid",
            "damping_ratio",
            "damped_frequency_hz",
            "modal_inertia_kg_m2",
        ])?;
        for m in &modal.modes {
            w.write_record([
                m.label(),
                format!("{:.9e}", m.frequency_hz),
                m.rigid.to_string(),
                opt(m.damping_ratio),
                opt(m.damped_frequency_hz),
                format!("{:.9e}", m.modal_inertia_kg_m2),
            ])?;
        }
        Ok(())
    })
}

/// Node positions and the normalized angle of every mode at every node.
pub fn mode_shapes_csv(modal: &ModalAnalysis) -> anyhow::Result<String> {
    csv_string(|w| {
        let mut header = vec!["x_m".to_string(), "station".to_string()];
        header.extend(
            modal
                .modes
                .iter()
                .map(|m| format!("mode_{}_rad", m.label())),
        );
        w.write_record(&header)?;
        for (i, x) in modal.node_positions_m.iter().enumerate() {
            let station = modal.node_station[i].clone().unwrap_or_default();
            let mut row = vec![format!("{x:.9e}"), station];
            row.extend(modal.modes.iter().map(|m| format!("{:.9e}", m.shape[i])));
            w.write_record(&row)?;
        }
        Ok(())
    })
}

/// Strain and kinetic energy fractions per mode and element.
pub fn energies_csv(modal: &ModalAnalysis) -> anyhow::Result<String> {
    csv_string(|w| {
        w.write_record(["mode", "frequency_hz", "energy", "element", "fraction"])?;
        for m in &modal.modes {
            let sets = [
                ("strain", m.strain_energy.as_deref().unwrap_or(&[])),
                ("kinetic", &m.kinetic_energy[..]),
            ];
            for (kind, shares) in sets {
                for s in shares {
                    w.write_record([
                        m.label(),
                        format!("{:.9e}", m.frequency_hz),
                        kind.to_string(),
                        s.name.clone(),
                        format!("{:.9e}", s.fraction),
                    ])?;
                }
            }
        }
        Ok(())
    })
}
