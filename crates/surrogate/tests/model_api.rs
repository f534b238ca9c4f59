//! Fast checks of the training API on a small toy set: both presets run, shapes and
//! files, the error messages a user can see.

use surrogate::toy::ToyModel;
use surrogate::{
    Dataset, DatasetSpec, Preset, Progress, RunOptions, SampleOutputs, TrainConfig, TrainedModel,
    run_dataset, train,
};

fn small_dataset(dir: &std::path::Path) -> Dataset {
    let toy = ToyModel::default();
    let opts = RunOptions {
        progress: Progress::Quiet,
        ..RunOptions::default()
    };
    run_dataset(
        &DatasetSpec::oocyte_flat(80, 1),
        dir,
        |p| toy.forward(p),
        &opts,
    )
    .unwrap();
    Dataset::load(dir).unwrap()
}

#[test]
fn both_presets_train_save_load_and_predict() {
    let tmp = tempfile::tempdir().unwrap();
    let ds = small_dataset(&tmp.path().join("d"));
    for preset in [Preset::Default, Preset::Paper] {
        let mut cfg = TrainConfig::preset(preset, 3);
        cfg.epochs = 3;
        let (model, report) = train(&ds, &cfg).unwrap();
        assert_eq!(report.card.n_test, 12);
        assert_eq!(report.held_out.mean.len(), 12);
        assert_eq!(report.held_out.mean[0].len(), 6);
        let dir = tmp.path().join(format!("{preset:?}"));
        model.save(&dir).unwrap();
        let written = surrogate::write_report(&report, &dir).unwrap();
        assert_eq!(written.len(), 7);
        let back: surrogate::TrainReport =
            serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap())
                .unwrap();
        assert_eq!(back, report);
        let loaded = TrainedModel::load(&dir).unwrap();
        let s = ds.records[0].outputs.as_ref().unwrap();
        let p = loaded.predict(s).unwrap();
        assert_eq!(p, model.predict(s).unwrap());
        for i in 0..6 {
            let q = &ds.space.parameters()[i];
            assert!(q.low <= p.lower[i] && p.lower[i] <= p.mean[i]);
            assert!(p.mean[i] <= p.upper[i] && p.upper[i] <= q.high);
            assert!(p.std_normalised[i] > 0.0);
        }
    }
}

#[test]
fn user_visible_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let ds = small_dataset(&tmp.path().join("d"));
    let mut cfg = TrainConfig::preset(Preset::Default, 3);
    cfg.epochs = 1;
    let (model, _) = train(&ds, &cfg).unwrap();
    let e = model.predict(&SampleOutputs::default()).unwrap_err();
    assert_eq!(e.to_string(), "input `flat` is missing: the sample has []");

    let missing = tmp.path().join("nope");
    let e = TrainedModel::load(&missing).unwrap_err();
    assert!(e.to_string().starts_with("cannot read `"), "{e}");
    assert!(e.to_string().contains("model.json"), "{e}");

    let dir = tmp.path().join("m");
    model.save(&dir).unwrap();
    std::fs::write(dir.join("model.json"), "{\"format\": 1}").unwrap();
    let e = TrainedModel::load(&dir).unwrap_err();
    assert!(e.to_string().starts_with("cannot parse JSON `"), "{e}");

    let mut few = ds.clone();
    few.records.truncate(10);
    let e = train(&few, &cfg).unwrap_err();
    assert_eq!(
        e.to_string(),
        "not enough samples: 20 successful samples needed, 10 found"
    );
    let mut bad = cfg.clone();
    bad.test_fraction = 0.0;
    let e = train(&ds, &bad).unwrap_err();
    assert_eq!(
        e.to_string(),
        "invalid training configuration: test_fraction 0 must be in (0, 0.9)"
    );
}

#[test]
fn contour_vectors_are_extra_inputs_for_both_presets() {
    let tmp = tempfile::tempdir().unwrap();
    let toy = ToyModel::default();
    // A stand-in contour: 10 numbers that depend on kappa_z (as a deformed outline would).
    let forward = |p: &surrogate::ParameterPoint| {
        let mut o = toy.forward(p)?;
        let kappa = p.values["kappa_z"];
        o.contours.insert(
            "flat/outer@10".into(),
            (0..10).map(|i| 75.0 - i as f64 / (1.0 + kappa)).collect(),
        );
        Ok(o)
    };
    let opts = RunOptions {
        progress: Progress::Quiet,
        ..RunOptions::default()
    };
    let dir = tmp.path().join("d");
    run_dataset(&DatasetSpec::oocyte_flat(60, 2), &dir, forward, &opts).unwrap();
    let ds = Dataset::load(&dir).unwrap();
    for preset in [Preset::Default, Preset::Paper] {
        let mut cfg = TrainConfig::preset(preset, 1);
        cfg.epochs = 2;
        cfg.use_contours = true;
        let (model, _) = train(&ds, &cfg).unwrap();
        assert_eq!(model.card().inputs.contours[0].len, 10);
        assert_eq!(
            model.card().normalisation.n_outputs(&model.card().inputs),
            131
        );
        let mut s = ds.records[0].outputs.clone().unwrap();
        assert!(model.predict(&s).is_ok());
        s.contours.clear();
        let e = model.predict(&s).unwrap_err();
        assert_eq!(
            e.to_string(),
            "input `flat/outer@10` is missing: the sample has []"
        );
    }
}

/// The trained network does not depend on the caller's thread count: its tensor work runs
/// on one thread of its own, and the draws of the measurement model are seeded per row.
#[test]
fn training_is_the_same_on_one_and_two_threads() {
    let tmp = tempfile::tempdir().unwrap();
    let ds = small_dataset(&tmp.path().join("d"));
    let mut cfg = TrainConfig::preset(Preset::Default, 5);
    cfg.epochs = 3;
    let on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| train(&ds, &cfg).unwrap())
    };
    let ((one, r1), (two, r2)) = (on(1), on(2));
    assert_eq!(r1.held_out, r2.held_out);
    let s = ds.records[0].outputs.as_ref().unwrap();
    assert_eq!(one.predict(s).unwrap(), two.predict(s).unwrap());
}
