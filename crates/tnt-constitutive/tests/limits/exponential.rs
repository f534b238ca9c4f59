//! The exponential update of constant-rate networks (`NetworkUpdate::Exponential`): the
//! viscous limit of a network that relaxes within a step, its error against the split's on
//! a finite-strain shear ramp, the determinant it keeps, and `k = 0`.

use crate::common::*;
use crate::convergence::errors;
use nalgebra::Matrix3;
use tnt_constitutive::{Kinetics, Material, NetworkUpdate, Volumetric};

fn shear(gamma: f64) -> Matrix3<f64> {
    let mut f = Matrix3::identity();
    f[(0, 1)] = gamma;
    f
}

/// A Maxwell network (G 2 kPa, k 10 1/s) sheared at 0.002 1/s for 5 s in steps of 0.5 s
/// (`k dt = 5`): the small-strain answer is `G rate / k (1 - e^{-k t})`. The exponential
/// update gives it to 0.5 %; the split gives `h / sinh h` of it (`h = k dt / 2`, 0.41), as
/// its module docs say.
#[test]
fn a_network_that_relaxes_within_a_step_keeps_its_viscous_stress() {
    let (g, k, rate, dt) = (2.0, 10.0, 0.002, 0.5);
    let path: Vec<Matrix3<f64>> = (1..=10).map(|i| shear(rate * dt * f64::from(i))).collect();
    let exact = g * rate / k * (1.0 - (-k * 5.0f64).exp());
    let m = maxwell(
        g,
        Kinetics::Constant { detachment_rate: k },
        Volumetric::Incompressible,
    );
    let (s, _) = run_path(
        &m.clone().with_network_update(NetworkUpdate::Exponential),
        &path,
        dt,
    );
    let exp = s[9][(0, 1)];
    assert!((exp / exact - 1.0).abs() < 5e-3, "{exp} vs {exact}");
    let (s, _) = run_path(&m, &path, dt);
    let split = s[9][(0, 1)];
    let h = 0.5 * k * dt;
    let ratio = h / h.sinh();
    assert!(
        (split / exact / ratio - 1.0).abs() < 1e-2,
        "{split} vs {exact} x {ratio}"
    );
}

/// On the finite-strain ramp of `convergence.rs`, the exponential update errs by under a
/// fiftieth of the split's at every step size, converging at an order between 1.7 and 2.1,
/// and both converge to the same stresses (to 1e-6 kPa at the finest steps).
#[test]
fn on_a_shear_ramp_it_errs_a_fiftieth_of_the_split() {
    let split = sls(1.0, 2.0, 1.0, Volumetric::quadratic(30.0));
    let exp = split
        .clone()
        .with_network_update(NetworkUpdate::Exponential);
    let (es, ee) = (errors(&split), errors(&exp));
    for (a, b) in es.iter().zip(&ee) {
        assert!(*b < a / 50.0, "split {es:?} exponential {ee:?}");
    }
    for w in ee.windows(2) {
        let order = (w[0] / w[1]).log2();
        assert!((1.7..2.1).contains(&order), "orders of {ee:?}");
    }
    let fine = |m: &Material| {
        let h = 0.5 / 256.0;
        let path: Vec<Matrix3<f64>> = (1..=2560)
            .map(|i| shear(0.1 * (f64::from(i) * h).min(5.0)))
            .collect();
        run_path(m, &path, h).0[2559][(0, 1)]
    };
    assert!((fine(&split) - fine(&exp)).abs() < 1e-6);
}

/// A compressible path (stretch and shear, J from 1 to 1.1 and back to 0.95): the state
/// keeps `det(mu) = J^2` to round-off at every step, for slow and fast networks.
#[test]
fn the_conformation_keeps_det_mu_equal_to_j_squared() {
    for k in [0.01, 1.0, 100.0] {
        let m = maxwell(
            1.5,
            Kinetics::Constant { detachment_rate: k },
            Volumetric::quadratic(20.0),
        )
        .with_network_update(NetworkUpdate::Exponential);
        let mut state = vec![0.0; m.state_len()];
        m.init_state(&mut state);
        let mut next = state.clone();
        let mut f_prev = Matrix3::identity();
        for i in 1..=40 {
            let t = f64::from(i) / 40.0;
            let mut f = shear(0.6 * t);
            f[(2, 2)] = 1.0 + 0.1 * (std::f64::consts::PI * t).sin() - 0.05 * t;
            m.update(&f_prev, &f, 0.2, &state, &mut next).unwrap();
            let mu = tnt_constitutive::tensor::from_voigt(&next);
            let j = f.determinant();
            assert!(
                (mu.determinant() / (j * j) - 1.0).abs() < 1e-12,
                "k {k}, step {i}: det mu {} vs J^2 {}",
                mu.determinant(),
                j * j
            );
            std::mem::swap(&mut state, &mut next);
            f_prev = f;
        }
    }
}

/// `k = 0`: the update is the affine push, as the split's (elastic, to round-off).
#[test]
fn without_kinetics_it_is_the_push_forward() {
    let m = maxwell(
        1.0,
        Kinetics::Constant {
            detachment_rate: 0.0,
        },
        Volumetric::quadratic(30.0),
    );
    let path: Vec<Matrix3<f64>> = (1..=5).map(|i| shear(0.2 * f64::from(i))).collect();
    let (a, _) = run_path(&m, &path, 1.0);
    let (b, _) = run_path(
        &m.clone().with_network_update(NetworkUpdate::Exponential),
        &path,
        1.0,
    );
    for (x, y) in a.iter().zip(&b) {
        assert!(max_abs(&(x - y)) < 1e-12 * max_abs(x), "{x} {y}");
    }
}
