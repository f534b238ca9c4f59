//! A material: a volumetric law plus any number of networks, and its quadrature-point update.

use nalgebra::{Matrix3, SMatrix};

use crate::TntError;
use crate::network::{
    ALL_COLUMNS, AXISYMMETRIC_COLUMNS, AXISYMMETRIC_ROWS, Kinetics, Network, NetworkUpdate,
    accumulate_neo_hookean, cubic_root, relax, relax_factors, relax_with,
};
use crate::tensor::{from_voigt, write_voigt};
use crate::volumetric::Volumetric;

/// Number of state values per dynamic network (its conformation tensor in Voigt order).
pub const STATE_PER_DYNAMIC_NETWORK: usize = 6;

/// Number of step-cache values per dynamic network (see [`Material::prepare_step`]): the
/// reference metric `B` (Voigt, 6), `det(B)^{-5/6}`, `k dt/2`, `G e^{-k dt/2}` (kPa) and the
/// factors `(a, 1 - a, 1 - a^3)`, `a = e^{-k dt/2}`, of the second half relaxation.
pub const STEP_CACHE_PER_DYNAMIC_NETWORK: usize = 12;

/// The result of one quadrature-point update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointResponse {
    /// Cauchy stress at the end of the step, kPa (symmetric).
    pub stress: Matrix3<f64>,
    /// Consistent tangent `d sigma / d F_{n+1}` of the discrete update, kPa: rows are the
    /// Voigt components of `sigma` `(11, 22, 33, 12, 13, 23)`, columns the components of `F`
    /// in row-major order (column `3 k + l` is `F_kl`).
    pub tangent: SMatrix<f64, 6, 9>,
}

impl PointResponse {
    /// First Piola-Kirchhoff stress `P = J sigma F^{-T}`, kPa.
    pub fn first_piola(&self, f: &Matrix3<f64>) -> Matrix3<f64> {
        let j = f.determinant();
        let f_inv = f.try_inverse().unwrap_or_else(Matrix3::zeros);
        j * self.stress * f_inv.transpose()
    }

    /// Tangent `dP/dF` (kPa) of the first Piola-Kirchhoff stress, both indexed row-major:
    /// entry `(3 i + j, 3 k + l)` is `dP_ij / dF_kl`.
    pub fn first_piola_tangent(&self, f: &Matrix3<f64>) -> SMatrix<f64, 9, 9> {
        let j = f.determinant();
        let fi = f.try_inverse().unwrap_or_else(Matrix3::zeros);
        let s = &self.stress;
        // sigma F^-T, i.e. (s fi^T)_ij = s_im fi_jm
        let s_fit = s * fi.transpose();
        let mut out = SMatrix::<f64, 9, 9>::zeros();
        for k in 0..3 {
            for l in 0..3 {
                let col = 3 * k + l;
                let column = self.tangent.column(col);
                let ds = from_voigt(&[
                    column[0], column[1], column[2], column[3], column[4], column[5],
                ]);
                let ds_fit = ds * fi.transpose();
                for i in 0..3 {
                    for jj in 0..3 {
                        // dJ/dF_kl = J fi_lk ; d fi_jm / dF_kl = -fi_jk fi_lm
                        out[(3 * i + jj, col)] = j
                            * (fi[(l, k)] * s_fit[(i, jj)] + ds_fit[(i, jj)]
                                - s_fit[(i, l)] * fi[(jj, k)]);
                    }
                }
            }
        }
        out
    }
}

/// A TNT material: one volumetric law and one or more networks whose stresses add
/// (equal-strain assembly, paper section 3.2).
///
/// Only dynamic networks carry state: [`state_len`](Self::state_len) values per quadrature
/// point, 6 per dynamic network (its conformation tensor, Voigt order, dimensionless).
///
/// # Example
/// ```
/// use nalgebra::Matrix3;
/// use tnt_constitutive::{Kinetics, Material, Network, Volumetric};
/// // The paper's zona pellucida (Table 2) with a bulk modulus of 50 kPa.
/// let zona = Material::try_new(
///     Volumetric::quadratic(50.0),
///     vec![
///         Network::Static { shear_modulus: 1.3 },
///         Network::Dynamic { shear_modulus: 0.51, kinetics: Kinetics::Constant { detachment_rate: 1.0 / 8.9 } },
///     ],
/// )?;
/// let mut state = vec![0.0; zona.state_len()];
/// zona.init_state(&mut state);
/// let mut next = state.clone();
/// let f = Matrix3::new(1.0, 0.01, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0); // simple shear 1%
/// let r = zona.update(&Matrix3::identity(), &f, 0.0, &state, &mut next)?;
/// // instantaneous shear modulus 1.3 + 0.51 kPa
/// approx::assert_relative_eq!(r.stress[(0, 1)], 1.81 * 0.01, max_relative = 1e-3);
/// # Ok::<(), tnt_constitutive::TntError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Material {
    volumetric: Volumetric,
    networks: Vec<Network>,
    n_dynamic: usize,
    update: NetworkUpdate,
}

/// `Ok` if `value` is finite and passes `ok`; otherwise the error naming `name`.
fn check(name: String, value: f64, ok: bool, requirement: &'static str) -> Result<(), TntError> {
    if value.is_finite() && ok {
        Ok(())
    } else {
        Err(TntError::InvalidParameter {
            name,
            value,
            requirement,
        })
    }
}

/// Adds the tangent `d(p I)/dF = dp F^{-T}` of a mean stress `p` with `dp = J U''(J)` (kPa).
fn add_volumetric_tangent(
    tangent: &mut SMatrix<f64, 6, 9>,
    dp: f64,
    f_inv: &Matrix3<f64>,
    columns: &[usize],
) {
    for &col in columns {
        let v = dp * f_inv[(col % 3, col / 3)];
        for row in 0..3 {
            tangent[(row, col)] += v;
        }
    }
}

/// The tangent columns an update computes: the axisymmetric solver's five, or all nine.
fn tangent_columns(axisymmetric: bool) -> &'static [usize] {
    if axisymmetric {
        &AXISYMMETRIC_COLUMNS
    } else {
        &ALL_COLUMNS
    }
}

/// Whether `F` has the axisymmetric block form (axes `(r, z, theta)`): no `r theta` or
/// `z theta` entries.
fn is_axisymmetric(f: &Matrix3<f64>) -> bool {
    f[(0, 2)] == 0.0 && f[(1, 2)] == 0.0 && f[(2, 0)] == 0.0 && f[(2, 1)] == 0.0
}

fn check_positive(name: String, value: f64, requirement: &'static str) -> Result<(), TntError> {
    check(name, value, value > 0.0, requirement)
}

impl Material {
    /// A material from its volumetric law and networks, checked: moduli positive and finite,
    /// rates non-negative and finite, at least one network.
    pub fn try_new(volumetric: Volumetric, networks: Vec<Network>) -> Result<Self, TntError> {
        if let Volumetric::Compressible { bulk_modulus, .. } = volumetric {
            check_positive(
                "volumetric.bulk_kpa".into(),
                bulk_modulus,
                "a bulk modulus must be positive and finite (kPa)",
            )?;
        }
        if networks.is_empty() {
            return Err(TntError::NoNetworks);
        }
        for (i, n) in networks.iter().enumerate() {
            check_positive(
                format!("networks[{i}].shear_kpa"),
                n.shear_modulus(),
                "a shear modulus must be positive and finite (kPa)",
            )?;
            if let Network::Dynamic { kinetics, .. } = n {
                check(
                    format!("networks[{i}].rate_per_s"),
                    kinetics.base_rate(),
                    kinetics.base_rate() >= 0.0,
                    "a detachment rate must be non-negative and finite (1/s)",
                )?;
                if let Kinetics::Bell { force_scale, .. } = kinetics {
                    check_positive(
                        format!("networks[{i}].kinetics.force_scale"),
                        *force_scale,
                        "a Bell force scale must be positive and finite (dimensionless stretch)",
                    )?;
                }
            }
        }
        let n_dynamic = networks.iter().filter(|n| n.is_dynamic()).count();
        Ok(Material {
            volumetric,
            networks,
            n_dynamic,
            update: NetworkUpdate::default(),
        })
    }

    /// The material with its constant-rate networks updated by `update` (default
    /// [`NetworkUpdate::Split`]; Bell networks are always split).
    ///
    /// ```
    /// use tnt_constitutive::{Material, NetworkUpdate};
    /// let m = Material::neo_hookean(1.0, 50.0)?.with_network_update(NetworkUpdate::Exponential);
    /// assert_eq!(m.network_update(), NetworkUpdate::Exponential);
    /// # Ok::<(), tnt_constitutive::TntError>(())
    /// ```
    #[must_use]
    pub fn with_network_update(mut self, update: NetworkUpdate) -> Self {
        self.update = update;
        self
    }

    /// How the constant-rate networks are updated over a step.
    pub fn network_update(&self) -> NetworkUpdate {
        self.update
    }

    /// A compressible neo-Hookean solid (one static network, the paper's quadratic
    /// volumetric energy): shear modulus and bulk modulus in kPa.
    pub fn neo_hookean(shear_modulus: f64, bulk_modulus: f64) -> Result<Self, TntError> {
        Self::try_new(
            Volumetric::quadratic(bulk_modulus),
            vec![Network::Static { shear_modulus }],
        )
    }

    /// The volumetric law.
    pub fn volumetric(&self) -> &Volumetric {
        &self.volumetric
    }

    /// The networks, in the order given.
    pub fn networks(&self) -> &[Network] {
        &self.networks
    }

    /// Whether the material is exactly incompressible.
    pub fn is_incompressible(&self) -> bool {
        self.volumetric.is_incompressible()
    }

    /// Whether [`PointResponse::first_piola_tangent`] has major symmetry: true unless a
    /// network has force-dependent kinetics.
    pub fn has_symmetric_tangent(&self) -> bool {
        !self.networks.iter().any(|n| match n {
            Network::Dynamic { kinetics, .. } => kinetics.is_force_dependent(),
            Network::Static { .. } => false,
        })
    }

    /// Sum of the network shear moduli (the instantaneous small-strain shear modulus), kPa.
    pub fn instantaneous_shear_modulus(&self) -> f64 {
        self.networks.iter().map(Network::shear_modulus).sum()
    }

    /// Number of state values per quadrature point (6 per dynamic network; 0 if none).
    pub fn state_len(&self) -> usize {
        STATE_PER_DYNAMIC_NETWORK * self.n_dynamic
    }

    /// Writes the stress-free reference state (`mu = I` for every dynamic network).
    ///
    /// # Panics
    /// If `state.len() != self.state_len()` (a programming error).
    pub fn init_state(&self, state: &mut [f64]) {
        assert_eq!(state.len(), self.state_len(), "state length");
        for chunk in state.chunks_exact_mut(STATE_PER_DYNAMIC_NETWORK) {
            chunk.copy_from_slice(&[1.0, 1.0, 1.0, 0.0, 0.0, 0.0]);
        }
    }

    /// The conformation tensors stored in a state slice, one per dynamic network.
    pub fn conformations<'a>(&self, state: &'a [f64]) -> impl Iterator<Item = Matrix3<f64>> + 'a {
        state
            .chunks_exact(STATE_PER_DYNAMIC_NETWORK)
            .map(from_voigt)
    }

    /// Full update: network stresses plus the volumetric term (none if incompressible).
    ///
    /// From the deformation gradient `f_n` and state `state_n` at `t_n` to `f_new` at
    /// `t_n + dt` (`dt` in s, >= 0; `dt = 0` is an instantaneous, purely elastic step):
    /// writes the new state into `state_new` and returns the Cauchy stress (kPa) and the
    /// exact tangent of this discrete update.
    ///
    /// # Errors
    /// [`TntError::InadmissibleDeformation`] if `det F` is not positive and finite (at either
    /// end), [`TntError::InvalidTimeStep`] if `dt` is negative or not finite.
    ///
    /// # Panics
    /// If a state slice does not have [`state_len`](Self::state_len) values.
    pub fn update(
        &self,
        f_n: &Matrix3<f64>,
        f_new: &Matrix3<f64>,
        dt: f64,
        state_n: &[f64],
        state_new: &mut [f64],
    ) -> Result<PointResponse, TntError> {
        let mut r = PointResponse {
            stress: Matrix3::zeros(),
            tangent: SMatrix::zeros(),
        };
        let fi = self.networks_into(
            f_n,
            f_new,
            dt,
            state_n,
            state_new,
            &mut r.stress,
            Some(&mut r.tangent),
        )?;
        if let Volumetric::Compressible { .. } = self.volumetric {
            let j = f_new.determinant();
            let p = self.volumetric.mean_stress(j);
            let dp = self.volumetric.dmean_stress_dj(j) * j;
            for d in 0..3 {
                r.stress[(d, d)] += p;
            }
            add_volumetric_tangent(&mut r.tangent, dp, &fi, &ALL_COLUMNS);
        }
        Ok(r)
    }

    /// The network part of [`update`](Self::update) alone: the sum of the network stresses
    /// (each traceless, `G J_e^{-5/3} dev(mu)`), without the volumetric term. A mixed u-p
    /// solver adds its own pressure.
    pub fn update_networks(
        &self,
        f_n: &Matrix3<f64>,
        f_new: &Matrix3<f64>,
        dt: f64,
        state_n: &[f64],
        state_new: &mut [f64],
    ) -> Result<PointResponse, TntError> {
        let mut r = PointResponse {
            stress: Matrix3::zeros(),
            tangent: SMatrix::zeros(),
        };
        self.networks_into(
            f_n,
            f_new,
            dt,
            state_n,
            state_new,
            &mut r.stress,
            Some(&mut r.tangent),
        )?;
        Ok(r)
    }

    /// [`update`](Self::update) without the tangent: the same Cauchy stress (kPa) and the
    /// same new state, at about half the cost (residual-only evaluations of a solver).
    ///
    /// # Errors
    /// As [`update`](Self::update).
    pub fn update_stress(
        &self,
        f_n: &Matrix3<f64>,
        f_new: &Matrix3<f64>,
        dt: f64,
        state_n: &[f64],
        state_new: &mut [f64],
    ) -> Result<Matrix3<f64>, TntError> {
        let mut stress = self.update_networks_stress(f_n, f_new, dt, state_n, state_new)?;
        if let Volumetric::Compressible { .. } = self.volumetric {
            let p = self.volumetric.mean_stress(f_new.determinant());
            for d in 0..3 {
                stress[(d, d)] += p;
            }
        }
        Ok(stress)
    }

    /// [`update_networks`](Self::update_networks) without the tangent: the network stress
    /// (kPa) and the new state.
    ///
    /// # Errors
    /// As [`update`](Self::update).
    pub fn update_networks_stress(
        &self,
        f_n: &Matrix3<f64>,
        f_new: &Matrix3<f64>,
        dt: f64,
        state_n: &[f64],
        state_new: &mut [f64],
    ) -> Result<Matrix3<f64>, TntError> {
        let mut stress = Matrix3::zeros();
        self.networks_into(f_n, f_new, dt, state_n, state_new, &mut stress, None)?;
        Ok(stress)
    }

    /// Number of values per quadrature point of the step cache of
    /// [`prepare_step`](Self::prepare_step): [`STEP_CACHE_PER_DYNAMIC_NETWORK`] per dynamic
    /// network (0 if none).
    pub fn step_cache_len(&self) -> usize {
        STEP_CACHE_PER_DYNAMIC_NETWORK * self.n_dynamic
    }

    /// Everything of an update over `dt` (s) that depends only on the state entering the step:
    /// for each dynamic network the reference metric `B = F_n^{-1} relax(mu_n, k dt/2)
    /// F_n^{-T}` (Voigt), `det(B)^{-5/6}`, and for a constant rate the second half relaxation
    /// `k dt/2` and `G e^{-k dt/2}` (kPa); with [`NetworkUpdate::Exponential`] (constant
    /// rate) the reference metric `a B_n + x_n (phi_1 - a) C_n^-1`, `det(B_n)^{-5/6}`, 0, `G`,
    /// `det(B_n)` and the estimate `x_n (1 - phi_1)` of the isotropic shift (module docs of
    /// `network`). `cache` has [`step_cache_len`](Self::step_cache_len)
    /// values; [`update_prepared`](Self::update_prepared) then evaluates any `F_{n+1}` of the
    /// step with the same result as [`update`](Self::update) (to round-off).
    ///
    /// # Errors
    /// [`TntError::InvalidTimeStep`] if `dt` is negative or not finite,
    /// [`TntError::InadmissibleDeformation`] if `det F_n` is not positive and finite (only
    /// read when the material has a dynamic network).
    ///
    /// # Panics
    /// If `state_n` does not have [`state_len`](Self::state_len) values or `cache` not
    /// [`step_cache_len`](Self::step_cache_len) (programming errors).
    pub fn prepare_step(
        &self,
        f_n: &Matrix3<f64>,
        dt: f64,
        state_n: &[f64],
        cache: &mut [f64],
    ) -> Result<(), TntError> {
        assert_eq!(state_n.len(), self.state_len(), "state_n length");
        assert_eq!(cache.len(), self.step_cache_len(), "step cache length");
        if !(dt.is_finite() && dt >= 0.0) {
            return Err(TntError::InvalidTimeStep { dt });
        }
        if self.n_dynamic == 0 {
            return Ok(());
        }
        let jn = f_n.determinant();
        let fni = f_n
            .try_inverse()
            .filter(|_| jn.is_finite() && jn > 0.0)
            .ok_or(TntError::InadmissibleDeformation { det: jn })?;
        let dynamic = self.networks.iter().filter_map(|n| match *n {
            Network::Dynamic {
                shear_modulus,
                kinetics,
            } => Some((shear_modulus, kinetics)),
            Network::Static { .. } => None,
        });
        let chunks = state_n
            .chunks_exact(STATE_PER_DYNAMIC_NETWORK)
            .zip(cache.chunks_exact_mut(STEP_CACHE_PER_DYNAMIC_NETWORK));
        for ((shear_modulus, kinetics), (mu, c)) in dynamic.zip(chunks) {
            let mu_n = from_voigt(mu);
            if self.update == NetworkUpdate::Exponential && !kinetics.is_force_dependent() {
                // the exponential update (crate::network, module docs): B = a B_n +
                // x_n (phi_1 - a) C_n^-1 fixed over the step, det(mu_{n+1}) = J^2 det(B_n)
                let lambda = kinetics.base_rate() * dt;
                let a = (-lambda).exp();
                let phi1 = if lambda > 1e-8 {
                    -(-lambda).exp_m1() / lambda
                } else {
                    1.0 - 0.5 * lambda
                };
                let x_n = 3.0 / mu_n.try_inverse().map_or(3.0, |m| m.trace());
                let b_n = crate::tensor::sym(&(fni * mu_n * fni.transpose()));
                let c_inv = crate::tensor::sym(&(fni * fni.transpose()));
                let b_ref = a * b_n + x_n * (phi1 - a) * c_inv;
                write_voigt(&b_ref, &mut c[..6]);
                let det_bn = b_n.determinant();
                c[6] = crate::tensor::inv_cbrt(det_bn) / det_bn.sqrt();
                c[7] = 0.0;
                c[8] = shear_modulus;
                c[9] = det_bn;
                c[10] = x_n * (1.0 - phi1);
                c[11] = 0.0;
                continue;
            }
            // 1. half relaxation at the rate of the state entering the step
            let (k1, _) = kinetics.rate(&mu_n);
            let m_half = relax(&mu_n, 0.5 * k1 * dt);
            // the reference metric of the affine push-forward M = F B F^T
            let b_ref = crate::tensor::sym(&(fni * m_half * fni.transpose()));
            write_voigt(&b_ref, &mut c[..6]);
            let det_b = b_ref.determinant();
            c[6] = crate::tensor::inv_cbrt(det_b) / det_b.sqrt();
            // 3. (constant rate) the second half relaxation does not depend on F_{n+1}
            let theta = 0.5 * kinetics.base_rate() * dt;
            c[7] = theta;
            c[8] = shear_modulus * (-theta).exp();
            let factors = if theta > 0.0 {
                relax_factors(theta)
            } else {
                [1.0, 0.0, 0.0]
            };
            c[9..12].copy_from_slice(&factors);
        }
        Ok(())
    }

    /// The update of [`update`](Self::update) (`volumetric`: with the volumetric term) or of
    /// [`update_networks`](Self::update_networks) (without), from the step cache that
    /// [`prepare_step`](Self::prepare_step) wrote for the same quadrature point, state and
    /// `dt` (s): writes the new state into `state_new` (if given: a trial evaluation whose
    /// state is not kept skips the second relaxation), returns the Cauchy stress (kPa) and,
    /// if `tangent` is given (zero on entry), adds the exact tangent into it.
    ///
    /// # Errors
    /// [`TntError::InadmissibleDeformation`] if `det F_{n+1}` is not positive and finite.
    ///
    /// # Panics
    /// If a slice has the wrong length (a programming error).
    pub fn update_prepared(
        &self,
        f_new: &Matrix3<f64>,
        dt: f64,
        cache: &[f64],
        state_new: Option<&mut [f64]>,
        volumetric: bool,
        tangent: Option<&mut SMatrix<f64, 6, 9>>,
    ) -> Result<Matrix3<f64>, TntError> {
        self.update_prepared_columns(f_new, dt, cache, state_new, volumetric, tangent, false)
    }

    /// [`update_prepared`](Self::update_prepared) for an axisymmetric solver (axes
    /// `(r, z, theta)`): the tangent gets only its [`AXISYMMETRIC_COLUMNS`] (`F_rr, F_rz,
    /// F_zr, F_zz, F_tt`), exact whatever `F`; the other columns are left as on entry. At an
    /// axisymmetric state (no `r theta` or `z theta` entries in `F_{n+1}` or the step's
    /// reference metric) it skips the tangent's last two rows in them too, which are zero
    /// there. Stress and state are those of `update_prepared`, to the bit.
    ///
    /// # Errors
    /// As [`update_prepared`](Self::update_prepared).
    ///
    /// # Panics
    /// If a slice has the wrong length (a programming error).
    pub fn update_prepared_axisymmetric(
        &self,
        f_new: &Matrix3<f64>,
        dt: f64,
        cache: &[f64],
        state_new: Option<&mut [f64]>,
        volumetric: bool,
        tangent: Option<&mut SMatrix<f64, 6, 9>>,
    ) -> Result<Matrix3<f64>, TntError> {
        self.update_prepared_columns(f_new, dt, cache, state_new, volumetric, tangent, true)
    }

    /// [`update_prepared`](Self::update_prepared), with only the axisymmetric columns of
    /// the tangent when `axisymmetric`.
    #[allow(clippy::too_many_arguments)]
    fn update_prepared_columns(
        &self,
        f_new: &Matrix3<f64>,
        dt: f64,
        cache: &[f64],
        state_new: Option<&mut [f64]>,
        volumetric: bool,
        tangent: Option<&mut SMatrix<f64, 6, 9>>,
        axisymmetric: bool,
    ) -> Result<Matrix3<f64>, TntError> {
        assert_eq!(cache.len(), self.step_cache_len(), "step cache length");
        let mut stress = Matrix3::zeros();
        let mut tangent = tangent;
        let fi = self.networks_prepared(
            f_new,
            dt,
            cache,
            state_new,
            &mut stress,
            tangent.as_deref_mut(),
            axisymmetric,
        )?;
        if volumetric && let Volumetric::Compressible { .. } = self.volumetric {
            let j = f_new.determinant();
            let p = self.volumetric.mean_stress(j);
            for d in 0..3 {
                stress[(d, d)] += p;
            }
            if let Some(t) = tangent {
                let dp = self.volumetric.dmean_stress_dj(j) * j;
                add_volumetric_tangent(t, dp, &fi, tangent_columns(axisymmetric));
            }
        }
        Ok(stress)
    }

    /// The network update: adds the network stresses to `stress` and, if given, their
    /// tangent to `tangent` (both zero on entry); returns `F_{n+1}^{-1}` for the volumetric
    /// term (zero, not computed, without a tangent).
    #[allow(clippy::too_many_arguments)]
    fn networks_into(
        &self,
        f_n: &Matrix3<f64>,
        f_new: &Matrix3<f64>,
        dt: f64,
        state_n: &[f64],
        state_new: &mut [f64],
        stress: &mut Matrix3<f64>,
        tangent: Option<&mut SMatrix<f64, 6, 9>>,
    ) -> Result<Matrix3<f64>, TntError> {
        assert_eq!(state_n.len(), self.state_len(), "state_n length");
        if !(dt.is_finite() && dt >= 0.0) {
            return Err(TntError::InvalidTimeStep { dt });
        }
        let j = f_new.determinant();
        if !(j.is_finite() && j > 0.0) {
            return Err(TntError::InadmissibleDeformation { det: j });
        }
        let len = self.step_cache_len();
        let mut small = [0.0; 4 * STEP_CACHE_PER_DYNAMIC_NETWORK];
        let mut large = Vec::new();
        let cache: &mut [f64] = if len <= small.len() {
            &mut small[..len]
        } else {
            large.resize(len, 0.0);
            &mut large
        };
        self.prepare_step(f_n, dt, state_n, cache)?;
        self.networks_prepared(f_new, dt, cache, Some(state_new), stress, tangent, false)
    }

    /// The network update of a prepared step (see [`networks_into`](Self::networks_into)).
    #[allow(clippy::too_many_arguments)]
    fn networks_prepared(
        &self,
        f_new: &Matrix3<f64>,
        dt: f64,
        cache: &[f64],
        mut state_new: Option<&mut [f64]>,
        stress: &mut Matrix3<f64>,
        mut tangent: Option<&mut SMatrix<f64, 6, 9>>,
        axisymmetric: bool,
    ) -> Result<Matrix3<f64>, TntError> {
        let with_tangent = tangent.is_some();
        let columns = tangent_columns(axisymmetric);
        // only the axisymmetric columns, at an axisymmetric F: the last two rows are zero
        let block = axisymmetric && is_axisymmetric(f_new);
        if let Some(s) = state_new.as_deref() {
            assert_eq!(s.len(), self.state_len(), "state_new length");
        }
        let j = f_new.determinant();
        if !(j.is_finite() && j > 0.0) {
            return Err(TntError::InadmissibleDeformation { det: j });
        }
        let f_inv = if with_tangent {
            f_new
                .try_inverse()
                .ok_or(TntError::InadmissibleDeformation { det: j })?
        } else {
            Matrix3::zeros()
        };
        // det(F F^T)^{-5/6} = J^{-5/3} = (J^{-1/3})^2 / J, shared by all networks
        let y = crate::tensor::inv_cbrt(j);
        let j53 = y * y / j;
        let mut slot = 0;
        let mut cslot = 0;
        for network in &self.networks {
            match *network {
                Network::Static { shear_modulus } => {
                    let b = f_new * f_new.transpose();
                    let rows = if block { AXISYMMETRIC_ROWS } else { 6 };
                    accumulate_neo_hookean(
                        shear_modulus,
                        0.0,
                        j53,
                        &b,
                        f_new,
                        &f_inv,
                        stress,
                        tangent.as_deref_mut(),
                        columns,
                        rows,
                    );
                }
                Network::Dynamic {
                    shear_modulus,
                    kinetics,
                } => {
                    let range = slot..slot + STATE_PER_DYNAMIC_NETWORK;
                    slot += STATE_PER_DYNAMIC_NETWORK;
                    let c = &cache[cslot..cslot + STEP_CACHE_PER_DYNAMIC_NETWORK];
                    cslot += STEP_CACHE_PER_DYNAMIC_NETWORK;
                    // 2. affine push-forward: M = F B F^T
                    let b_ref = from_voigt(&c[..6]);
                    let w = f_new * b_ref;
                    let m = crate::tensor::sym(&(w * f_new.transpose()));
                    // det(M)^{-5/6} = J^{-5/3} det(B)^{-5/6}
                    let scale = j53 * c[6];
                    // 3. half relaxation at the rate of the pushed-forward state
                    let force_dependent = kinetics.is_force_dependent();
                    let (theta, g_eff, dg_dtr) = if force_dependent {
                        let (k2, dk2_dtr) = kinetics.rate(&m);
                        let theta = 0.5 * k2 * dt;
                        let g_eff = shear_modulus * (-theta).exp();
                        let dg_dtr = if g_eff > 0.0 {
                            -g_eff * 0.5 * dt * dk2_dtr
                        } else {
                            0.0
                        };
                        (theta, g_eff, dg_dtr)
                    } else {
                        (c[7], c[8], 0.0)
                    };
                    let rows = if block && c[4] == 0.0 && c[5] == 0.0 {
                        AXISYMMETRIC_ROWS
                    } else {
                        6
                    };
                    accumulate_neo_hookean(
                        g_eff,
                        dg_dtr,
                        scale,
                        &m,
                        &w,
                        &f_inv,
                        stress,
                        tangent.as_deref_mut(),
                        columns,
                        rows,
                    );
                    let Some(state_new) = state_new.as_deref_mut() else {
                        continue;
                    };
                    let mu_new = if force_dependent {
                        relax(&m, theta)
                    } else if self.update == NetworkUpdate::Exponential {
                        // det(m + y I) = J^2 det(B_n), from the step's estimate of y
                        let (i1, i2, i3) = crate::tensor::invariants(&m);
                        let y = cubic_root(i1, i2, j * j * c[9] - i3, c[10], 1.0);
                        m + Matrix3::identity() * y
                    } else if theta > 0.0 {
                        relax_with(&m, [c[9], c[10], c[11]])
                    } else {
                        m
                    };
                    write_voigt(&mu_new, &mut state_new[range]);
                }
            }
        }
        Ok(f_inv)
    }
}
