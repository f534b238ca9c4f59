//! One quadrature-point update with tangent, for the materials the solver meets most, and
//! the solver's per-iteration path: a step prepared once (`prepare_step`), then evaluated
//! with tangent and as a stress-only trial without the new state (`update_prepared`).
//!
//! `cargo bench -p tnt-constitutive --bench update`

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Matrix3;
use std::hint::black_box;
use tnt_constitutive::{Kinetics, Material, Network, Volumetric};

fn materials() -> Vec<(&'static str, Material)> {
    let dynamic = |g: f64, k: f64| Network::Dynamic {
        shear_modulus: g,
        kinetics: Kinetics::Constant { detachment_rate: k },
    };
    let ok = |r: Result<Material, _>| r.unwrap_or_else(|e| panic!("{e}"));
    vec![
        ("static_compressible", ok(Material::neo_hookean(1.3, 50.0))),
        (
            "hybrid_zona",
            ok(Material::try_new(
                Volumetric::quadratic(50.0),
                vec![Network::Static { shear_modulus: 1.3 }, dynamic(0.51, 0.112)],
            )),
        ),
        (
            "incompressible_cytoplasm",
            ok(Material::try_new(
                Volumetric::Incompressible,
                vec![dynamic(0.1, 1.0)],
            )),
        ),
        (
            "hybrid_zona_bell",
            ok(Material::try_new(
                Volumetric::quadratic(50.0),
                vec![
                    Network::Static { shear_modulus: 1.3 },
                    Network::Dynamic {
                        shear_modulus: 0.51,
                        kinetics: Kinetics::Bell {
                            detachment_rate: 0.112,
                            force_scale: 0.2,
                        },
                    },
                ],
            )),
        ),
    ]
}

fn bench_update(c: &mut Criterion) {
    let f_n = Matrix3::new(1.05, 0.1, 0.0, 0.02, 0.97, 0.0, 0.0, 0.0, 1.01);
    let f = Matrix3::new(1.06, 0.11, 0.0, 0.02, 0.965, 0.0, 0.0, 0.0, 1.012);
    let mut group = c.benchmark_group("point_update_with_tangent");
    for (name, m) in materials() {
        let mut state = vec![0.0; m.state_len()];
        m.init_state(&mut state);
        let mut next = state.clone();
        // put the state somewhere non-trivial
        let _ = m.update(&Matrix3::identity(), &f_n, 0.5, &state.clone(), &mut state);
        group.bench_function(name, |b| {
            b.iter(|| {
                black_box(
                    m.update(
                        black_box(&f_n),
                        black_box(&f),
                        black_box(0.05),
                        &state,
                        &mut next,
                    )
                    .map(|r| r.stress[(0, 1)]),
                )
            })
        });
    }
    group.finish();
}

fn bench_prepared(c: &mut Criterion) {
    let f_n = Matrix3::new(1.05, 0.1, 0.0, 0.02, 0.97, 0.0, 0.0, 0.0, 1.01);
    let f = Matrix3::new(1.06, 0.11, 0.0, 0.02, 0.965, 0.0, 0.0, 0.0, 1.012);
    let dt = 0.05;
    for (label, with_tangent) in [
        ("point_update_prepared_with_tangent", true),
        ("point_update_prepared_stress_trial", false),
    ] {
        let mut group = c.benchmark_group(label);
        for (name, m) in materials() {
            let mut state = vec![0.0; m.state_len()];
            m.init_state(&mut state);
            let _ = m.update(&Matrix3::identity(), &f_n, 0.5, &state.clone(), &mut state);
            let mut cache = vec![0.0; m.step_cache_len()];
            m.prepare_step(&f_n, dt, &state, &mut cache)
                .unwrap_or_else(|e| panic!("{e}"));
            let mut next = state.clone();
            let volumetric = !m.is_incompressible();
            group.bench_function(name, |b| {
                b.iter(|| {
                    let mut t = nalgebra::SMatrix::<f64, 6, 9>::zeros();
                    let (state_new, tangent) = if with_tangent {
                        (Some(&mut next[..]), Some(&mut t))
                    } else {
                        (None, None)
                    };
                    black_box(
                        m.update_prepared(
                            black_box(&f),
                            dt,
                            &cache,
                            state_new,
                            volumetric,
                            tangent,
                        )
                        .map(|s| s[(0, 1)]),
                    )
                })
            });
        }
        group.finish();
    }
}

criterion_group!(benches, bench_update, bench_prepared);
criterion_main!(benches);
