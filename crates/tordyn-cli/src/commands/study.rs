//! `tordyn study MODEL --out DIR`: the paper's whole method in one command. check -> modes
//! (free and locked rings, hybrid and FEM) -> hybrid/FEM comparison -> damper characteristics
//! -> FRF surface -> optimum current (eq. 5.1) -> time histories at resonance -> amplitude
//! characteristics -> (with an asynchronous motor) a direct-on-line start-up -> (with a control
//! file) the closed loop -> `study.json` and a self-contained `index.html` (see `report`).
//! Settings left out of the study file follow the model (`StudySettings::for_model`). The output directory holds only files the
//! study wrote and lists them in a manifest (see [`outdir`]).

pub mod closed_loop;
mod outdir;
pub mod provenance;
mod settings;

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Args, Parser};
use serde::Serialize;

use super::load_model;
use tordyn_core::damper::Characteristic;
use tordyn_core::modal::band::{current_steps_a, BandOfInterest};
use tordyn_core::Model;

#[derive(Args)]
pub struct StudyArgs {
    /// Model file (TOML).
    pub model: PathBuf,
    /// Study settings (TOML: band_hz, frequency_step_hz, currents_a, sensors,
    /// load_amplitude_nm); every key optional. Left out, each follows the model: the band
    /// from its modes, the currents from its dampers' range, the first torque sensor.
    #[arg(long, value_name = "FILE")]
    pub study: Option<PathBuf>,
    /// Output directory: one subdirectory per step, study.json and index.html.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Print study.json's contents to standard output when the study is done (the steps'
    /// progress then goes to standard error).
    #[arg(long)]
    pub json: bool,
}

/// The study's settings: each from the study file or, left out there, from the model.
#[derive(Debug, Clone, Serialize)]
pub struct StudySettings {
    /// Frequency band of the FRF optimum and the amplitude characteristics, Hz.
    pub band_hz: [f64; 2],
    /// Load-frequency step of the amplitude characteristics, Hz.
    pub frequency_step_hz: f64,
    /// Currents of the amplitude characteristics, A.
    pub currents_a: Vec<f64>,
    /// Sensors the optimum minimizes (empty: the first torque sensor).
    pub sensors: Vec<String>,
    /// Harmonic load amplitude, N m (None: the model's load).
    pub load_amplitude_nm: Option<f64>,
    /// The keys the study file set (the others follow the model).
    pub from_file: Vec<&'static str>,
}

impl StudySettings {
    /// The defaults for `model`: the band of its damper's modes (`modal::band`) on the sweep's
    /// step, as every command's default (`super::band`), round currents over the range every
    /// damper admits, the first torque sensor, the model's own load amplitude.
    pub fn for_model(model: &Model, band: &BandOfInterest) -> Self {
        let band_hz = super::band::default_band_hz(band);
        StudySettings {
            band_hz,
            frequency_step_hz: super::band::default_step_hz(
                band_hz,
                band.step_hz,
                super::band::GridUse::Sweep,
            ),
            currents_a: default_currents_a(model),
            sensors: Vec::new(),
            load_amplitude_nm: None,
            from_file: Vec::new(),
        }
    }

    /// Where `key` came from, for the report.
    pub fn origin(&self, key: &str) -> &'static str {
        if self.from_file.contains(&key) {
            "study file"
        } else {
            "model"
        }
    }
}

/// The currents every damper admits, A: from the highest table start to the lowest
/// admissible maximum (one current drives all dampers in the study's steps); without dampers,
/// those every characteristic admits; `(0, 0)` without either.
pub fn current_range_a(model: &Model) -> (f64, f64) {
    let used: Vec<usize> = if model.dampers.is_empty() {
        (0..model.characteristics.len()).collect()
    } else {
        model.dampers.iter().map(|d| d.characteristic).collect()
    };
    let tables = used
        .into_iter()
        .map(|k| Characteristic::new(&model.characteristics[k]));
    let lowest = tables
        .clone()
        .map(|c| c.table.current_a[0])
        .fold(0.0, f64::max);
    let highest = tables
        .map(|c| c.max_admissible_current_a())
        .reduce(f64::min)
        .unwrap_or(lowest);
    (lowest, highest.max(lowest))
}

/// The default currents of `sweep`, `damper` and the study, A: round steps over
/// [`current_range_a`] ([`current_steps_a`]).
pub fn default_currents_a(model: &Model) -> Vec<f64> {
    let (lowest, highest) = current_range_a(model);
    current_steps_a(lowest, highest)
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

/// One step of the study: run, or left out with the reason (the report says which and why).
#[derive(Debug, Clone, Serialize)]
pub struct Step {
    /// The step's title.
    pub title: String,
    /// Whether it runs.
    pub ran: bool,
    /// Why it was left out.
    pub skipped_because: Option<String>,
}

/// Everything the report knows beyond the steps' own result files.
#[derive(Debug, Clone, Serialize)]
pub struct StudyRun {
    /// Version, command line, inputs with SHA-256, date.
    pub provenance: provenance::Provenance,
    /// The settings, each with its origin.
    pub settings: StudySettings,
    /// The modes the band was built on.
    pub band: BandOfInterest,
    /// The steps, in order, run or left out.
    pub steps: Vec<Step>,
    /// Whether the model has an asynchronous motor (the machines in the loop).
    pub machines: bool,
    /// The currents of the time histories at resonance, A, each with why it was chosen.
    pub simulated_currents: Vec<(f64, String)>,
}

/// The control file a study runs the closed loop with: `<model stem>.control.toml` beside the
/// model file (`examples/lab-rig.control.toml` for the lab rig), if there is one.
pub fn control_file_of(model: &Path) -> Option<std::path::PathBuf> {
    let stem = model.file_stem()?.to_str()?;
    let path = model.with_file_name(format!("{stem}.control.toml"));
    path.is_file().then_some(path)
}

/// The plan: every step, with the ones the model has no use for left out and why.
fn plan(model: &Path, machines: bool) -> Vec<Step> {
    let run = |t: &str| Step {
        title: t.into(),
        ran: true,
        skipped_because: None,
    };
    let skip = |t: &str, why: String| Step {
        title: t.into(),
        ran: false,
        skipped_because: Some(why),
    };
    let no_motor = "the model has no asynchronous motor (an ideal drive)".to_string();
    let drive = if machines {
        "with the motor in the loop"
    } else {
        "with an ideal drive"
    };
    let mut steps = vec![
        run("check"),
        run("modes: FEM and hybrid, free and locked rings"),
        run("hybrid against FEM"),
        run("damper characteristics (Figs. 4-5)"),
        run("FRF surface (Fig. 7)"),
        run("optimum damping and current, eq. (5.1), ideal drive"),
    ];
    let optimum_with_motor = "optimum damping and current, eq. (5.1), motor in the loop";
    steps.push(if machines {
        run(optimum_with_motor)
    } else {
        skip(optimum_with_motor, no_motor.clone())
    });
    steps.push(run("time histories at resonance (Figs. 8-9)"));
    steps.push(run(&format!(
        "amplitude characteristics {drive} (Figs. 10-11)"
    )));
    steps.push(if machines {
        run("direct-on-line start-up")
    } else {
        skip("direct-on-line start-up", no_motor.clone())
    });
    let campbell = "interference (Campbell) diagram, API 684 separation margins";
    steps.push(if machines {
        run(campbell)
    } else {
        skip(
            campbell,
            format!("{no_motor}: no running speed or supply to check"),
        )
    });
    let stem = model
        .file_stem()
        .map_or("MODEL".into(), |s| s.to_string_lossy().into_owned());
    let closed = "closed loop: every strategy of the control file in every scenario";
    steps.push(match control_file_of(model) {
        Some(_) => run(closed),
        None => skip(
            closed,
            format!("no control file {stem}.control.toml beside the model"),
        ),
    });
    steps.push(run("report"));
    steps
}

/// Prints `== [n/N] title` for the steps that run, numbered among themselves.
struct Progress<'a> {
    steps: &'a [Step],
    done: usize,
}

impl Progress<'_> {
    fn next(&mut self, title_starts: &str) {
        self.done += 1;
        let total = self.steps.iter().filter(|s| s.ran).count();
        let title = self
            .steps
            .iter()
            .find(|s| s.ran && s.title.starts_with(title_starts))
            .map_or(title_starts, |s| s.title.as_str());
        println!("\n== [{}/{total}] {title}", self.done);
    }
}

pub fn run(a: &StudyArgs) -> anyhow::Result<()> {
    if !a.json {
        return run_study(a);
    }
    {
        let _progress = crate::output::StdoutToStderr::new();
        run_study(a)?;
    }
    let json = std::fs::read_to_string(a.out.join("study.json"))
        .with_context(|| format!("reading {}", a.out.join("study.json").display()))?;
    println!("{}", json.trim_end());
    Ok(())
}

fn run_study(a: &StudyArgs) -> anyhow::Result<()> {
    let started = std::time::Instant::now();
    let model = load_model(&a.model)?;
    let band = super::band::of_model(&model, "study")?;
    let defaults = StudySettings::for_model(&model, &band);
    let settings = match &a.study {
        Some(path) => settings::read(path, &model, defaults)?,
        None => defaults,
    };
    settings::check_work(&settings)?;
    // The control file beside the model is checked against it before the first step, not
    // at the closed loop's turn after the sweep.
    if let Some(control) = control_file_of(&a.model) {
        super::control::run(&parse(&args(&[
            &a.model.display().to_string(),
            "--control",
            &control.display().to_string(),
            "--out",
            &a.out.join("control").display().to_string(),
            "--check-only",
        ]))?)
        .map_err(|e| match e.downcast::<crate::InputError>() {
            Ok(crate::InputError(m)) => anyhow::Error::new(crate::InputError(format!(
                "study: the control file {} beside the model: {m}",
                control.display()
            ))),
            Err(e) => e,
        })?;
    }
    let mut inputs = vec![provenance::input("model", &a.model)?];
    if let Some(path) = &a.study {
        inputs.push(provenance::input("study settings", path)?);
    }
    if let Some(path) = control_file_of(&a.model) {
        inputs.push(provenance::input("control", &path)?);
    }
    let machines = tordyn_core::motor::has_machines(&model);
    let mut study = StudyRun {
        provenance: provenance::Provenance {
            tool: format!("tordyn {}", env!("CARGO_PKG_VERSION")),
            command_line: provenance::command_line(),
            inputs,
            date_utc: provenance::now_utc(),
        },
        settings,
        band,
        steps: plan(&a.model, machines),
        machines,
        simulated_currents: Vec::new(),
    };
    // Before any step: the output directory must be new, empty or the study's own.
    let dir = outdir::prepare(&a.out)?;
    // The steps write below the work directory while naming the final paths.
    let staging = crate::output::stage(&a.out, dir.work());
    steps(a, &model, &mut study, &a.out)?;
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

/// The currents of the time histories: the lowest and the next of the sweep's currents, then
/// the optimum when a current realizes it, else the highest.
fn simulated_currents(settings: &StudySettings, optimum: Option<f64>) -> Vec<(f64, String)> {
    let c = &settings.currents_a;
    let mut out = vec![(c[0], "the lowest current".to_string())];
    if let Some(&next) = c.get(1) {
        out.push((next, "the next current of the sweep".into()));
    }
    match optimum {
        Some(i0) => out.push((i0, "the optimum i0 of eq. (5.1)".into())),
        None => {
            if let Some(&top) = c.last().filter(|t| !out.iter().any(|o| o.0 == **t)) {
                out.push((
                    top,
                    "the highest current (no current realizes the optimum)".into(),
                ));
            }
        }
    }
    out
}

/// Run every step into `dir` (the final output directory: the writes are staged).
fn steps(a: &StudyArgs, model: &Model, study: &mut StudyRun, dir: &Path) -> anyhow::Result<()> {
    let settings = study.settings.clone();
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
    let plan = study.steps.clone();
    let mut progress = Progress {
        steps: &plan,
        done: 0,
    };
    progress.next("check");
    super::check::run(&a.model, false)?;
    progress.next("modes");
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
    progress.next("hybrid against FEM");
    super::compare::run(&parse(&args(&[&m, "--out", &out("compare")]))?)?;
    progress.next("damper characteristics");
    let currents_list = settings
        .currents_a
        .iter()
        .map(|c| c.to_string())
        .collect::<Vec<_>>()
        .join(",");
    super::damper::run(&parse(&args(&[
        &m,
        "--currents",
        &currents_list,
        "--out",
        &out("damper"),
    ]))?)?;
    progress.next("FRF surface");
    let band = format!("{f0}:{f1}");
    // The sweep's step (0.5 Hz on the paper's band) keeps the inline heat map light; the
    // optimum refines its peaks itself.
    let mut frf = args(&[
        &m,
        "--f",
        &format!("{f0}:{f1}:{}", settings.frequency_step_hz),
        "--out",
        &out("frf"),
    ]);
    // The surface shows one sensor: the first the optimum minimizes.
    if let Some(first) = settings.sensors.first() {
        frf.extend(args(&["--sensor", first]));
    }
    super::frf::run(&parse(&frf)?)?;
    progress.next("optimum damping and current, eq. (5.1), ideal");
    for (sub, motors) in [("optimize", false), ("optimize-motors", true)] {
        if motors && !study.machines {
            continue;
        }
        if motors {
            progress.next("optimum damping and current, eq. (5.1), motor");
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
    // The time histories run at the resonance of the drive simulate uses: with the machines in
    // the loop (its default on a train with an asynchronous motor) the motor's electromagnetic
    // stiffness and damping move it off the ideal drive's.
    let resonance_of = |file: &str| -> anyhow::Result<Option<f64>> {
        Ok(
            read_json(&crate::output::staged(&dir.join(file)))?["passive_peak_frequency_hz"]
                .as_f64(),
        )
    };
    let f_res = if study.machines {
        resonance_of("optimize-motors/optimum.json")?
    } else {
        None
    }
    .or(optimum["passive_peak_frequency_hz"].as_f64())
    .unwrap_or(f0);
    progress.next("time histories");
    study.simulated_currents = simulated_currents(&settings, i0);
    let currents = study
        .simulated_currents
        .iter()
        .map(|(c, _)| format!("{c:.4}"))
        .collect::<Vec<_>>()
        .join(",");
    let sim = args(&[
        &m,
        "--current",
        &currents,
        "--load-frequency",
        &format!("{f_res:.6e}"),
        "--out",
        &out("simulate"),
    ]);
    super::simulate::run(&parse(&with_amplitude(sim))?)?;
    progress.next("amplitude characteristics");
    let sweep = args(&[
        &m,
        "--currents",
        &currents_list,
        "--f",
        &format!("{f0}:{f1}:{}", settings.frequency_step_hz),
        "--out",
        &out("sweep"),
    ]);
    super::sweep::run(&parse(&with_amplitude(sweep))?)?;
    if study.machines {
        progress.next("direct-on-line start-up");
        super::simulate::run(&parse(&args(&[
            &m,
            "--start-up",
            "--out",
            &out("startup"),
        ]))?)?;
    }
    if let Some([low, high]) = study
        .machines
        .then(|| super::campbell::operating_range_rpm(model))
        .flatten()
    {
        progress.next("interference");
        super::campbell::run(&parse(&args(&[
            &m,
            "--speed",
            &format!("{low}:{high}"),
            "--electrical",
            "--out",
            &out("campbell"),
        ]))?)?;
    }
    if let Some(control) = control_file_of(&a.model) {
        progress.next("closed loop");
        // A strategy whose design or run fails is reported (control_runs.json `failed`) while
        // the others and the rest of the study go on.
        let (failed, runs) = super::control::run_reporting(&parse(&args(&[
            &m,
            "--control",
            &control.display().to_string(),
            "--out",
            &out("control"),
        ]))?)?;
        for f in &failed {
            eprintln!("closed loop: failed: {f}");
        }
        if !failed.is_empty() {
            println!(
                "closed loop: {} of {runs} runs failed (reported in control/control_runs.json)",
                failed.len()
            );
        }
    }
    progress.next("report");
    let staged = crate::output::staged(dir);
    let summary = super::report::summary(model, &staged, study)?;
    let html = super::report::html(model, &staged, study, &summary)?;
    let json = serde_json::to_string_pretty(&serde_json::json!({
        "study": study,
        "results": summary,
    }))?;
    crate::output::write_all(
        dir,
        &[
            crate::output::OutputFile::new("study.json", format!("{json}\n")),
            crate::output::OutputFile::new("index.html", html),
        ],
    )?;
    Ok(())
}

/// Read a JSON result of an earlier step.
pub fn read_json(path: &Path) -> anyhow::Result<serde_json::Value> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    Ok(serde_json::from_str(&text)?)
}
