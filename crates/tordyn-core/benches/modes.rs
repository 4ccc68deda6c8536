//! Lowest 10 modes of a uniform free-free chain of 10^2 ... 10^5 elements: Sturm bisection and
//! inverse iteration on the tridiagonal pencil should grow linearly with the element count.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use tordyn_core::modal::{analyze_modes, ModeOptions};
use tordyn_core::model::{MassFormulation, MeshSettings};
use tordyn_core::parse_model;

const SIZES: [usize; 4] = [100, 1_000, 10_000, 100_000];

fn uniform_chain() -> tordyn_core::Model {
    let text = "[[material]]\nname = \"steel\"\nshear_modulus_pa = 80e9\ndensity_kg_m3 = 7850.0\n\
                [[station]]\nname = \"a\"\n[[station]]\nname = \"b\"\n\
                [[shaft]]\nname = \"s\"\nfrom = \"a\"\nto = \"b\"\nlength_m = 2.0\nouter_diameter_m = 0.05\nmaterial = \"steel\"\nretardation_time_s = 1e-5\n";
    parse_model(text, "bench.toml").unwrap()
}

fn lowest_ten_modes(c: &mut Criterion) {
    let model = uniform_chain();
    let mut group = c.benchmark_group("lowest_10_modes_uniform_chain");
    group.sample_size(10);
    for n in SIZES {
        for damped in [false, true] {
            let options = ModeOptions {
                count: 10,
                damped,
                mesh: Some(MeshSettings {
                    max_element_length_m: f64::INFINITY,
                    elements_per_segment: n,
                    mass: MassFormulation::Consistent,
                }),
                ..ModeOptions::default()
            };
            let name = if damped {
                "undamped+damped"
            } else {
                "undamped"
            };
            group.bench_with_input(BenchmarkId::new(name, n), &options, |b, o| {
                b.iter(|| analyze_modes(&model, o).unwrap())
            });
        }
    }
    group.finish();
}

criterion_group!(benches, lowest_ten_modes);
criterion_main!(benches);
