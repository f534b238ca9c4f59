//! Acceptance on the closed-form toy model (`surrogate::toy`, Lee-Radok flat punch SLS):
//! 1500 samples of the default oocyte space (Latin hypercube, seed 42) through the real
//! dataset runner, the default preset (seed 7), held-out metrics on 15 %.
//!
//! Expected: R^2 >= 0.92 for g_zs, g_zd, k_z (the zona terms carry the force; the mixture
//! density network gives 0.999 / 0.98 / 0.93 on this set); kappa_z
//! (a <= 5 % scale factor, confounded with the moduli), g_c and k_c (a 1 % load share, under
//! 0.2 % noise) flagged not identifiable; calibrated 90 % intervals cover 0.8..0.97 of the
//! held-out samples for every parameter. Also: save/load round trip and the PNGs.

use surrogate::toy::ToyModel;
use surrogate::{
    Dataset, DatasetSpec, Preset, Progress, RunOptions, TrainConfig, TrainedModel, run_dataset,
    train, write_plots,
};

#[test]
fn default_preset_on_1500_toy_samples() {
    let tmp = tempfile::tempdir().unwrap();
    let data_dir = tmp.path().join("data");
    let toy = ToyModel::default();
    let opts = RunOptions {
        progress: Progress::Quiet,
        ..RunOptions::default()
    };
    let run = run_dataset(
        &DatasetSpec::oocyte_flat(1500, 42),
        &data_dir,
        |p| toy.forward(p),
        &opts,
    )
    .unwrap();
    assert_eq!((run.ok, run.failed), (1500, 0));
    let ds = Dataset::load(&data_dir).unwrap();
    let (model, report) = train(&ds, &TrainConfig::preset(Preset::Default, 7)).unwrap();
    println!("{}", report.table());
    let m = &report.card.metrics;
    let names: Vec<&str> = m.iter().map(|x| x.name.as_str()).collect();
    assert_eq!(names, ["g_zs", "g_zd", "k_z", "kappa_z", "g_c", "k_c"]);
    for x in &m[..3] {
        assert!(x.r2 >= 0.92, "{}: R^2 = {}", x.name, x.r2);
        assert!(x.identifiable, "{} should be identifiable", x.name);
    }
    for x in &m[3..] {
        assert!(x.r2 < 0.3, "{}: R^2 = {}", x.name, x.r2);
        assert!(!x.identifiable, "{} should not be identifiable", x.name);
        assert!(x.mean_width90 > 0.7, "{}: width {}", x.name, x.mean_width90);
    }
    for x in m {
        assert!(
            (0.8..=0.97).contains(&x.coverage90),
            "{}: coverage {}",
            x.name,
            x.coverage90
        );
    }
    assert_eq!(
        (
            report.card.n_train,
            report.card.n_calibration,
            report.card.n_test
        ),
        (1084, 191, 225)
    );

    // Save, load, predict the same numbers.
    let model_dir = tmp.path().join("model");
    model.save(&model_dir).unwrap();
    let loaded = TrainedModel::load(&model_dir).unwrap();
    assert_eq!(loaded.card(), model.card());
    let sample = ds.records[3].outputs.as_ref().unwrap();
    let a = model.predict(sample).unwrap();
    let b = loaded.predict(sample).unwrap();
    assert_eq!(a, b);
    let truth = &ds.records[3].parameters;
    let (g, lo, hi) = a.get("g_zs").unwrap();
    assert!(lo <= g && g <= hi);
    assert!(
        (g / truth["g_zs"] - 1.0).abs() < 0.1,
        "g_zs {g} vs {}",
        truth["g_zs"]
    );
    assert_eq!(a.identifiable, [true, true, true, false, false, false]);
    let card: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(model_dir.join("model.json")).unwrap())
            .unwrap();
    assert_eq!(card["metrics"][3]["identifiable"], false);
    assert_eq!(card["preset"], "default");

    let pngs = write_plots(&report, &tmp.path().join("plots")).unwrap();
    assert_eq!(pngs.len(), 6);
    for p in pngs {
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!(&bytes[1..4], b"PNG", "{}", p.display());
    }
}
