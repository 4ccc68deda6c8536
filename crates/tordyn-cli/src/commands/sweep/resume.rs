//! The sweep's resume file `DIR/sweep.partial.jsonl`: a header line naming the sweep it
//! belongs to, then one finished point per line (JSON, written as each point finishes).
//!
//! The header records the tool version, an FNV-1a hash of the model file's bytes and every
//! setting that changes a point's numbers (structural model, load, friction, drive, currents,
//! band, steady-state settings). A file whose header differs, or that holds a malformed or
//! duplicated point, is refused with its line number and left alone: it may be a different
//! sweep's work. A last line without its newline is what an interruption cuts: it is dropped
//! and its point recomputed. The floats are written shortest-round-trip (serde_json/ryu) and
//! read back exactly (serde_json's `float_roundtrip`), so a resumed sweep's files are
//! bit-identical to an uninterrupted one's.

use std::io::{Seek, Write};
use std::path::Path;

use serde_json::Value;
use tordyn_core::integration::steady::{SteadyPoint, SteadySettings};

use crate::InputError;

/// Name of the resume file inside the sweep's output directory.
pub const FILE: &str = "sweep.partial.jsonl";

/// Format tag of the header line, bumped when the format or the points' computation changes (3:
/// the harmonic start in the steps' own periodic solution and steps per period no longer a power
/// of two; a file of format 2 would mix two computations in one sweep).
const FORMAT: u64 = 3;

/// 64-bit FNV-1a of `bytes`. Hand-written because the value is stored in a file and compared
/// by later runs, possibly of another build: std's `DefaultHasher` is explicitly not stable
/// across Rust releases. FNV-1a is not cryptographic; it only has to notice an edited model.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        hash ^= u64::from(b);
        hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
    }
    hash
}

/// What identifies one sweep: the header line of its resume file.
pub struct SweepKey<'a> {
    pub model_bytes: &'a [u8],
    pub structural_model: &'a str,
    pub load_station: &'a str,
    pub settings: &'a SteadySettings,
    pub currents_a: &'a [f64],
    /// Band start, end and step, Hz.
    pub band_hz: [f64; 3],
}

/// The header line for `key` (a JSON object; compared key by key on resume).
pub fn header(key: &SweepKey) -> Value {
    let s = key.settings;
    serde_json::json!({
        "tordyn_sweep_resume": FORMAT,
        "version": env!("CARGO_PKG_VERSION"),
        "model_fnv1a64": format!("{:016x}", fnv1a64(key.model_bytes)),
        "structural_model": key.structural_model,
        "load_station": key.load_station,
        "amplitude_nm": s.load.1,
        "friction": s.friction,
        "drive": s.drive,
        "currents_a": key.currents_a,
        "band_hz": key.band_hz,
        "resolve_hz": s.resolve_hz,
        "min_steps_per_period": s.min_steps_per_period,
        "tolerance": s.tolerance,
        "analysis_periods": s.analysis_periods,
        "max_duration_s": s.max_duration_s,
    })
}

/// What an existing resume file allows.
pub enum Resume {
    /// No usable file (none, or only a header cut by an interruption): start afresh.
    Fresh,
    /// Finished points, and the length of the file's complete lines (a cut last line beyond it
    /// is dropped before appending).
    Continue {
        points: Vec<SteadyPoint>,
        complete_len: u64,
    },
}

fn refuse(path: &Path, line: usize, what: String) -> anyhow::Error {
    InputError(format!(
        "{}:{line}: {what}; delete the file to start the sweep afresh, or choose another --out",
        path.display()
    ))
    .into()
}

/// Read the resume file at `path` for a sweep with header `expected` over `grid`
/// (current A, frequency Hz) with the model's `sensors`. Refused (exit 2) when it belongs to
/// another sweep or holds a malformed or duplicated point.
pub fn read(
    path: &Path,
    expected: &Value,
    grid: &[(f64, f64)],
    sensors: &[String],
) -> anyhow::Result<Resume> {
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Resume::Fresh),
        Err(e) => return Err(InputError(format!("cannot read {}: {e}", path.display())).into()),
    };
    // Complete lines end in '\n'; what follows the last one was cut by an interruption.
    let complete_len = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |p| p + 1);
    let mut lines = bytes[..complete_len].split(|&b| b == b'\n');
    let expected_line = expected.to_string();
    let Some(first) = lines.next().filter(|_| complete_len > 0) else {
        // Not even the header is complete: ours if it is the start of our header.
        if expected_line.as_bytes().starts_with(&bytes) {
            return Ok(Resume::Fresh);
        }
        return Err(refuse(
            path,
            1,
            "not a tordyn sweep resume file (no complete header line)".into(),
        ));
    };
    check_header(path, first, expected)?;
    let mut points: Vec<SteadyPoint> = Vec::new();
    let mut seen: Vec<Option<usize>> = vec![None; grid.len()];
    // `split` yields an empty piece after the final '\n': not a line.
    let body: Vec<&[u8]> = lines.collect();
    let body = &body[..body.len().saturating_sub(1)];
    for (k, raw) in body.iter().enumerate() {
        let n = k + 2;
        let text = std::str::from_utf8(raw)
            .map_err(|e| refuse(path, n, format!("not valid UTF-8 ({e})")))?;
        let p: SteadyPoint = serde_json::from_str(text)
            .map_err(|e| refuse(path, n, format!("not a sweep point: {e}")))?;
        let Some(slot) = grid
            .iter()
            .position(|&(i, f)| i == p.current_a && f == p.frequency_hz)
        else {
            return Err(refuse(
                path,
                n,
                format!(
                    "the point at {} A, {} Hz is not on this sweep's grid",
                    p.current_a, p.frequency_hz
                ),
            ));
        };
        if let Some(m) = seen[slot] {
            return Err(refuse(
                path,
                n,
                format!(
                    "the point at {} A, {} Hz is a duplicate of line {m}",
                    p.current_a, p.frequency_hz
                ),
            ));
        }
        seen[slot] = Some(n);
        let names: Vec<&str> = p.amplitudes.iter().map(|a| a.sensor.as_str()).collect();
        if names != sensors {
            return Err(refuse(
                path,
                n,
                format!(
                    "the point has amplitudes for [{}], the model's sensors are [{}]",
                    names.join(", "),
                    sensors.join(", ")
                ),
            ));
        }
        let finite = p
            .amplitudes
            .iter()
            .chain(&p.drive_torques)
            .all(|a| a.fft.is_finite() && a.half_peak_to_peak.is_finite());
        if !finite {
            return Err(refuse(
                path,
                n,
                "the point has a non-finite amplitude".into(),
            ));
        }
        let drives = |q: &SteadyPoint| -> Vec<String> {
            q.drive_torques.iter().map(|a| a.sensor.clone()).collect()
        };
        if let Some(first) = points.first().filter(|q| drives(q) != drives(&p)) {
            return Err(refuse(
                path,
                n,
                format!(
                    "the point has drive torques for [{}], the first point for [{}]",
                    drives(&p).join(", "),
                    drives(first).join(", ")
                ),
            ));
        }
        points.push(p);
    }
    Ok(Resume::Continue {
        points,
        complete_len: complete_len as u64,
    })
}

/// The header line must be ours and equal to `expected`, key by key (the first difference is
/// named).
fn check_header(path: &Path, line: &[u8], expected: &Value) -> anyhow::Result<()> {
    let found: Option<serde_json::Map<String, Value>> = std::str::from_utf8(line)
        .ok()
        .and_then(|t| serde_json::from_str(t).ok())
        .filter(|m: &serde_json::Map<String, Value>| m.contains_key("tordyn_sweep_resume"));
    let Some(found) = found else {
        return Err(refuse(
            path,
            1,
            "not a resume header of this tordyn version (an older format or another file)".into(),
        ));
    };
    let expected = expected.as_object().expect("the header is an object");
    for (key, want) in expected {
        let have = found.get(key).unwrap_or(&Value::Null);
        if have != want {
            let what = if key == "model_fnv1a64" {
                "the model file changed since the interrupted sweep".to_string()
            } else {
                format!("it was written for {key} = {have}, this sweep has {want}")
            };
            return Err(refuse(
                path,
                1,
                format!("a different sweep's resume file: {what}"),
            ));
        }
    }
    if let Some(extra) = found.keys().find(|k| !expected.contains_key(*k)) {
        return Err(refuse(
            path,
            1,
            format!("a different sweep's resume file: unknown setting `{extra}`"),
        ));
    }
    Ok(())
}

/// Open the resume file for appending: a new file with `header`, or the existing one cut back
/// to its complete lines.
pub fn open(path: &Path, header: &Value, resume: &Resume) -> std::io::Result<std::fs::File> {
    match resume {
        Resume::Fresh => {
            let mut f = std::fs::File::create(path)?;
            f.write_all(format!("{header}\n").as_bytes())?;
            Ok(f)
        }
        Resume::Continue { complete_len, .. } => {
            let mut f = std::fs::OpenOptions::new().write(true).open(path)?;
            f.set_len(*complete_len)?;
            f.seek(std::io::SeekFrom::End(0))?;
            Ok(f)
        }
    }
}

/// Removes the resume file when dropped: after a complete sweep (its points are in the
/// results) and after any failure (a numerical failure at a point fails again on a rerun, so
/// its neighbours are not worth a resume). An interrupt exits without running destructors and
/// so keeps the file for the rerun to resume.
pub struct RemoveWhenDone<'a>(pub &'a Path);

impl Drop for RemoveWhenDone<'_> {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(self.0);
    }
}

#[cfg(test)]
mod tests {
    use super::fnv1a64;

    #[test]
    fn fnv1a64_matches_the_published_test_vectors() {
        // Reference values of the FNV specification (draft-eastlake-fnv, test vectors).
        assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x8594_4171_f739_67e8);
    }
}
