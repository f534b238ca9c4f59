//! The fit's coordinates: the model space's normalised `u`, except that the zona's shear
//! moduli are replaced by their values at the bulk modulus `kappa_z`. With
//! `f(G) = G / (1 + c G / kappa_z)` ([`RIDGE_BULK_WEIGHT`] `c`; `c = 1/3` would make `f` a
//! third of Young's modulus `9 kappa G / (3 kappa + G)`), the static network's `g_zs` is
//! replaced by `e_s = f(g_zs)` on `g_zs`'s normalised scale, and the dynamic network's
//! `g_zd` by `e_d = f(g_zs + g_zd) - f(g_zs)` on `g_zd`'s.
//!
//! Indentation forces pin the zona's stiffness at a given compressibility far better than
//! they pin the compressibility: the data's chi^2 is nearly flat along a curve on which
//! both shear moduli rise as `kappa_z` falls, the instantaneous `g_zs + g_zd` and the
//! relaxed `g_zs` each keeping its `f`. In `u` that curve is bent: a Gauss-Newton model
//! sees no descent along it, and the Laplace Gaussian at a point on its steep end covers
//! only that end. In these coordinates it is nearly straight: the fit follows it to where
//! the prior wants it, and the Laplace Gaussian, drawn here and mapped back to `u`, bends
//! with it.

use nalgebra::DMatrix;
use surrogate::{Parameter, ParameterSpace, Scale};

/// `c` in the fit's stiffness coordinates `f(G) = G / (1 + c G / kappa_z)`: measured on a
/// held-out flat + sharp pair (balanced mesh) whose fits on the fast mesh end equally well
/// (chi^2 within 1) at `kappa_z` 3 and 86 kPa, where `f` of `g_zs` and of `g_zs + g_zd`
/// agree between the two for `c` 0.425 and 0.43.
pub const RIDGE_BULK_WEIGHT: f64 = 0.43;

/// The map between the fit's coordinates `w` and the normalised parameters `u` of the free
/// parameters (the first `k` entries of a point; the contact shifts after them are the same
/// in both).
#[derive(Debug, Clone, Default)]
pub(super) struct Coordinates {
    ridge: Option<Ridge>,
    k: usize,
}

#[derive(Debug, Clone)]
struct Ridge {
    /// Positions of g_zs, g_zd (when free) and kappa_z among the free parameters, and their
    /// parameters.
    g: (usize, Parameter),
    d: Option<(usize, Parameter)>,
    kappa: (usize, Parameter),
}

/// A parameter's physical value at normalised `u`, without clamping to `[0, 1]`.
fn value_unclamped(p: &Parameter, u: f64) -> f64 {
    match p.scale {
        Scale::Linear => p.low + u * (p.high - p.low),
        Scale::Log => p.low * (p.high / p.low).powf(u),
    }
}

/// `u` of a positive value `v` (`+inf` for an infinite one, `-inf` for none at or below 0).
fn unit_of(p: &Parameter, v: f64) -> f64 {
    if v.is_infinite() && v > 0.0 {
        f64::INFINITY
    } else if (v <= 0.0 || v.is_nan()) && p.scale == Scale::Log {
        f64::NEG_INFINITY
    } else {
        p.to_unit_unchecked(v)
    }
}

/// `f(G) = G / (1 + c G / kappa)`.
fn stiffness(g: f64, kappa: f64) -> f64 {
    g / (1.0 + RIDGE_BULK_WEIGHT * g / kappa)
}

/// The inverse of [`stiffness`]: `+inf` at or beyond `kappa / c`, `-inf` at or below 0.
fn modulus(e: f64, kappa: f64) -> f64 {
    if e <= 0.0 {
        return f64::NEG_INFINITY;
    }
    let inv = 1.0 / e - RIDGE_BULK_WEIGHT / kappa;
    if inv <= 0.0 { f64::INFINITY } else { 1.0 / inv }
}

impl Coordinates {
    /// The coordinates of the free parameters `free` of `space`: the stiffness coordinates
    /// when both `g_zs` and `kappa_z` are free (and `g_zd`'s too when it is), `u` itself
    /// otherwise.
    pub(super) fn new(space: &ParameterSpace, free: &[usize]) -> Coordinates {
        let pos = |name: &str| {
            space
                .index_of(name)
                .ok()
                .and_then(|i| free.iter().position(|&f| f == i))
                .map(|q| (q, space.parameters()[free[q]].clone()))
        };
        let ridge = match (pos("g_zs"), pos("kappa_z")) {
            (Some(g), Some(kappa)) => Some(Ridge {
                g,
                d: pos("g_zd"),
                kappa,
            }),
            _ => None,
        };
        Coordinates {
            ridge,
            k: free.len(),
        }
    }

    /// The position of `kappa_z` among the free parameters when the map is not the
    /// identity: the direction along the ridge.
    pub(super) fn kappa(&self) -> Option<usize> {
        self.ridge.as_ref().map(|r| r.kappa.0)
    }

    /// Whether the map is not the identity.
    #[cfg(test)]
    pub(super) fn is_curved(&self) -> bool {
        self.ridge.is_some()
    }

    /// `u` of the point `w`, not clamped: a modulus outside the space (or none, a
    /// stiffness at or above `kappa_z / c`) comes out outside `[0, 1]`.
    pub(super) fn to_u_raw(&self, w: &[f64]) -> Vec<f64> {
        let mut u = w.to_vec();
        if let Some(r) = &self.ridge {
            let kappa = r.kappa.1.from_unit(w[r.kappa.0]);
            let e_s = value_unclamped(&r.g.1, w[r.g.0]);
            let g_s = modulus(e_s, kappa);
            u[r.g.0] = unit_of(&r.g.1, g_s);
            if let Some((q, pd)) = &r.d {
                let e_d = value_unclamped(pd, w[*q]);
                let g_0 = modulus(e_s + e_d, kappa);
                u[*q] = if g_0.is_infinite() && g_0 > 0.0 {
                    f64::INFINITY
                } else if g_s.is_finite() {
                    unit_of(pd, g_0 - g_s)
                } else {
                    f64::NEG_INFINITY
                };
            }
        }
        u
    }

    /// `u` of the point `w`, the free parameters clamped to `[0, 1]`.
    pub(super) fn to_u(&self, w: &[f64]) -> Vec<f64> {
        let mut u = self.to_u_raw(w);
        for v in u.iter_mut().take(self.k) {
            *v = if v.is_nan() { 0.5 } else { v.clamp(0.0, 1.0) };
        }
        u
    }

    /// Whether `w`'s free parameters lie in the model's space.
    pub(super) fn inside(&self, w: &[f64]) -> bool {
        self.to_u_raw(w)
            .iter()
            .take(self.k)
            .all(|v| (0.0..=1.0).contains(v))
    }

    /// The fit's coordinates of `u` (clamped to the space first).
    pub(super) fn to_w(&self, u: &[f64]) -> Vec<f64> {
        let mut w = u.to_vec();
        if let Some(r) = &self.ridge {
            let g = r.g.1.from_unit(u[r.g.0]);
            let kappa = r.kappa.1.from_unit(u[r.kappa.0]);
            let e_s = stiffness(g, kappa);
            w[r.g.0] = r.g.1.to_unit_unchecked(e_s);
            if let Some((q, pd)) = &r.d {
                let gd = pd.from_unit(u[*q]);
                w[*q] = pd.to_unit_unchecked(stiffness(g + gd, kappa) - e_s);
            }
        }
        w
    }

    /// The Jacobian `du / dw` of the free parameters at `w` (k x k; central differences of
    /// the closed form, no simulation).
    pub(super) fn jacobian(&self, w: &[f64]) -> DMatrix<f64> {
        let k = self.k;
        let mut d = DMatrix::<f64>::identity(k, k);
        if let Some(r) = &self.ridge {
            let h = 1e-6;
            let rows: Vec<usize> = std::iter::once(r.g.0)
                .chain(r.d.as_ref().map(|(q, _)| *q))
                .collect();
            let cols: Vec<usize> = rows.iter().copied().chain([r.kappa.0]).collect();
            for &j in &cols {
                let (mut a, mut b) = (w.to_vec(), w.to_vec());
                a[j] += h;
                b[j] -= h;
                let (ua, ub) = (self.to_u_raw(&a), self.to_u_raw(&b));
                for &i in &rows {
                    d[(i, j)] = (ua[i] - ub[i]) / (2.0 * h);
                }
            }
        }
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use surrogate::ParameterSpace;

    fn space() -> ParameterSpace {
        ParameterSpace::oocyte_default()
    }

    #[test]
    fn the_map_and_its_inverse_agree_and_keep_e() {
        let s = space();
        let free: Vec<usize> = (0..s.parameters().len()).collect();
        let c = Coordinates::new(&s, &free);
        assert!(c.is_curved());
        let ig = s.index_of("g_zs").unwrap();
        let id = s.index_of("g_zd").unwrap();
        let ik = s.index_of("kappa_z").unwrap();
        for (g, kappa) in [(1.3, 40.0), (2.5, 3.0), (0.3, 150.0), (7.9, 2.1)] {
            let mut u = vec![0.5; free.len()];
            u[ig] = s.parameters()[ig].to_unit(g).unwrap();
            u[ik] = s.parameters()[ik].to_unit(kappa).unwrap();
            u.push(0.1); // a contact shift, the same in both
            let w = c.to_w(&u);
            assert_eq!(w[free.len()], 0.1);
            let e = s.parameters()[ig].from_unit(w[ig]);
            let expected = g / (1.0 + RIDGE_BULK_WEIGHT * g / kappa);
            assert!((e / expected - 1.0).abs() < 1e-12, "{e} {expected}");
            // the dynamic network's coordinate: f(g_zs + g_zd) - f(g_zs)
            let gd = s.parameters()[id].from_unit(0.5);
            let e_d = s.parameters()[id].from_unit(w[id]);
            let expected_d = (g + gd) / (1.0 + RIDGE_BULK_WEIGHT * (g + gd) / kappa) - expected;
            assert!((e_d / expected_d - 1.0).abs() < 1e-9, "{e_d} {expected_d}");
            let back = c.to_u(&w);
            for (a, b) in back.iter().zip(&u) {
                assert!((a - b).abs() < 1e-12, "{back:?} {u:?}");
            }
            assert!(c.inside(&w));
            // du/dw against a finite difference in kappa at fixed e: g rises as kappa falls
            let d = c.jacobian(&w);
            assert!(d[(ig, ik)] < 0.0 && d[(ig, ig)] > 1.0 - 1e-9, "{d}");
            assert!(d[(id, ik)] < 0.0, "{d}");
            // and against a finite difference of the map itself
            let h = 1e-5;
            let mut wp = w.clone();
            wp[ik] += h;
            let fd = (c.to_u_raw(&wp)[id] - c.to_u_raw(&w)[id]) / h;
            assert!(
                (fd - d[(id, ik)]).abs() < 1e-3 * (1.0 + fd.abs()),
                "{fd} {d}"
            );
        }
    }

    #[test]
    fn identity_without_both_moduli_free() {
        let s = space();
        let ig = s.index_of("g_zs").unwrap();
        let free: Vec<usize> = (0..s.parameters().len()).filter(|&i| i != ig).collect();
        let c = Coordinates::new(&s, &free);
        assert!(!c.is_curved());
        let u = vec![0.3; free.len()];
        assert_eq!(c.to_w(&u), u);
        assert_eq!(c.jacobian(&u), DMatrix::identity(free.len(), free.len()));
    }

    #[test]
    fn a_stiffness_beyond_the_bulk_limit_leaves_the_space() {
        let s = space();
        let free: Vec<usize> = (0..s.parameters().len()).collect();
        let c = Coordinates::new(&s, &free);
        let ig = s.index_of("g_zs").unwrap();
        let ik = s.index_of("kappa_z").unwrap();
        let mut w = vec![0.5; free.len()];
        w[ik] = 0.0; // kappa at its low bound
        w[ig] = 1.0; // e at g's high bound: g would be infinite or above it
        assert!(!c.inside(&w));
        assert_eq!(c.to_u(&w)[ig], 1.0);
    }
}
