use crate::common::*;
use nalgebra::Matrix3;
use proptest::prelude::*;
use tnt_constitutive::tensor::is_spd;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    /// Superposing a time-varying rigid rotation Q(t) on a whole deformation path rotates the
    /// stress, Q sigma Q^T, at every step; stresses stay symmetric; every conformation tensor
    /// stays SPD with det(mu) = J^2 to round-off.
    #[test]
    fn rotating_the_path_rotates_the_stress(
        material in material(),
        f1 in deformation_gradient(),
        f2 in deformation_gradient(),
        axis in prop::array::uniform3(-1.0..1.0f64),
        log_dt in -3.0..1.0f64,
    ) {
        let steps = 12;
        let dt = 10f64.powf(log_dt);
        // a path from I through f1 to f2 and back toward f1
        let path: Vec<Matrix3<f64>> = (1..=steps)
            .map(|i| {
                let s = i as f64 / steps as f64;
                if s <= 0.5 { Matrix3::identity() * (1.0 - 2.0 * s) + f1 * (2.0 * s) }
                else { f1 * (2.0 - 2.0 * s) + f2 * (2.0 * s - 1.0) }
            })
            .filter(|f| f.determinant() > 0.2)
            .collect();
        let rotations: Vec<Matrix3<f64>> = (1..=path.len())
            .map(|i| rotation([axis[0] * i as f64, axis[1] * i as f64, axis[2] * i as f64]))
            .collect();
        let rotated: Vec<Matrix3<f64>> = path.iter().zip(&rotations).map(|(f, q)| q * f).collect();
        let (s, _) = run_path(&material, &path, dt);
        let (sr, _) = run_path(&material, &rotated, dt);
        for ((a, b), q) in s.iter().zip(&sr).zip(&rotations) {
            let scale = max_abs(a).max(1e-3);
            prop_assert!(max_abs(&(q * a * q.transpose() - b)) <= 1e-10 * scale);
            prop_assert!(max_abs(&(a - a.transpose())) <= 1e-13 * scale);
        }
        // conformation tensors along the path
        let mut state = vec![0.0; material.state_len()];
        material.init_state(&mut state);
        let mut next = state.clone();
        let mut f_prev = Matrix3::identity();
        for f in &path {
            material.update(&f_prev, f, dt, &state, &mut next).unwrap();
            let j = f.determinant();
            for mu in material.conformations(&next) {
                prop_assert!(is_spd(&mu), "{mu}");
                prop_assert!((mu.determinant() / (j * j) - 1.0).abs() < 1e-12);
            }
            std::mem::swap(&mut state, &mut next);
            f_prev = *f;
        }
    }
}
