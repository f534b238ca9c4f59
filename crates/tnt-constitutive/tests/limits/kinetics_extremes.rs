//! Stiff and slow kinetics: k dt from 1e-8 to 1e8 stays finite, reaches the relaxed state,
//! and k -> 0 is the static network.

use crate::common::*;
use approx::assert_relative_eq;
use nalgebra::Matrix3;
use tnt_constitutive::driver::{DriverOptions, LoadPath, PointProtocol, run_point};
use tnt_constitutive::{Kinetics, Material, Network, Volumetric};

fn finite_strain_f() -> Matrix3<f64> {
    Matrix3::new(1.3, 0.8, 0.1, -0.2, 0.9, 0.05, 0.0, 0.1, 1.1)
}

/// k dt = 1e8 in one step: the dynamic network is fully relaxed (mu = J^{2/3} I, zero stress),
/// a hybrid gives exactly its static part, and nothing is NaN.
#[test]
fn stiff_kinetics_give_the_relaxed_answer() {
    let f = finite_strain_f();
    let j = f.determinant();
    let gd = 0.8;
    let dyn_only = maxwell(
        gd,
        Kinetics::Constant {
            detachment_rate: 1e8,
        },
        Volumetric::Incompressible,
    );
    let mut state = vec![0.0; 6];
    dyn_only.init_state(&mut state);
    let mut next = state.clone();
    let r = dyn_only
        .update(&Matrix3::identity(), &f, 1.0, &state, &mut next)
        .unwrap();
    assert!(
        r.stress
            .iter()
            .chain(r.tangent.iter())
            .all(|x| x.is_finite())
    );
    assert!(max_abs(&r.stress) < 1e-15 * gd, "{}", r.stress);
    let mu = dyn_only.conformations(&next).next().unwrap();
    assert_relative_eq!(mu, Matrix3::identity() * j.powf(2.0 / 3.0), epsilon = 1e-13);

    let hybrid = sls(1.3, gd, 1e8, Volumetric::quadratic(50.0));
    let static_only = Material::neo_hookean(1.3, 50.0).unwrap();
    let mut state = vec![0.0; 6];
    hybrid.init_state(&mut state);
    let mut next = state.clone();
    let a = hybrid
        .update(&Matrix3::identity(), &f, 1.0, &state, &mut next)
        .unwrap();
    let b = static_only
        .update(&Matrix3::identity(), &f, 1.0, &[], &mut [])
        .unwrap();
    assert_relative_eq!(a.stress, b.stress, max_relative = 1e-14);
    assert_relative_eq!(a.tangent, b.tangent, max_relative = 1e-12, epsilon = 1e-14);
}

/// Over k dt in [1e-8, 1e8] the one-step stress is finite and decreases monotonically from
/// the elastic value to zero; at k dt = 1e-8 it is the elastic value to 1e-8.
#[test]
fn one_step_stress_is_monotone_in_k_dt() {
    let f = finite_strain_f();
    let elastic = {
        let m = Material::try_new(
            Volumetric::Incompressible,
            vec![Network::Static { shear_modulus: 1.0 }],
        )
        .unwrap();
        m.update(&Matrix3::identity(), &f, 0.0, &[], &mut [])
            .unwrap()
            .stress
    };
    let mut previous = f64::INFINITY;
    for e in -16..=16 {
        let kdt = 10f64.powf(e as f64 * 0.5);
        let m = maxwell(
            1.0,
            Kinetics::Constant {
                detachment_rate: kdt,
            },
            Volumetric::Incompressible,
        );
        let (s, state) = run_path(&m, &[f], 1.0);
        assert!(state.iter().all(|x| x.is_finite()));
        let size = max_abs(&s[0]);
        assert!(
            size.is_finite() && size <= previous,
            "k dt = {kdt}: {size} > {previous}"
        );
        previous = size;
        if e == -16 {
            assert_relative_eq!(s[0], elastic, max_relative = 1e-7);
        }
    }
    assert!(previous < 1e-20);
}

/// k = 1e-12: a 20 s finite-strain shear ramp and 20 s hold equals the static network to 1e-9.
#[test]
fn slow_kinetics_equal_the_static_network() {
    let p = PointProtocol {
        path: LoadPath::SimpleShear { rate: 0.05 },
        t_end: 20.0,
        hold: 20.0,
        dt: 0.5,
    };
    let slow = maxwell(
        0.6,
        Kinetics::Constant {
            detachment_rate: 1e-12,
        },
        Volumetric::quadratic(10.0),
    );
    let elastic = Material::neo_hookean(0.6, 10.0).unwrap();
    let a = run_point(&slow, &p, &DriverOptions::default()).unwrap();
    let b = run_point(&elastic, &p, &DriverOptions::default()).unwrap();
    for (x, y) in a.samples.iter().zip(&b.samples) {
        let scale = max_abs(&y.stress).max(1e-300);
        assert!(
            max_abs(&(x.stress - y.stress)) <= 1e-9 * scale,
            "t={}",
            x.time
        );
    }
}

/// A driver run with k = 1e8 (k dt = 5e7 per sample) is finite and carries only the static
/// stress; the Bell law at huge stretch (rate overflow guarded) too.
#[test]
fn stiff_kinetics_through_the_driver() {
    let p = PointProtocol {
        path: LoadPath::SimpleShear { rate: 0.5 },
        t_end: 4.0,
        hold: 2.0,
        dt: 0.5,
    };
    let stiff = sls(1.0, 3.0, 1e8, Volumetric::quadratic(20.0));
    let elastic = Material::neo_hookean(1.0, 20.0).unwrap();
    let a = run_point(&stiff, &p, &DriverOptions::default()).unwrap();
    let b = run_point(&elastic, &p, &DriverOptions::default()).unwrap();
    for (x, y) in a.samples.iter().zip(&b.samples) {
        assert!(x.stress.iter().all(|v| v.is_finite()));
        assert!(max_abs(&(x.stress - y.stress)) <= 1e-9 * max_abs(&y.stress).max(1.0));
    }
    let bell = maxwell(
        1.0,
        Kinetics::Bell {
            detachment_rate: 1.0,
            force_scale: 1e-3,
        },
        Volumetric::quadratic(20.0),
    );
    let c = run_point(&bell, &p, &DriverOptions::default()).unwrap();
    let constant = maxwell(
        1.0,
        Kinetics::Constant {
            detachment_rate: 1.0,
        },
        Volumetric::quadratic(20.0),
    );
    let d = run_point(&constant, &p, &DriverOptions::default()).unwrap();
    assert!(
        c.samples
            .iter()
            .all(|s| s.stress.iter().all(|v| v.is_finite()))
    );
    // stretched chains detach much faster: the peak shear stress is far below the
    // constant-rate network's
    let peak = |r: &tnt_constitutive::driver::PointRun| {
        r.samples
            .iter()
            .map(|s| s.stress[(0, 1)].abs())
            .fold(0.0, f64::max)
    };
    assert!(peak(&c) < 0.3 * peak(&d), "{} vs {}", peak(&c), peak(&d));
}
