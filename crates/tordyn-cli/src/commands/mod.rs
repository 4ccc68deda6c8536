//! One module per command.

pub mod check;
pub mod compare;
pub mod damper;
pub mod frf;
pub mod grid;
pub mod modes;
pub mod optimize;
pub mod report;
pub mod simulate;
pub mod startup;
pub mod structure;
pub mod study;
pub mod sweep;
pub mod tune;

use std::path::Path;

use anyhow::Context;
use tordyn_core::Model;

use crate::InputError;

/// Read and validate a model file. Errors carry file, line and column.
pub fn load_model(path: &Path) -> anyhow::Result<Model> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| InputError(format!("cannot read model file {}: {e}", path.display())))
        .context("loading the model")?;
    Ok(tordyn_core::parse_model(
        &text,
        &path.display().to_string(),
    )?)
}
