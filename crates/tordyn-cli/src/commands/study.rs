//! `tordyn study MODEL --out DIR`: the paper's whole method in one command. check -> modes
//! (free and locked rings, hybrid and FEM) -> hybrid/FEM comparison -> damper characteristics
//! -> FRF surface -> optimum current (eq. 5.1) -> time histories at resonance for 0 A, 0.5 A and
//! the optimum -> amplitude characteristics with the motors -> a direct-on-line start-up ->
//! a self-contained `index.html` (see `report`). The output directory holds only files the
//! study wrote and lists them in a manifest (see [`outdir`]).

pub mod closed_loop;
mod outdir;
mod settings;

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Args, Parser};
use serde::Deserialize;

use super::load_model;
use tordyn_core::Model;

#[derive(Args)]
pub struct StudyArgs {
    /// Model file (TOML).
    pub model: PathBuf,
    /// Study settings (TOML: band_hz, frequency_step_hz, currents_a, sensors,
    /// load_amplitude_nm); the defaults reproduce the paper.
    #[arg(long, value_name = "FILE")]
    pub study: Option<PathBuf>,
    /// Output directory: one subdirectory per step and index.html.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// The study's settings; every key optional.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StudySettings {
    /// Frequency band of the FRF optimum and the amplitude characteristics, Hz.
    pub band_hz: [f64; 2],
    /// Load-frequency step of the amplitude characteristics, Hz.
    pub frequency_step_hz: f64,
    /// Currents of the amplitude characteristics, A.
    pub currents_a: Vec<f64>,
    /// Sensors the optimum minimizes (empty: the first torque sensor).
    pub sensors: Vec<String>,
    /// Harmonic load amplitude, N m (default: the model's load, 0.25 x nominal on the lab rig).
    pub load_amplitude_nm: Option<f64>,
}

impl Default for StudySettings {
    fn default() -> Self {
        StudySettings {
            band_hz: [0.5, 150.5],
            frequency_step_hz: 0.5,
            currents_a: vec![0.0, 0.5, 1.0, 1.5],
            sensors: Vec::new(),
            load_amplitude_nm: None,
        }
    }
}

/// Parse a command's arguments as the command line would.
fn parse<A: Args>(argv: &[String]) -> anyhow::Result<A> {
    #[derive(Parser)]
    #[command(no_binary_name = true)]
    struct Wrapper<T: Args> {
        #[command(flatten)]
        inner: T,
    }
    Ok(Wrapper::<A>::try_parse_from(argv)
        .map_err(|e| anyhow::anyhow!("internal argument error: {e}"))?
        .inner)
}

fn args(items: &[&str]) -> Vec<String> {
    items.iter().map(|s| s.to_string()).collect()
}

fn step(title: &str, n: usize) {
    println!("\n== [{n}/11] {title}");
}

/// The control file a study runs the closed loop with: `<model stem>.control.toml` beside the
/// model file (`examples/lab-rig.control.toml` for the lab rig), if there is one.
pub fn control_file_of(model: &Path) -> Option<std::path::PathBuf> {
    let stem = model.file_stem()?.to_str()?;
    let path = model.with_file_name(format!("{stem}.control.toml"));
    path.is_file().then_some(path)
}

pub fn run(a: &StudyArgs) -> anyhow::Result<()> {
    let started = std::time::Instant::now();
    let model = load_model(&a.model)?;
    let settings = match &a.study {
        Some(path) => settings::read(path, &model)?,
        None => StudySettings::default(),
    };
    settings::check_work(&settings)?;
    // Before any step: the output directory must be new, empty or the study's own.
    let dir = outdir::prepare(&a.out)?;
    // The steps write below the work directory while naming the final paths.
    let staging = crate::output::stage(&a.out, dir.work());
    steps(a, &model, &settings, &a.out)?;
    drop(staging);
    dir.commit()?;
    println!(
        "\nstudy of {} finished in {:.1} s: open {}",
        model.name,
        started.elapsed().as_secs_f64(),
        a.out.join("index.html").display()
    );
    Ok(())
}

/// Run every step into `dir` (the final output directory: the writes are staged).
fn steps(a: &StudyArgs, model: &Model, settings: &StudySettings, dir: &Path) -> anyhow::Result<()> {
    let [f0, f1] = settings.band_hz;
    let m = a.model.display().to_string();
    let out = |sub: &str| dir.join(sub).display().to_string();
    let sensors = settings.sensors.join(",");
    let with_sensors = |mut v: Vec<String>| {
        if !sensors.is_empty() {
            v.extend(args(&["--sensor", &sensors]));
        }
        v
    };
    let with_amplitude = |mut v: Vec<String>| {
        if let Some(amp) = settings.load_amplitude_nm {
            v.extend(args(&["--amplitude", &amp.to_string()]));
        }
        v
    };
    step("check", 1);
    super::check::run(&a.model, false)?;
    step("modes: FEM and hybrid, free and locked rings", 2);
    for (structure, rings) in [
        ("fem", "free"),
        ("fem", "locked"),
        ("hybrid", "free"),
        ("hybrid", "locked"),
    ] {
        let dir = out(&format!("modes-{structure}-{rings}"));
        super::modes::run(&parse(&args(&[
            &m, "--model", structure, "--rings", rings, "--count", "6", "--out", &dir,
        ]))?)?;
    }
    step("hybrid against FEM", 3);
    super::compare::run(&parse(&args(&[&m, "--out", &out("compare")]))?)?;
    step("damper characteristics (Figs. 4-5)", 4);
    super::damper::run(&parse(&args(&[&m, "--out", &out("damper")]))?)?;
    step("FRF surface (Fig. 7)", 5);
    let band = format!("{f0}:{f1}");
    let mut frf = args(&[
        &m,
        "--f",
        // 0.5 Hz columns keep the inline heat map light; the optimum refines its peaks itself.
        &format!("{f0}:{f1}:0.5"),
        "--out",
        &out("frf"),
    ]);
    // The surface shows one sensor: the first the optimum minimizes.
    if let Some(first) = settings.sensors.first() {
        frf.extend(args(&["--sensor", first]));
    }
    super::frf::run(&parse(&frf)?)?;
    let machines = tordyn_core::motor::has_machines(model);
    step(
        if machines {
            "optimum damping and current, eq. (5.1), ideal drive and motor in the loop"
        } else {
            "optimum damping and current, eq. (5.1)"
        },
        6,
    );
    for (sub, motors) in [("optimize", false), ("optimize-motors", true)] {
        if motors && !machines {
            continue;
        }
        let mut v = args(&[&m, "--band", &band, "--out", &out(sub)]);
        if motors {
            v.push("--motors".into());
        }
        super::optimize::run(&parse(&with_sensors(v))?)?;
    }
    let optimum: serde_json::Value =
        read_json(&crate::output::staged(&dir.join("optimize/optimum.json")))?;
    let i0 = optimum["current_a"].as_f64();
    let f_res = optimum["passive_peak_frequency_hz"].as_f64().unwrap_or(f0);
    step("time histories at resonance (Figs. 8-9)", 7);
    let mut currents = vec![0.0, 0.5];
    currents.extend(i0);
    let currents = currents
        .iter()
        .map(|c| format!("{c:.4}"))
        .collect::<Vec<_>>()
        .join(",");
    let sim = args(&[
        &m,
        "--current",
        &currents,
        "--load-frequency",
        &format!("{f_res:.2}"),
        "--duration",
        "0.5",
        "--out",
        &out("simulate"),
    ]);
    super::simulate::run(&parse(&with_amplitude(sim))?)?;
    step("amplitude characteristics with the motors (Figs. 10-11)", 8);
    let list = settings
        .currents_a
        .iter()
        .map(|c| c.to_string())
        .collect::<Vec<_>>()
        .join(",");
    let sweep = args(&[
        &m,
        "--currents",
        &list,
        "--f",
        &format!("{f0}:{f1}:{}", settings.frequency_step_hz),
        "--out",
        &out("sweep"),
    ]);
    super::sweep::run(&parse(&with_amplitude(sweep))?)?;
    if machines {
        step("direct-on-line start-up", 9);
        super::simulate::run(&parse(&args(&[
            &m,
            "--start-up",
            "--out",
            &out("startup"),
        ]))?)?;
    }
    if let Some(control) = control_file_of(&a.model) {
        step(
            "closed loop: every strategy of the control file in every scenario (issue 13)",
            10,
        );
        super::control::run(&parse(&args(&[
            &m,
            "--control",
            &control.display().to_string(),
            "--out",
            &out("control"),
        ]))?)?;
    }
    step("report", 11);
    let html = super::report::html(model, &crate::output::staged(dir), settings, machines)?;
    crate::output::write_all(dir, &[crate::output::OutputFile::new("index.html", html)])?;
    Ok(())
}

/// Read a JSON result of an earlier step.
pub fn read_json(path: &Path) -> anyhow::Result<serde_json::Value> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    Ok(serde_json::from_str(&text)?)
}
