//! Polymer networks: static (Eq. 2) and dynamic (Eq. 1), their kinetics, and the
//! discrete conformation update.
//!
//! # The update of a dynamic network over a step `[t_n, t_n + dt]`
//!
//! Eq. 1 is split into its affine part `mu' = l mu + mu l^T` and its kinetic part
//! `mu' = -k (mu - 3/tr(mu^-1) I)`, each solved exactly, and composed by Strang splitting:
//!
//! 1. relax `mu_n` over `dt/2`:   `M_h = relax(mu_n, k dt/2)`;
//! 2. push forward affinely:       `M = f M_h f^T`, `f = F_{n+1} F_n^{-1}` (exact for any path);
//! 3. relax over `dt/2`:           `mu_{n+1} = relax(M, k dt/2)`.
//!
//! The kinetic flow keeps the eigenvectors and the determinant of `mu` (its trace term is
//! exactly what makes `d det(mu)/dt = 0`), so its exact solution over a time `t` is
//! `relax(M, k t) = e^{-k t} M + x I` with the unique `x >= 0` for which
//! `det(e^{-kt} M + x I) = det M` (see [`relax`]). The update is therefore exact for `k = 0`,
//! unconditionally stable (a convex combination of `M` and an isotropic tensor of the same
//! determinant), reaches the relaxed state `det(M)^{1/3} I` as `k dt -> infinity`, keeps
//! `det(mu) = J^2` to round-off, and is second order in `dt` for constant kinetics (first
//! order for force-dependent kinetics, whose rate is taken at the start of each half step).
//!
//! Since `dev(e^{-kt} M + x I) = e^{-kt} dev(M)`, the network's stress after the step is
//! `sigma = G e^{-k dt/2} det(M)^{-5/6} dev(M)`: a neo-Hookean stress of `F_{n+1}` with a fixed
//! "reference metric" `B = F_n^{-1} M_h F_n^{-T}` (`M = F B F^T`). Its tangent is exact and,
//! for a constant rate, has the major symmetry of a hyperelastic one.
//!
//! # The exponential update ([`NetworkUpdate::Exponential`], constant kinetics)
//!
//! The split's kinetic half steps relax what the affine push made all at once in the middle
//! of the step, so a network that relaxes within a step (`k dt >> 1`) carries too little
//! stress: at a steady strain rate `D` its viscous stress `2 G D / k` comes out times
//! `h / sinh h`, `h = k dt / 2` (0.96 at `k dt = 1`, 0.85 at 2, 0.41 at 5), and the step has
//! to be capped at `k dt ~ 1`. Pulled back, the conformation `B = F^-1 mu F^-T` obeys the
//! linear `B' = -k (B - x C^-1)` (`C^-1 = F^-1 F^-T`), solved over the step with `C^-1`
//! linear in time and the natural state's `x = 3 / tr(mu^-1)` at `t_n`:
//!
//! `mu_{n+1} = F_{n+1} B F_{n+1}^T + y I`, `B = a B_n + x_n (phi_1 - a) C_n^-1`,
//!
//! with `a = e^{-k dt}`, `phi_1 = (1 - a) / (k dt)` (the `C_{n+1}^-1` part of the integral
//! pushes forward to a multiple of `I`) and `y` the root that keeps `det(mu_{n+1}) = J_{n+1}^2
//! det(B_n)` (the kinetics keep the determinant, as in the split). The viscous limit is exact
//! (`phi_1 ~ 1 / (k dt)`), `k = 0` is the pure push, and the stress `G det(mu)^{-5/6}
//! dev(F B F^T)` is again a neo-Hookean stress of `F_{n+1}` with a reference metric fixed
//! over the step: the same exact tangent, no more work per evaluation. Its error on a
//! finite-strain shear ramp (`tests/limits/convergence.rs`) is about a hundredth of the
//! split's at the same step, converging at an order of 1.8-1.95 (the frozen `x_n`).

use nalgebra::{Matrix3, SMatrix};

/// How a dynamic network with a constant rate is updated over a time step (module docs).
/// Force-dependent (Bell) networks are always split.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NetworkUpdate {
    /// Strang splitting of the affine push and the kinetics: second order in `dt`, its
    /// viscous stress low by `h / sinh h` (`h = k dt / 2`) where a network relaxes within a
    /// step.
    #[default]
    Split,
    /// The pulled-back kinetics solved over the step with `C^-1` linear in time: exact in
    /// the viscous limit.
    Exponential,
}

/// Largest exponent allowed in a Bell rate, so that `exp` stays finite (`e^600 ~ 1e260`).
const BELL_MAX_EXPONENT: f64 = 600.0;

/// Detachment kinetics of a dynamic network.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kinetics {
    /// Constant detachment rate `k` (1/s, >= 0): the paper's law.
    Constant {
        /// Detachment rate `k_d`, 1/s.
        detachment_rate: f64,
    },
    /// Force-dependent (Bell-type) detachment: `k = k_0 exp((lambda_c - 1) / lambda_s)`.
    ///
    /// The chain force measure is the average chain stretch above rest,
    /// `lambda_c - 1 = sqrt(tr(mu)/3) - 1`, which is proportional to the mean force of
    /// Gaussian chains; `lambda_s = force_scale` (dimensionless, > 0) is the stretch over which
    /// the rate grows by a factor `e`. At rest (`mu = I`) the rate is `k_0`.
    Bell {
        /// Force-free detachment rate `k_0`, 1/s.
        detachment_rate: f64,
        /// Stretch scale `lambda_s` (dimensionless).
        force_scale: f64,
    },
}

impl Kinetics {
    /// The force-free detachment rate `k_0`, 1/s.
    pub fn base_rate(&self) -> f64 {
        match *self {
            Kinetics::Constant { detachment_rate }
            | Kinetics::Bell {
                detachment_rate, ..
            } => detachment_rate,
        }
    }

    /// Detachment rate (1/s) for a network of conformation `mu`, and `dk/d tr(mu)` (1/s).
    #[inline]
    pub fn rate(&self, mu: &Matrix3<f64>) -> (f64, f64) {
        match *self {
            Kinetics::Constant { detachment_rate } => (detachment_rate, 0.0),
            Kinetics::Bell {
                detachment_rate,
                force_scale,
            } => {
                let stretch = (mu.trace() / 3.0).max(0.0).sqrt();
                let exponent = (stretch - 1.0) / force_scale;
                if exponent >= BELL_MAX_EXPONENT {
                    (detachment_rate * BELL_MAX_EXPONENT.exp(), 0.0)
                } else {
                    let k = detachment_rate * exponent.exp();
                    // d stretch / d tr(mu) = 1 / (6 stretch)
                    (k, k / (force_scale * 6.0 * stretch.max(f64::MIN_POSITIVE)))
                }
            }
        }
    }

    /// Whether the rate depends on the deformation (then the tangent is unsymmetric).
    pub fn is_force_dependent(&self) -> bool {
        matches!(self, Kinetics::Bell { .. })
    }
}

/// A polymer network of a material.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Network {
    /// Static network (`k = 0`): `mu = b = F F^T` (Eq. 2), no state.
    Static {
        /// Shear modulus `G = c kT`, kPa.
        shear_modulus: f64,
    },
    /// Dynamic network whose conformation evolves by Eq. 1; carries 6 state values.
    Dynamic {
        /// Shear modulus `G = c kT`, kPa.
        shear_modulus: f64,
        /// Its detachment kinetics.
        kinetics: Kinetics,
    },
}

impl Network {
    /// Shear modulus `G`, kPa.
    pub fn shear_modulus(&self) -> f64 {
        match *self {
            Network::Static { shear_modulus } | Network::Dynamic { shear_modulus, .. } => {
                shear_modulus
            }
        }
    }

    /// Whether the network carries a conformation tensor as state.
    pub fn is_dynamic(&self) -> bool {
        matches!(self, Network::Dynamic { .. })
    }
}

/// Exact solution of the kinetic part of Eq. 1 over a time `t` with `theta = k t >= 0`:
/// `e^{-theta} m + x I` with `x >= 0` such that the determinant is unchanged.
///
/// `x` is the root of the cubic `x^3 + a I1 x^2 + a^2 I2 x - (1 - a^3) I3 = 0`
/// (`a = e^{-theta}`, `I1..I3` the invariants of `m`), which has exactly one root `x >= 0`
/// for a symmetric positive definite `m`; Newton's method from an upper bound converges to
/// it monotonically (the cubic is increasing and convex for `x >= 0`).
///
/// # Example
/// ```
/// use nalgebra::Matrix3;
/// use tnt_constitutive::network::relax;
/// let m = Matrix3::new(2.0, 0.3, 0.0, 0.3, 0.8, 0.0, 0.0, 0.0, 0.7);
/// let r = relax(&m, 1e9); // fully relaxed: isotropic with the same determinant
/// let iso = m.determinant().cbrt();
/// approx::assert_relative_eq!(r, Matrix3::identity() * iso, epsilon = 1e-12);
/// approx::assert_relative_eq!(relax(&m, 0.3).determinant(), m.determinant(), epsilon = 1e-13);
/// ```
pub fn relax(m: &Matrix3<f64>, theta: f64) -> Matrix3<f64> {
    if theta <= 0.0 {
        return *m;
    }
    relax_with(m, relax_factors(theta))
}

/// `(a, 1 - a, 1 - a^3)` with `a = e^{-theta}` (`theta > 0`), the factors of [`relax`] that
/// depend on `theta` only: one exponential, `1 - a^3 = (1 - a)(1 + a + a^2)` without
/// cancellation.
#[inline]
pub(crate) fn relax_factors(theta: f64) -> [f64; 3] {
    let one_minus_a = -(-theta).exp_m1();
    let a = if theta < 0.5 {
        1.0 - one_minus_a
    } else {
        (-theta).exp()
    };
    [a, one_minus_a, one_minus_a * (1.0 + a + a * a)]
}

/// [`relax`] from the factors of [`relax_factors`] (`theta > 0`).
pub(crate) fn relax_with(m: &Matrix3<f64>, factors: [f64; 3]) -> Matrix3<f64> {
    let [a, one_minus_a, one_minus_a3] = factors;
    let (i1, i2, i3) = crate::tensor::invariants(m);
    let c = one_minus_a3 * i3;
    let x = if c <= 0.0 {
        0.0
    } else {
        let (b1, b2) = (a * i1, a * a * i2);
        // Upper bounds of the root: (1 - a) I1 / 3 (exact for an isotropic m; by concavity
        // of ln det and I1^3 / 27 >= I3, the cubic is >= 0 there) and c / b2.
        let mut x = one_minus_a * i1 / 3.0;
        if b2 > 0.0 {
            x = x.min(c / b2);
        }
        if x.is_nan() || x.is_infinite() || x <= 0.0 {
            x = c.cbrt();
        }
        cubic_root(b1, b2, c, x, 0.0).max(0.0)
    };
    let mut r = a * m;
    for i in 0..3 {
        r[(i, i)] += x;
    }
    r
}

/// The root of `x^3 + b1 x^2 + b2 x - c` that Newton's method reaches from `x` (at most 60
/// steps, until a step is below 1e-15 of `|x| + scale`): the isotropic shift `x I` that
/// gives a conformation the determinant `c` asks ([`relax_with`], whose `x` is positive,
/// with `scale` 0; and the exponential update's `y`, which vanishes at `k = 0`, with
/// `scale` 1, and `b1`, `b2` the first two invariants of the matrix shifted).
#[inline]
pub(crate) fn cubic_root(b1: f64, b2: f64, c: f64, mut x: f64, scale: f64) -> f64 {
    for _ in 0..60 {
        let phi = ((x + b1) * x + b2) * x - c;
        let dphi = (3.0 * x + 2.0 * b1) * x + b2;
        let step = phi / dphi;
        x -= step;
        if step.abs() <= 1e-15 * (x.abs() + scale) || !(step.is_finite()) {
            break;
        }
    }
    x
}

/// Accumulates into `stress` and `tangent` the stress of a network whose (pre-relaxation)
/// conformation is `M = W F^T` with effective modulus `g_eff = G e^{-k dt/2}`, and its
/// derivative with respect to `F`.
///
/// `w = F B` (so that `dM = dF w^T... ` column-wise, `dM/dF_kl = e_k (x) w_l + w_l (x) e_k`),
/// `f_inv = F^{-1}`. `dg_dtr` is `d g_eff / d tr(M)` (non-zero only for Bell kinetics).
/// `scale` is `det(M)^{-5/6}` (the caller has it from `det F` without a root of `det M`).
/// With `tangent = None` only the stress is accumulated (`w` and `f_inv` are not read).
/// `columns` are the tangent's columns `3 k + l` to compute and `rows` its first rows (in
/// Voigt order) to compute in them: all nine and six in general; [`AXISYMMETRIC_COLUMNS`] and
/// [`AXISYMMETRIC_ROWS`] when `F`, `B` (so `w` and `M`) have the axisymmetric block form.
#[inline]
#[allow(clippy::too_many_arguments)]
pub(crate) fn accumulate_neo_hookean(
    g_eff: f64,
    dg_dtr: f64,
    scale: f64,
    m: &Matrix3<f64>,
    w: &Matrix3<f64>,
    f_inv: &Matrix3<f64>,
    stress: &mut Matrix3<f64>,
    tangent: Option<&mut SMatrix<f64, 6, 9>>,
    columns: &[usize],
    rows: usize,
) {
    let c = g_eff * scale;
    let dev_m = crate::tensor::dev(m);
    *stress += c * dev_m;
    let Some(tangent) = tangent else {
        return;
    };
    let dev_voigt = [
        dev_m[(0, 0)],
        dev_m[(1, 1)],
        dev_m[(2, 2)],
        dev_m[(0, 1)],
        dev_m[(0, 2)],
        dev_m[(1, 2)],
    ];
    for &col in columns {
        let (k, l) = (col / 3, col % 3);
        let wl = [w[(0, l)], w[(1, l)], w[(2, l)]];
        // d tr(M) / dF_kl = 2 w_k ; d ln det M / dF_kl = 2 F^-1_lk
        let dlog_det = 2.0 * f_inv[(l, k)];
        let dtr = 2.0 * wl[k];
        let coef_dev = -(5.0 / 6.0) * dlog_det * c + dg_dtr * dtr * scale;
        for (row, &(p, q)) in crate::tensor::VOIGT_PAIRS[..rows].iter().enumerate() {
            let mut dm = 0.0;
            if p == k {
                dm += wl[q];
            }
            if q == k {
                dm += wl[p];
            }
            if p == q {
                dm -= dtr / 3.0;
            }
            tangent[(row, col)] += c * dm + coef_dev * dev_voigt[row];
        }
    }
}

/// Every column `3 k + l` of a tangent `d sigma / d F`.
pub(crate) const ALL_COLUMNS: [usize; 9] = [0, 1, 2, 3, 4, 5, 6, 7, 8];

/// The columns of `d sigma / d F` that an axisymmetric solver reads: `F_rr, F_rz, F_zr,
/// F_zz, F_tt` (axes `(r, z, theta)`), `3 k + l` for `(k, l)` = (0, 0), (0, 1), (1, 0),
/// (1, 1), (2, 2).
pub const AXISYMMETRIC_COLUMNS: [usize; 5] = [0, 1, 3, 4, 8];

/// In the [`AXISYMMETRIC_COLUMNS`], a tangent at an axisymmetric state is zero outside its
/// first four Voigt rows `(rr, zz, tt, rz)`: the `r theta` and `z theta` stresses stay zero
/// under in-plane and hoop increments.
pub const AXISYMMETRIC_ROWS: usize = 4;
