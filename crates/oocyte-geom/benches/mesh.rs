//! Mesh generation time per preset for the default oocyte (R = 75 um, zona 15 um), half and
//! quarter sections, plus the one-body sphere. Element, node and dof counts are printed.
//!
//! Run: `cargo bench -p oocyte-geom --bench mesh`

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use oocyte_geom::{Body, MeshPreset, Section, generate};

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("generate");
    let bodies = [
        (
            "oocyte",
            Body::Oocyte {
                radius_um: 75.0,
                zona_thickness_um: 15.0,
            },
        ),
        ("sphere", Body::Sphere { radius_um: 75.0 }),
    ];
    for (name, body) in bodies {
        for section in [Section::Half, Section::Quarter] {
            for preset in [
                MeshPreset::Fast,
                MeshPreset::Balanced,
                MeshPreset::Reference,
            ] {
                let o = preset.options();
                let Ok(m) = generate(&body, section, &o) else {
                    continue;
                };
                let q = m.quality();
                println!(
                    "{name} {section:?} {preset:?}: {} elements, {} nodes, {} dofs, min scaled Jacobian {:.3}, max aspect {:.2}",
                    q.n_elements, q.n_nodes, q.n_dofs, q.min_scaled_jacobian, q.max_aspect_ratio
                );
                let id = BenchmarkId::new(format!("{name}/{section:?}"), format!("{preset:?}"));
                group.bench_with_input(id, &o, |b, o| {
                    b.iter(|| generate(&body, section, o).map(|m| m.nodes.len()))
                });
            }
        }
    }
    group.finish();
    // Validation cost (the solver may call it once per mesh).
    let m = generate(
        &bodies[0].1,
        Section::Half,
        &MeshPreset::Reference.options(),
    );
    if let Ok(m) = m {
        c.bench_function("validate/oocyte/Half/Reference", |b| {
            b.iter(|| m.validate().is_ok())
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
