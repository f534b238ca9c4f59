use crate::common::*;
use nalgebra::{Matrix3, SMatrix};
use proptest::prelude::*;
use tnt_constitutive::Material;

/// A random non-trivial state: the material stepped from I to `f_n`, then held a step.
fn state_at(material: &Material, f_n: &Matrix3<f64>, dt: f64) -> Vec<f64> {
    run_path(material, &[*f_n, *f_n], dt).1
}

fn fd_tangent(
    material: &Material,
    f_n: &Matrix3<f64>,
    f: &Matrix3<f64>,
    dt: f64,
    state: &[f64],
) -> SMatrix<f64, 6, 9> {
    let h = 1e-6;
    let mut scratch = state.to_vec();
    let mut out = SMatrix::<f64, 6, 9>::zeros();
    for k in 0..3 {
        for l in 0..3 {
            let mut fp = *f;
            let mut fm = *f;
            fp[(k, l)] += h;
            fm[(k, l)] -= h;
            let sp = material
                .update(f_n, &fp, dt, state, &mut scratch)
                .unwrap()
                .stress;
            let sm = material
                .update(f_n, &fm, dt, state, &mut scratch)
                .unwrap()
                .stress;
            let d = (sp - sm) / (2.0 * h);
            let v = tnt_constitutive::tensor::to_voigt(&d);
            out.set_column(3 * k + l, &v);
        }
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(160))]

    /// d sigma / d F_{n+1} equals central differences of the update to 1e-6 relative (of the
    /// largest entry), for every kind of material, state and time step.
    #[test]
    fn tangent_matches_finite_differences(
        material in material(),
        f_n in deformation_gradient(),
        inc in increment(),
        log_dt in -4.0..2.0f64,
    ) {
        let dt = 10f64.powf(log_dt);
        let f = inc * f_n;
        prop_assume!(f.determinant() > 0.3);
        let state = state_at(&material, &f_n, dt);
        let mut next = state.clone();
        let r = material.update(&f_n, &f, dt, &state, &mut next).unwrap();
        let fd = fd_tangent(&material, &f_n, &f, dt, &state);
        let scale = r.tangent.abs().max();
        let err = (r.tangent - fd).abs().max();
        prop_assert!(err <= 1e-6 * scale, "err {err:e} scale {scale:e}");
    }

    /// dP/dF equals central differences of P = J sigma F^-T; for constant-rate kinetics it has
    /// the major symmetry of an incremental potential (so the global tangent is symmetric).
    #[test]
    fn first_piola_tangent_matches_and_is_symmetric(
        material in material(),
        f_n in deformation_gradient(),
        inc in increment(),
        log_dt in -4.0..2.0f64,
    ) {
        let dt = 10f64.powf(log_dt);
        let f = inc * f_n;
        prop_assume!(f.determinant() > 0.3);
        let state = state_at(&material, &f_n, dt);
        let mut next = state.clone();
        let r = material.update(&f_n, &f, dt, &state, &mut next).unwrap();
        let a = r.first_piola_tangent(&f);
        let h = 1e-6;
        let mut fd = SMatrix::<f64, 9, 9>::zeros();
        for c in 0..9 {
            let (k, l) = (c / 3, c % 3);
            let mut fp = f;
            let mut fm = f;
            fp[(k, l)] += h;
            fm[(k, l)] -= h;
            let pp = material.update(&f_n, &fp, dt, &state, &mut next).unwrap().first_piola(&fp);
            let pm = material.update(&f_n, &fm, dt, &state, &mut next).unwrap().first_piola(&fm);
            let d = (pp - pm) / (2.0 * h);
            for i in 0..3 { for j in 0..3 { fd[(3 * i + j, c)] = d[(i, j)]; } }
        }
        let scale = a.abs().max();
        prop_assert!((a - fd).abs().max() <= 1e-6 * scale);
        if material.has_symmetric_tangent() {
            prop_assert!((a - a.transpose()).abs().max() <= 1e-10 * scale);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(120))]

    /// A step prepared once ([`Material::prepare_step`]) and evaluated at two deformations
    /// gives the stress, tangent and new state of the plain update at each, to 1e-13 of the
    /// largest entry, with and without the volumetric term and the tangent.
    #[test]
    fn prepared_update_matches_update(
        material in material(),
        f_n in deformation_gradient(),
        inc in increment(),
        log_dt in -4.0..2.0f64,
    ) {
        let dt = 10f64.powf(log_dt);
        let state = state_at(&material, &f_n, dt);
        let mut cache = vec![f64::NAN; material.step_cache_len()];
        material.prepare_step(&f_n, dt, &state, &mut cache).unwrap();
        for f in [inc * f_n, inc * inc * f_n] {
            prop_assume!(f.determinant() > 0.3);
            for volumetric in [true, false] {
                let mut s_ref = state.clone();
                let r = if volumetric {
                    material.update(&f_n, &f, dt, &state, &mut s_ref).unwrap()
                } else {
                    material.update_networks(&f_n, &f, dt, &state, &mut s_ref).unwrap()
                };
                let mut s_new = vec![f64::NAN; state.len()];
                let mut t = SMatrix::<f64, 6, 9>::zeros();
                let sig = material
                    .update_prepared(&f, dt, &cache, Some(&mut s_new), volumetric, Some(&mut t))
                    .unwrap();
                let mut s_new2 = vec![f64::NAN; state.len()];
                let sig2 = material
                    .update_prepared(&f, dt, &cache, Some(&mut s_new2), volumetric, None)
                    .unwrap();
                // a trial evaluation (no new state): the same stress
                let sig3 = material
                    .update_prepared(&f, dt, &cache, None, volumetric, None)
                    .unwrap();
                prop_assert_eq!(sig3, sig2);
                let scale = r.stress.abs().max().max(1e-300);
                prop_assert!((sig - r.stress).abs().max() <= 1e-13 * scale);
                prop_assert!((sig2 - r.stress).abs().max() <= 1e-13 * scale);
                let tscale = r.tangent.abs().max();
                prop_assert!((t - r.tangent).abs().max() <= 1e-13 * tscale);
                for ((a, b), c) in s_new.iter().zip(&s_new2).zip(&s_ref) {
                    prop_assert!((a - c).abs() <= 1e-13 * c.abs().max(1.0));
                    prop_assert!((b - c).abs() <= 1e-13 * c.abs().max(1.0));
                }
            }
        }
    }
}

/// `F` with the axisymmetric block form: the `r z` block of `f` and its hoop stretch.
fn axisymmetric(f: &Matrix3<f64>) -> Matrix3<f64> {
    let mut a = *f;
    for (i, j) in [(0, 2), (1, 2), (2, 0), (2, 1)] {
        a[(i, j)] = 0.0;
    }
    a
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(120))]

    /// The axisymmetric update gives the stress and state of the full one to the bit and the
    /// same tangent in the axisymmetric columns (`F_rr, F_rz, F_zr, F_zz, F_tt`), to the bit,
    /// leaving the other columns at zero: at a general `F` and at an axisymmetric one (whose
    /// last two tangent rows it skips in those columns).
    #[test]
    fn axisymmetric_update_matches_the_full_one_in_its_columns(
        material in material(),
        f_n in deformation_gradient(),
        inc in increment(),
        log_dt in -4.0..2.0f64,
    ) {
        let dt = 10f64.powf(log_dt);
        for block in [false, true] {
            let f_n = if block { axisymmetric(&f_n) } else { f_n };
            let f = if block { axisymmetric(&(inc * f_n)) } else { inc * f_n };
            prop_assume!(f.determinant() > 0.3 && f_n.determinant() > 0.3);
            let state = state_at(&material, &f_n, dt);
            let mut cache = vec![f64::NAN; material.step_cache_len()];
            material.prepare_step(&f_n, dt, &state, &mut cache).unwrap();
            for volumetric in [true, false] {
                let (mut s_full, mut s_axi) = (state.clone(), state.clone());
                let (mut t_full, mut t_axi) = (SMatrix::<f64, 6, 9>::zeros(), SMatrix::zeros());
                let sig_full = material
                    .update_prepared(&f, dt, &cache, Some(&mut s_full), volumetric, Some(&mut t_full))
                    .unwrap();
                let sig_axi = material
                    .update_prepared_axisymmetric(
                        &f, dt, &cache, Some(&mut s_axi), volumetric, Some(&mut t_axi),
                    )
                    .unwrap();
                prop_assert_eq!(sig_axi, sig_full);
                prop_assert_eq!(&s_axi, &s_full);
                for col in 0..9 {
                    for row in 0..6 {
                        let want = if tnt_constitutive::network::AXISYMMETRIC_COLUMNS.contains(&col) {
                            t_full[(row, col)]
                        } else {
                            0.0
                        };
                        prop_assert_eq!(t_axi[(row, col)], want, "row {} col {}", row, col);
                    }
                }
            }
        }
    }
}
