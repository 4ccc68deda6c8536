//! The report's figures, each with a caption made from the model and the results (names,
//! frequencies, currents, whether a reduction is a cut) and links to the files of its data.

use std::path::Path;

use tordyn_core::damper::{Characteristic, TorqueLaw};
use tordyn_core::Model;

use tordyn_core::modal::band::ModePair;

use super::summary::{Summary, CUT_FACTOR, PEAK_SHIFT};
use super::{hz, list, number};
use crate::commands::study::StudyRun;

/// One figure: title, caption (plain text, escaped when written) and its SVG below the study
/// directory.
pub struct Figure {
    pub title: String,
    pub caption: String,
    pub file: String,
}

fn fig(title: impl Into<String>, caption: impl Into<String>, file: &str) -> Figure {
    Figure {
        title: title.into(),
        caption: caption.into(),
        file: file.into(),
    }
}

/// "damper `a` at station `b`" for every damper.
fn dampers_at(model: &Model) -> String {
    list(
        &model
            .dampers
            .iter()
            .map(|d| format!("`{}` at `{}`", d.name, model.stations[d.station].name))
            .collect::<Vec<_>>(),
    )
}

/// How each damper's fluid is simulated in the time domain.
fn laws(model: &Model) -> String {
    let mut names: Vec<&str> = model
        .dampers
        .iter()
        .map(|d| match d.law {
            TorqueLaw::Bingham => "exact Bingham stick-slip of the rings (eq. 2.1)",
            TorqueLaw::Tanh { .. } => "the tanh-regularized friction law",
            TorqueLaw::BoucWen(_) => "Bouc-Wen hysteresis",
        })
        .collect();
    names.dedup();
    list(&names.iter().map(|s| s.to_string()).collect::<Vec<_>>())
}

/// The modes inside the study's band (at most three; the lowest one always).
fn band_modes(study: &StudyRun) -> Vec<&ModePair> {
    let top = study.settings.band_hz[1];
    study
        .band
        .modes
        .iter()
        .enumerate()
        .filter(|(k, m)| *k == 0 || m.free_hz <= top)
        .map(|(_, m)| m)
        .take(3)
        .collect()
}

/// The elastic frequencies inside the band (exact, free or locked rings), Hz.
fn modes_hz(study: &StudyRun, locked: bool) -> Vec<f64> {
    band_modes(study)
        .iter()
        .map(|m| if locked { m.locked_hz } else { m.free_hz })
        .collect()
}

fn excitation(s: &Summary) -> String {
    match &s.load {
        Some((name, station)) => format!("the harmonic load `{name}` at station `{station}`"),
        None => "a harmonic torque at the last station".into(),
    }
}

/// The sentence on the sweep's peaks: a cut (with the threshold) or by how much they fell.
fn sweep_verdict(s: &Summary) -> String {
    let mut parts = Vec::new();
    for p in &s.sweep {
        let first = &p.peaks[0];
        let fall = 100.0 * (1.0 - 1.0 / p.reduction);
        let claim = if p.is_cut {
            format!(
                "`{}`: the peak is cut by {}x (from {} A to {} A)",
                p.sensor,
                number(p.reduction, 2),
                number(first.current_a, 2),
                number(p.best_current_a, 2)
            )
        } else if p.best_current_a == first.current_a {
            format!(
                "`{}`: no current lowers the peak below its value at {} A",
                p.sensor,
                number(first.current_a, 2)
            )
        } else {
            format!(
                "`{}`: {} A lowers the peak by {:.0} % ({}x), no cut",
                p.sensor,
                number(p.best_current_a, 2),
                fall,
                number(p.reduction, 2)
            )
        };
        let last = p.peaks.last().expect("peaks");
        let moved = (first.frequency_hz - last.frequency_hz) / first.frequency_hz;
        let shift = if moved > PEAK_SHIFT {
            format!(
                "; at {} A the lock-up moves it down from {} to {}",
                number(last.current_a, 2),
                hz(first.frequency_hz),
                hz(last.frequency_hz)
            )
        } else {
            String::new()
        };
        parts.push(format!("{claim}{shift}"));
    }
    format!(
        "{}. (This report calls a reduction a cut from a factor {} on.)",
        parts.join("; "),
        number(CUT_FACTOR, 2)
    )
}

/// Every figure of the study that was written, in the report's order.
pub fn figures(model: &Model, out: &Path, study: &StudyRun, s: &Summary) -> Vec<Figure> {
    let free = modes_hz(study, false);
    let locked = modes_hz(study, true);
    let hz_list = |v: &[f64]| list(&v.iter().map(|f| hz(*f)).collect::<Vec<_>>());
    let mut out_figs = vec![
        fig(
            "Mode shapes, rings free (hybrid model)",
            format!(
                "Angle of every station in the lowest modes, from the exact eigenfunctions of the continuous macro-elements; elastic modes in the band at {}. The rings of {} are free, coupled to their stations only through the fluid.",
                hz_list(&free),
                dampers_at(model)
            ),
            "modes-hybrid-free/modes.svg",
        ),
        fig(
            "Mode shapes, rings locked",
            {
                let moved: Vec<String> = band_modes(study)
                    .iter()
                    .map(|m| {
                        format!(
                            "mode {} from {} to {} ({:.1} %)",
                            m.mode,
                            hz(m.free_hz),
                            hz(m.locked_hz),
                            -100.0 * m.shift
                        )
                    })
                    .collect();
                format!(
                    "The same with the rings stuck to their stations (the lock-up at high current): the added ring inertia moves {}.",
                    list(&moved)
                )
            },
            "modes-hybrid-locked/modes.svg",
        ),
        fig(
            "FEM against the hybrid model",
            "Relative error of the finite-element frequencies against the exact ones as the mesh is refined; the fitted slope is the observed order of convergence.",
            "compare/compare.svg",
        ),
    ];
    let characteristics: Vec<String> = model
        .characteristics
        .iter()
        .filter(|c| {
            model
                .dampers
                .iter()
                .any(|d| std::ptr::eq(&model.characteristics[d.characteristic], *c))
        })
        .map(|c| {
            let top = Characteristic::new(c).max_admissible_current_a();
            let table_end = c.current_a[c.current_a.len() - 1];
            if c.extrapolate && top > table_end {
                format!(
                    "`{}` (table to {} A, extrapolated, dashed, up to {} A)",
                    c.name,
                    number(table_end, 2),
                    number(top, 2)
                )
            } else {
                format!("`{}` (table to {} A)", c.name, number(table_end, 2))
            }
        })
        .collect();
    out_figs.push(fig(
        "MR damper characteristics (paper Figs. 4-5)",
        format!(
            "Friction torque and viscous coefficient against coil current, as the model file gives them: characteristic {} of {}.",
            list(&characteristics),
            dampers_at(model)
        ),
        "damper/damper_characteristic.svg",
    ));
    out_figs.push(fig(
        "Damper torque against slip speed",
        format!(
            "Eq. (2.1) at the study's currents ({} A): the friction step M_F(i) plus the viscous slope d(i).",
            list(&study.settings.currents_a.iter().map(|c| number(*c, 2)).collect::<Vec<_>>())
        ),
        "damper/damper_torque.svg",
    ));
    out_figs.push(fig(
        "Frequency response over frequency and damping (paper Fig. 7)",
        format!(
            "Linear FRF, torque at `{}` per N m of {}, friction neglected, as a function of load frequency and damper coefficient d: small d leaves the free-ring resonances ({}), large d locks the rings ({}); the optimum lies between.",
            s.sensor,
            excitation(s),
            hz_list(&free),
            hz_list(&locked)
        ),
        "frf/frf_surface.svg",
    ));
    if let Ok(frf) = crate::commands::study::read_json(&out.join("frf/frf.json")) {
        let ds: Vec<String> = frf["curves"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(|c| c["d_nms_per_rad"].as_f64())
            .map(|d| number(d, 3))
            .collect();
        out_figs.push(fig(
            "Frequency response, amplitude and phase (Bode pair)",
            format!(
                "The linear FRF at `{}` for d = {} N m s/rad (the damper's d at 0, 0.5 and 1 A where its table has them, and the surface's largest d): amplitude on a log axis, phase unwrapped along frequency.",
                s.sensor,
                list(&ds)
            ),
            "frf/frf_curves.svg",
        ));
    }
    let in_band = band_modes(study).len();
    let best = s
        .root_locus_best
        .iter()
        .filter(|(m, _, _)| *m <= in_band)
        .map(|(m, d, z)| {
            format!(
                "mode {m}: {:.1} % at d = {} N m s/rad",
                100.0 * z,
                number(*d, 3)
            )
        })
        .collect::<Vec<_>>();
    out_figs.push(fig(
        "Root locus of the optimum",
        format!(
            "Damped natural frequencies and damping ratios as the damper coefficient grows from the free-ring to the locked-ring modes; d0 = {} N m s/rad is marked. Largest damping ratio along each branch: {}.",
            number(s.optimum["optimal_damping_nms_per_rad"].as_f64().unwrap_or(f64::NAN), 3),
            list(&best)
        ),
        "optimize/root_locus.svg",
    ));
    let currents: Vec<String> = study
        .simulated_currents
        .iter()
        .map(|(c, why)| format!("{} A ({why})", number(*c, 3)))
        .collect();
    out_figs.push(fig(
        "Time histories at resonance (paper Figs. 8-9)",
        format!(
            "Dynamic torques under {} at {} (the passive FRF peak), for {}, with {}.",
            excitation(s),
            hz(s.optimum["passive_peak_frequency_hz"]
                .as_f64()
                .unwrap_or(f64::NAN)),
            list(&currents),
            laws(model)
        ),
        "simulate/simulate.svg",
    ));
    let drive = if study.machines {
        let motors: Vec<String> = model
            .motors
            .iter()
            .map(|m| format!("`{}`", m.name))
            .collect();
        let machines: Vec<String> = model
            .loads
            .iter()
            .filter(|l| l.machine.is_some())
            .map(|l| format!("`{}`", l.name))
            .collect();
        let mut d = format!("with the motor {}", list(&motors));
        if !machines.is_empty() {
            d += &format!(" and the load machine {}", list(&machines));
        }
        d + " in the loop"
    } else {
        "with an ideal drive (the model has no asynchronous motor)".into()
    };
    let last_panel = if study.machines {
        " The last panel is the motor's own torque at the load frequency."
    } else {
        ""
    };
    out_figs.push(fig(
        "Amplitude characteristics (paper Figs. 10-11)",
        format!(
            "Steady-state amplitude at the load frequency against load frequency for each current, {drive}. {}{last_panel}",
            sweep_verdict(s)
        ),
        "sweep/sweep.svg",
    ));
    if study.machines {
        let starts = crate::commands::study::read_json(&out.join("startup/startup.json"))
            .map_or(true, |st| st["starts"] != false);
        out_figs.push(fig(
            "Direct-on-line start-up",
            if starts {
                "The motor switched on at standstill against the loads' mean torque: speed, electro-magnetic torque (eq. 4.1), stator current, and the torques in the train as the run-up passes the resonances."
            } else {
                "The motor switched on at standstill against the loads' mean torque, which exceeds its starting torque: it does not start (a stall, the train pushed backwards by the load), so no resonance is passed."
            },
            "startup/startup.svg",
        ));
    }
    if let Ok(c) = crate::commands::study::read_json(&out.join("campbell/campbell.json")) {
        let range = crate::output::plot::ticks::linear_label;
        let speeds = &c["speed_range_rpm"];
        let failures: Vec<String> = c["crossings"]
            .as_array()
            .into_iter()
            .flatten()
            .filter(|x| x["pass"] == false)
            .map(|x| {
                format!(
                    "{} with {} ({:.1} %)",
                    x["natural"].as_str().unwrap_or("-"),
                    x["excitation"].as_str().unwrap_or("-"),
                    100.0 * x["margin"].as_f64().unwrap_or(f64::NAN)
                )
            })
            .collect();
        let count = c["crossings"].as_array().map_or(0, Vec::len);
        let required = 100.0 * c["required_margin"].as_f64().unwrap_or(f64::NAN);
        let verdict = if failures.is_empty() {
            format!("all {count} keep the {required:.0} % margin of API 684")
        } else {
            format!(
                "{} of {count} fall short of the {required:.0} % margin of API 684: {}",
                failures.len(),
                list(&failures)
            )
        };
        out_figs.push(fig(
            "Interference (Campbell) diagram",
            format!(
                "Natural frequencies (rings free solid, locked dashed) against running speed, with the shaft orders, the supply frequency and its second harmonic, and twice the slip frequency; operating range {} to {} rpm (nominal to synchronous speed of the motor). Crossings and constant lines: {verdict}.",
                range(speeds[0].as_f64().unwrap_or(f64::NAN), 1.0),
                range(speeds[1].as_f64().unwrap_or(f64::NAN), 1.0),
            ),
            "campbell/campbell.svg",
        ));
    }
    out_figs.retain(|f| out.join(&f.file).exists());
    out_figs
}
