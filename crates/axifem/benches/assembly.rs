//! Assembly and factorization of the default oocyte (R = 75 um, zona 15 um, half section)
//! on the oocyte-geom presets, and the cost of an inert dynamic network.
//!
//! Run: `cargo bench -p axifem --bench assembly`. Reports medians; per element and per dof
//! follow from the printed sizes (criterion's throughput is per element). `ramp/*` runs the
//! whole quasi-static ramp of `examples/oocyte_ramp.rs` (balanced, 1 and 2 threads).

use std::sync::Arc;

use axifem::{
    Component, Condition, History, Mesh, Parallelism, Simulation, SolverOptions,
    material::Constitutive,
};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use oocyte_geom::{MeshPreset, Section};
use tnt_constitutive::{Kinetics, Material, Network, Volumetric};

fn scene(preset: MeshPreset, parallelism: Parallelism, inert: bool) -> Simulation {
    let mut options = SolverOptions {
        parallelism,
        ..Default::default()
    };
    options.steps.dt_initial = 0.5;
    options.steps.dt_max = 0.5;
    let mesh: Mesh =
        oocyte_geom::oocyte(75.0, 15.0, Section::Half, &preset.options()).expect("mesh");
    let mut zona_networks = vec![
        Network::Static { shear_modulus: 1.3 },
        Network::Dynamic {
            shear_modulus: 0.51,
            kinetics: Kinetics::Constant {
                detachment_rate: 1.0 / 8.9,
            },
        },
    ];
    if inert {
        zona_networks.push(Network::Dynamic {
            shear_modulus: 0.1,
            kinetics: Kinetics::Constant {
                detachment_rate: 0.0,
            },
        });
    }
    let zona: Arc<dyn Constitutive> =
        Arc::new(Material::try_new(Volumetric::quadratic(50.0), zona_networks).expect("zona"));
    let cytoplasm: Arc<dyn Constitutive> = Arc::new(
        Material::try_new(
            Volumetric::Incompressible,
            vec![Network::Dynamic {
                shear_modulus: 0.1,
                kinetics: Kinetics::Constant {
                    detachment_rate: 1.0,
                },
            }],
        )
        .expect("cytoplasm"),
    );
    let mut conditions = Condition::pipette().to_vec();
    conditions.push(Condition::Prescribed {
        node_set: "top_cap".into(),
        component: Component::Z,
        displacement: History::ramp_hold(-10.0, 10.0).expect("history"),
    });
    Simulation::try_new(
        mesh,
        &[("zona", zona), ("cytoplasm", cytoplasm)],
        &conditions,
        options,
    )
    .expect("simulation")
}

fn bench(c: &mut Criterion) {
    for preset in [MeshPreset::Fast, MeshPreset::Balanced] {
        for (label, par) in [
            ("1 thread", Parallelism::Serial),
            ("2 threads", Parallelism::Rayon { threads: 2 }),
        ] {
            let mut sim = scene(preset, par, false);
            let (n_el, dofs) = (sim.stats().elements, sim.stats().dofs);
            println!(
                "{preset:?}: {n_el} elements, {dofs} dofs, {} nonzeros",
                sim.stats().nonzeros
            );
            let mut g = c.benchmark_group(format!("assembly/{preset:?}/{label}"));
            g.throughput(Throughput::Elements(n_el as u64));
            g.bench_function("residual+tangent", |b| {
                b.iter(|| sim.assemble_tangent(0.5, 0.5).expect("assembly"))
            });
            g.finish();
            if par == Parallelism::Serial {
                // the tangent to factorize (also when a filter skipped the assembly above)
                sim.assemble_tangent(0.5, 0.5).expect("assembly");
                let mut g = c.benchmark_group(format!("factorization/{preset:?}"));
                g.bench_function("cholesky numeric", |b| {
                    b.iter(|| sim.factorize_tangent().expect("factorization"))
                });
                g.finish();
            }
        }
        // the inert network costs time, not accuracy (accuracy: tests/solver)
        let mut sim = scene(preset, Parallelism::Serial, true);
        let mut g = c.benchmark_group(format!("assembly/{preset:?}/1 thread, inert extra network"));
        g.throughput(Throughput::Elements(sim.stats().elements as u64));
        g.bench_function("residual+tangent", |b| {
            b.iter(|| sim.assemble_tangent(0.5, 0.5).expect("assembly"))
        });
        g.finish();
    }
}

/// One full quasi-static ramp (top cap pushed 10 um at 1 um/s, 20 samples) per iteration.
fn ramp(c: &mut Criterion) {
    let outputs = axifem::Outputs {
        sample_times: (1..=20).map(|i| 0.5 * i as f64).collect(),
        reaction_sets: vec!["top_cap".into()],
        ..Default::default()
    };
    let mut g = c.benchmark_group("ramp/Balanced");
    g.sample_size(10);
    for (label, par) in [
        ("1 thread", Parallelism::Serial),
        ("2 threads", Parallelism::Rayon { threads: 2 }),
    ] {
        g.bench_function(label, |b| {
            b.iter_batched(
                || scene(MeshPreset::Balanced, par, false),
                |mut sim| sim.run(&outputs).expect("ramp"),
                criterion::BatchSize::PerIteration,
            )
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(3)).warm_up_time(std::time::Duration::from_secs(1));
    targets = bench, ramp
}
criterion_main!(benches);
