//! Shared helpers and proptest strategies for the tnt-constitutive tests.
#![allow(dead_code)]

use nalgebra::{Matrix3, Rotation3, Vector3};
use proptest::prelude::*;
use tnt_constitutive::{Kinetics, Material, Network, NetworkUpdate, Volumetric, VolumetricEnergy};

/// A rotation from an axis-angle vector.
pub fn rotation(v: [f64; 3]) -> Matrix3<f64> {
    Rotation3::from_scaled_axis(Vector3::new(v[0], v[1], v[2])).into_inner()
}

/// Deformation gradients `R1 diag(s) R2` with stretches in [0.6, 1.4] and det F in [0.5, 2].
pub fn deformation_gradient() -> impl Strategy<Value = Matrix3<f64>> {
    (
        prop::array::uniform3(-3.0..3.0f64),
        prop::array::uniform3(-3.0..3.0f64),
        prop::array::uniform3(0.6..1.4f64),
    )
        .prop_map(|(a, b, s)| {
            rotation(a) * Matrix3::from_diagonal(&Vector3::new(s[0], s[1], s[2])) * rotation(b)
        })
        .prop_filter("det F in [0.5, 2]", |f| {
            let d = f.determinant();
            (0.5..=2.0).contains(&d)
        })
}

/// A small perturbation `I + eps A` of a deformation gradient.
pub fn increment() -> impl Strategy<Value = Matrix3<f64>> {
    prop::array::uniform9(-0.08..0.08f64)
        .prop_map(|a| Matrix3::identity() + Matrix3::from_row_slice(&a))
}

/// Hybrid materials over wide parameter ranges, compressible (both energies) or not, with
/// constant or Bell kinetics, either network update.
pub fn material() -> impl Strategy<Value = Material> {
    (
        0.05..10.0f64,
        0.01..5.0f64,
        -4.0..2.0f64,
        prop::option::of(1.0..500.0f64),
        any::<bool>(),
        prop::option::of(0.05..2.0f64),
        any::<bool>(),
    )
        .prop_map(|(gs, gd, log_k, bulk, log_barrier, bell, exponential)| {
            let k = 10f64.powf(log_k);
            let volumetric = match bulk {
                Some(b) => Volumetric::Compressible {
                    bulk_modulus: b,
                    energy: if log_barrier {
                        VolumetricEnergy::LogBarrier
                    } else {
                        VolumetricEnergy::Quadratic
                    },
                },
                None => Volumetric::Incompressible,
            };
            let kinetics = match bell {
                Some(s) => Kinetics::Bell {
                    detachment_rate: k,
                    force_scale: s,
                },
                None => Kinetics::Constant { detachment_rate: k },
            };
            Material::try_new(
                volumetric,
                vec![
                    Network::Static { shear_modulus: gs },
                    Network::Dynamic {
                        shear_modulus: gd,
                        kinetics,
                    },
                ],
            )
            .expect("valid test material")
            .with_network_update(if exponential {
                NetworkUpdate::Exponential
            } else {
                NetworkUpdate::Split
            })
        })
}

/// Standard linear solid (static + one constant-rate dynamic network).
pub fn sls(gs: f64, gd: f64, k: f64, volumetric: Volumetric) -> Material {
    Material::try_new(
        volumetric,
        vec![
            Network::Static { shear_modulus: gs },
            Network::Dynamic {
                shear_modulus: gd,
                kinetics: Kinetics::Constant { detachment_rate: k },
            },
        ],
    )
    .expect("valid SLS")
}

/// A single dynamic network (Maxwell), given volumetric law.
pub fn maxwell(gd: f64, kinetics: Kinetics, volumetric: Volumetric) -> Material {
    Material::try_new(
        volumetric,
        vec![Network::Dynamic {
            shear_modulus: gd,
            kinetics,
        }],
    )
    .expect("valid Maxwell")
}

/// Runs `material` through `path` (deformation gradients at equal steps `dt`), returning the
/// stresses after each step and the final state.
pub fn run_path(
    material: &Material,
    path: &[Matrix3<f64>],
    dt: f64,
) -> (Vec<Matrix3<f64>>, Vec<f64>) {
    let mut state = vec![0.0; material.state_len()];
    material.init_state(&mut state);
    let mut next = state.clone();
    let mut f_prev = Matrix3::identity();
    let mut out = Vec::with_capacity(path.len());
    for f in path {
        let r = material
            .update(&f_prev, f, dt, &state, &mut next)
            .expect("update");
        out.push(r.stress);
        std::mem::swap(&mut state, &mut next);
        f_prev = *f;
    }
    (out, state)
}

/// Largest absolute entry.
pub fn max_abs(m: &Matrix3<f64>) -> f64 {
    m.abs().max()
}
