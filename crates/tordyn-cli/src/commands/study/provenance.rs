//! Where a study's results come from: the tool version, the command line, the input files with
//! their SHA-256, and the date (the report's first screen and `study.json`).

use std::path::Path;

use serde::Serialize;
use sha2::{Digest, Sha256};

/// One input file of the study.
#[derive(Debug, Clone, Serialize)]
pub struct InputFile {
    /// What the file is: `model`, `study settings` or `control`.
    pub role: &'static str,
    /// The path as given (or as found beside the model).
    pub path: String,
    /// SHA-256 of the file's bytes, lower-case hex.
    pub sha256: String,
}

/// The provenance block.
#[derive(Debug, Clone, Serialize)]
pub struct Provenance {
    /// `tordyn` and its version.
    pub tool: String,
    /// The command line, each argument shell-quoted where needed.
    pub command_line: String,
    /// The inputs, model first.
    pub inputs: Vec<InputFile>,
    /// UTC date and time the study started, ISO 8601 (`SOURCE_DATE_EPOCH` when set, for
    /// reproducible reports).
    pub date_utc: String,
}

/// SHA-256 of `bytes`, lower-case hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// One input file with its hash.
pub fn input(role: &'static str, path: &Path) -> anyhow::Result<InputFile> {
    let bytes = std::fs::read(path)
        .map_err(|e| crate::InputError(format!("cannot read {}: {e}", path.display())))?;
    Ok(InputFile {
        role,
        path: path.display().to_string(),
        sha256: sha256_hex(&bytes),
    })
}

/// An argument as a POSIX shell would need it to read back the same.
fn quoted(arg: &str) -> String {
    let plain = !arg.is_empty()
        && arg
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./:=,+@%".contains(c));
    if plain {
        arg.to_string()
    } else {
        format!("'{}'", arg.replace('\'', r"'\''"))
    }
}

/// The process's command line, the program shown as `tordyn`.
pub fn command_line() -> String {
    let mut args: Vec<String> = std::env::args().skip(1).map(|a| quoted(&a)).collect();
    args.insert(0, "tordyn".into());
    args.join(" ")
}

/// The civil date of a day count since 1970-01-01 (Hinnant's `civil_from_days`, proleptic
/// Gregorian): hand-written so that one date needs no date-time crate.
fn civil_from_days(days: i64) -> (i64, u32, u32) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let month = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let year = yoe + era * 400 + i64::from(month <= 2);
    (year, month, day)
}

/// Seconds since the Unix epoch as ISO 8601 UTC, `YYYY-MM-DDTHH:MM:SSZ`.
pub fn iso_utc(seconds: i64) -> String {
    let (days, secs) = (seconds.div_euclid(86_400), seconds.rem_euclid(86_400));
    let (y, m, d) = civil_from_days(days);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        secs / 3600,
        secs / 60 % 60,
        secs % 60
    )
}

/// Now (or `SOURCE_DATE_EPOCH`), ISO 8601 UTC.
pub fn now_utc() -> String {
    let fixed = std::env::var("SOURCE_DATE_EPOCH")
        .ok()
        .and_then(|s| s.trim().parse::<i64>().ok());
    let seconds = fixed.unwrap_or_else(|| {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs() as i64)
    });
    iso_utc(seconds)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sha256_of_the_standard_test_vectors() {
        // FIPS 180-2 examples.
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        assert_eq!(
            sha256_hex(b""),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
        );
    }

    #[test]
    fn dates_across_leap_years_and_centuries() {
        assert_eq!(iso_utc(0), "1970-01-01T00:00:00Z");
        // 2000-02-29 12:34:56 (a leap day in a century year divisible by 400).
        assert_eq!(iso_utc(951_827_696), "2000-02-29T12:34:56Z");
        // 2100-03-01: 2100 is no leap year.
        assert_eq!(iso_utc(4_107_542_400), "2100-03-01T00:00:00Z");
        assert_eq!(iso_utc(-1), "1969-12-31T23:59:59Z");
    }

    #[test]
    fn arguments_are_quoted_only_where_a_shell_needs_it() {
        assert_eq!(quoted("examples/lab-rig.toml"), "examples/lab-rig.toml");
        assert_eq!(quoted("my model.toml"), "'my model.toml'");
        assert_eq!(quoted("it's"), r"'it'\''s'");
        assert_eq!(quoted(""), "''");
    }
}
