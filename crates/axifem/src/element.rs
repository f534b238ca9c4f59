//! Q9 axisymmetric total-Lagrangian element kernels: displacement and mixed u-p
//! (Q2 / P1-discontinuous, statically condensed); the same kernels on the 9 nodes read as
//! four bilinear sub-elements ([`ElementOrder::Linear`], 16 quadrature points).
//!
//! Element dof order: (u_r, u_z) interleaved per node, 18 dofs. The reduced strain operator
//! `B` (5 x 18) maps element dofs to the increments of [F_rr, F_rZ, F_zR, F_zZ, F_tt] with
//! F_tt = r / R (the hoop stretch). All integrals carry the weight `2 pi R dR dZ`, so the
//! element forces are total ring forces in nN.

use nalgebra::{Matrix3, SMatrix, SVector};

use crate::material::{
    Constitutive, MaterialFailure, piola_reduced_with, piola_stress_reduced_with,
};
use crate::shape::ElementOrder;

/// Element dofs.
pub const NDOF: usize = 18;
/// Element tangent, 18 x 18.
pub type ElementMatrix = SMatrix<f64, NDOF, NDOF>;
/// Element vector, 18.
pub type ElementVector = SVector<f64, NDOF>;

/// Precomputed data of one quadrature point.
#[derive(Debug, Clone, Copy)]
pub struct QuadPoint {
    /// Shape function values.
    pub n: [f64; 9],
    /// Reference gradients [dN/dR, dN/dZ].
    pub dn: [[f64; 2]; 9],
    /// Reference radius R (um).
    pub radius: f64,
    /// `N / R` (1/um): the hoop row of the strain operator.
    pub n_over_r: [f64; 9],
    /// Reference volume weight `w_gauss * det(J) * 2 pi R` (um^3).
    pub weight: f64,
    /// Pressure modes [1, (R - Rc)/h, (Z - Zc)/h].
    pub psi: [f64; 3],
}

/// Most quadrature points of an element ([`ElementOrder::quadrature_points`]).
pub const MAX_QP: usize = 16;

/// Precomputed geometry of one element.
#[derive(Debug, Clone)]
pub struct ElementGeometry {
    /// Displacement order.
    pub order: ElementOrder,
    /// The quadrature points: 3 x 3 Gauss points (quadratic), or 2 x 2 on each of the four
    /// sub-elements (linear), row by row in eta.
    pub qp: Vec<QuadPoint>,
    /// Inverse of the pressure-mode mass matrix `M = sum psi psi^T w` (1/um^3; zeros if
    /// singular), used by mixed elements to project theta and p.
    pub mass_inverse: Matrix3<f64>,
    /// Reference nodal coordinates (r, z), um.
    pub nodes: [[f64; 2]; 9],
    /// Reference Jacobian determinants where the element can fold
    /// ([`ElementOrder::fold_jacobians`]).
    pub node_jacobians: [f64; 16],
}

impl ElementGeometry {
    /// The smallest ratio of the current to the reference Jacobian determinant at the
    /// nodes under the displacements `u` (um), over the nodes whose reference value is
    /// positive: not positive when the element folds between its Gauss points.
    pub fn min_nodal_jacobian_ratio(&self, u: &[f64; NDOF]) -> f64 {
        let x: [[f64; 2]; 9] =
            std::array::from_fn(|a| [self.nodes[a][0] + u[2 * a], self.nodes[a][1] + u[2 * a + 1]]);
        let det = self.order.fold_jacobians(&x);
        det.iter()
            .zip(&self.node_jacobians)
            .filter(|(_, r)| **r > 0.0)
            .fold(f64::INFINITY, |m, (d, r)| m.min(d / r))
    }
}

impl ElementGeometry {
    /// From the 9 reference nodal coordinates, as a Q9; `None` if a Jacobian is not
    /// positive or a Gauss point is at r <= 0.
    pub fn new(x: &[[f64; 2]; 9]) -> Option<Self> {
        Self::with_order(x, ElementOrder::Quadratic)
    }

    /// From the 9 reference nodal coordinates with the given displacement order; `None` if
    /// a Jacobian is not positive or a Gauss point is at r <= 0.
    pub fn with_order(x: &[[f64; 2]; 9], order: ElementOrder) -> Option<Self> {
        let centre = x[8];
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for p in x {
            for c in 0..2 {
                lo[c] = lo[c].min(p[c]);
                hi[c] = hi[c].max(p[c]);
            }
        }
        let h = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(f64::MIN_POSITIVE);
        let rule = order.rule();
        let mut qp = Vec::with_capacity(order.quadrature_points());
        for &(eta, we) in rule {
            for &(xi, wx) in rule {
                let (n, dnl) = order.shape(xi, eta);
                let mut jac = [[0.0; 2]; 2]; // jac[c][d] = dX_c / dxi_d
                let mut pos = [0.0; 2];
                for a in 0..9 {
                    for c in 0..2 {
                        pos[c] += n[a] * x[a][c];
                        jac[c][0] += x[a][c] * dnl[a][0];
                        jac[c][1] += x[a][c] * dnl[a][1];
                    }
                }
                let det = jac[0][0] * jac[1][1] - jac[0][1] * jac[1][0];
                if !(det > 0.0) || !(pos[0] > 0.0) {
                    return None;
                }
                // inverse: dxi_d / dX_c
                let inv = [
                    [jac[1][1] / det, -jac[0][1] / det],
                    [-jac[1][0] / det, jac[0][0] / det],
                ];
                let mut dn = [[0.0; 2]; 9];
                for a in 0..9 {
                    for c in 0..2 {
                        dn[a][c] = dnl[a][0] * inv[0][c] + dnl[a][1] * inv[1][c];
                    }
                }
                qp.push(QuadPoint {
                    n,
                    dn,
                    radius: pos[0],
                    n_over_r: std::array::from_fn(|a| n[a] / pos[0]),
                    weight: wx * we * det * 2.0 * std::f64::consts::PI * pos[0],
                    psi: [1.0, (pos[0] - centre[0]) / h, (pos[1] - centre[1]) / h],
                });
            }
        }
        let mut mm = Matrix3::<f64>::zeros();
        for q in &qp {
            let psi = nalgebra::Vector3::from(q.psi);
            mm += psi * psi.transpose() * q.weight;
        }
        let mass_inverse = mm.try_inverse().unwrap_or_else(Matrix3::zeros);
        Some(ElementGeometry {
            order,
            qp,
            mass_inverse,
            nodes: *x,
            node_jacobians: order.fold_jacobians(x),
        })
    }
}

/// How an element treats the volume.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Volumetric {
    /// Plain displacement element: the material's full stress (volumetric term included).
    Displacement,
    /// Mixed u-theta-p (Hu-Washizu, P1 theta and p, condensed): network stress from the
    /// material plus the mean stress `U'(theta)` of the projected dilatation.
    Mixed,
    /// Exact incompressibility by augmented Lagrangian: mean stress
    /// `p = lambda + penalty (theta - 1)`, lambda the element multipliers (P1).
    Augmented {
        /// Penalty modulus (kPa).
        penalty: f64,
        /// Multiplier coefficients on the modes [1, (R-Rc)/h, (Z-Zc)/h] (kPa).
        lambda: [f64; 3],
    },
}

/// An element whose current-to-reference Jacobian ratio at one of its nodes
/// ([`ElementGeometry::min_nodal_jacobian_ratio`]) is at or below this is folded, and is
/// reported as inverted like a non-positive Jacobian at a Gauss point (the line search then
/// backtracks, and a step that cannot avoid it is cut back). Small negative ratios are
/// harmless: a surface corner flattened past 180 degrees under a small sphere gives -1e-9 to
/// -0.1 in runs whose forces match the reference mesh to 0.3 %. A node pushed past its
/// neighbour along the surface gives -0.4 to -1; unchecked, the fast mesh under a 5 um sphere
/// then snaps onto such a folded branch beyond 11 um and returns forces 60 % low.
pub const FOLD_RATIO: f64 = -0.5;

/// Inputs of one element evaluation.
pub struct ElementInput<'a> {
    /// Element geometry.
    pub geometry: &'a ElementGeometry,
    /// Material.
    pub material: &'a dyn Constitutive,
    /// Volume treatment.
    pub volumetric: Volumetric,
    /// Current nodal displacements (u_r, u_z interleaved), um.
    pub u: &'a [f64; NDOF],
    /// Displacements of the last converged state, um.
    pub u_n: &'a [f64; NDOF],
    /// Time step (s).
    pub dt: f64,
    /// Internal state at t_n: (quadrature points) x `state_len` values (empty when the law
    /// has none).
    pub state_n: &'a [f64],
    /// The material's per-step cache ([`Constitutive::prepare_step`] at each quadrature
    /// point from `u_n`, `state_n` and `dt`): (quadrature points) x `step_cache_len` values, or `None` to
    /// evaluate without it.
    pub step_cache: Option<&'a [f64]>,
    /// Write the new internal state into `state_new` (false: a trial evaluation whose state
    /// is not kept; with a step cache the material may then skip it).
    pub write_state: bool,
    /// Compute the tangent too.
    pub tangent: bool,
    /// Time the material updates into [`ElementOutput::material_seconds`] (two clock reads
    /// per element; the solver samples one element in [`MATERIAL_TIMING_STRIDE`]).
    pub time_material: bool,
}

/// The solver times the material updates of one element in this many (every assembly) and
/// scales the sum: the clock reads of every element would cost about 2 % of a run.
pub const MATERIAL_TIMING_STRIDE: usize = 8;

/// Outputs of one element evaluation.
#[derive(Debug, Clone)]
pub struct ElementOutput {
    /// Internal force (nN).
    pub residual: ElementVector,
    /// External force of pressure loads on the element's sides (nN), included in `residual`
    /// with a minus sign.
    pub external: ElementVector,
    /// Tangent d residual / d u (nN/um), if requested.
    pub matrix: ElementMatrix,
    /// Mixed elements: mean-stress coefficients p (kPa) on the pressure modes.
    pub mean_stress: [f64; 3],
    /// Mixed elements: coefficients of theta - 1 on the pressure modes (projected J - 1).
    pub dilatation: [f64; 3],
    /// Mixed elements: `G` (3 x 18, um^3 / um = um^2) with the pressure part of `residual`
    /// equal to `G^T p` (p the mean-stress coefficients, kPa; so nN), `G = d/du int psi J dV`.
    /// Computed by tangent evaluations; zeros otherwise ([`pressure_coupling`] computes it
    /// alone).
    pub pressure_coupling: SMatrix<f64, 3, NDOF>,
    /// Seconds spent in material updates (0 unless [`ElementInput::time_material`]).
    pub material_seconds: f64,
    /// Per quadrature point: the reduced material tangent and d2J/dF2 (tangent evaluations
    /// only; kept here so residual evaluations do not clear them).
    scratch: Box<TangentScratch>,
}

/// Per-quadrature-point data of one evaluation, kept with the output so that no call
/// clears it (every entry read is written first in the same call).
#[derive(Debug, Clone)]
struct TangentScratch {
    /// Reduced material tangent (tangent evaluations).
    a5: [[[f64; 5]; 5]; MAX_QP],
    /// d2J/dF2 on the reduced components (mixed tangent evaluations).
    d2j: [[[f64; 5]; 5]; MAX_QP],
    /// F^-1.
    finv: [Matrix3<f64>; MAX_QP],
    /// J.
    j: [f64; MAX_QP],
    /// Reduced first Piola-Kirchhoff stress.
    p5: [[f64; 5]; MAX_QP],
    /// dJ/dF on the reduced components (mixed).
    dj: [[f64; 5]; MAX_QP],
    /// Mean stress (mixed).
    p: [f64; MAX_QP],
}

impl Default for ElementOutput {
    fn default() -> Self {
        ElementOutput {
            residual: ElementVector::zeros(),
            external: ElementVector::zeros(),
            matrix: ElementMatrix::zeros(),
            mean_stress: [0.0; 3],
            dilatation: [0.0; 3],
            pressure_coupling: SMatrix::zeros(),
            material_seconds: 0.0,
            scratch: Box::new(TangentScratch {
                a5: [[[0.0; 5]; 5]; MAX_QP],
                d2j: [[[0.0; 5]; 5]; MAX_QP],
                finv: [Matrix3::zeros(); MAX_QP],
                j: [0.0; MAX_QP],
                p5: [[0.0; 5]; MAX_QP],
                dj: [[0.0; 5]; MAX_QP],
                p: [0.0; MAX_QP],
            }),
        }
    }
}

/// Failure inside an element.
#[derive(Debug, Clone, PartialEq)]
pub enum ElementFailure {
    /// J, the hoop stretch or the projected dilatation is not positive.
    Inverted {
        /// Offending value.
        jacobian: f64,
    },
    /// The material update failed.
    Material(MaterialFailure),
}

/// Deformation gradient (3D, hoop included) at a quadrature point.
#[inline]
pub fn deformation_gradient(q: &QuadPoint, u: &[f64; NDOF]) -> Matrix3<f64> {
    let mut f = Matrix3::identity();
    for a in 0..9 {
        let (ur, uz) = (u[2 * a], u[2 * a + 1]);
        f[(0, 0)] += ur * q.dn[a][0];
        f[(0, 1)] += ur * q.dn[a][1];
        f[(1, 0)] += uz * q.dn[a][0];
        f[(1, 1)] += uz * q.dn[a][1];
        f[(2, 2)] += ur * q.n_over_r[a];
    }
    f
}

#[allow(dead_code)]
#[inline]
fn b_matrix(q: &QuadPoint) -> SMatrix<f64, 5, NDOF> {
    let mut b = SMatrix::<f64, 5, NDOF>::zeros();
    for a in 0..9 {
        b[(0, 2 * a)] = q.dn[a][0];
        b[(1, 2 * a)] = q.dn[a][1];
        b[(4, 2 * a)] = q.n_over_r[a];
        b[(2, 2 * a + 1)] = q.dn[a][0];
        b[(3, 2 * a + 1)] = q.dn[a][1];
    }
    b
}

/// dJ/dF and d2J/dF2 on the reduced components [F_rr, F_rZ, F_zR, F_zZ, F_tt] (the second
/// derivatives only `with_second`, zeros otherwise).
#[inline]
fn jacobian_derivatives(
    j: f64,
    finv: &Matrix3<f64>,
    with_second: bool,
) -> ([f64; 5], [[f64; 5]; 5]) {
    const IDX: [(usize, usize); 5] = [(0, 0), (0, 1), (1, 0), (1, 1), (2, 2)];
    let mut dj = [0.0; 5];
    let mut d2j = [[0.0; 5]; 5];
    for (a, &(i, jj)) in IDX.iter().enumerate() {
        dj[a] = j * finv[(jj, i)];
        if !with_second {
            continue;
        }
        for (b, &(m, nn)) in IDX.iter().enumerate() {
            d2j[a][b] = j * (finv[(nn, m)] * finv[(jj, i)] - finv[(jj, m)] * finv[(nn, i)]);
        }
    }
    (dj, d2j)
}

/// Determinant and inverse of an axisymmetric deformation gradient (the in-plane 2 x 2
/// block and the hoop stretch; the other entries are zero). The inverse is zero if `J = 0`.
#[inline]
pub fn axisymmetric_inverse(f: &Matrix3<f64>) -> (f64, Matrix3<f64>) {
    let (a, b, c, d, h) = (f[(0, 0)], f[(0, 1)], f[(1, 0)], f[(1, 1)], f[(2, 2)]);
    let det2 = a * d - b * c;
    let j = det2 * h;
    if j == 0.0 {
        return (j, Matrix3::zeros());
    }
    let r = 1.0 / det2;
    let inv = Matrix3::new(d * r, -b * r, 0.0, -c * r, a * r, 0.0, 0.0, 0.0, 1.0 / h);
    (j, inv)
}

/// The element's 18 dof values (u_r, u_z interleaved per node) of the nodal field `values`
/// (2 per node) on its connectivity `conn`.
#[inline]
pub fn gather(values: &[f64], conn: &[usize; 9]) -> [f64; NDOF] {
    std::array::from_fn(|i| values[2 * conn[i / 2] + i % 2])
}

/// Adds one quadrature point's `psi dJ/du w` to `G` (3 x 18).
#[inline]
fn accumulate_coupling(gmat: &mut SMatrix<f64, 3, NDOF>, q: &QuadPoint, dj: &[f64; 5]) {
    for a in 0..9 {
        let (dr, dz, nr) = (q.dn[a][0], q.dn[a][1], q.n_over_r[a]);
        let vr = q.weight * (dj[0] * dr + dj[1] * dz + dj[4] * nr);
        let vz = q.weight * (dj[2] * dr + dj[3] * dz);
        for c in 0..3 {
            gmat[(c, 2 * a)] += q.psi[c] * vr;
            gmat[(c, 2 * a + 1)] += q.psi[c] * vz;
        }
    }
}

/// `G = d/du int psi J dV` (3 x 18, um^2) of a mixed element at the displacements `u`
/// (um): [`ElementOutput::pressure_coupling`] of a tangent evaluation at `u`, to the bit,
/// from the kinematics alone (no material update). The multiplier (Uzawa) updates of
/// incompressible elements move the residual by `G^T dlambda` with it.
pub fn pressure_coupling(geometry: &ElementGeometry, u: &[f64; NDOF]) -> SMatrix<f64, 3, NDOF> {
    let mut gmat = SMatrix::<f64, 3, NDOF>::zeros();
    for q in &geometry.qp {
        let f = deformation_gradient(q, u);
        let (j, finv) = axisymmetric_inverse(&f);
        let (dj, _) = jacobian_derivatives(j, &finv, false);
        accumulate_coupling(&mut gmat, q, &dj);
    }
    gmat
}

/// Evaluates one element: internal force, tangent and (mixed) element pressure data.
/// `state_new` receives the updated internal state ((quadrature points) x `state_len`).
pub fn evaluate(
    input: &ElementInput<'_>,
    state_new: &mut [f64],
    out: &mut ElementOutput,
) -> Result<(), ElementFailure> {
    let ns = input.material.state_len();
    let nc = input.material.step_cache_len();
    // a prepared update that does not read F_n (the TNT law: its cache has all it needs)
    let skip_step_start = input.step_cache.is_some() && !input.material.prepared_reads_step_start();
    let geometry = input.geometry;
    // (through the slices: a memset, where nalgebra's `fill` walks the entries one by one)
    out.residual.as_mut_slice().fill(0.0);
    out.external.as_mut_slice().fill(0.0);
    if input.tangent {
        out.matrix.as_mut_slice().fill(0.0);
    }
    out.mean_stress = [0.0; 3];
    out.dilatation = [0.0; 3];
    let mixed = !matches!(input.volumetric, Volumetric::Displacement);
    // an element folded between its Gauss points (a node pushed past its neighbour) is as
    // inverted as one with a negative Jacobian at a Gauss point (see FOLD_RATIO)
    let fold = geometry.min_nodal_jacobian_ratio(input.u);
    if !(fold > FOLD_RATIO) {
        return Err(ElementFailure::Inverted { jacobian: fold });
    }
    // Pass 1: kinematics and material response at each quadrature point.
    let TangentScratch {
        a5,
        d2j: d2jq,
        finv: finv_q,
        j: j_q,
        p5,
        dj: djq,
        p: pq,
    } = &mut *out.scratch;
    let clock = input.time_material.then(std::time::Instant::now);
    for (k, q) in geometry.qp.iter().enumerate() {
        let f = deformation_gradient(q, input.u);
        let (det, finv) = axisymmetric_inverse(&f);
        if !(det > 0.0) || !(f[(2, 2)] > 0.0) {
            return Err(ElementFailure::Inverted {
                jacobian: det.min(f[(2, 2)]),
            });
        }
        let f_n = if skip_step_start {
            Matrix3::identity()
        } else {
            deformation_gradient(q, input.u_n)
        };
        let (sn, snew) = if ns > 0 {
            (
                &input.state_n[k * ns..(k + 1) * ns],
                &mut state_new[k * ns..(k + 1) * ns],
            )
        } else {
            (&input.state_n[..0], &mut state_new[..0])
        };
        let m = input.material;
        if let Some(cache) = input.step_cache {
            let c = &cache[k * nc..(k + 1) * nc];
            if input.tangent {
                let mut t = SMatrix::<f64, 6, 9>::zeros();
                let snew = input.write_state.then_some(snew);
                let stress = m
                    .update_prepared(&f_n, &f, input.dt, sn, c, snew, mixed, Some(&mut t))
                    .map_err(ElementFailure::Material)?;
                let resp = crate::material::StressTangent { stress, tangent: t };
                (p5[k], a5[k]) = piola_reduced_with(det, &finv, &resp);
            } else {
                let snew = input.write_state.then_some(snew);
                let sig = m
                    .update_prepared(&f_n, &f, input.dt, sn, c, snew, mixed, None)
                    .map_err(ElementFailure::Material)?;
                p5[k] = piola_stress_reduced_with(det, &finv, &sig);
            }
        } else if input.tangent {
            let resp = if mixed {
                m.update_networks(&f_n, &f, input.dt, sn, snew)
            } else {
                m.update(&f_n, &f, input.dt, sn, snew)
            }
            .map_err(ElementFailure::Material)?;
            (p5[k], a5[k]) = piola_reduced_with(det, &finv, &resp);
        } else {
            let sig = if mixed {
                m.update_networks_stress(&f_n, &f, input.dt, sn, snew)
            } else {
                m.update_stress(&f_n, &f, input.dt, sn, snew)
            }
            .map_err(ElementFailure::Material)?;
            p5[k] = piola_stress_reduced_with(det, &finv, &sig);
        }
        finv_q[k] = finv;
        j_q[k] = det;
    }
    out.material_seconds = clock.map_or(0.0, |c| c.elapsed().as_secs_f64());
    // Pass 2 (mixed): projected dilatation theta and mean stress p, both P1 on the element.
    let mut gmat = SMatrix::<f64, 3, NDOF>::zeros();
    let mut vol_block = nalgebra::Matrix3::<f64>::zeros();
    if mixed {
        let minv = geometry.mass_inverse;
        let mut g = nalgebra::Vector3::<f64>::zeros();
        for (k, q) in geometry.qp.iter().enumerate() {
            let j = j_q[k];
            let (dj, d2j) = jacobian_derivatives(j, &finv_q[k], input.tangent);
            if input.tangent {
                d2jq[k] = d2j;
            }
            djq[k] = dj;
            let psi = nalgebra::Vector3::from(q.psi);
            g += psi * (j * q.weight);
            // G is needed by the tangent (the multiplier updates compute it alone:
            // pressure_coupling)
            if input.tangent {
                accumulate_coupling(&mut gmat, q, &dj);
            }
        }
        let theta = minv * g;
        let e0 = nalgebra::Vector3::new(1.0, 0.0, 0.0);
        out.dilatation = (theta - e0).into();
        let p = match input.volumetric {
            Volumetric::Augmented { penalty, lambda } => {
                // M^-1 H M^-1 = penalty M^-1
                if input.tangent {
                    vol_block = minv * penalty;
                }
                nalgebra::Vector3::from(lambda) + (theta - e0) * penalty
            }
            _ => {
                let mut h = nalgebra::Vector3::<f64>::zeros();
                let mut hh = nalgebra::Matrix3::<f64>::zeros();
                for q in geometry.qp.iter() {
                    let psi = nalgebra::Vector3::from(q.psi);
                    let th = psi.dot(&theta);
                    if !(th > 0.0) {
                        return Err(ElementFailure::Inverted { jacobian: th });
                    }
                    h += psi * (input.material.mean_stress(th) * q.weight);
                    hh += psi * psi.transpose() * (input.material.dmean_stress_dj(th) * q.weight);
                }
                vol_block = minv * hh * minv;
                minv * h
            }
        };
        out.mean_stress = p.into();
        for (k, q) in geometry.qp.iter().enumerate() {
            pq[k] = q.psi[0] * p[0] + q.psi[1] * p[1] + q.psi[2] * p[2];
        }
    }
    // Pass 3: integrate, exploiting the sparsity of B (r-dof: rows 0, 1, 4; z-dof: rows 2, 3).
    // A law with a symmetric tangent has a symmetric element tangent: one triangle is
    // integrated and mirrored (equal to the full product to round-off).
    let symmetric = input.tangent && input.material.has_symmetric_tangent();
    for (k, q) in geometry.qp.iter().enumerate() {
        let mut pk = p5[k];
        let mut ak = a5[k];
        if mixed {
            for i in 0..5 {
                pk[i] += djq[k][i] * pq[k];
                if !input.tangent {
                    continue;
                }
                for j in 0..5 {
                    ak[i][j] += d2jq[k][i][j] * pq[k];
                }
            }
        }
        let w = q.weight;
        let mut cols = [[0.0; 3]; 9]; // B entries per node: [dN/dR, dN/dZ, N/R]
        for a in 0..9 {
            cols[a] = [q.dn[a][0], q.dn[a][1], q.n_over_r[a]];
            let c = cols[a];
            out.residual[2 * a] += w * (c[0] * pk[0] + c[1] * pk[1] + c[2] * pk[4]);
            out.residual[2 * a + 1] += w * (c[0] * pk[2] + c[1] * pk[3]);
        }
        if input.tangent {
            // AB (5 x 18), scaled by w
            let mut ab = [[0.0; NDOF]; 5];
            for (b, c) in cols.iter().enumerate() {
                for i in 0..5 {
                    ab[i][2 * b] = w * (ak[i][0] * c[0] + ak[i][1] * c[1] + ak[i][4] * c[2]);
                    ab[i][2 * b + 1] = w * (ak[i][2] * c[0] + ak[i][3] * c[1]);
                }
            }
            if symmetric {
                // K_ji = K_ij: the upper triangle, column by column (contiguous in memory:
                // the matrix is column-major, and zipped slices let the loops vectorize)
                let m = out.matrix.as_mut_slice();
                for (a, c) in cols.iter().enumerate() {
                    let (r0, r1) = (2 * a, 2 * a + 1);
                    let col = &mut m[r0 * NDOF..=r0 * NDOF + r0];
                    for (((x, a0), a1), a4) in col.iter_mut().zip(&ab[0]).zip(&ab[1]).zip(&ab[4]) {
                        *x += c[0] * a0 + c[1] * a1 + c[2] * a4;
                    }
                    let col = &mut m[r1 * NDOF..=r1 * NDOF + r1];
                    for ((x, a2), a3) in col.iter_mut().zip(&ab[2]).zip(&ab[3]) {
                        *x += c[0] * a2 + c[1] * a3;
                    }
                }
            } else {
                for (a, c) in cols.iter().enumerate() {
                    for j in 0..NDOF {
                        out.matrix[(2 * a, j)] +=
                            c[0] * ab[0][j] + c[1] * ab[1][j] + c[2] * ab[4][j];
                        out.matrix[(2 * a + 1, j)] += c[0] * ab[2][j] + c[1] * ab[3][j];
                    }
                }
            }
        }
    }
    if symmetric {
        out.matrix.fill_lower_triangle_with_upper_triangle();
    }
    if mixed && input.tangent {
        out.matrix += gmat.transpose() * vol_block * gmat;
    }
    out.pressure_coupling = gmat;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axisymmetric_inverse_matches_the_general_inverse() {
        let f = Matrix3::new(1.1, 0.23, 0.0, -0.17, 0.93, 0.0, 0.0, 0.0, 1.07);
        let (j, inv) = axisymmetric_inverse(&f);
        assert!((j - f.determinant()).abs() <= 1e-15);
        let general = f.try_inverse().unwrap();
        assert!((inv - general).amax() <= 1e-15);
        assert!((f * inv - Matrix3::identity()).amax() <= 1e-15);
        let (j0, inv0) = axisymmetric_inverse(&Matrix3::zeros());
        assert_eq!(j0, 0.0);
        assert_eq!(inv0, Matrix3::zeros());
    }
}
