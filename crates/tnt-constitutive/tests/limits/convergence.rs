//! Convergence order in dt of the Strang-split update, measured on a finite-strain shear
//! ramp-hold (gamma to 0.5, k = 1/s): order 2 for constant kinetics, 1 for Bell kinetics.

use crate::common::*;
use nalgebra::Matrix3;
use tnt_constitutive::{Kinetics, Material, Network, Volumetric};

/// Max error of sigma_12 at the 0.5 s samples against a run stepped at 1/2048 of a sample,
/// at steps of 1, 1/2, 1/4 and 1/8 of a sample.
pub(crate) fn errors(material: &Material) -> Vec<f64> {
    let (rate, t_end, t_total, sample) = (0.1, 5.0, 10.0, 0.5);
    let path = |h: f64| -> Vec<Matrix3<f64>> {
        let n = (t_total / h).round() as usize;
        (1..=n)
            .map(|i| {
                let t = (i as f64 * h).min(t_end);
                let mut f = Matrix3::identity();
                f[(0, 1)] = rate * t;
                f
            })
            .collect()
    };
    let stress_at_samples = |h: f64| -> Vec<f64> {
        let (s, _) = run_path(material, &path(h), h);
        let every = (sample / h).round() as usize;
        s.iter()
            .skip(every - 1)
            .step_by(every)
            .map(|m| m[(0, 1)])
            .collect()
    };
    let reference = stress_at_samples(sample / 2048.0);
    [1.0, 2.0, 4.0, 8.0]
        .iter()
        .map(|d| {
            let s = stress_at_samples(sample / d);
            s.iter()
                .zip(&reference)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        })
        .collect()
}

fn orders(e: &[f64]) -> Vec<f64> {
    e.windows(2).map(|w| (w[0] / w[1]).log2()).collect()
}

#[test]
fn second_order_for_constant_kinetics() {
    let m = sls(1.0, 2.0, 1.0, Volumetric::quadratic(30.0));
    let e = errors(&m);
    let p = orders(&e);
    println!("constant rate: errors {e:?}, observed orders {p:?}");
    for o in p {
        assert!((1.9..2.1).contains(&o), "order {o}");
    }
}

#[test]
fn first_order_for_bell_kinetics() {
    let m = Material::try_new(
        Volumetric::quadratic(30.0),
        vec![Network::Dynamic {
            shear_modulus: 2.0,
            kinetics: Kinetics::Bell {
                detachment_rate: 1.0,
                force_scale: 0.1,
            },
        }],
    )
    .unwrap();
    let e = errors(&m);
    let p = orders(&e);
    println!("Bell: errors {e:?}, observed orders {p:?}");
    for o in p {
        assert!((0.9..2.1).contains(&o), "order {o}");
    }
}
