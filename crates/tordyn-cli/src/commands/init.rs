//! `tordyn init FILE [--example NAME]`: write a commented starting model (three disks, one MR damper, an ideal
//! drive, a harmonic load: `examples/three-disk.toml`), the first step of docs/tutorial.md.

use std::io::Write;
use std::path::PathBuf;

use clap::Args;

use crate::InputError;

/// The starting model, every section commented.
pub const TEMPLATE: &str = include_str!("../../templates/three-disk.toml");

/// The shipped example trains (docs/gallery.md), so that the tutorial and the docs run from
/// any directory, not only from a clone of the repository.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Example {
    /// Three disks, one MR damper, an ideal drive: the tutorial's model (examples/three-disk.toml).
    ThreeDisk,
    /// The paper's laboratory rig, two MR dampers and two induction machines (examples/lab-rig.toml).
    LabRig,
    /// A pump with its 1 MW induction motor (examples/pump-train.toml).
    PumpTrain,
    /// The IEEE First Benchmark turbine-generator in SI units (examples/ieee-first-benchmark.toml).
    IeeeFirstBenchmark,
    /// A ship's propulsion line (examples/ship-propulsion.toml).
    ShipPropulsion,
    /// A compressor train (examples/compressor-train.toml).
    CompressorTrain,
    /// A genset with a rubber coupling (examples/genset-rubber-coupling.toml).
    GensetRubberCoupling,
    /// A drill string, first mode below 1 Hz (examples/drill-string.toml).
    DrillString,
    /// A lightly damped steel line shaft (examples/steel-line-shaft.toml).
    SteelLineShaft,
    /// A micro torsion rig (examples/micro-torsion-rig.toml).
    MicroTorsionRig,
    /// Den Hartog's damped absorber as a train (examples/den-hartog.toml).
    DenHartog,
}

impl Example {
    /// The example's model file, as shipped in examples/.
    fn text(self) -> &'static str {
        match self {
            Example::ThreeDisk => TEMPLATE,
            Example::LabRig => include_str!("../../../../examples/lab-rig.toml"),
            Example::PumpTrain => include_str!("../../../../examples/pump-train.toml"),
            Example::IeeeFirstBenchmark => {
                include_str!("../../../../examples/ieee-first-benchmark.toml")
            }
            Example::ShipPropulsion => include_str!("../../../../examples/ship-propulsion.toml"),
            Example::CompressorTrain => include_str!("../../../../examples/compressor-train.toml"),
            Example::GensetRubberCoupling => {
                include_str!("../../../../examples/genset-rubber-coupling.toml")
            }
            Example::DrillString => include_str!("../../../../examples/drill-string.toml"),
            Example::SteelLineShaft => include_str!("../../../../examples/steel-line-shaft.toml"),
            Example::MicroTorsionRig => {
                include_str!("../../../../examples/micro-torsion-rig.toml")
            }
            Example::DenHartog => include_str!("../../../../examples/den-hartog.toml"),
        }
    }
}

#[derive(Args)]
pub struct InitArgs {
    /// The model file to write (TOML); refused if it exists.
    pub file: PathBuf,
    /// Which shipped train to start from.
    #[arg(long, value_enum, default_value_t = Example::ThreeDisk)]
    pub example: Example,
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
    file.write_all(args.example.text().as_bytes())
        .and_then(|()| file.flush())
        .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", args.file.display()))?;
    match args.example {
        Example::ThreeDisk => println!(
            "wrote {}: three disks, one MR damper, an ideal drive; next: tordyn check {0}",
            args.file.display()
        ),
        e => println!(
            "wrote {}: the shipped example {}; next: tordyn check {0}",
            args.file.display(),
            clap::ValueEnum::to_possible_value(&e)
                .map_or(String::new(), |v| v.get_name().to_string())
        ),
    }
    Ok(())
}
