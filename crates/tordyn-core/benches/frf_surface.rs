//! The full lab-rig FRF surface of paper Fig. 7: 1501 frequencies x 101 damping values, on
//! all cores (rayon over the damping values), FEM and exact hybrid paths.

use criterion::{criterion_group, criterion_main, Criterion};
use tordyn_core::frequency_response::surface::{frf_surface, DamperSetting};
use tordyn_core::frequency_response::{evaluator, Path};
use tordyn_core::parse_model;

fn surface(c: &mut Criterion) {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/lab-rig.toml"
    ))
    .unwrap();
    let rig = parse_model(&text, "lab-rig.toml").unwrap();
    let input = rig.station("brake").unwrap();
    let sensor = rig.sensor("torque-meter-I").unwrap().kind;
    let freqs: Vec<f64> = (0..1501).map(|i| (0.1 * i as f64).max(1e-3)).collect();
    let ds: Vec<f64> = (0..101).map(|j| 0.05 * j as f64).collect();
    let mut g = c.benchmark_group("lab_rig_frf_surface_1501x101");
    g.sample_size(10);
    for path in [Path::Fem, Path::Exact, Path::Modal] {
        let r = evaluator(&rig, path, 150.0).unwrap();
        g.bench_function(path.as_str(), |b| {
            b.iter(|| {
                frf_surface(
                    r.as_ref(),
                    2,
                    input,
                    &sensor,
                    &freqs,
                    &ds,
                    &DamperSetting::AllEqual,
                )
                .unwrap()
            })
        });
    }
    g.finish();
}

criterion_group!(benches, surface);
criterion_main!(benches);
