//! Small tensor helpers: Voigt storage of symmetric 3x3 tensors and deviators.
//!
//! Voigt order everywhere in this crate: `(11, 22, 33, 12, 13, 23)`. In the axisymmetric
//! solver the axes are `(r, z, theta)`, so the first four entries are `rr, zz, tt, rz`.
//! Voigt vectors hold tensor components (no factor 2 on the shear entries).

use nalgebra::{Matrix3, Vector6};

/// The index pairs `(i, j)` of the Voigt components, in order `(11, 22, 33, 12, 13, 23)`.
pub const VOIGT_PAIRS: [(usize, usize); 6] = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)];

/// Voigt vector of a symmetric tensor (the upper triangle is read).
#[inline]
pub fn to_voigt(m: &Matrix3<f64>) -> Vector6<f64> {
    Vector6::new(
        m[(0, 0)],
        m[(1, 1)],
        m[(2, 2)],
        m[(0, 1)],
        m[(0, 2)],
        m[(1, 2)],
    )
}

/// Symmetric tensor from its Voigt vector.
#[inline]
pub fn from_voigt(v: &[f64]) -> Matrix3<f64> {
    Matrix3::new(v[0], v[3], v[4], v[3], v[1], v[5], v[4], v[5], v[2])
}

/// Writes the Voigt components of a symmetric tensor into `out[..6]`.
#[inline]
pub fn write_voigt(m: &Matrix3<f64>, out: &mut [f64]) {
    out[0] = m[(0, 0)];
    out[1] = m[(1, 1)];
    out[2] = m[(2, 2)];
    out[3] = m[(0, 1)];
    out[4] = m[(0, 2)];
    out[5] = m[(1, 2)];
}

/// Deviatoric part `A - tr(A)/3 I`.
#[inline]
pub fn dev(m: &Matrix3<f64>) -> Matrix3<f64> {
    let p = m.trace() / 3.0;
    let mut d = *m;
    for i in 0..3 {
        d[(i, i)] -= p;
    }
    d
}

/// Symmetric part `(A + A^T)/2`.
#[inline]
pub fn sym(m: &Matrix3<f64>) -> Matrix3<f64> {
    0.5 * (m + m.transpose())
}

/// The three principal invariants `(I1, I2, I3)` of a 3x3 tensor.
#[inline]
pub fn invariants(m: &Matrix3<f64>) -> (f64, f64, f64) {
    let i1 = m.trace();
    let i2 = 0.5 * (i1 * i1 - (m * m).trace());
    (i1, i2, m.determinant())
}

/// Whether a symmetric tensor is positive definite (Sylvester's criterion on leading minors).
pub fn is_spd(m: &Matrix3<f64>) -> bool {
    let a = m[(0, 0)];
    let minor2 = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
    let sym_ok = (m - m.transpose()).abs().max() <= 1e-12 * m.abs().max().max(1.0);
    sym_ok && a > 0.0 && minor2 > 0.0 && m.determinant() > 0.0
}

/// `x^{-1/3}` for `x > 0`, within 1e-15 relative of the exact value (tested against `cbrt`),
/// cheaper than `1 / x.cbrt()` (no division, no libm call): a bit-level initial guess (3.5 %)
/// refined by three division-free Newton steps `y <- y (4 - x y^3) / 3` (quadratic) and a last
/// one in residual form. Zero, subnormal and infinite `x` go through `1 / cbrt`; negative
/// and NaN `x` give NaN.
#[inline]
pub fn inv_cbrt(x: f64) -> f64 {
    if !(f64::MIN_POSITIVE..f64::MAX).contains(&x) {
        return if x >= 0.0 { 1.0 / x.cbrt() } else { f64::NAN };
    }
    // bits(x^{-1/3}) ~ (4/3) bits(1) - bits(x) / 3: the exponent (and mantissa, linearly)
    let mut y = f64::from_bits(0x553E_F0FF_289D_D796 - x.to_bits() / 3);
    for _ in 0..3 {
        let y3 = y * y * y;
        y *= (4.0 - x * y3) * (1.0 / 3.0);
    }
    // one last Newton step in the residual form, for the last bits
    let r = 1.0 - x * (y * y * y);
    y + y * r * (1.0 / 3.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inv_cbrt_matches_cbrt_to_1e_15() {
        // a log-uniform sweep over 600 decades and a fine one around J = 1
        let mut worst: f64 = 0.0;
        for k in 0..=60_000 {
            let e = -300.0 + 600.0 * f64::from(k) / 60_000.0;
            let near = 0.5 + 1.5 * f64::from(k) / 60_000.0;
            for x in [10f64.powf(e), near, 1.0 + 1e-11 * f64::from(k - 30_000)] {
                let exact = 1.0 / x.cbrt();
                worst = worst.max((inv_cbrt(x) - exact).abs() / exact);
            }
        }
        assert!(worst < 1e-15, "worst relative error {worst:e}");
        assert_eq!(inv_cbrt(1.0), 1.0);
        assert_eq!(inv_cbrt(8.0), 0.5);
        // outside the normal range
        assert_eq!(inv_cbrt(f64::INFINITY), 0.0);
        assert!(inv_cbrt(-1.0).is_nan());
        let sub = 1e-310;
        assert!((inv_cbrt(sub) * sub.cbrt() - 1.0).abs() < 1e-15);
        assert_eq!(inv_cbrt(0.0), f64::INFINITY);
        assert!(inv_cbrt(f64::NAN).is_nan());
    }
}
