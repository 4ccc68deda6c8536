//! `tordyn init FILE`: write a commented starting model (three disks, one MR damper, an ideal
//! drive, a harmonic load: `examples/three-disk.toml`), the first step of docs/tutorial.md.

use std::io::Write;
use std::path::PathBuf;

use clap::Args;

use crate::InputError;

/// The starting model, every section commented.
pub const TEMPLATE: &str = include_str!("../../templates/three-disk.toml");

#[derive(Args)]
pub struct InitArgs {
    /// The model file to write (TOML); refused if it exists.
    pub file: PathBuf,
}

pub fn run(args: &InitArgs) -> anyhow::Result<()> {
    // create_new: an existing file (a user's model) is never overwritten.
    let mut file = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&args.file)
        .map_err(|e| {
            InputError(if e.kind() == std::io::ErrorKind::AlreadyExists {
                format!(
                    "{} exists: tordyn init writes only a new file (choose another name)",
                    args.file.display()
                )
            } else {
                format!("cannot create {}: {e}", args.file.display())
            })
        })?;
    file.write_all(TEMPLATE.as_bytes())
        .and_then(|()| file.flush())
        .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", args.file.display()))?;
    println!(
        "wrote {}: three disks, one MR damper, an ideal drive; next: tordyn check {0}",
        args.file.display()
    );
    Ok(())
}
