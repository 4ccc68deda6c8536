//! `tordyn export MODEL --state-space --format npz|mat|json --out FILE`: the linearized train
//! as (A, B, C, D) with named inputs and outputs for control design in other tools
//! (tordyn_core::control::state_space::linearized_train; docs in output/state_space.rs).

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use tordyn_core::control::state_space::{linearized_train, ExportStructure, Linearization};

use super::frf::damping_at;
use super::load_model;
use crate::output::{self, state_space as files};
use crate::{InputError, Rings};

/// File format of the export.
#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum Format {
    /// numpy's zip of .npy arrays (`numpy.load`).
    Npz,
    /// MATLAB level 5 (`load` in MATLAB or Octave, `scipy.io.loadmat`).
    Mat,
    /// JSON, matrices as arrays of rows.
    Json,
}

/// Structural model of the exported system.
#[derive(Clone, Copy, Debug, ValueEnum, Default, PartialEq, Eq)]
pub enum ExportModel {
    /// Finite elements (eq. 3.5), every free node of the mesh.
    #[default]
    Fem,
    /// The hybrid modal model (eq. 3.4) with --modes modes, plain truncation (with
    /// --static-correction: the truncated modes' residual flexibility in D and C).
    Modal,
}

#[derive(Args)]
pub struct ExportArgs {
    /// Model file (TOML).
    pub model: PathBuf,
    /// Export the linearized state space (the only export so far; required).
    #[arg(long)]
    pub state_space: bool,
    /// File format [default: from the --out extension].
    #[arg(long, value_enum)]
    pub format: Option<Format>,
    /// Output file; an existing file is replaced only when tordyn export wrote it (optional
    /// with --json).
    #[arg(long, value_name = "FILE", required_unless_present = "json")]
    pub out: Option<PathBuf>,
    /// Print the state space as JSON (the json format) to standard output instead of the
    /// summary.
    #[arg(long)]
    pub json: bool,
    /// Structural model.
    #[arg(long = "model", value_enum, default_value_t = ExportModel::Fem)]
    pub structure: ExportModel,
    /// Modes of the modal model, rigid included.
    #[arg(long, default_value_t = 12, value_parser = clap::value_parser!(u16).range(1..=1000))]
    pub modes: u16,
    /// With --model modal: add the truncated modes' static (residual-flexibility) share to
    /// the torque and angle outputs (D and C terms, no new states; inertia relief on a free
    /// train). Speeds and slips stay uncorrected (their residual `i omega R` is improper).
    #[arg(long)]
    pub static_correction: bool,
    /// Damper rings free (ring speeds are states) or locked (FEM only).
    #[arg(long, value_enum, default_value_t = Rings::Free)]
    pub rings: Rings,
    /// Damper coefficients, N m s/rad: one for every damper or one per damper (default: d at
    /// 0 A).
    #[arg(long, value_delimiter = ',', value_parser = super::values::damping_nms_per_rad)]
    pub d: Vec<f64>,
    /// Stations with a torque input (repeatable; default: every station).
    #[arg(long, value_name = "STATION")]
    pub input: Vec<String>,
}

/// The format `--format` names, else the one of the file's extension.
fn format_of(args: &ExportArgs, out: &std::path::Path) -> Result<Format, InputError> {
    if let Some(f) = args.format {
        return Ok(f);
    }
    match out.extension().and_then(|e| e.to_str()) {
        Some("npz") => Ok(Format::Npz),
        Some("mat") => Ok(Format::Mat),
        Some("json") => Ok(Format::Json),
        other => Err(InputError(format!(
            "--out {}: cannot tell the format from {}; give --format npz, mat or json",
            out.display(),
            other.map_or("a name without an extension".to_string(), |e| format!(
                "the extension `.{e}`"
            ))
        ))),
    }
}

pub fn run(args: &ExportArgs) -> anyhow::Result<()> {
    if !args.state_space {
        return Err(InputError("nothing to export: give --state-space".into()).into());
    }
    if args.static_correction && args.structure != ExportModel::Modal {
        return Err(InputError(
            "--static-correction corrects a modal truncation: give --model modal (the FEM \
             export keeps every node)"
                .into(),
        )
        .into());
    }
    let format = match &args.out {
        Some(out) => {
            refuse_foreign_file(out)?;
            Some(format_of(args, out)?)
        }
        None => None,
    };
    let model = load_model(&args.model)?;
    let dampers = model.dampers.len();
    let damper_d = match args.d.as_slice() {
        [] => damping_at(&model, 0.0)
            .ok_or_else(|| InputError("a characteristic does not cover 0 A: give --d".into()))?,
        [d] => vec![*d; dampers],
        many if many.len() == dampers => many.to_vec(),
        many => {
            return Err(InputError(format!(
                "--d: {} values for {dampers} dampers; give one value or one per damper",
                many.len()
            ))
            .into())
        }
    };
    let input_stations = if args.input.is_empty() {
        model.stations.iter().map(|s| s.name.clone()).collect()
    } else {
        args.input.clone()
    };
    let structure = match args.structure {
        ExportModel::Fem => ExportStructure::Fem,
        ExportModel::Modal => ExportStructure::Modal {
            modes: usize::from(args.modes),
            static_correction: args.static_correction,
        },
    };
    let rings = args.rings.core();
    let ss = linearized_train(
        &model,
        &Linearization {
            structure,
            rings,
            damper_d: damper_d.clone(),
            input_stations,
        },
    )
    .map_err(|e| InputError(e.to_string()))?;
    let finite =
        |m: &faer::Mat<f64>| (0..m.nrows()).all(|i| (0..m.ncols()).all(|j| m[(i, j)].is_finite()));
    if !(finite(&ss.a) && finite(&ss.b) && finite(&ss.c)) {
        anyhow::bail!("the state space is not finite: numerical failure, nothing written");
    }
    let about = files::Description {
        model: &model.name,
        structural_model: match (args.structure, args.static_correction) {
            (ExportModel::Fem, _) => "fem",
            (ExportModel::Modal, false) => "modal",
            (ExportModel::Modal, true) => "modal+static-correction",
        },
        rings: rings.as_str(),
        damper_d_nms_per_rad: &damper_d,
    };
    if let (Some(out), Some(format)) = (&args.out, format) {
        let bytes = match format {
            Format::Npz => files::npz(&ss, &about)?,
            Format::Mat => files::mat(&ss, &about)?,
            Format::Json => files::json(&ss, &about)?,
        };
        output::write_all_to(out, bytes)?;
    }
    if args.json {
        let text = files::json(&ss, &about)?;
        println!("{}", String::from_utf8_lossy(&text).trim_end());
        return Ok(());
    }
    let Some(out) = &args.out else {
        return Ok(());
    };
    println!(
        "wrote {}: {} states, {} inputs, {} outputs ({}, rings {})",
        out.display(),
        ss.order(),
        ss.inputs.len(),
        ss.outputs.len(),
        about.structural_model,
        about.rings
    );
    Ok(())
}

/// An existing --out that tordyn export did not write is the user's: refused (exit 2).
fn refuse_foreign_file(out: &std::path::Path) -> anyhow::Result<()> {
    if out.is_dir() {
        return Err(InputError(format!("--out {} is a directory", out.display())).into());
    }
    match std::fs::read(out) {
        Ok(bytes) if files::written_by_tordyn(&bytes) => Ok(()),
        Ok(_) => Err(InputError(format!(
            "--out {} exists and was not written by tordyn export: not replaced; move it or \
             choose another --out",
            out.display()
        ))
        .into()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(InputError(format!("cannot read --out {}: {e}", out.display())).into()),
    }
}
