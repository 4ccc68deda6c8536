//! One module per command.

pub mod band;
pub mod bench;
pub mod bench_serve;
pub mod campbell;
pub mod check;
pub mod compare;
pub mod control;
pub mod damper;
pub mod export;
pub mod frf;
pub mod grid;
pub mod init;
pub mod log;
pub mod modes;
pub mod optimize;
pub mod per_frequency;
pub mod remote;
pub mod report;
pub mod serve;
pub mod simulate;
pub mod startup;
pub mod structure;
pub mod study;
pub mod sweep;
pub mod token;
pub mod tune;
pub mod values;

use std::path::Path;

use anyhow::Context;
use tordyn_core::Model;

use crate::InputError;

/// Read and validate a model file. Errors carry file, line and column.
pub fn load_model(path: &Path) -> anyhow::Result<Model> {
    let bytes = std::fs::read(path)
        .map_err(|e| InputError(format!("cannot read model file {}: {e}", path.display())))
        .context("loading the model")?;
    Ok(tordyn_core::model::parse_model_bytes(
        &bytes,
        &path.display().to_string(),
    )?)
}

/// A modal-analysis failure for the user: a request beyond the work limits is an input error
/// (exit 2, with the numbers), anything else a numerical failure (exit 1).
pub fn modal_error(e: tordyn_core::modal::ModalError) -> anyhow::Error {
    use tordyn_core::modal::{exact::ExactError, ModalError};
    match e {
        ModalError::Exact(ExactError::TooLarge(limit)) => InputError(limit.to_string()).into(),
        e => anyhow::Error::new(e).context("modal analysis failed"),
    }
}
