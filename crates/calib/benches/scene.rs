//! A whole default scene, end to end: `examples/scenes/oocyte_flat.toml` and
//! `oocyte_sharp.toml` (the default oocyte on the balanced mesh, 10 um at 1 um/s, 50 s hold,
//! 121 samples), meshing, set-up, the run and the post-processing of `calib::simulate`, on
//! one thread.
//!
//! Run: `cargo bench -p calib --bench scene` (criterion medians; about a minute).
//! `scripts/bench_table.sh` prints them as a table for `docs/performance.md`.

use std::path::Path;

use calib::{Scene, SimulationOptions, simulate};
use criterion::{Criterion, criterion_group, criterion_main};

fn scenes(c: &mut Criterion) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/scenes");
    let mut group = c.benchmark_group("scene");
    group.sample_size(10);
    for name in ["flat", "sharp"] {
        let path = dir.join(format!("oocyte_{name}.toml"));
        let scene = match Scene::from_file(&path) {
            Ok(s) => s,
            Err(e) => panic!("{}: {e}", path.display()),
        };
        group.bench_function(name, |b| {
            b.iter(|| match simulate(&scene, &SimulationOptions::default()) {
                Ok(r) => r.force.len(),
                Err(e) => panic!("{name}: {e}"),
            })
        });
    }
    group.finish();
}

criterion_group!(benches, scenes);
criterion_main!(benches);
