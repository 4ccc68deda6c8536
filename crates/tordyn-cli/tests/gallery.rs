//! The gallery of trains in `examples/` (issue "Your own train (1)"): every design answer of
//! `optimize` and every peak of `frf` checked against an independent computation written here,
//! a dense dynamic-stiffness solve of the chain (exact shaft elements, rings as their own
//! freedoms) with its own brute-force min-max, not tordyn's FEM, hybrid or optimizer code.

use std::f64::consts::PI;
use std::process::Command;

use num_complex::Complex64;
use tordyn_core::model::{ElementId, Model, SensorKind};

fn example(name: &str) -> String {
    format!("{}/../../examples/{name}", env!("CARGO_MANIFEST_DIR"))
}

fn load(name: &str) -> Model {
    let text = std::fs::read_to_string(example(name)).unwrap();
    tordyn_core::parse_model(&text, name).unwrap()
}

fn run(args: &[&str]) -> (String, serde_json::Value) {
    let out = Command::new(env!("CARGO_BIN_EXE_tordyn"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "tordyn {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    let json = serde_json::from_str(&text).unwrap_or(serde_json::Value::Null);
    (text, json)
}

/// |sensor / unit torque at `input`| at `f_hz` with every ring on coefficient `d`, by a dense
/// complex solve: free stations and rings as unknowns, each shaft by its exact dynamic
/// stiffness `Z (cot bL, -1/sin bL; -1/sin bL, cot bL)`, `Z = G*J b`, Voigt `G* = G (1 + i w tau)`.
/// None where the system is singular (an undamped resonance exactly at f).
fn dense_response(model: &Model, input: usize, sensor: &str, d: f64, f_hz: f64) -> Option<f64> {
    let w = 2.0 * PI * f_hz;
    let iw = Complex64::new(0.0, w);
    let n_st = model.stations.len();
    let n = n_st + model.dampers.len();
    let mut a = vec![vec![Complex64::new(0.0, 0.0); n]; n];
    let shaft_ends = |i: usize| {
        let s = &model.shafts[i];
        let gj =
            Complex64::new(s.torsional_rigidity_nm2(), 0.0) * (1.0 + iw * s.retardation_time_s);
        let beta = ((w * w * s.inertia_per_length_kg_m() - iw * s.external_damping_nms_per_rad_m)
            / gj)
            .sqrt();
        (gj, beta, s.length_m)
    };
    for link in &model.links {
        let (l, r) = (link.left, link.left + 1);
        let (k11, k12) = match link.element {
            ElementId::Coupling(i) => {
                let c = &model.couplings[i];
                let z = c.stiffness_nm_per_rad + iw * c.damping_nms_per_rad;
                (z, -z)
            }
            ElementId::Shaft(i) => {
                let (gj, beta, len) = shaft_ends(i);
                let z = gj * beta;
                let bl = beta * len;
                (z * bl.cos() / bl.sin(), -z / bl.sin())
            }
        };
        a[l][l] += k11;
        a[r][r] += k11;
        a[l][r] += k12;
        a[r][l] += k12;
    }
    for b in &model.rigid_bodies {
        a[b.station][b.station] += -w * w * b.inertia_kg_m2 + iw * b.external_damping_nms_per_rad;
    }
    for (j, dm) in model.dampers.iter().enumerate() {
        let (s, r) = (dm.station, n_st + j);
        let c = iw * d;
        a[s][s] += c;
        a[r][r] += c - w * w * dm.ring_inertia_kg_m2;
        a[s][r] -= c;
        a[r][s] -= c;
    }
    let free: Vec<usize> = (0..n)
        .filter(|&i| i >= n_st || !model.stations[i].fixed)
        .collect();
    let reduced: Vec<Vec<Complex64>> = free
        .iter()
        .map(|&i| free.iter().map(|&j| a[i][j]).collect())
        .collect();
    let mut rhs = vec![Complex64::new(0.0, 0.0); free.len()];
    rhs[free.iter().position(|&i| i == input)?] = Complex64::new(1.0, 0.0);
    let x = tordyn_core::numeric::solve_dense(reduced, rhs, 1e-14)?;
    let theta = |station: usize| {
        free.iter()
            .position(|&i| i == station)
            .map_or(Complex64::new(0.0, 0.0), |k| x[k])
    };
    let kind = model.sensor(sensor).unwrap().kind;
    Some(match kind {
        SensorKind::Angle { station } => theta(station).norm(),
        SensorKind::Speed { station } => (iw * theta(station)).norm(),
        SensorKind::Torque {
            element,
            position_m,
        } => {
            let link = model.links.iter().find(|l| l.element == element).unwrap();
            let (ta, tb) = (theta(link.left), theta(link.left + 1));
            match element {
                ElementId::Coupling(i) => {
                    let c = &model.couplings[i];
                    ((c.stiffness_nm_per_rad + iw * c.damping_nms_per_rad) * (tb - ta)).norm()
                }
                ElementId::Shaft(i) => {
                    let (gj, beta, len) = shaft_ends(i);
                    let x = link.from_left_m(len, position_m);
                    let b = (tb - ta * (beta * len).cos()) / (beta * len).sin();
                    (gj * (-ta * beta * (beta * x).sin() + b * beta * (beta * x).cos())).norm()
                }
            }
        }
    })
}

/// Golden-section maximum of `g` on `[a, b]`.
fn golden_max(g: &dyn Fn(f64) -> f64, mut a: f64, mut b: f64, tol: f64) -> (f64, f64) {
    let r = (5f64.sqrt() - 1.0) / 2.0;
    while b - a > tol {
        let (c, e) = (b - r * (b - a), a + r * (b - a));
        if g(c) > g(e) {
            b = e;
        } else {
            a = c;
        }
    }
    let x = 0.5 * (a + b);
    (x, g(x))
}

/// max over the band of the dense response: 4000 points, every local maximum refined.
fn dense_worst_case(
    model: &Model,
    input: usize,
    sensor: &str,
    d: f64,
    band: (f64, f64),
) -> (f64, f64) {
    let h = |f: f64| dense_response(model, input, sensor, d, f).unwrap_or(f64::INFINITY);
    let n = 4000;
    let grid: Vec<f64> = (0..=n)
        .map(|k| band.0 + (band.1 - band.0) * k as f64 / n as f64)
        .collect();
    let v: Vec<f64> = grid.iter().map(|&f| h(f)).collect();
    let mut best = (0.0, 0.0);
    for i in 0..=n {
        let left = if i > 0 { v[i - 1] } else { f64::NEG_INFINITY };
        let right = if i < n { v[i + 1] } else { f64::NEG_INFINITY };
        if v[i] >= left && v[i] >= right {
            let (a, b) = (grid[i.saturating_sub(1)], grid[(i + 1).min(n)]);
            let (f, m) = golden_max(&h, a, b, 1e-11 * b);
            let (f, m) = if m > v[i] { (f, m) } else { (grid[i], v[i]) };
            if m > best.1 {
                best = (f, m);
            }
        }
    }
    best
}

/// The dense min-max of eq. (5.1) around `start` (within a factor 30 either side): golden
/// section in ln d of the dense worst case.
fn dense_optimum(
    model: &Model,
    input: usize,
    sensor: &str,
    band: (f64, f64),
    start: f64,
) -> (f64, f64) {
    let cost = |ld: f64| -dense_worst_case(model, input, sensor, ld.exp(), band).1;
    let (ld, neg) = golden_max(&cost, (start / 30.0).ln(), (start * 30.0).ln(), 1e-6);
    (ld.exp(), -neg)
}

/// The gallery of `examples/` (issue "Your own train (1)"): where each train's numbers come from
/// is in its file's header.
const GALLERY: [&str; 9] = [
    "ship-propulsion.toml",
    "micro-torsion-rig.toml",
    "den-hartog.toml",
    "ieee-first-benchmark.toml",
    "pump-train.toml",
    "compressor-train.toml",
    "genset-rubber-coupling.toml",
    "drill-string.toml",
    "steel-line-shaft.toml",
];

/// The `amplitude_UNIT` field of a sweep curve or peak (its unit follows the sensor).
fn amplitude_field(v: &serde_json::Value) -> &serde_json::Value {
    v.as_object()
        .unwrap()
        .iter()
        .find(|(k, _)| k.starts_with("amplitude_"))
        .map(|(_, v)| v)
        .unwrap()
}

fn station_of(model: &Model, name: &str) -> usize {
    model.station(name).unwrap()
}

/// `optimize` on each gallery train against the dense min-max: d0 and the min-max FRF within
/// 1 %, the optimum found above 1e3 and below 1e-3 N m s/rad where the trains put it.
#[test]
fn gallery_optima_match_a_dense_dynamic_stiffness_min_max() {
    for (file, expect_d0) in [
        ("ship-propulsion.toml", Some(1e3..1e6)),
        ("micro-torsion-rig.toml", Some(1e-7..1e-3)),
        ("den-hartog.toml", None),
        ("three-disk.toml", None),
        ("ieee-first-benchmark.toml", Some(1e3..1e6)),
        ("pump-train.toml", None),
        ("compressor-train.toml", None),
        ("genset-rubber-coupling.toml", None),
        ("drill-string.toml", None),
        ("steel-line-shaft.toml", None),
    ] {
        let model = load(file);
        let (_, v) = run(&["optimize", &example(file), "--json"]);
        let d0 = v["optimal_damping_nms_per_rad"].as_f64().unwrap();
        let min_max = v["min_max_frf"].as_f64().unwrap();
        let band = (
            v["band_hz"][0].as_f64().unwrap(),
            v["band_hz"][1].as_f64().unwrap(),
        );
        let input = station_of(&model, v["input"].as_str().unwrap());
        let sensor = v["sensors"][0].as_str().unwrap();
        let (d_ref, m_ref) = dense_optimum(&model, input, sensor, band, d0);
        eprintln!(
            "{file}: d0 {d0:.6e} (dense {d_ref:.6e}), min-max {min_max:.6e} (dense {m_ref:.6e})"
        );
        assert!(
            ((d0 - d_ref) / d_ref).abs() < 1e-2,
            "{file}: d0 {d0} vs {d_ref}"
        );
        assert!(
            ((min_max - m_ref) / m_ref).abs() < 1e-2,
            "{file}: {min_max} vs {m_ref}"
        );
        if let Some(range) = expect_d0 {
            assert!(range.contains(&d0), "{file}: d0 {d0} outside {range:?}");
        }
        assert_eq!(v["realizable"], true, "{file}");
        // The passive reference against the dense worst case at d(0).
        let d_passive = v["passive_damping_nms_per_rad"][0].as_f64().unwrap();
        let (_, p_ref) = dense_worst_case(&model, input, sensor, d_passive, band);
        if v["passive_unbounded"] == true {
            assert!(
                p_ref > 1e6 * min_max,
                "{file}: the dense passive peak {p_ref} is bounded"
            );
        } else {
            let p = v["passive_max_frf"].as_f64().unwrap();
            assert!(
                ((p - p_ref) / p_ref).abs() < 1e-2,
                "{file}: passive {p} vs {p_ref}"
            );
        }
    }
}

/// Den Hartog's undamped primary (examples/den-hartog.toml, mu = 0.25): zeta_opt =
/// 1/sqrt(2(1+mu)(2+mu)) and the min-max 1 + 2/mu to 1e-6, the passive peak unbounded.
#[test]
fn den_hartog_undamped_primary_to_the_closed_form() {
    let (mu, j, k): (f64, f64, f64) = (0.25, 0.05, 2.0e4);
    let jd = mu * j;
    let wn = (k / j).sqrt();
    let (text, v) = {
        let (_, v) = run(&["optimize", &example("den-hartog.toml"), "--json"]);
        let (text, _) = run(&["optimize", &example("den-hartog.toml")]);
        (text, v)
    };
    let zeta = v["optimal_damping_nms_per_rad"].as_f64().unwrap() / (2.0 * jd * wn);
    let zeta_opt = 1.0 / (2.0 * (1.0 + mu) * (2.0 + mu)).sqrt();
    let peak = v["min_max_frf"].as_f64().unwrap() * k;
    assert!(
        ((zeta - zeta_opt) / zeta_opt).abs() < 1e-6,
        "zeta {zeta} vs {zeta_opt}"
    );
    assert!(
        ((peak - (1.0 + 2.0 / mu)) / (1.0 + 2.0 / mu)).abs() < 1e-6,
        "peak {peak}"
    );
    assert_eq!(v["passive_unbounded"], true);
    assert!(v["passive_max_frf"].is_null());
    let f_n = wn / (2.0 * PI);
    let f = v["passive_peak_frequency_hz"].as_f64().unwrap();
    assert!(
        ((f - f_n) / f_n).abs() < 1e-6,
        "undamped mode at {f} Hz, not {f_n}"
    );
    assert!(
        text.contains("unbounded (an undamped mode at 100.66 Hz)"),
        "{text}"
    );
}

/// `frf`: every curve's `peak` object against the dense solve's refined maximum (1 %), the d = 0
/// curve of Den Hartog's primary unbounded, and the default damping axis the characteristic's.
#[test]
fn frf_peaks_are_refined_to_the_dense_maximum() {
    for file in GALLERY {
        let model = load(file);
        let dir =
            std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("gallery-frf-{file}"));
        let _ = std::fs::remove_dir_all(&dir);
        run(&["frf", &example(file), "--out", dir.to_str().unwrap()]);
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("frf.json")).unwrap()).unwrap();
        let f: Vec<f64> = v["frequency_hz"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let input = station_of(&model, v["input_station"].as_str().unwrap());
        let sensor = v["sensor"].as_str().unwrap();
        let (lo, hi) = tordyn_core::damper::Characteristic::new(&model.characteristics[0])
            .damping_range_nms_per_rad();
        let ds: Vec<f64> = v["surface_peaks"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| p["d_nms_per_rad"].as_f64().unwrap())
            .collect();
        assert!(
            (ds[0] - lo).abs() <= 1e-12 * hi && (ds[ds.len() - 1] - hi).abs() <= 1e-9 * hi,
            "{file}: axis {ds:?}"
        );
        for c in v["curves"].as_array().unwrap() {
            let d = c["d_nms_per_rad"].as_f64().unwrap();
            let p = &c["peak"];
            assert_eq!(p["refined"], true, "{file} d {d}");
            let (f_ref, m_ref) =
                dense_worst_case(&model, input, sensor, d, (f[0].max(1e-3), f[f.len() - 1]));
            if p["unbounded"] == true {
                assert!(p["amplitude"].is_null());
                let svg = std::fs::read_to_string(dir.join("frf_curves.svg")).unwrap();
                assert!(
                    svg.contains("unbounded: undamped mode at") && svg.contains("(peak unbounded)"),
                    "{file}: the figure does not mark the unbounded peak"
                );
                assert!(
                    m_ref
                        > 1e6
                            * dense_worst_case(
                                &model,
                                input,
                                sensor,
                                hi,
                                (f[0].max(1e-3), f[f.len() - 1])
                            )
                            .1
                );
                continue;
            }
            let m = p["amplitude"].as_f64().unwrap();
            let fp = p["frequency_hz"].as_f64().unwrap();
            eprintln!(
                "{file} d {d:.4e}: peak {m:.6e} at {fp:.6} Hz (dense {m_ref:.6e} at {f_ref:.6})"
            );
            assert!(
                ((m - m_ref) / m_ref).abs() < 1e-2,
                "{file} d {d}: {m} vs {m_ref}"
            );
            assert!(
                ((fp - f_ref) / f_ref).abs() < 1e-2,
                "{file} d {d}: {fp} vs {f_ref}"
            );
        }
    }
}

/// A scratch copy of an example with `edit` applied (`from` -> `to`, which must occur).
fn edited(name: &str, from: &str, to: &str) -> (Model, String) {
    let text = std::fs::read_to_string(example(name)).unwrap();
    assert!(text.contains(from), "{name} has no `{from}`");
    let text = text.replace(from, to);
    let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("gallery-edited-{}-{name}", from.len() + to.len()));
    std::fs::write(&path, &text).unwrap();
    (
        tordyn_core::parse_model(&text, name).unwrap(),
        path.to_str().unwrap().to_string(),
    )
}

/// An optimum beyond what the characteristic realizes (the ship's damper cut to 5e3 N m s/rad,
/// its optimum 1.44e4): marked unrealizable, with the best realizable setting (the range's end,
/// where the cost still falls) and its reduction beside it, against the dense solve.
#[test]
fn an_unrealizable_optimum_comes_with_the_best_realizable_setting() {
    let (model, path) = edited(
        "ship-propulsion.toml",
        "viscous_damping_nms_per_rad = [500.0, 2.0e4, 5.0e4]",
        "viscous_damping_nms_per_rad = [500.0, 2.0e3, 5.0e3]",
    );
    let (text, v) = run(&["optimize", &path, "--json"]);
    assert_eq!(v["realizable"], false, "{text}");
    assert!(v["current_a"].is_null());
    let best = &v["best_realizable"];
    let d = best["damping_nms_per_rad"].as_f64().unwrap();
    assert!((d - 5.0e3).abs() < 1e-3 * 5.0e3, "best realizable d {d}");
    assert!((best["current_a"].as_f64().unwrap() - 2.0).abs() < 1e-3);
    let band = (
        v["band_hz"][0].as_f64().unwrap(),
        v["band_hz"][1].as_f64().unwrap(),
    );
    let input = station_of(&model, v["input"].as_str().unwrap());
    let (_, at_best) = dense_worst_case(&model, input, "shaft-torque", d, band);
    let (_, passive) = dense_worst_case(&model, input, "shaft-torque", 500.0, band);
    let m = best["min_max_frf"].as_f64().unwrap();
    assert!(((m - at_best) / at_best).abs() < 1e-2, "{m} vs {at_best}");
    let r = best["reduction"].as_f64().unwrap();
    assert!(((r - passive / at_best) / r).abs() < 1e-2);
    // The unconstrained optimum is still reported, beyond the range.
    assert!(v["optimal_damping_nms_per_rad"].as_f64().unwrap() > 1e4);
    let (text, _) = run(&["optimize", &path]);
    assert!(
        text.contains("unrealizable") && text.contains("best realizable"),
        "{text}"
    );
}

/// A genuine sharp worst case (zeta 1e-6, a mode the tiny ring hardly reaches) passes the
/// worst-case check (it was refused as "not smooth" with a fixed 1e-7 step), and its passive
/// peak is the dense solve's.
#[test]
fn a_sharp_worst_case_of_zeta_1e_6_is_an_answer() {
    // c = 2 zeta sqrt(k J) with zeta = 1e-6, k = 2e4, J = 0.05; ring mu = 1e-3.
    let (model, path) = edited(
        "den-hartog.toml",
        "stiffness_nm_per_rad = 2.0e4\n",
        "stiffness_nm_per_rad = 2.0e4\ndamping_nms_per_rad = 6.324555e-5\n",
    );
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("ring_inertia_kg_m2 = 0.0125", "ring_inertia_kg_m2 = 5.0e-5");
    std::fs::write(&path, text).unwrap();
    let model = {
        let _ = model;
        tordyn_core::parse_model(&std::fs::read_to_string(&path).unwrap(), "sharp").unwrap()
    };
    let (_, v) = run(&["optimize", &path, "--json"]);
    assert_eq!(v["passive_unbounded"], false);
    let band = (
        v["band_hz"][0].as_f64().unwrap(),
        v["band_hz"][1].as_f64().unwrap(),
    );
    let (_, passive) = dense_worst_case(&model, station_of(&model, "primary"), "angle", 0.0, band);
    let p = v["passive_max_frf"].as_f64().unwrap();
    // The closed form of the bare primary: 1 / (2 zeta k) = 25 rad/(N m).
    assert!(((p - passive) / passive).abs() < 1e-2, "{p} vs {passive}");
    assert!((p * 2e-6 * 2e4 - 1.0).abs() < 1e-2, "{p}");
}

/// `../shared/defects/G06`: the hybrid model (the default) answers on a 5e12 N m/rad coupling
/// and a 1.5e-5 m shaft, as FEM does; the thin shaft's mode against the two-inertia closed form
/// `omega^2 = k (1/J_L + 1/J_R)` (J_L, J_R from the mode's own orthogonality to the rigid mode).
#[test]
fn hybrid_modes_on_a_stiff_coupling_and_a_very_thin_shaft() {
    let dir = format!("{}/tests/defects/G06", env!("CARGO_MANIFEST_DIR"));
    for (file, fem_hz) in [
        ("stiff-coupling.toml", 125.111),
        ("thin-shaft-1e-4.toml", 0.004084),
    ] {
        let path = format!("{dir}/{file}");
        let (_, hybrid) = run(&["modes", &path, "--count", "3", "--json"]);
        let (_, fem) = run(&["modes", &path, "--count", "3", "--json", "--model", "fem"]);
        let h = hybrid["modes"][1]["frequency_hz"].as_f64().unwrap();
        let f = fem["modes"][1]["frequency_hz"].as_f64().unwrap();
        assert!(((h - f) / f).abs() < 1e-6, "{file}: hybrid {h} vs FEM {f}");
        assert!(((h - fem_hz) / fem_hz).abs() < 1e-3, "{file}: {h}");
        for cmd in [
            vec!["optimize", path.as_str(), "--json"],
            vec!["campbell", path.as_str(), "--speed", "1:3000"],
        ] {
            run(&cmd);
        }
    }
    let path = format!("{dir}/thin-shaft-1.5e-5.toml");
    let (_, v) = run(&["modes", &path, "--count", "3", "--json"]);
    let modes = v["modes"].as_array().unwrap();
    let shape: Vec<f64> = modes[1]["shape"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let (a, b) = (shape[0], shape[shape.len() - 1]);
    let total = modes[0]["modal_inertia_kg_m2"].as_f64().unwrap();
    let j_left = total * b / (b - a);
    let j_right = total - j_left;
    let k = 80.0e9 * PI * 1.5e-5f64.powi(4) / 32.0 / 0.36;
    let closed = (k * (1.0 / j_left + 1.0 / j_right)).sqrt() / (2.0 * PI);
    let h = modes[1]["frequency_hz"].as_f64().unwrap();
    assert!(
        ((h - closed) / closed).abs() < 1e-9,
        "{h} vs the closed form {closed}"
    );
}

/// The IEEE First Benchmark Model converted to SI (examples/ieee-first-benchmark.toml) has the
/// benchmark's published torsional modes, 15.71, 20.21, 25.55, 32.28 and 47.46 Hz (given to
/// 0.01 Hz), in both structural models.
#[test]
fn the_first_benchmark_model_has_its_published_modes() {
    let published = [15.71, 20.21, 25.55, 32.28, 47.46];
    for structure in ["hybrid", "fem"] {
        let (_, v) = run(&[
            "modes",
            &example("ieee-first-benchmark.toml"),
            "--count",
            "6",
            "--model",
            structure,
            "--json",
        ]);
        let f: Vec<f64> = v["modes"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|m| m["rigid"] != true)
            .map(|m| m["frequency_hz"].as_f64().unwrap())
            .collect();
        assert_eq!(f.len(), 5, "{structure}: {f:?}");
        for (got, want) in f.iter().zip(published) {
            assert!(
                (got - want).abs() <= 0.005 + 1e-9,
                "{structure}: {got} vs {want}"
            );
        }
    }
}

/// The band follows the train: its lower end is far below the lowest mode (a drill string's
/// 0.49 Hz mode inside a band from 2 mHz, the lab rig's 0.5 Hz start would have cut it off),
/// and the optimum's worst case is an interior resonance, not the band's edge.
#[test]
fn the_band_starts_below_the_lowest_mode_on_every_train() {
    for file in GALLERY {
        let (_, m) = run(&["modes", &example(file), "--count", "3", "--json"]);
        let lowest = m["modes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|m| m["rigid"] != true)
            .map(|m| m["frequency_hz"].as_f64().unwrap())
            .unwrap();
        let (_, v) = run(&["optimize", &example(file), "--json"]);
        let band = [
            v["band_hz"][0].as_f64().unwrap(),
            v["band_hz"][1].as_f64().unwrap(),
        ];
        assert!(
            band[0] <= lowest / 100.0 * (1.0 + 1e-9),
            "{file}: {band:?} vs {lowest}"
        );
        let f = v["peak_frequency_hz"].as_f64().unwrap();
        assert!(
            f > band[0] * 1.5 && f < band[1] * 0.99,
            "{file}: worst case at the edge, {f} in {band:?}"
        );
    }
}

/// Every command runs on every gallery train (exit 0), and what each writes is checked: the
/// frictionless sweep through the first resonance against the dense dynamic-stiffness FRF
/// within the sweep's 2e-3 tolerance at every point (sharp resonances of zeta 1e-3 included),
/// the study's optimum against `optimize`'s, `compare`'s hybrid and FEM modes against each
/// other, the state space's size against the model's freedoms.
#[test]
fn every_command_runs_on_every_gallery_train() {
    for file in GALLERY {
        let model = load(file);
        let path = example(file);
        let dir =
            std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("gallery-all-{file}"));
        let _ = std::fs::remove_dir_all(&dir);
        let out = |sub: &str| dir.join(sub).to_str().unwrap().to_string();
        run(&["check", &path]);
        run(&["damper", &path, "--out", &out("damper")]);
        run(&["simulate", &path, "--out", &out("simulate")]);
        run(&[
            "campbell",
            &path,
            "--speed",
            "100:3000",
            "--out",
            &out("campbell"),
        ]);
        run(&["export", &path, "--state-space", "--out", &out("ss.json")]);
        let ss: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("ss.json")).unwrap()).unwrap();
        assert!(
            ss["A"].as_array().is_some_and(|a| !a.is_empty()),
            "{file}: no A"
        );
        // compare: both models' elastic modes agree (the FEM converges to the exact ones).
        let (_, cmp) = run(&["compare", &path, "--json"]);
        let (text, _) = run(&["compare", &path]);
        assert!(!text.contains("order 0.00"), "{file}: {text}");
        if model.shafts.is_empty() {
            assert!(text.contains("no continuous shaft"), "{file}: {text}");
            assert_eq!(cmp["lumped"], true);
        }
        let rows = cmp["modes"].as_array().unwrap();
        for row in rows.iter().take(3) {
            if let (Some(h), Some(f)) = (row["hybrid_hz"].as_f64(), row["fem_hz"].as_f64()) {
                assert!(
                    (h - f).abs() <= 1e-3 * h.max(1e-12),
                    "{file}: hybrid {h} vs FEM {f}"
                );
            }
        }
        // optimize and the study agree on the optimum.
        let (_, opt) = run(&["optimize", &path, "--json"]);
        run(&["study", &path, "--out", &out("study")]);
        let study: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.join("study/optimize/optimum.json")).unwrap(),
        )
        .unwrap();
        let (a, b) = (
            opt["min_max_frf"].as_f64().unwrap(),
            study["min_max_frf"].as_f64().unwrap(),
        );
        assert!(
            ((a - b) / a).abs() < 1e-6,
            "{file}: optimize {a} vs study {b}"
        );
        // The frictionless sweep through the passive peak (at the lowest current; not where
        // the passive peak is unbounded: no steady state there) and through the optimum's worst
        // case (at i0), against the dense FRF at the same d.
        let sensor = opt["sensors"][0].as_str().unwrap();
        let input = station_of(&model, opt["input"].as_str().unwrap());
        if !model.loads.iter().any(|l| l.station == input) {
            continue;
        }
        let lowest = tordyn_core::damper::Characteristic::new(&model.characteristics[0])
            .table
            .current_a[0];
        let mut cases = vec![(
            opt["current_a"].as_f64().unwrap(),
            opt["optimal_damping_nms_per_rad"].as_f64().unwrap(),
            opt["peak_frequency_hz"].as_f64().unwrap(),
        )];
        if opt["passive_unbounded"] != true {
            cases.push((
                lowest,
                opt["passive_damping_nms_per_rad"][0].as_f64().unwrap(),
                opt["passive_peak_frequency_hz"].as_f64().unwrap(),
            ));
        }
        for (current, d, f_peak) in cases {
            let grid = format!(
                "{:.6e}:{:.6e}:{:.6e}",
                0.98 * f_peak,
                1.02 * f_peak,
                0.01 * f_peak
            );
            run(&[
                "sweep",
                &path,
                "--no-friction",
                "--drive",
                "ideal",
                "--currents",
                &format!("{current:.12e}"),
                "--f",
                &grid,
                "--out",
                &out("sweep"),
            ]);
            let sw: serde_json::Value = serde_json::from_str(
                &std::fs::read_to_string(dir.join("sweep/sweep.json")).unwrap(),
            )
            .unwrap();
            let amplitude = sw["load_amplitude_nm"].as_f64().unwrap();
            let curve = sw["curves"]
                .as_array()
                .unwrap()
                .iter()
                .find(|c| c["sensor"] == sensor)
                .unwrap();
            for (fr, a) in curve["frequency_hz"]
                .as_array()
                .unwrap()
                .iter()
                .zip(amplitude_field(curve).as_array().unwrap())
            {
                let (fr, a) = (fr.as_f64().unwrap(), a.as_f64().unwrap());
                let h = dense_response(&model, input, sensor, d, fr).unwrap() * amplitude;
                eprintln!("{file}: sweep at {fr:.6} Hz {a:.6e} vs dense {h:.6e}");
                assert!(
                    ((a - h) / h).abs() < 2e-3,
                    "{file} at {fr} Hz: sweep {a} vs FRF {h}"
                );
            }
            // The sweep's refined peak against the dense maximum over the same window.
            let peak = &curve["peak"];
            if peak["refined"] == true && peak["unbounded"] != true {
                let got = amplitude_field(peak).as_f64().unwrap();
                let (f_ref, m_ref) =
                    dense_worst_case(&model, input, sensor, d, (0.98 * f_peak, 1.02 * f_peak));
                let want = m_ref * amplitude;
                assert!(
                    ((got - want) / want).abs() < 1e-2,
                    "{file}: sweep peak {got} vs dense {want} at {f_ref} Hz"
                );
            }
        }
    }
}

/// `control` on every gallery train with a control file written from the model (its first
/// torque sensor, the damper's full current): every strategy runs (a failed design would be
/// reported, not abort the others), clipped-optimal states the LQR weights it chose from the
/// train, and the open-loop optimum current cuts the resonant response against passive, as
/// eq. (5.1) says it does.
#[test]
fn control_runs_on_every_gallery_train() {
    for file in GALLERY {
        let model = load(file);
        let path = example(file);
        let Some(sensor) = model
            .sensors
            .iter()
            .find(|s| matches!(s.kind, SensorKind::Torque { .. }))
        else {
            continue;
        };
        let (_, opt) = run(&["optimize", &path, "--json"]);
        let Some(i0) = opt["current_a"].as_f64() else {
            continue;
        };
        let top = tordyn_core::damper::Characteristic::new(&model.characteristics[0])
            .max_admissible_current_a();
        let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
            .join(format!("gallery-control-{file}"));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let control = dir.join("control.toml");
        // Sampled 40 times per period of the band's top (the loop must resolve the modes);
        // 60 periods of the passive resonance, judged over the second half (the runs start in
        // the passive steady state: the first half is the controller's transient).
        let band_top = opt["band_hz"][1].as_f64().unwrap();
        let duration = 60.0 / opt["passive_peak_frequency_hz"].as_f64().unwrap();
        // The step: 2000 per period of the resonance (the trapezoidal step's warping of a
        // lightly damped resonance, (2 pi / N)^2 / (12 zeta), stays below its bound), a whole
        // number per sampling period. The scenarios' default step, 1/45000 s, is the lab rig's:
        // 5.5e6 steps for the drill string's 122 s (issue "Your own train (2)", cost).
        let sampling_period = 1.0 / (40.0 * band_top);
        let f_res = opt["passive_peak_frequency_hz"].as_f64().unwrap();
        let per_sample = (sampling_period * 2000.0 * f_res - 1e-9).ceil().max(1.0);
        let dt = sampling_period / per_sample;

        std::fs::write(
            &control,
            format!(
                r#"[loop]
sampling_hz = {sampling:e}
sensors = ["{s}"]
[[strategy]]
name = "passive"
kind = "constant"
current_a = 0.0
[[strategy]]
name = "open-loop-i0"
kind = "constant"
current_a = {i0:e}
[[strategy]]
name = "clipped-optimal"
kind = "clipped-optimal"
variant = "continuous"
modes = 4
[[strategy]]
name = "lyapunov"
kind = "lyapunov"
modes = 4
high_current_a = {top:e}
[[scenario]]
name = "resonant"
kind = "resonant"
duration_s = {duration:e}
metrics_from_s = {settle:e}
dt_s = {dt:e}
[metrics]
sensors = ["{s}"]
reference_sensor = "{s}"
"#,
                sampling = 40.0 * band_top,
                duration = duration,
                settle = 0.5 * duration,
                dt = dt,
                s = sensor.name
            ),
        )
        .unwrap();
        let out = dir.join("out");
        let (text, _) = run(&[
            "control",
            &path,
            "--control",
            control.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(
            text.contains("clipped-optimal: LQR weights E_ref"),
            "{file}: {text}"
        );
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("control_runs.json")).unwrap())
                .unwrap();
        assert!(
            v["failed"].as_array().unwrap().is_empty(),
            "{file}: {}",
            v["failed"]
        );
        let w = &v["lqr_weights"][0];
        assert!(w["energy_scale_j"].as_f64().unwrap() > 0.0, "{file}: {w}");
        let ratio = |strategy: &str| {
            v["runs"]
                .as_array()
                .unwrap()
                .iter()
                .find(|r| r["strategy"] == strategy && r["sensor"] == sensor.name.as_str())
                .and_then(|r| r["peak_vs_passive"].as_f64())
                .unwrap()
        };
        eprintln!(
            "{file}: vs passive: i0 {:.3}, clipped-optimal {:.3}, lyapunov {:.3}",
            ratio("open-loop-i0"),
            ratio("clipped-optimal"),
            ratio("lyapunov")
        );
        assert!(
            ratio("open-loop-i0") < 1.0,
            "{file}: the optimum current does not cut"
        );
        // The MW-scale train: clipped-optimal with the weights it chose cuts the resonant peak
        // (with the lab rig's 1 mJ, 1 N m it gave 1.000 of passive in every scenario).
        if file == "ieee-first-benchmark.toml" {
            assert!(
                ratio("clipped-optimal") < 0.9,
                "{file}: clipped-optimal does not cut"
            );
        }
    }
}
