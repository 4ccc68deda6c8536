//! Result files: CSV and JSON renderers, SVG plots, and all-or-nothing writing.

pub mod plot;

use std::path::Path;

use anyhow::Context;
use tordyn_core::modal::ModalAnalysis;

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

/// Write all files into `dir` (created if needed): each goes to a temporary name first and is
/// renamed into place, so an interrupted or failed run leaves no partial file.
pub fn write_all(dir: &Path, files: &[OutputFile]) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create output directory {}", dir.display()))?;
    let mut temporary = Vec::new();
    for f in files {
        let tmp = dir.join(format!(".{}.partial", f.name));
        std::fs::write(&tmp, &f.contents)
            .with_context(|| format!("cannot write {}", tmp.display()))?;
        temporary.push((tmp, dir.join(f.name)));
    }
    for (tmp, target) in temporary {
        std::fs::rename(&tmp, &target)
            .with_context(|| format!("cannot write {}", target.display()))?;
    }
    Ok(())
}

/// Write one file atomically (temporary name, then rename).
pub fn write_all_to(path: &Path, contents: &str) -> anyhow::Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .context("output path has no file name")?
        .to_string_lossy();
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let tmp = dir.join(format!(".{name}.partial"));
    std::fs::write(&tmp, contents).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))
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
            "index",
            "frequency_hz",
            "rigid",
            "damping_ratio",
            "damped_frequency_hz",
            "modal_inertia_kg_m2",
        ])?;
        for m in &modal.modes {
            w.write_record([
                m.index.to_string(),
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
        header.extend(modal.modes.iter().map(|m| format!("mode_{}_rad", m.index)));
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
                        m.index.to_string(),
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
