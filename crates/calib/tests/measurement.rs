//! The measurement model applied (`calib::measurement`): synthesised raw records cleaned by
//! the experiment code return the clean history, the noise they were given, a baseline
//! without a spurious drift and the contact; `observe` is deterministic and covers the
//! model's time range.

use std::collections::BTreeMap;

use calib::experiment::{Experiment, Geometry, Indenter, Metadata, history_from_curve, interp};
use calib::measurement::{approach_samples, observe, observe_curve, synthesize, write_experiment};
use calib::scene::ProtocolSpec;
use calib::surrogate::rng::Rng;
use calib::surrogate::{ForceHistory, MeasurementDraw, MeasurementModel, SampleOutputs};

/// The default protocol: 10 um at 1 um/s, 50 s hold, every 0.5 s (121 samples).
fn protocol() -> ProtocolSpec {
    ProtocolSpec {
        depth_um: 10.0,
        rate_um_per_s: 1.0,
        hold_s: 50.0,
        sample_dt_s: 0.5,
    }
}

/// An analytic stand-in for a finite element curve: F = k d^m on the ramp, then relaxing to
/// 60 % with an 8 s time constant. The flat one, `k = 33, m = 0.85`, has the onset and the
/// peak (233 nN) of the default flat history at the default parameters; the sharp one is
/// `k = 0.8, m = 1.5` (peak 25 nN).
fn history_km(k: f64, m: f64) -> ForceHistory {
    let p = protocol();
    let time_s: Vec<f64> = (0..p.sample_count())
        .map(|i| i as f64 * p.sample_dt_s)
        .collect();
    let fd = k * p.depth_um.powf(m);
    let force_nn = time_s
        .iter()
        .map(|&t| {
            if t <= p.ramp_s() {
                k * (p.rate_um_per_s * t).powf(m)
            } else {
                fd * (0.6 + 0.4 * (-(t - p.ramp_s()) / 8.0).exp())
            }
        })
        .collect();
    ForceHistory { time_s, force_nn }
}

/// The flat (`k > 1`) or sharp stand-in.
fn history(k: f64) -> ForceHistory {
    if k > 1.0 {
        history_km(33.0, 0.85)
    } else {
        history_km(k, 1.5)
    }
}

fn peak(h: &ForceHistory) -> f64 {
    h.force_nn.iter().fold(0.0f64, |a, f| a.max(f.abs()))
}

/// A draw with no effect at all.
fn clean_draw() -> MeasurementDraw {
    MeasurementModel::none().draw(&mut Rng::new(1), 0)
}

#[test]
fn a_clean_draw_returns_the_clean_history() {
    let h = history(33.0);
    assert_eq!(h.time_s.len(), 121);
    let c = observe_curve(&h, &protocol(), Indenter::Flat, &clean_draw(), 0).unwrap();
    assert_eq!(c.preprocessing.contact_method, "first row");
    let o = history_from_curve(&c, Some(60.0));
    assert_eq!(o.time_s.len(), h.time_s.len());
    for ((t, f), (t0, f0)) in o
        .time_s
        .iter()
        .zip(&o.force_nn)
        .zip(h.time_s.iter().zip(&h.force_nn))
    {
        assert!((t - t0).abs() < 1e-12, "{t} vs {t0}");
        assert!((f - f0).abs() < 1e-9, "t = {t}: {f} vs {f0}");
    }
    assert!((c.protocol.depth_um - 10.0).abs() < 1e-9);
    assert!((c.protocol.rate_um_per_s - 1.0).abs() < 1e-9);
    assert!((c.protocol.hold_s - 50.0).abs() < 1e-9);
    assert!((c.protocol.sample_dt_s - 0.5).abs() < 1e-12);
}

#[test]
fn white_noise_comes_back_with_its_standard_deviation() {
    let h = history(33.0);
    let sigma = 0.01 * peak(&h);
    let mut residuals = Vec::new();
    for seed in 1..=8u64 {
        let draw = MeasurementDraw {
            white_noise: 0.01,
            noise_seed: seed,
            contour_noise_um: 0.0,
            ..clean_draw()
        };
        let c = observe_curve(&h, &protocol(), Indenter::Flat, &draw, 0).unwrap();
        assert_eq!(c.time_s.len(), 120);
        for (t, f) in c.time_s.iter().zip(&c.force_nn) {
            residuals.push(f - interp(&h.time_s, &h.force_nn, *t));
        }
    }
    let n = residuals.len() as f64;
    let mean = residuals.iter().sum::<f64>() / n;
    let sd = (residuals.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    eprintln!("white noise: sd {sd:.4} nN vs {sigma:.4} nN over {n} samples, mean {mean:.4}");
    assert!((sd / sigma - 1.0).abs() < 0.1, "sd {sd} vs {sigma}");
    assert!(mean.abs() < 4.0 * sigma / n.sqrt(), "mean {mean}");
}

/// Least-squares slope and its standard error (to compare with subtracting the fitted drift
/// whatever its standard error).
fn slope(t: &[f64], y: &[f64]) -> (f64, f64) {
    let n = t.len() as f64;
    let tb = t.iter().sum::<f64>() / n;
    let yb = y.iter().sum::<f64>() / n;
    let sxx: f64 = t.iter().map(|v| (v - tb).powi(2)).sum();
    let b = t
        .iter()
        .zip(y)
        .map(|(a, c)| (a - tb) * (c - yb))
        .sum::<f64>()
        / sxx;
    let sse: f64 = t
        .iter()
        .zip(y)
        .map(|(a, c)| (c - yb - b * (a - tb)).powi(2))
        .sum();
    (b, (sse / (n - 2.0)).sqrt() / sxx.sqrt())
}

#[test]
fn an_insignificant_drift_on_a_short_approach_is_not_removed() {
    let h = history(33.0);
    let pk = peak(&h);
    let sigma = 0.01 * pk;
    let true_drift = 0.01; // nN/s
    let draw = MeasurementDraw {
        white_noise: 0.01,
        baseline_offset: 0.02,
        baseline_drift_per_s: true_drift / pk,
        approach_s: Some(6.0),
        noise_seed: SPURIOUS_SEED,
        contour_noise_um: 0.0,
        ..clean_draw()
    };
    assert_eq!(approach_samples(6.0, 0.5), 12);
    // the raw approach: 13 samples up to and including the contact; the plain least-squares
    // drift of this seed is spurious, about 10 times the truth
    let (csv, _) = synthesize(&h, &protocol(), &draw, 0);
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|c| c.parse().unwrap()).collect())
        .collect();
    let (t, f): (Vec<f64>, Vec<f64>) = rows[..13].iter().map(|r| (r[0], r[2])).unzip();
    let (b, se) = slope(&t, &f);
    eprintln!("approach least squares: drift {b:.4} +- {se:.4} nN/s (truth {true_drift})");
    assert!(b.abs() > 0.3 && b.abs() < 3.0 * se, "{b} +- {se}");

    let c = observe_curve(&h, &protocol(), Indenter::Flat, &draw, 0).unwrap();
    let p = &c.preprocessing;
    eprintln!("{:?}", p.notes);
    assert_eq!(p.contact_method, "force signal");
    assert!((12..=13).contains(&p.pre_contact_samples), "{p:?}");
    assert!(p.drift_se_nn_per_s > 0.0);
    // never a drift larger than 3 standard errors' worth of the truth
    if p.drift_significant {
        assert!((p.drift_nn_per_s - true_drift).abs() <= 3.0 * p.drift_se_nn_per_s);
    } else {
        assert_eq!(p.drift_nn_per_s, 0.0);
    }
    // the hold (last 5 s) within 3 noise standard deviations of the truth
    let hold: Vec<f64> = c
        .time_s
        .iter()
        .zip(&c.force_nn)
        .filter(|(t, _)| **t >= 55.0)
        .map(|(t, f)| f - interp(&h.time_s, &h.force_nn, *t))
        .collect();
    let err = hold.iter().sum::<f64>() / hold.len() as f64;
    eprintln!(
        "hold error {err:.3} nN (noise {sigma:.3} nN); subtracting the fitted drift whatever its standard error: {:.3} nN",
        err - b * 50.0
    );
    assert!(err.abs() < 3.0 * sigma, "{err} vs {sigma}");
    // subtracting the fitted drift b whatever its standard error is off by |b| x ~55 s
    assert!((b * 55.0).abs() > 3.0 * sigma);
}

/// A noise seed whose 13-sample approach fits a spurious drift (see the test above).
const SPURIOUS_SEED: u64 = 11;

#[test]
fn contact_is_found_to_about_100_ms_despite_a_contact_time_error() {
    let h = history(33.0);
    let mut worst: f64 = 0.0;
    let mut errors = Vec::new();
    for (i, (a, e)) in [(6.0, 0.3), (6.0, -0.3), (3.2, 0.3), (9.7, -0.3)]
        .into_iter()
        .enumerate()
    {
        for seed in 0..5u64 {
            let draw = MeasurementDraw {
                white_noise: 0.01,
                baseline_offset: -0.03,
                approach_s: Some(a),
                contact_time_error_s: e,
                noise_seed: 100 * i as u64 + seed,
                contour_noise_um: 0.0,
                ..clean_draw()
            };
            let c = observe_curve(&h, &protocol(), Indenter::Flat, &draw, 0).unwrap();
            let truth = approach_samples(a, 0.5) as f64 * 0.5;
            let err = c.preprocessing.contact_time_s - truth;
            eprintln!("approach {a} s, seed {seed}: contact off by {err:+.4} s");
            errors.push(err);
            worst = worst.max(err.abs());
            // the observed history covers the model's span (0 to 60 s)
            let o = history_from_curve(&c, Some(60.0));
            assert!(*o.time_s.last().unwrap() >= 60.0 - 0.5);
        }
    }
    // 1 % noise sampled every 0.5 s: rms 0.08 s, 1 curve in 20 just past 0.15 s
    let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
    eprintln!("contact error with an approach: rms {rms:.4} s, largest {worst:.4} s");
    assert!(rms < 0.1, "rms {rms}");
    assert!(worst < 0.2, "largest {worst}");
    assert!(
        errors.iter().filter(|e| e.abs() > 0.15).count() <= 1,
        "{errors:?}"
    );
    // without an approach the record's contact is the instrument's: the curve is the clean
    // one shifted by the error, and still covers the span
    for e in [0.3, -0.3] {
        let draw = MeasurementDraw {
            contact_time_error_s: e,
            ..clean_draw()
        };
        let c = observe_curve(&h, &protocol(), Indenter::Flat, &draw, 0).unwrap();
        assert_eq!(c.preprocessing.contact_method, "first row");
        for (t, f) in c.time_s.iter().zip(&c.force_nn) {
            let want = interp(&h.time_s, &h.force_nn, t + e);
            assert!((f - want).abs() < 1e-9, "t = {t}: {f} vs {want}");
        }
        assert!((c.protocol.depth_um - (10.0 - e)).abs() < 1e-9);
        let o = history_from_curve(&c, Some(60.0));
        assert!(*o.time_s.last().unwrap() >= 60.0 - 0.5, "{e}");
    }
}

fn sample() -> (SampleOutputs, BTreeMap<String, (Indenter, ProtocolSpec)>) {
    let mut s = SampleOutputs::default();
    let mut scenes = BTreeMap::new();
    for (name, ind, k) in [
        ("flat:fast", Indenter::Flat, 6.0),
        ("sharp:fast", Indenter::Sharp, 0.8),
    ] {
        let t = calib::dataset::template(name, ".".as_ref()).unwrap();
        assert_eq!(t.scene.indenter, ind.spec());
        scenes.insert(name.to_string(), (ind, t.scene.protocol));
        s.histories.insert(name.to_string(), history(k));
    }
    s.contours
        .insert("flat:fast/outer@60".into(), vec![75.0; 4]);
    (s, scenes)
}

#[test]
fn observe_is_deterministic_and_covers_the_span() {
    let (s, scenes) = sample();
    let m = MeasurementModel::default();
    let a = observe(&s, &scenes, &m, None, &mut Rng::new(42)).unwrap();
    let b = observe(&s, &scenes, &m, None, &mut Rng::new(42)).unwrap();
    assert_eq!(a, b);
    let c = observe(&s, &scenes, &m, None, &mut Rng::new(43)).unwrap();
    assert_ne!(a, c);
    // contours keep their keys and lengths; their pixel noise is within 5 sd of 0.6 um
    assert_eq!(a.contours.len(), s.contours.len());
    for (k, v) in &a.contours {
        assert_eq!(v.len(), s.contours[k].len());
        assert!(
            v.iter()
                .zip(&s.contours[k])
                .all(|(x, y)| (x - y).abs() < 3.0)
        );
    }
    // the curves of one sample have their own noise: the same history twice differs
    let mut same = s.clone();
    same.histories.insert("sharp:fast".into(), history(33.0));
    let o = observe(&same, &scenes, &m, None, &mut Rng::new(42)).unwrap();
    assert_ne!(o.histories["flat:fast"], o.histories["sharp:fast"]);
    // many draws of the default model: every history covers 0-60 s within one sample
    let mut rng = Rng::new(7);
    let mut failures = 0;
    for _ in 0..60 {
        match observe(&s, &scenes, &m, None, &mut rng) {
            Ok(o) => {
                for h in o.histories.values() {
                    assert_eq!(h.time_s[0], 0.0);
                    assert!(
                        *h.time_s.last().unwrap() >= 60.0 - 0.5,
                        "{:?}",
                        h.time_s.last()
                    );
                }
            }
            Err(e) => {
                eprintln!("{e}");
                failures += 1;
            }
        }
    }
    assert_eq!(failures, 0);
}

#[test]
fn written_experiments_read_back_through_the_calibration_path() {
    let dir = tempfile::tempdir().unwrap();
    let p = protocol();
    let truth = BTreeMap::from([("g_zs".to_string(), 1.3), ("k_z".to_string(), 0.112)]);
    let draw = MeasurementDraw {
        white_noise: 0.005,
        baseline_offset: 0.04,
        approach_s: Some(8.0),
        noise_seed: 3,
        contour_noise_um: 0.0,
        ..clean_draw()
    };
    let path = write_experiment(
        dir.path(),
        "cell1",
        &[
            (Indenter::Flat, history(33.0), p),
            (Indenter::Sharp, history(0.8), p),
        ],
        &draw,
        Some(&truth),
        Geometry::default(),
    )
    .unwrap();
    assert_eq!(path, dir.path().join("cell1.csv"));
    assert!(dir.path().join("cell1_sharp.csv").is_file());
    let e = Experiment::from_file(&path, &Metadata::default()).unwrap();
    assert_eq!(e.curves.len(), 2);
    assert_eq!(e.curves[0].indenter, Indenter::Flat);
    assert_eq!(e.curves[1].indenter, Indenter::Sharp);
    assert_eq!(e.truth.as_ref(), Some(&truth));
    assert_eq!(e.geometry, Geometry::default());
    for c in &e.curves {
        assert!((c.protocol.depth_um - 10.0).abs() < 0.5, "{:?}", c.protocol);
    }
    // a sharp main curve with a second curve is refused
    let bad = write_experiment(
        dir.path(),
        "bad",
        &[
            (Indenter::Sharp, history(0.8), p),
            (Indenter::Flat, history(33.0), p),
        ],
        &draw,
        None,
        Geometry::default(),
    );
    assert!(
        bad.unwrap_err()
            .to_string()
            .contains("flat and then a sharp")
    );
}

/// The contour noise is drawn from a stream of its own: a model with contour noise draws the
/// same force effects as one without, its standard deviation lies in the model's range, and
/// `observe` adds it to every contour value, each contour its own sequence.
#[test]
fn contour_noise_has_its_spread_and_leaves_the_force_effects_alone() {
    let with = MeasurementModel::default();
    let without = MeasurementModel {
        contour_noise_um: [0.0, 0.0],
        ..MeasurementModel::default()
    };
    let [lo, hi] = with.contour_noise_um;
    assert!(lo >= 0.0 && hi > lo);
    let mut sigmas = Vec::new();
    for seed in 0..200 {
        let a = with.draw(&mut Rng::new(seed), 3);
        let b = without.draw(&mut Rng::new(seed), 3);
        assert_eq!(b.contour_noise_um, 0.0);
        assert_eq!(
            MeasurementDraw {
                contour_noise_um: 0.0,
                ..a.clone()
            },
            b
        );
        assert!(
            (lo..=hi).contains(&a.contour_noise_um),
            "{}",
            a.contour_noise_um
        );
        sigmas.push(a.contour_noise_um);
    }
    // uniform in [lo, hi]: the mean of 200 draws within 4 standard errors of the middle
    let mean = sigmas.iter().sum::<f64>() / sigmas.len() as f64;
    let se = (hi - lo) / 12f64.sqrt() / (sigmas.len() as f64).sqrt();
    assert!((mean - 0.5 * (lo + hi)).abs() < 4.0 * se, "mean {mean}");

    let n = 4000;
    let outputs = SampleOutputs {
        histories: BTreeMap::new(),
        contours: [
            ("flat/outer@10".to_string(), vec![75.0; n]),
            ("flat/interface@10".to_string(), vec![60.0; n]),
        ]
        .into_iter()
        .collect(),
    };
    let model = MeasurementModel {
        contour_noise_um: [0.4, 0.4],
        ..MeasurementModel::none()
    };
    let o = observe(&outputs, &BTreeMap::new(), &model, None, &mut Rng::new(9)).unwrap();
    let outer = &o.contours["flat/outer@10"];
    let inner = &o.contours["flat/interface@10"];
    for (c, centre) in [(outer, 75.0), (inner, 60.0)] {
        let m = c.iter().sum::<f64>() / n as f64;
        let sd = (c.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
        // standard error of the mean 0.4 / sqrt(4000) = 0.0063; of the sd about 1.1 %
        assert!((m - centre).abs() < 0.03, "mean {m}");
        assert!((sd / 0.4 - 1.0).abs() < 0.05, "sd {sd}");
    }
    let shifted: Vec<f64> = inner.iter().map(|v| v + 15.0).collect();
    let same = outer
        .iter()
        .zip(&shifted)
        .filter(|(a, b)| (*a - *b).abs() < 1e-12)
        .count();
    assert_eq!(same, 0, "the two contours drew the same noise");
    // deterministic in the generator
    let again = observe(&outputs, &BTreeMap::new(), &model, None, &mut Rng::new(9)).unwrap();
    assert_eq!(again, o);
}
