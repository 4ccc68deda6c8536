//! Result files: CSV and JSON renderers, SVG plots, and all-or-nothing writing.
//!
//! Every file reaches its final name by a rename from a hidden temporary `.NAME.partial` in
//! the same directory. The temporaries are [`temporary::Temporary`] guards: an error (disk
//! full, a directory where a file should go) or an interrupt removes every one of them, and
//! directories created for the output are removed again if the write fails. A rerun of the
//! same command replaces its own result names, as a rerun is meant to. A temporary left by a
//! SIGKILL has the name the next write uses and is replaced by it.

pub mod plot;
pub mod state_space;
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
    pub name: String,
    pub contents: String,
}

impl OutputFile {
    pub fn new(name: impl Into<String>, contents: String) -> Self {
        OutputFile {
            name: name.into(),
            contents,
        }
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
fn write_temporary(target: &Path, contents: &[u8]) -> anyhow::Result<temporary::Temporary> {
    let name = target
        .file_name()
        .context("output path has no file name")?
        .to_string_lossy();
    let tmp = target.with_file_name(format!(".{name}.partial"));
    let (guard, mut file) = temporary::create(&tmp, Kind::File, |p| std::fs::File::create(p))
        .with_context(|| format!("cannot write {}", tmp.display()))?;
    file.write_all(contents)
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

/// The results of a command with `--json` and an optional `--out`: the files go into `out`
/// when given ([`write_all`]); with `json` (the command's JSON file's contents) that is
/// printed to standard output. Returns whether the caller prints its text summary (no
/// `--json`).
pub fn deliver(
    out: Option<&Path>,
    files: &[OutputFile],
    json: Option<&str>,
) -> anyhow::Result<bool> {
    if let Some(dir) = out {
        write_all(dir, files)?;
    }
    match json {
        Some(j) => {
            println!("{}", j.trim_end());
            Ok(false)
        }
        None => Ok(true),
    }
}

/// A coil current for a legend or a label, A: at most three decimals, as the report and the
/// summaries write currents (the optimum's 1.0453175 A is `1.045`; 0.5 stays `0.5`).
pub fn current_label(i_a: f64) -> String {
    let rounded = (i_a * 1000.0).round() / 1000.0;
    // (Adding 0.0 turns a -0 into 0.)
    format!("{}", rounded + 0.0)
}

/// While alive, what the process writes to standard output goes to standard error: a command
/// whose standard output is its JSON result (`study --json`) runs steps that print their
/// progress. Unix only (elsewhere the progress stays on standard output).
pub struct StdoutToStderr {
    #[cfg(unix)]
    saved: Option<i32>,
}

impl StdoutToStderr {
    pub fn new() -> Self {
        use std::io::Write;
        let _ = std::io::stdout().flush();
        #[cfg(unix)]
        {
            // SAFETY: dup/dup2 on the process's own standard descriptors; the saved copy is
            // owned by this guard and closed by its drop.
            let saved = unsafe {
                let saved = libc::dup(1);
                (saved >= 0 && libc::dup2(2, 1) >= 0).then_some(saved)
            };
            StdoutToStderr { saved }
        }
        #[cfg(not(unix))]
        StdoutToStderr {}
    }
}

impl Default for StdoutToStderr {
    fn default() -> Self {
        Self::new()
    }
}

impl Drop for StdoutToStderr {
    fn drop(&mut self) {
        use std::io::Write;
        let _ = std::io::stdout().flush();
        #[cfg(unix)]
        if let Some(saved) = self.saved {
            // SAFETY: `saved` is the descriptor this guard duplicated from standard output.
            unsafe {
                libc::dup2(saved, 1);
                libc::close(saved);
            }
        }
    }
}

/// "wrote NAMES to DIR" after a command's summary, when it wrote into a directory.
pub fn say_wrote(what: &str, out: Option<&Path>) {
    if let Some(dir) = out {
        println!("wrote {what} to {}", dir.display());
    }
}

/// Write all files into `dir` (created if needed): every file goes to a temporary first, and
/// only when all are written are they renamed into place; on any error every temporary (and
/// any directory created for them) is removed.
pub fn write_all(dir: &Path, files: &[OutputFile]) -> anyhow::Result<()> {
    let dir = staged(dir);
    for f in files {
        refuse_directory(&dir.join(&f.name))?;
    }
    let created = create_output_dir(&dir)?;
    let mut written = Vec::new();
    for f in files {
        let target = dir.join(&f.name);
        written.push((write_temporary(&target, f.contents.as_bytes())?, target));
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
pub fn write_all_to(path: &Path, contents: impl AsRef<[u8]>) -> anyhow::Result<()> {
    let path = staged(path);
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    refuse_directory(&path)?;
    let created = create_output_dir(dir)?;
    let tmp = write_temporary(&path, contents.as_ref())?;
    std::fs::rename(tmp.path(), &path)
        .with_context(|| format!("cannot write {}", path.display()))?;
    tmp.keep();
    created.into_iter().for_each(temporary::Temporary::keep);
    Ok(())
}

/// A CSV file rendered in memory (the files reach disk all together, see [`write_all`]).
pub fn csv_string(
    write: impl FnOnce(&mut csv::Writer<Vec<u8>>) -> csv::Result<()>,
) -> anyhow::Result<String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    write(&mut w)?;
    Ok(String::from_utf8(w.into_inner().context("csv buffer")?)?)
}

/// Numbers written straight into CSV fields, without a `String` per field: [`Fields::number`]
/// as the shortest decimal that reads back as the same f64 (ryu; `NaN`, `inf`, `-inf` as
/// Rust prints them), [`Fields::plain`] as Rust's `{x}` (the same value, never an exponent:
/// for grid columns such as frequencies, whose plain form the files have always had).
#[derive(Default)]
pub struct Fields {
    ryu: ryu::Buffer,
    text: String,
}

impl Fields {
    /// A number field.
    pub fn number<W: Write>(&mut self, w: &mut csv::Writer<W>, x: f64) -> csv::Result<()> {
        w.write_field(self.ryu.format(x))
    }

    /// An optional number field (empty for None).
    pub fn optional<W: Write>(
        &mut self,
        w: &mut csv::Writer<W>,
        x: Option<f64>,
    ) -> csv::Result<()> {
        match x {
            Some(x) => self.number(w, x),
            None => w.write_field(""),
        }
    }

    /// A number field as `{x}`.
    pub fn plain<W: Write>(&mut self, w: &mut csv::Writer<W>, x: f64) -> csv::Result<()> {
        use std::fmt::Write as _;
        self.text.clear();
        write!(self.text, "{x}").expect("writing to a String");
        w.write_field(&self.text)
    }

    /// End the row.
    pub fn end<W: Write>(&mut self, w: &mut csv::Writer<W>) -> csv::Result<()> {
        w.write_record(None::<&[u8]>)
    }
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
        let mut f = Fields::default();
        for m in &modal.modes {
            w.write_field(m.label())?;
            f.number(w, m.frequency_hz)?;
            w.write_field(m.rigid.to_string())?;
            f.optional(w, m.damping_ratio)?;
            f.optional(w, m.damped_frequency_hz)?;
            f.number(w, m.modal_inertia_kg_m2)?;
            f.end(w)?;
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
        let mut f = Fields::default();
        for (i, &x) in modal.node_positions_m.iter().enumerate() {
            f.number(w, x)?;
            w.write_field(modal.node_station[i].as_deref().unwrap_or_default())?;
            for m in &modal.modes {
                f.number(w, m.shape[i])?;
            }
            f.end(w)?;
        }
        Ok(())
    })
}

/// Strain and kinetic energy fractions per mode and element.
pub fn energies_csv(modal: &ModalAnalysis) -> anyhow::Result<String> {
    csv_string(|w| {
        w.write_record(["mode", "frequency_hz", "energy", "element", "fraction"])?;
        let mut f = Fields::default();
        for m in &modal.modes {
            let sets = [
                ("strain", m.strain_energy.as_deref().unwrap_or(&[])),
                ("kinetic", &m.kinetic_energy[..]),
            ];
            for (kind, shares) in sets {
                for s in shares {
                    w.write_field(m.label())?;
                    f.number(w, m.frequency_hz)?;
                    w.write_field(kind)?;
                    w.write_field(&s.name)?;
                    f.number(w, s.fraction)?;
                    f.end(w)?;
                }
            }
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    /// Issue 33 item 5: legends write currents as the report does (three decimals at most).
    #[test]
    fn currents_in_legends_have_the_reports_decimals() {
        assert_eq!(super::current_label(1.0453175), "1.045");
        assert_eq!(super::current_label(0.5), "0.5");
        assert_eq!(super::current_label(0.0), "0");
        assert_eq!(super::current_label(1.5), "1.5");
        assert_eq!(super::current_label(-0.0001), "0");
    }
}
