//! Fixed-length parametrizations of a (deformed) cell surface, shared by the solver's
//! contour outputs, the image measurement and the surrogate's inputs.
//!
//! The input is an ordered meridian polyline `(r, z)` in um, from the top pole along the
//! surface (for a mesh: [`crate::Mesh::edge_set_polyline`] of `"outer"` or `"interface"`
//! with the displacement; for an image: [`crate::measure::extract_contour`]).
//!
//! Two parametrizations:
//!
//! * [`radial_profile`]: the distance `rho_k` from a fixed centre (the initial cell centre,
//!   normally the origin) to the surface along rays at the polar angles
//!   `theta_k = k * theta_max / (n - 1)`, `k = 0..n`, **measured from the top pole**
//!   (`+z`, the indenter side) toward `+r`; `theta_max = pi` for a half section,
//!   `pi / 2` for a quarter. The ray at `theta` points along `(sin theta, cos theta)`.
//!   When a ray crosses the surface more than once (a surface that is not star-shaped
//!   from the centre, e.g. a deep dimple under a sharp indenter), the **farthest**
//!   crossing is used, i.e. the envelope seen from the centre, and
//!   [`RadialProfile::star_shaped`] is `false`.
//! * [`arc_length_resample`]: `n` points equally spaced in arc length from the first to
//!   the last polyline point; defined for any shape.

use serde::{Deserialize, Serialize};

use crate::error::{GeomError, Result, finite};

/// A radial profile: `radius_um[k]` at `theta_rad[k]` (both of length n).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RadialProfile {
    /// Polar angles from the top pole, radians, `k * theta_max / (n - 1)`.
    pub theta_rad: Vec<f64>,
    /// Distance from the centre to the surface along each ray, um.
    pub radius_um: Vec<f64>,
    /// `false` when some ray crossed the surface more than once (farthest crossing used).
    pub star_shaped: bool,
}

/// Which fixed-length parametrization to produce (serde: `{ kind = "radial", n = 64 }`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ContourKind {
    /// [`radial_profile`] with `n` angles over `[0, theta_max_rad]`: n values.
    Radial {
        /// Number of angles, >= 2.
        n: usize,
        /// Largest polar angle, radians (pi for a half section).
        theta_max_rad: f64,
    },
    /// [`arc_length_resample`] with `n` points: 2n values `r0, z0, r1, z1, ...`.
    ArcLength {
        /// Number of points, >= 2.
        n: usize,
    },
}

impl ContourKind {
    /// Length of the vector [`ContourKind::features`] returns.
    pub fn len(&self) -> usize {
        match *self {
            ContourKind::Radial { n, .. } => n,
            ContourKind::ArcLength { n } => 2 * n,
        }
    }

    /// Always false (a contour has at least 2 values); for clippy's `len` convention.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The fixed-length feature vector of `polyline` (um), the radial kind about `center`.
    pub fn features(&self, polyline: &[[f64; 2]], center: [f64; 2]) -> Result<Vec<f64>> {
        match *self {
            ContourKind::Radial { n, theta_max_rad } => {
                Ok(radial_profile(polyline, center, n, theta_max_rad)?.radius_um)
            }
            ContourKind::ArcLength { n } => Ok(arc_length_resample(polyline, n)?
                .into_iter()
                .flatten()
                .collect()),
        }
    }
}

fn check_polyline(polyline: &[[f64; 2]]) -> Result<()> {
    if polyline.len() < 2 {
        return Err(GeomError::Contour {
            reason: format!("a polyline needs at least 2 points, got {}", polyline.len()),
        });
    }
    if let Some((i, p)) = polyline
        .iter()
        .enumerate()
        .find(|(_, p)| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(GeomError::Contour {
            reason: format!("point {i} is not finite: {p:?}"),
        });
    }
    Ok(())
}

/// Distances from `center` to `polyline` along `n` rays at polar angles
/// `k * theta_max_rad / (n - 1)` from the top pole (see the module docs for conventions
/// and for surfaces that are not star-shaped).
///
/// Errors: fewer than 2 points or angles, non-finite input, or a ray that misses the
/// polyline (it does not span the requested angles).
pub fn radial_profile(
    polyline: &[[f64; 2]],
    center: [f64; 2],
    n: usize,
    theta_max_rad: f64,
) -> Result<RadialProfile> {
    check_polyline(polyline)?;
    finite("theta_max_rad", theta_max_rad)?;
    finite("center", center[0])?;
    finite("center", center[1])?;
    if n < 2 {
        return Err(GeomError::Contour {
            reason: format!("need at least 2 angles, got {n}"),
        });
    }
    if !(theta_max_rad > 0.0 && theta_max_rad <= std::f64::consts::PI + 1e-12) {
        return Err(GeomError::Contour {
            reason: format!("theta_max_rad = {theta_max_rad} must be in (0, pi]"),
        });
    }
    let mut theta_rad = Vec::with_capacity(n);
    let mut radius_um = Vec::with_capacity(n);
    let mut star_shaped = true;
    let scale = polyline
        .iter()
        .map(|p| (p[0] - center[0]).hypot(p[1] - center[1]))
        .fold(0.0, f64::max)
        .max(1e-300);
    for k in 0..n {
        let theta = theta_max_rad * k as f64 / (n - 1) as f64;
        let d = [theta.sin(), theta.cos()];
        let mut hits: Vec<f64> = Vec::new();
        for w in polyline.windows(2) {
            if let Some(t) = ray_segment(center, d, w[0], w[1], scale) {
                hits.push(t);
            }
        }
        if hits.is_empty() {
            // The ends of the polyline may sit a hair off the axis (images): accept the
            // nearest endpoint when its angle matches within 1e-6 rad.
            for p in [polyline[0], polyline[polyline.len() - 1]] {
                let ang = (p[0] - center[0]).atan2(p[1] - center[1]);
                if (ang - theta).abs() < 1e-6 {
                    hits.push((p[0] - center[0]).hypot(p[1] - center[1]));
                }
            }
        }
        hits.sort_by(f64::total_cmp);
        hits.dedup_by(|a, b| (*a - *b).abs() <= 1e-9 * scale);
        let Some(&far) = hits.last() else {
            return Err(GeomError::Contour {
                reason: format!(
                    "the ray at theta = {theta:.6} rad from the centre {center:?} misses the polyline (it must span polar angles 0 to {theta_max_rad:.6} rad, ordered from the top pole)"
                ),
            });
        };
        if hits.len() > 1 {
            star_shaped = false;
        }
        theta_rad.push(theta);
        radius_um.push(far);
    }
    Ok(RadialProfile {
        theta_rad,
        radius_um,
        star_shaped,
    })
}

/// Parameter `t >= 0` where the ray `c + t d` meets segment `[p, q]`, if it does.
fn ray_segment(c: [f64; 2], d: [f64; 2], p: [f64; 2], q: [f64; 2], scale: f64) -> Option<f64> {
    let e = [q[0] - p[0], q[1] - p[1]];
    let w = [p[0] - c[0], p[1] - c[1]];
    // Solve t d - s e = w.
    let det = -d[0] * e[1] + d[1] * e[0];
    let len = e[0].hypot(e[1]);
    if len == 0.0 {
        return None;
    }
    if det.abs() < 1e-14 * len {
        // Parallel: a collinear segment on the ray gives its far end.
        let cross = d[0] * w[1] - d[1] * w[0];
        if cross.abs() > 1e-12 * scale {
            return None;
        }
        let tp = w[0] * d[0] + w[1] * d[1];
        let tq = tp + e[0] * d[0] + e[1] * d[1];
        let t = tp.max(tq);
        return (t >= 0.0).then_some(t);
    }
    let t = (-w[0] * e[1] + w[1] * e[0]) / det;
    let s = (d[0] * w[1] - d[1] * w[0]) / det;
    let tol = 1e-10;
    (t >= -1e-12 * scale && (-tol..=1.0 + tol).contains(&s)).then_some(t.max(0.0))
}

/// Total length (um) of a polyline.
pub fn polyline_length(polyline: &[[f64; 2]]) -> f64 {
    polyline
        .windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .sum()
}

/// `n` points equally spaced in arc length along `polyline`, first and last points exact.
pub fn arc_length_resample(polyline: &[[f64; 2]], n: usize) -> Result<Vec<[f64; 2]>> {
    check_polyline(polyline)?;
    if n < 2 {
        return Err(GeomError::Contour {
            reason: format!("need at least 2 points, got {n}"),
        });
    }
    let mut cum = vec![0.0];
    for w in polyline.windows(2) {
        let l = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
        cum.push(cum[cum.len() - 1] + l);
    }
    let total = cum[cum.len() - 1];
    if total <= 0.0 {
        return Err(GeomError::Contour {
            reason: "the polyline has zero length".into(),
        });
    }
    let mut out = Vec::with_capacity(n);
    let mut seg = 0;
    for k in 0..n {
        let s = total * k as f64 / (n - 1) as f64;
        while seg + 2 < cum.len() && cum[seg + 1] < s {
            seg += 1;
        }
        let l = cum[seg + 1] - cum[seg];
        let f = if l > 0.0 {
            ((s - cum[seg]) / l).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (p, q) = (polyline[seg], polyline[seg + 1]);
        out.push([p[0] + f * (q[0] - p[0]), p[1] + f * (q[1] - p[1])]);
    }
    out[n - 1] = polyline[polyline.len() - 1];
    Ok(out)
}
