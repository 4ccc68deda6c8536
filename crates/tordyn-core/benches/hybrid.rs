//! Hybrid model: exact natural frequencies of a 10^3-segment stepped chain, and the exact
//! frequency response at 1501 frequencies (lab rig and the stepped chain).

use criterion::{criterion_group, criterion_main, Criterion};
use tordyn_core::assembly::{HybridModel, RingState};
use tordyn_core::frequency_response::exact::ExactResponse;
use tordyn_core::frequency_response::Response;
use tordyn_core::modal::exact::exact_modes;
use tordyn_core::units::hz_to_rad_s;
use tordyn_core::{parse_model, Model};

/// 1000 segments of 50 mm alternating 30/40 mm diameter, a 0.01 kg m^2 disk every 10th station.
fn stepped_chain(segments: usize) -> Model {
    let mut s = String::from(
        "[[material]]\nname = \"steel\"\nshear_modulus_pa = 80e9\ndensity_kg_m3 = 7850.0\n",
    );
    for i in 0..=segments {
        s += &format!("[[station]]\nname = \"s{i}\"\n");
        if i % 10 == 0 {
            s += &format!(
                "[[rigid_body]]\nname = \"disk{i}\"\nstation = \"s{i}\"\ninertia_kg_m2 = 0.01\n"
            );
        }
    }
    for i in 0..segments {
        let d = if i % 2 == 0 { 0.03 } else { 0.04 };
        s += &format!("[[shaft]]\nname = \"e{i}\"\nfrom = \"s{i}\"\nto = \"s{}\"\nlength_m = 0.05\nouter_diameter_m = {d}\nmaterial = \"steel\"\nretardation_time_s = 1e-5\n", i + 1);
    }
    s += "[[sensor]]\nname = \"t\"\nkind = \"torque\"\nelement = \"e10\"\n";
    parse_model(&s, "stepped.toml").unwrap()
}

fn lab_rig() -> Model {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/lab-rig.toml"
    ))
    .unwrap();
    parse_model(&text, "lab-rig.toml").unwrap()
}

fn frf_sweep(model: &Model, input: usize, sensor: &str, d: f64) -> f64 {
    let r = ExactResponse::new(model, hz_to_rad_s(150.0));
    let s = model.sensor(sensor).unwrap().kind;
    let dampers = vec![d; model.dampers.len()];
    (0..1501)
        .map(|i| {
            r.response(input, &s, &dampers, hz_to_rad_s(0.1 * i as f64 + 1e-3))
                .unwrap()
                .norm()
        })
        .sum()
}

fn hybrid(c: &mut Criterion) {
    let chain = stepped_chain(1000);
    let mut g = c.benchmark_group("hybrid");
    g.sample_size(10);
    g.bench_function("natural_frequencies_10_modes_1000_segments", |b| {
        let h = HybridModel::new(&chain, RingState::Free);
        b.iter(|| exact_modes(&h, 10).unwrap())
    });
    g.bench_function("exact_frf_1501_frequencies_1000_segments", |b| {
        b.iter(|| frf_sweep(&chain, 0, "t", 0.0))
    });
    let rig = lab_rig();
    let brake = rig.station("brake").unwrap();
    g.bench_function("exact_frf_1501_frequencies_lab_rig", |b| {
        b.iter(|| frf_sweep(&rig, brake, "torque-meter-I", 1.3))
    });
    g.finish();
}

criterion_group!(benches, hybrid);
criterion_main!(benches);
