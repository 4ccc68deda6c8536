//! libFuzzer target: bytes accepted as a model go through the cheap analyses (four FEM and four
//! hybrid modes, the FEM, exact and modal FRF at a few frequencies); every number must be
//! finite or the analysis must return an error. Models whose FEM mesh exceeds 5000 elements are skipped:
//! legitimate but slow, and libFuzzer would report them as timeouts.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tordyn_core::frequency_response::{evaluator, Path};
use tordyn_core::modal::{analyze_modes, ModeOptions, StructuralModel};
use tordyn_core::model::{parse_model_bytes, ElementId};
use tordyn_core::units::hz_to_rad_s;

fuzz_target!(|data: &[u8]| {
    let Ok(model) = parse_model_bytes(data, "fuzz.toml") else {
        return;
    };
    let elements: usize = model
        .links
        .iter()
        .filter(|l| matches!(l.element, ElementId::Shaft(_)))
        .map(|l| model.mesh.elements_for(model.element_length_m(l.element)))
        .sum();
    if elements > 5_000 {
        return;
    }
    for structure in [StructuralModel::Fem, StructuralModel::Hybrid] {
        let opts = ModeOptions {
            structure,
            count: 4,
            ..ModeOptions::default()
        };
        let Ok(a) = analyze_modes(&model, &opts) else {
            continue;
        };
        for m in &a.modes {
            let numbers = [m.frequency_hz, m.modal_inertia_kg_m2]
                .into_iter()
                .chain(m.damping_ratio)
                .chain(m.damped_frequency_hz)
                .chain(m.shape.iter().copied())
                .chain(m.kinetic_energy.iter().map(|e| e.fraction))
                .chain(m.strain_energy.iter().flatten().map(|e| e.fraction))
                .chain(m.sensors.iter().map(|s| s.value));
            for v in numbers {
                assert!(v.is_finite(), "mode {}: {v}", m.index);
            }
        }
    }
    let input = model
        .loads
        .first()
        .map_or(model.stations.len() - 1, |l| l.station);
    let d = vec![0.5; model.dampers.len()];
    for path in [Path::Fem, Path::Exact, Path::Modal] {
        let Ok(response) = evaluator(&model, path, 150.0) else {
            continue;
        };
        for sensor in &model.sensors {
            for f_hz in [1e-3, 10.0, 54.4, 150.0] {
                if let Ok(z) = response.response(input, &sensor.kind, &d, hz_to_rad_s(f_hz)) {
                    assert!(
                        z.re.is_finite() && z.im.is_finite(),
                        "{}: {z}",
                        path.as_str()
                    );
                }
            }
        }
    }
});
