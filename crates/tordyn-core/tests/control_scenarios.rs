//! Scenarios of the closed-loop comparison (issue 13 item 3): the coast-down's motor (an ideal
//! source of its steady torque until the switch-off) against the induction machine itself, the
//! default resonance against the natural frequency, and the control file example.

use tordyn_core::control::scenario::{self, DriveChoice, Scenario, ScenarioKind};
use tordyn_core::integration::fem::FemStructure;
use tordyn_core::integration::{simulate, SimOptions, Start};
use tordyn_core::modal::{analyze_modes, ModeOptions};
use tordyn_core::motor::{model_drives, operating_point_on};
use tordyn_core::signal::excitation::TimeFunction;
use tordyn_core::Model;

fn lab_rig() -> Model {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/lab-rig.toml");
    tordyn_core::parse_model(&std::fs::read_to_string(path).unwrap(), path).unwrap()
}

fn scenario(kind: ScenarioKind, duration_s: f64) -> Scenario {
    Scenario {
        name: "s".into(),
        kind,
        duration_s,
        dt_s: None,
        structure: None,
        drive: None,
        metrics_from_s: 0.0,
    }
}

fn options(model: &Model, start: Start, duration_s: f64) -> SimOptions {
    let (_, d, _) = tordyn_core::integration::steady::damper_parameters(model, 0.0).unwrap();
    SimOptions {
        steady: None,
        dt_s: scenario::DEFAULT_MAX_DT_S,
        duration_s,
        record_every: 1,
        start,
        friction_nm: vec![0.0; model.dampers.len()],
        viscous_nms_per_rad: d,
        coupling: Default::default(),
    }
}

/// Before the switch-off the coast-down's ideal motor (its steady torque at the operating
/// point) and the induction machine in the loop are the same motor: the train rests in its
/// static equilibrium either way. After it the torque is 0 and the train decelerates.
#[test]
fn coast_down_motor_is_the_machine_until_the_switch_off() {
    let model = lab_rig();
    let fem = FemStructure::new(&model, &model.mesh);
    let off_s = 0.05;
    let sc = scenario(
        ScenarioKind::CoastDown {
            off_s,
            load_after_nm: None,
        },
        0.15,
    );
    let reference = &model.sensor("torque-meter-II").unwrap().kind;
    let setup = scenario::setup(&model, &fem, &sc, DriveChoice::Machines, reference).unwrap();
    assert!(
        setup.drives.iter().all(|d| d.name != "drive"),
        "the motor became a torque step"
    );
    let coast = simulate(
        &model,
        &fem,
        &setup.excitations,
        &setup.drives,
        &options(&model, setup.start, 0.15),
    )
    .unwrap();
    // The machine itself, steady at its operating point, never switched off.
    let loads: Vec<TimeFunction> = vec![TimeFunction::Constant { torque_nm: -10.0 }];
    let (drives, excitations) = model_drives(&model, &loads);
    let drives: Vec<_> = drives.into_iter().map(|d| d.settled()).collect();
    let op = operating_point_on(&fem, &drives, &excitations).unwrap();
    let start = Start::Operating {
        speed_rad_s: op.speed_rad_s,
        frequency_hz: None,
    };
    let machine = simulate(
        &model,
        &fem,
        &excitations,
        &drives,
        &options(&model, start, 0.15),
    )
    .unwrap();
    let k_tm1 = model
        .sensors
        .iter()
        .position(|s| s.name == "torque-meter-I")
        .unwrap();
    let (a, b) = (&coast.sensors[k_tm1].1, &machine.sensors[k_tm1].1);
    let off = (off_s / scenario::DEFAULT_MAX_DT_S).round() as usize;
    let before = (0..off).map(|k| (a[k] - b[k]).abs()).fold(0.0, f64::max);
    eprintln!("coast-down vs machine before the switch-off: {before:e} N m");
    // Reason: both rest in the same equilibrium; the machine's trapezoidal electrical states
    // drift from their steady values by rounding and the step's error only (measured 5.7e-10
    // N m on 10 N m).
    assert!(before < 1e-6, "before the switch-off: {before:e} N m");
    assert!(
        (a[0] - setup.operating_value[k_tm1]).abs() < 1e-6,
        "{} vs {}",
        a[0],
        setup.operating_value[k_tm1]
    );
    // After it the released twist rings: the torque leaves the equilibrium by whole N m.
    let after = (off..a.len())
        .map(|k| (a[k] - b[k]).abs())
        .fold(0.0, f64::max);
    assert!(after > 1.0, "after the switch-off: {after} N m");
}

/// With d = 0 the rings are uncoupled: the default "0 A resonance" search must then find the
/// first elastic natural frequency with free rings (modal analysis, an independent method).
#[test]
fn the_resonance_search_finds_the_free_ring_natural_frequency() {
    let model = lab_rig();
    let modes = analyze_modes(
        &model,
        &ModeOptions {
            count: 3,
            ..ModeOptions::default()
        },
    )
    .unwrap();
    let f1 = modes.modes.iter().find(|m| !m.rigid).unwrap().frequency_hz;
    let brake = model.loads[0].station;
    let reference = &model.sensor("torque-meter-II").unwrap().kind;
    let f = scenario::first_resonance_hz(&model, brake, reference, &[0.0, 0.0]).unwrap();
    // Reason: undamped but for the Voigt damping (tau = 2e-5 s: zeta = omega tau / 2 = 3.4e-3),
    // which moves the peak of |H| by a few zeta^2 ~ 1e-5 relative (measured 2.2e-5); the
    // refinement stops at 1e-8 relative.
    assert!((f - f1).abs() < 1e-4 * f1, "{f} Hz vs {f1} Hz");
    // The 0 A resonance with d(0) = 0.2 N m s/rad lies near it.
    let f0 = scenario::first_resonance_hz(&model, brake, reference, &[0.2, 0.2]).unwrap();
    eprintln!("resonance at d = 0: {f} Hz, f1 = {f1} Hz; at d(0 A): {f0} Hz");
    assert!((f0 - f1).abs() < 0.05 * f1, "{f0} Hz vs {f1} Hz");
}

#[test]
fn the_example_control_file_parses() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/lab-rig.control.toml"
    );
    let c =
        tordyn_core::control::parse_control(&std::fs::read_to_string(path).unwrap(), path).unwrap();
    let kinds: Vec<&str> = c.strategies.iter().map(|s| s.kind.as_str()).collect();
    for (kind, _, _) in tordyn_core::control::registry::KINDS {
        assert!(
            kinds.contains(kind),
            "the example has no `{kind}` strategy: {kinds:?}"
        );
    }
    let scenarios: Vec<&str> = c.scenarios.iter().map(|s| s.scenario.kind.name()).collect();
    let all: Vec<&str> = scenario::SCENARIO_KINDS.iter().map(|k| k.0).collect();
    assert_eq!(scenarios, all, "every scenario kind once");
}

/// The resonance search follows the model's band: a drill string's first resonance at 0.49 Hz
/// (below the 1 Hz where a fixed scan started) and a micro rig's, against the hybrid model's
/// first mode (lightly damped: the peak of |H| lies within a few zeta^2 of it).
#[test]
fn the_resonance_search_covers_the_models_own_band() {
    for (file, sensor) in [
        ("drill-string.toml", "pipe-torque-at-surface"),
        ("compressor-train.toml", "coupling-torque"),
    ] {
        let path = format!("{}/../../examples/{file}", env!("CARGO_MANIFEST_DIR"));
        let model =
            tordyn_core::parse_model(&std::fs::read_to_string(&path).unwrap(), file).unwrap();
        let modes = analyze_modes(
            &model,
            &ModeOptions {
                count: 3,
                damped: true,
                ..ModeOptions::default()
            },
        )
        .unwrap();
        let mode = modes.modes.iter().find(|m| !m.rigid).unwrap();
        let zeta = mode.damping_ratio.unwrap_or(0.0);
        let input = model.loads[0].station;
        let reference = &model.sensor(sensor).unwrap().kind;
        let d: Vec<f64> = model.dampers.iter().map(|_| 0.0).collect();
        let f = scenario::first_resonance_hz(&model, input, reference, &d).unwrap();
        let f1 = mode.frequency_hz;
        eprintln!("{file}: resonance {f} Hz, first mode {f1} Hz, zeta {zeta}");
        assert!(
            (f - f1).abs() < (4.0 * zeta * zeta + 1e-6) * f1,
            "{file}: {f} Hz vs {f1} Hz"
        );
    }
}
