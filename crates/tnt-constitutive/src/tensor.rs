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
