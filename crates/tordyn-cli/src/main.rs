//! `tordyn`: command-line torsional-vibration analysis of drive trains with MR dampers.
//!
//! The binary turns commands into `tordyn_core` calls and results into files. Exit codes:
//! 0 success, 1 numerical or I/O failure, 2 bad input (model file or arguments), 3 the link to
//! a remote controller was lost during a run (its files are written: the run went on from
//! there on the safe current; docs/protocol.md).

mod commands;
mod output;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};

/// Torsional-vibration analysis and semi-active control of drive trains with MR dampers.
#[derive(Parser)]
#[command(
    name = "tordyn",
    version,
    about,
    long_about = None,
    after_help = "Conventions: the model file (TOML, SI units; docs/model-format.md) is the first \
argument of every command that reads one. Every default (band, frequency grid, currents, \
durations, steps) follows the model: its modes, its dampers' current range, its loads; a \
command's help says how. A `--strategy` or `--scenario` not given is the control file's \
first. `--json` prints a command's JSON result to standard output (`--out` is then optional, \
except for the study, whose report is its directory). \
Exit codes: 0 done, 1 numerical failure (reported, nothing written), 2 bad input (file:line:column \
for a model or control file), 3 the link to a controller was lost."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Write a commented starting model (three disks, one MR damper) to FILE.
    Init(commands::init::InitArgs),
    /// Validate a model file and summarize it (stations, elements, sensors, total inertia).
    Check {
        /// Model file (TOML).
        model: PathBuf,
        /// Print the summary (with the machine figures and any warnings) as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Natural frequencies, mode shapes, modal energies and damping ratios.
    Modes(commands::modes::ModesArgs),
    /// Hybrid (exact) against FEM natural frequencies, with the FEM error against mesh density.
    Compare(commands::compare::CompareArgs),
    /// MR damper characteristics M_F(i), d(i) and torque against slip speed (paper Figs. 4-5).
    Damper(commands::damper::DamperArgs),
    /// Frequency response over frequency and damper coefficient (paper Fig. 7).
    Frf(commands::frf::FrfArgs),
    /// The open-loop optimum damper coefficient and current, eq. (5.1), and the root locus.
    Optimize(commands::optimize::OptimizeArgs),
    /// Time histories of the nonlinear train with stick-slip MR dampers (paper Figs. 8-9).
    Simulate(commands::simulate::SimulateArgs),
    /// Closed-loop semi-active control: every strategy of a control file in every scenario
    /// (docs/control-file.md).
    Control(commands::control::ControlArgs),
    /// The linearized train as a state space (A, B, C, D) in .npz, .mat or .json.
    Export(commands::export::ExportArgs),
    /// Amplitude characteristics over load frequency for several currents (paper Figs. 10-11).
    Sweep(commands::sweep::SweepArgs),
    /// Interference (Campbell) diagram: natural frequencies against running speed (rpm) with
    /// shaft-order and electrical excitation lines, crossings and the API 684 margin.
    Campbell(commands::campbell::CampbellArgs),
    /// Tune stiffnesses (and optionally inertias) to measured natural frequencies.
    Tune(commands::tune::TuneArgs),
    /// The paper's whole semi-active design study with an HTML report (index.html).
    Study(commands::study::StudyArgs),
    /// The rig's measurement-control system: a controller running a control file's strategy
    /// over TCP (docs/protocol.md).
    Serve(commands::serve::ServeArgs),
    /// Summarize and plot a `tordyn serve --log` file (torques, currents, latency).
    Log(commands::log::LogArgs),
    /// Time one library computation in process (median of N runs) and print JSON with the
    /// results, for comparisons with other programs (docs/benchmarks.md).
    Bench(commands::bench::BenchArgs),
}

/// Damper-ring state for the undamped problem.
#[derive(Clone, Copy, Debug, ValueEnum, Default)]
pub enum Rings {
    /// Rings coupled only through the fluid: not part of the undamped problem.
    #[default]
    Free,
    /// Rings stuck to their stations: ring inertia added (lock-up).
    Locked,
}

impl Rings {
    /// The library's ring state.
    pub fn core(self) -> tordyn_core::assembly::RingState {
        match self {
            Rings::Free => tordyn_core::assembly::RingState::Free,
            Rings::Locked => tordyn_core::assembly::RingState::Locked,
        }
    }
}

/// Structural model of the train.
#[derive(Clone, Copy, Debug, ValueEnum, Default)]
pub enum Structure {
    /// Finite elements (paper eq. 3.5), mesh from the model file.
    Fem,
    /// Continuous macro-elements with exact eigenfunctions (paper eqs. 3.1-3.3): the default of
    /// every command that can evaluate it.
    #[default]
    Hybrid,
}

impl Structure {
    /// The library's name for it.
    pub fn core(self) -> tordyn_core::modal::StructuralModel {
        match self {
            Structure::Fem => tordyn_core::modal::StructuralModel::Fem,
            Structure::Hybrid => tordyn_core::modal::StructuralModel::Hybrid,
        }
    }
}

/// An error caused by the user's input: exit code 2.
#[derive(Debug)]
pub struct InputError(pub String);

impl std::fmt::Display for InputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for InputError {}

/// The link to a remote controller was lost during a run: exit code 3.
#[derive(Debug)]
pub struct LinkLost(pub String);

impl std::fmt::Display for LinkLost {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for LinkLost {}

fn main() -> ExitCode {
    // `tordyn ... | head` closes the pipe early: end quietly as other Unix tools do, instead of
    // panicking in println!.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    // Before any other thread: Ctrl-C removes this run's temporaries instead of leaving them.
    output::temporary::install_interrupt_cleanup();
    tordyn_core::numeric::use_sequential_dense_kernels();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Init(args) => commands::init::run(&args),
        Command::Check { model, json } => commands::check::run(&model, json),
        Command::Modes(args) => commands::modes::run(&args),
        Command::Compare(args) => commands::compare::run(&args),
        Command::Tune(args) => commands::tune::run(&args),
        Command::Damper(args) => commands::damper::run(&args),
        Command::Frf(args) => commands::frf::run(&args),
        Command::Optimize(args) => commands::optimize::run(&args),
        Command::Simulate(args) => commands::simulate::run(&args),
        Command::Sweep(args) => commands::sweep::run(&args),
        Command::Export(args) => commands::export::run(&args),
        Command::Control(args) => commands::control::run(&args),
        Command::Study(args) => commands::study::run(&args),
        Command::Campbell(args) => commands::campbell::run(&args),
        Command::Bench(args) => commands::bench::run(&args),
        Command::Serve(args) => commands::serve::run(&args),
        Command::Log(args) => commands::log::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let input = e.downcast_ref::<tordyn_core::ModelError>().is_some()
                || e.downcast_ref::<InputError>().is_some();
            eprintln!("error: {e:#}");
            if e.downcast_ref::<LinkLost>().is_some() {
                return ExitCode::from(3);
            }
            ExitCode::from(if input { 2 } else { 1 })
        }
    }
}
