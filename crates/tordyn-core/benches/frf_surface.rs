//! The full lab-rig FRF surface of paper Fig. 7: 1501 frequencies x 101 damping values, on
//! all cores (rayon over the frequencies), FEM, exact hybrid and modal paths; and the cost per
//! (frequency, d) point on an 11-DOF lumped train on one thread (criterion's throughput is
//! points per second).

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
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

fn per_point(c: &mut Criterion) {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/benches/data/lumped-11.toml"
    ))
    .unwrap();
    let train = parse_model(&text, "lumped-11.toml").unwrap();
    let input = train.station("s10").unwrap();
    let sensor = train.sensor("torque-meter-I").unwrap().kind;
    let freqs: Vec<f64> = (0..1501).map(|i| (0.1 * i as f64).max(1e-3)).collect();
    let ds: Vec<f64> = (0..101).map(|j| 0.05 * j as f64).collect();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let mut g = c.benchmark_group("lumped_11_dof_frf_per_point_one_thread");
    g.sample_size(20);
    g.throughput(Throughput::Elements((freqs.len() * ds.len()) as u64));
    for path in [Path::Fem, Path::Exact] {
        let r = evaluator(&train, path, 150.0).unwrap();
        g.bench_function(path.as_str(), |b| {
            b.iter(|| {
                one.install(|| {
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
            })
        });
    }
    g.finish();
}

criterion_group!(benches, surface, per_point);
criterion_main!(benches);
