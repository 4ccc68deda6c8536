//! The shared secret of `tordyn serve` and its clients, from where it is not visible to other
//! users (issue 28 item 8): `--token` shows in `ps` and the shell's history, so a file
//! (`--token-file`, readable by its owner only) or the environment (`TORDYN_TOKEN`) is the
//! way to give it on a shared machine.

use std::path::{Path, PathBuf};

use crate::InputError;

/// The environment variable read when neither `--token` nor `--token-file` is given.
pub const TOKEN_VARIABLE: &str = "TORDYN_TOKEN";

/// Where a command got its token: the option, the file (its first line), or the variable.
pub fn resolve(
    token: Option<&str>,
    token_file: Option<&PathBuf>,
) -> anyhow::Result<Option<Vec<u8>>> {
    if let Some(t) = token {
        return Ok(Some(t.as_bytes().to_vec()));
    }
    if let Some(path) = token_file {
        return from_file(path).map(Some);
    }
    match std::env::var(TOKEN_VARIABLE) {
        Ok(t) if !t.is_empty() => Ok(Some(t.into_bytes())),
        _ => Ok(None),
    }
}

fn from_file(path: &Path) -> anyhow::Result<Vec<u8>> {
    let bytes = std::fs::read(path).map_err(|e| {
        InputError(format!(
            "--token-file {}: cannot read it: {e}",
            path.display()
        ))
    })?;
    let line = bytes.split(|b| *b == b'\n').next().unwrap_or(&[]);
    let line = line.strip_suffix(b"\r").unwrap_or(line);
    if line.is_empty() {
        return Err(InputError(format!(
            "--token-file {}: its first line is empty; allowed: the token on the first line \
             (1 to 255 bytes)",
            path.display()
        ))
        .into());
    }
    Ok(line.to_vec())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_option_then_the_file_then_the_variable() {
        let dir = std::env::temp_dir().join(format!("tordyn-token-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("token");
        std::fs::write(&file, b"s3cret\r\nignored\n").unwrap();
        assert_eq!(
            resolve(Some("a"), Some(&file)).unwrap(),
            Some(b"a".to_vec())
        );
        assert_eq!(
            resolve(None, Some(&file)).unwrap(),
            Some(b"s3cret".to_vec())
        );
        std::fs::write(&file, b"\n").unwrap();
        let e = resolve(None, Some(&file)).unwrap_err().to_string();
        assert!(e.contains("first line is empty"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
