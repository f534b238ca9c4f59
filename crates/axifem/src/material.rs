//! The material interface the elements call at every quadrature point.
//!
//! Index convention: 3D index 0 = r, 1 = z, 2 = theta (hoop). The axisymmetric deformation
//! gradient is `F = [[F_rr, F_rZ, 0], [F_zR, F_zZ, 0], [0, 0, r/R]]`. Stresses are Cauchy
//! (kPa); tangents are `d sigma / d F` with rows in Voigt order (rr, zz, tt, rz, r-theta,
//! z-theta) and columns the components of `F` row-major (`k * 3 + l`).

use nalgebra::{Matrix3, SMatrix};

/// Cauchy stress (kPa) and its consistent tangent `d sigma / d F_new` (kPa), 6 x 9.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StressTangent {
    /// Cauchy stress, kPa.
    pub stress: Matrix3<f64>,
    /// Rows: Voigt (11, 22, 33, 12, 13, 23); columns: F row-major.
    pub tangent: SMatrix<f64, 6, 9>,
}

/// A material update that could not be carried out (inadmissible deformation, bad step).
#[derive(Debug, Clone, PartialEq)]
pub struct MaterialFailure {
    /// The material's message.
    pub reason: String,
}

/// A material law evaluated per quadrature point (implemented for
/// `tnt_constitutive::Material`, and by [`NeoHookean`] for verification).
///
/// Internal state is a flat slice of `state_len()` values per quadrature point; laws without
/// internal variables return 0 and the solver allocates nothing for them.
pub trait Constitutive: Send + Sync + std::fmt::Debug {
    /// Number of f64 internal variables per quadrature point (0 for elastic laws).
    fn state_len(&self) -> usize;
    /// Writes the stress-free reference state into `state` (length `state_len()`).
    fn init_state(&self, state: &mut [f64]);
    /// True if the law has no volumetric energy: the solver supplies the pressure.
    fn is_incompressible(&self) -> bool;
    /// Bulk modulus (kPa) of a compressible law, `None` if incompressible.
    fn bulk_modulus(&self) -> Option<f64>;
    /// Volumetric mean stress `U'(J)` (kPa); 0 for an incompressible law.
    fn mean_stress(&self, j: f64) -> f64;
    /// `U''(J)` (kPa).
    fn dmean_stress_dj(&self, j: f64) -> f64;
    /// Full update from `f_n` to `f_new` over `dt` (s): Cauchy stress including the
    /// volumetric term, and its tangent. `state_new` receives the updated internal state.
    fn update(
        &self,
        f_n: &Matrix3<f64>,
        f_new: &Matrix3<f64>,
        dt: f64,
        state_n: &[f64],
        state_new: &mut [f64],
    ) -> Result<StressTangent, MaterialFailure>;
    /// Same without the volumetric term (traceless network stress), for mixed elements.
    fn update_networks(
        &self,
        f_n: &Matrix3<f64>,
        f_new: &Matrix3<f64>,
        dt: f64,
        state_n: &[f64],
        state_new: &mut [f64],
    ) -> Result<StressTangent, MaterialFailure>;
    /// The Cauchy stress (kPa) of [`update`](Self::update) without its tangent, writing the
    /// same new state (residual-only assemblies). Default: `update(..)` and drop the tangent.
    fn update_stress(
        &self,
        f_n: &Matrix3<f64>,
        f_new: &Matrix3<f64>,
        dt: f64,
        state_n: &[f64],
        state_new: &mut [f64],
    ) -> Result<Matrix3<f64>, MaterialFailure> {
        self.update(f_n, f_new, dt, state_n, state_new)
            .map(|r| r.stress)
    }
    /// The network stress (kPa) of [`update_networks`](Self::update_networks) without its
    /// tangent, writing the same new state. Default: `update_networks(..)`, tangent dropped.
    fn update_networks_stress(
        &self,
        f_n: &Matrix3<f64>,
        f_new: &Matrix3<f64>,
        dt: f64,
        state_n: &[f64],
        state_new: &mut [f64],
    ) -> Result<Matrix3<f64>, MaterialFailure> {
        self.update_networks(f_n, f_new, dt, state_n, state_new)
            .map(|r| r.stress)
    }
    /// Values per quadrature point of the per-step cache of
    /// [`prepare_step`](Self::prepare_step) (default 0: no cache).
    fn step_cache_len(&self) -> usize {
        0
    }
    /// Writes into `cache` (length [`step_cache_len`](Self::step_cache_len)) what an update
    /// over `dt` (s) from `f_n` and `state_n` needs whatever `F_{n+1}` is (computed once per
    /// step instead of at every Newton iteration). Default: nothing.
    fn prepare_step(
        &self,
        _f_n: &Matrix3<f64>,
        _dt: f64,
        _state_n: &[f64],
        _cache: &mut [f64],
    ) -> Result<(), MaterialFailure> {
        Ok(())
    }
    /// Whether [`update_prepared`](Self::update_prepared) reads its `f_n` (default true;
    /// false lets the element skip computing `F_n` at every iteration and pass the identity).
    fn prepared_reads_step_start(&self) -> bool {
        true
    }
    /// The update of [`update`](Self::update) (`networks_only` false) or
    /// [`update_networks`](Self::update_networks) (true), with `cache` from
    /// [`prepare_step`](Self::prepare_step) for the same `f_n`, `dt` and `state_n`: returns the
    /// Cauchy stress (kPa) and, with `tangent` (zero on entry), writes its tangent there:
    /// the element reads only its columns of `F_rr, F_rz, F_zr, F_zz, F_tt` (`3 k + l` = 0,
    /// 1, 3, 4, 8), and an implementation may leave the others at zero (the TNT law does).
    /// The new state goes to `state_new` if given (`None`: a trial evaluation whose state is
    /// not kept). Default: the plain updates (the cache is not read).
    #[allow(clippy::too_many_arguments)]
    fn update_prepared(
        &self,
        f_n: &Matrix3<f64>,
        f_new: &Matrix3<f64>,
        dt: f64,
        state_n: &[f64],
        _cache: &[f64],
        state_new: Option<&mut [f64]>,
        networks_only: bool,
        tangent: Option<&mut SMatrix<f64, 6, 9>>,
    ) -> Result<Matrix3<f64>, MaterialFailure> {
        let mut scratch = Vec::new();
        let state_new = match state_new {
            Some(s) => s,
            None => {
                scratch.resize(self.state_len(), 0.0);
                &mut scratch[..]
            }
        };
        match (tangent, networks_only) {
            (Some(t), true) => self
                .update_networks(f_n, f_new, dt, state_n, state_new)
                .map(|r| {
                    *t = r.tangent;
                    r.stress
                }),
            (Some(t), false) => self.update(f_n, f_new, dt, state_n, state_new).map(|r| {
                *t = r.tangent;
                r.stress
            }),
            (None, true) => self.update_networks_stress(f_n, f_new, dt, state_n, state_new),
            (None, false) => self.update_stress(f_n, f_new, dt, state_n, state_new),
        }
    }
    /// False if the tangent lacks major symmetry (force-dependent kinetics). The global
    /// solve symmetrises the tangent then (Newton loses its quadratic rate).
    fn has_symmetric_tangent(&self) -> bool {
        true
    }
    /// Instantaneous shear modulus (kPa) at the reference state: `d sigma_rz / d F_rz` at
    /// `F = I`, `dt = 0`. Used to scale penalties and tolerances.
    fn initial_shear_modulus(&self) -> f64 {
        let eye = Matrix3::identity();
        let n = self.state_len();
        let mut s0 = vec![0.0; n];
        self.init_state(&mut s0);
        let mut s1 = s0.clone();
        self.update_networks(&eye, &eye, 0.0, &s0, &mut s1)
            .map_or(f64::NAN, |r| r.tangent[(3, 1)])
    }
}

/// Compressible neo-Hookean solid, `psi = G/2 (J^(-2/3) tr b - 3) + K/2 (J - 1)^2`, so
/// `sigma = G J^(-5/3) dev(b) + K (J - 1) I`; with `bulk_modulus = None` the incompressible
/// network part only. A verification material (the TNT static network has the same law).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NeoHookean {
    /// Shear modulus G, kPa.
    pub shear_modulus: f64,
    /// Bulk modulus K, kPa (`None`: incompressible).
    pub bulk_modulus: Option<f64>,
}

impl NeoHookean {
    fn network(&self, f: &Matrix3<f64>) -> StressTangent {
        let g = self.shear_modulus;
        let j = f.determinant();
        let finv = f.try_inverse().unwrap_or_else(Matrix3::zeros);
        let b = f * f.transpose();
        let trb = b.trace();
        let dev = b - Matrix3::identity() * (trb / 3.0);
        let c = g * j.powf(-5.0 / 3.0);
        let stress = dev * c;
        let mut tangent = SMatrix::<f64, 6, 9>::zeros();
        for (v, &(i, jj)) in VOIGT.iter().enumerate() {
            for m in 0..3 {
                for nn in 0..3 {
                    let dij = if i == jj { 1.0 } else { 0.0 };
                    let db = (if i == m { f[(jj, nn)] } else { 0.0 })
                        + (if jj == m { f[(i, nn)] } else { 0.0 });
                    let val = c
                        * (-5.0 / 3.0 * finv[(nn, m)] * dev[(i, jj)] + db
                            - 2.0 / 3.0 * f[(m, nn)] * dij);
                    tangent[(v, m * 3 + nn)] = val;
                }
            }
        }
        StressTangent { stress, tangent }
    }
}

/// Voigt pairs (11, 22, 33, 12, 13, 23) as 0-based index pairs.
pub const VOIGT: [(usize, usize); 6] = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)];

/// Voigt row of the symmetric pair (i, j).
#[inline]
pub fn voigt_index(i: usize, j: usize) -> usize {
    match (i.min(j), i.max(j)) {
        (0, 0) => 0,
        (1, 1) => 1,
        (2, 2) => 2,
        (0, 1) => 3,
        (0, 2) => 4,
        _ => 5,
    }
}

impl Constitutive for NeoHookean {
    fn state_len(&self) -> usize {
        0
    }
    fn init_state(&self, _state: &mut [f64]) {}
    fn is_incompressible(&self) -> bool {
        self.bulk_modulus.is_none()
    }
    fn bulk_modulus(&self) -> Option<f64> {
        self.bulk_modulus
    }
    fn mean_stress(&self, j: f64) -> f64 {
        self.bulk_modulus.map_or(0.0, |k| k * (j - 1.0))
    }
    fn dmean_stress_dj(&self, _j: f64) -> f64 {
        self.bulk_modulus.unwrap_or(0.0)
    }
    fn update(
        &self,
        _f_n: &Matrix3<f64>,
        f: &Matrix3<f64>,
        _dt: f64,
        _s: &[f64],
        _s1: &mut [f64],
    ) -> Result<StressTangent, MaterialFailure> {
        let mut out = self.network(f);
        if let Some(k) = self.bulk_modulus {
            let j = f.determinant();
            let finv = f.try_inverse().unwrap_or_else(Matrix3::zeros);
            for d in 0..3 {
                out.stress[(d, d)] += k * (j - 1.0);
                for m in 0..3 {
                    for nn in 0..3 {
                        out.tangent[(d, m * 3 + nn)] += k * j * finv[(nn, m)];
                    }
                }
            }
        }
        Ok(out)
    }
    fn update_networks(
        &self,
        _f_n: &Matrix3<f64>,
        f: &Matrix3<f64>,
        _dt: f64,
        _s: &[f64],
        _s1: &mut [f64],
    ) -> Result<StressTangent, MaterialFailure> {
        Ok(self.network(f))
    }
}

/// Reduced first Piola-Kirchhoff stress and tangent on the five non-zero axisymmetric
/// components of `F`, ordered [F_rr, F_rZ, F_zR, F_zZ, F_tt] (row-major 3D indices
/// 0, 1, 3, 4, 8): `P = J sigma F^-T`, `A = dP/dF` (kPa).
pub fn piola_reduced(f: &Matrix3<f64>, resp: &StressTangent) -> ([f64; 5], [[f64; 5]; 5]) {
    let finv = f.try_inverse().unwrap_or_else(Matrix3::zeros);
    piola_reduced_with(f.determinant(), &finv, resp)
}

/// [`piola_reduced`] from `J = det F` and `F^-1` (computed once by the caller).
#[inline]
pub fn piola_reduced_with(
    j: f64,
    finv: &Matrix3<f64>,
    resp: &StressTangent,
) -> ([f64; 5], [[f64; 5]; 5]) {
    const IDX: [(usize, usize); 5] = [(0, 0), (0, 1), (1, 0), (1, 1), (2, 2)];
    let sig = &resp.stress;
    // S = sigma F^-T: S_iJ = sigma_ik Finv_Jk
    let s = sig * finv.transpose();
    let mut p = [0.0; 5];
    for (a, &(i, jj)) in IDX.iter().enumerate() {
        p[a] = j * s[(i, jj)];
    }
    let mut amat = [[0.0; 5]; 5];
    for (a, &(i, jj)) in IDX.iter().enumerate() {
        for (b, &(m, nn)) in IDX.iter().enumerate() {
            let col = m * 3 + nn;
            let mut dsig = 0.0;
            for k in 0..3 {
                dsig += resp.tangent[(voigt_index(i, k), col)] * finv[(jj, k)];
            }
            amat[a][b] = j * (finv[(nn, m)] * s[(i, jj)] + dsig - finv[(jj, m)] * s[(i, nn)]);
        }
    }
    (p, amat)
}

/// The reduced first Piola-Kirchhoff stress of [`piola_reduced`] alone, from the Cauchy
/// stress `sig` (kPa): `P = J sigma F^-T` on [F_rr, F_rZ, F_zR, F_zZ, F_tt].
pub fn piola_stress_reduced(f: &Matrix3<f64>, sig: &Matrix3<f64>) -> [f64; 5] {
    let finv = f.try_inverse().unwrap_or_else(Matrix3::zeros);
    piola_stress_reduced_with(f.determinant(), &finv, sig)
}

/// [`piola_stress_reduced`] from `J = det F` and `F^-1` (computed once by the caller).
#[inline]
pub fn piola_stress_reduced_with(j: f64, finv: &Matrix3<f64>, sig: &Matrix3<f64>) -> [f64; 5] {
    const IDX: [(usize, usize); 5] = [(0, 0), (0, 1), (1, 0), (1, 1), (2, 2)];
    let s = sig * finv.transpose();
    let mut p = [0.0; 5];
    for (a, &(i, jj)) in IDX.iter().enumerate() {
        p[a] = j * s[(i, jj)];
    }
    p
}

/// The TNT material of `tnt-constitutive` (static and dynamic networks, volumetric law).
/// The TNT update's result in this crate's types.
fn tnt_response(
    r: Result<tnt_constitutive::PointResponse, tnt_constitutive::TntError>,
) -> Result<StressTangent, MaterialFailure> {
    r.map(|r| StressTangent {
        stress: r.stress,
        tangent: r.tangent,
    })
    .map_err(tnt_failure)
}

/// A TNT update error as the solver's [`MaterialFailure`].
fn tnt_failure(e: tnt_constitutive::TntError) -> MaterialFailure {
    MaterialFailure {
        reason: e.to_string(),
    }
}

impl Constitutive for tnt_constitutive::Material {
    fn state_len(&self) -> usize {
        tnt_constitutive::Material::state_len(self)
    }
    fn init_state(&self, state: &mut [f64]) {
        tnt_constitutive::Material::init_state(self, state)
    }
    fn is_incompressible(&self) -> bool {
        tnt_constitutive::Material::is_incompressible(self)
    }
    fn bulk_modulus(&self) -> Option<f64> {
        self.volumetric().bulk_modulus()
    }
    fn mean_stress(&self, j: f64) -> f64 {
        self.volumetric().mean_stress(j)
    }
    fn dmean_stress_dj(&self, j: f64) -> f64 {
        self.volumetric().dmean_stress_dj(j)
    }
    fn update(
        &self,
        f_n: &Matrix3<f64>,
        f_new: &Matrix3<f64>,
        dt: f64,
        state_n: &[f64],
        state_new: &mut [f64],
    ) -> Result<StressTangent, MaterialFailure> {
        tnt_response(tnt_constitutive::Material::update(
            self, f_n, f_new, dt, state_n, state_new,
        ))
    }
    fn update_networks(
        &self,
        f_n: &Matrix3<f64>,
        f_new: &Matrix3<f64>,
        dt: f64,
        state_n: &[f64],
        state_new: &mut [f64],
    ) -> Result<StressTangent, MaterialFailure> {
        tnt_response(tnt_constitutive::Material::update_networks(
            self, f_n, f_new, dt, state_n, state_new,
        ))
    }
    fn update_stress(
        &self,
        f_n: &Matrix3<f64>,
        f_new: &Matrix3<f64>,
        dt: f64,
        state_n: &[f64],
        state_new: &mut [f64],
    ) -> Result<Matrix3<f64>, MaterialFailure> {
        tnt_constitutive::Material::update_stress(self, f_n, f_new, dt, state_n, state_new)
            .map_err(tnt_failure)
    }
    fn update_networks_stress(
        &self,
        f_n: &Matrix3<f64>,
        f_new: &Matrix3<f64>,
        dt: f64,
        state_n: &[f64],
        state_new: &mut [f64],
    ) -> Result<Matrix3<f64>, MaterialFailure> {
        tnt_constitutive::Material::update_networks_stress(self, f_n, f_new, dt, state_n, state_new)
            .map_err(tnt_failure)
    }
    fn step_cache_len(&self) -> usize {
        tnt_constitutive::Material::step_cache_len(self)
    }
    fn prepare_step(
        &self,
        f_n: &Matrix3<f64>,
        dt: f64,
        state_n: &[f64],
        cache: &mut [f64],
    ) -> Result<(), MaterialFailure> {
        tnt_constitutive::Material::prepare_step(self, f_n, dt, state_n, cache).map_err(tnt_failure)
    }
    fn prepared_reads_step_start(&self) -> bool {
        false
    }
    fn update_prepared(
        &self,
        _f_n: &Matrix3<f64>,
        f_new: &Matrix3<f64>,
        dt: f64,
        _state_n: &[f64],
        cache: &[f64],
        state_new: Option<&mut [f64]>,
        networks_only: bool,
        tangent: Option<&mut SMatrix<f64, 6, 9>>,
    ) -> Result<Matrix3<f64>, MaterialFailure> {
        tnt_constitutive::Material::update_prepared_axisymmetric(
            self,
            f_new,
            dt,
            cache,
            state_new,
            !networks_only,
            tangent,
        )
        .map_err(tnt_failure)
    }
    fn has_symmetric_tangent(&self) -> bool {
        tnt_constitutive::Material::has_symmetric_tangent(self)
    }
    fn initial_shear_modulus(&self) -> f64 {
        self.instantaneous_shear_modulus()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn neo_hookean_tangent_matches_finite_differences() {
        let mat = NeoHookean {
            shear_modulus: 1.3,
            bulk_modulus: Some(7.0),
        };
        let f = Matrix3::new(1.1, 0.2, 0.0, -0.1, 0.9, 0.0, 0.0, 0.0, 1.05);
        let r = mat.update(&f, &f, 0.0, &[], &mut []).unwrap();
        let h = 1e-7;
        for col in 0..9 {
            let mut fp = f;
            fp[(col / 3, col % 3)] += h;
            let mut fm = f;
            fm[(col / 3, col % 3)] -= h;
            let sp = mat.update(&fp, &fp, 0.0, &[], &mut []).unwrap().stress;
            let sm = mat.update(&fm, &fm, 0.0, &[], &mut []).unwrap().stress;
            for (v, &(i, j)) in VOIGT.iter().enumerate() {
                let fd = (sp[(i, j)] - sm[(i, j)]) / (2.0 * h);
                assert!(
                    (fd - r.tangent[(v, col)]).abs() < 1e-6,
                    "v {v} col {col}: {fd} vs {}",
                    r.tangent[(v, col)]
                );
            }
        }
        assert!((mat.initial_shear_modulus() - 1.3).abs() < 1e-12);
    }
}
