//! Finite strain, independent of the splitting: the driver against a direct RK4 integration
//! of Eq. 1, `mu' = l mu + mu l^T - k (mu - 3/tr(mu^-1) I)`, with `l = F' F^-1`, and Eq. 4 for
//! the stress, at 1e-4 s steps.

use nalgebra::Matrix3;
use tnt_constitutive::driver::{DriverOptions, LoadPath, PointProtocol, run_point};
use tnt_constitutive::tensor::dev;
use tnt_constitutive::{Kinetics, Network, Volumetric};

use crate::common::*;

fn rhs(mu: &Matrix3<f64>, l: &Matrix3<f64>, k: f64) -> Matrix3<f64> {
    let inv = mu.try_inverse().unwrap();
    l * mu + mu * l.transpose() - k * (mu - Matrix3::identity() * (3.0 / inv.trace()))
}

/// Reference stresses at the protocol's sample times by RK4 on Eq. 1 (one dynamic network
/// G_d, k, plus a static network G_s and the quadratic volumetric term).
fn reference(p: &PointProtocol, gs: f64, gd: f64, k: f64, kappa: f64) -> Vec<Matrix3<f64>> {
    let h = 1e-4;
    let n = (p.end_time() / h).round() as usize;
    let every = (p.dt / h).round() as usize;
    // F is piecewise linear with its kinks on step boundaries: F' is constant over a step.
    let lgrad = |t0: f64, t: f64| {
        let fdot = (p.imposed(t0 + h) - p.imposed(t0)) / h;
        fdot * p.imposed(t).try_inverse().unwrap()
    };
    let stress = |mu: &Matrix3<f64>, f: &Matrix3<f64>| {
        let j = f.determinant();
        let b = f * f.transpose();
        gs * j.powf(-5.0 / 3.0) * dev(&b)
            + gd * mu.determinant().powf(-5.0 / 6.0) * dev(mu)
            + Matrix3::identity() * kappa * (j - 1.0)
    };
    let mut mu = p.imposed(0.0) * p.imposed(0.0).transpose();
    let mut out = vec![stress(&mu, &p.imposed(0.0))];
    for i in 0..n {
        let t = i as f64 * h;
        let (l1, l2, l3) = (lgrad(t, t), lgrad(t, t + 0.5 * h), lgrad(t, t + h));
        let k1 = rhs(&mu, &l1, k);
        let k2 = rhs(&(mu + k1 * (0.5 * h)), &l2, k);
        let k3 = rhs(&(mu + k2 * (0.5 * h)), &l2, k);
        let k4 = rhs(&(mu + k3 * h), &l3, k);
        mu += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        if (i + 1) % every == 0 {
            out.push(stress(&mu, &p.imposed((i + 1) as f64 * h)));
        }
    }
    out
}

fn compare(p: &PointProtocol) {
    let (gs, gd, k, kappa) = (1.3, 2.0, 0.7, 20.0);
    let m = sls(gs, gd, k, Volumetric::quadratic(kappa));
    let run = run_point(&m, p, &DriverOptions::default()).unwrap();
    let expected = reference(p, gs, gd, k, kappa);
    assert_eq!(run.samples.len(), expected.len());
    let scale = expected.iter().map(max_abs).fold(0.0, f64::max);
    for (s, e) in run.samples.iter().zip(&expected) {
        let err = max_abs(&(s.stress - e));
        assert!(
            err <= 1e-8 * scale,
            "t = {}: {err:e} (scale {scale})\n{}\n{}",
            s.time,
            s.stress,
            e
        );
    }
}

/// Simple shear to gamma = 1.5 in 3 s, held 3 s.
#[test]
fn finite_shear_matches_direct_integration_of_eq1() {
    compare(&PointProtocol {
        path: LoadPath::SimpleShear { rate: 0.5 },
        t_end: 3.0,
        hold: 3.0,
        dt: 0.25,
    });
}

/// A table with volume change and rotation: F from I to a sheared, stretched, compressed state.
#[test]
fn prescribed_f_matches_direct_integration_of_eq1() {
    let f1 = Matrix3::new(1.4, 0.6, 0.0, -0.1, 0.8, 0.2, 0.0, 0.0, 0.95);
    let f2 = Matrix3::new(1.1, 0.9, 0.1, 0.2, 0.7, 0.0, 0.0, -0.2, 1.2);
    let path = LoadPath::DeformationGradient {
        times: vec![0.0, 1.5, 3.0],
        f: vec![Matrix3::identity(), f1, f2],
    };
    compare(&PointProtocol {
        path,
        t_end: 3.0,
        hold: 2.0,
        dt: 0.25,
    });
}

/// Dynamic networks with the Bell law reduce to the constant law when force_scale -> inf.
#[test]
fn bell_with_huge_scale_is_constant_rate() {
    let p = PointProtocol {
        path: LoadPath::SimpleShear { rate: 0.5 },
        t_end: 2.0,
        hold: 2.0,
        dt: 0.5,
    };
    let a = maxwell(
        1.0,
        Kinetics::Bell {
            detachment_rate: 0.7,
            force_scale: 1e12,
        },
        Volumetric::quadratic(5.0),
    );
    let b = maxwell(
        1.0,
        Kinetics::Constant {
            detachment_rate: 0.7,
        },
        Volumetric::quadratic(5.0),
    );
    let ra = run_point(&a, &p, &DriverOptions::default()).unwrap();
    let rb = run_point(&b, &p, &DriverOptions::default()).unwrap();
    for (x, y) in ra.samples.iter().zip(&rb.samples) {
        assert!(max_abs(&(x.stress - y.stress)) < 1e-9);
    }
    let _ = Network::Static { shear_modulus: 1.0 };
}
