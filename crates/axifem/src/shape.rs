//! Q9 (biquadratic Lagrange) shape functions and Gauss rules.
//!
//! Node order (counter-clockwise in (r, z)): corners 0 (-1,-1), 1 (1,-1), 2 (1,1), 3 (-1,1),
//! mid-edge 4 (0,-1), 5 (1,0), 6 (0,1), 7 (-1,0), centre 8 (0,0). Side `s` has the nodes
//! [`SIDE_NODES`]`[s]` in counter-clockwise order (start, mid, end).

/// Nodes of each element side, counter-clockwise: side 0 = `[0, 4, 1]`, 1 = `[1, 5, 2]`, 2 = `[2, 6, 3]`, 3 = `[3, 7, 0]`.
pub const SIDE_NODES: [[usize; 3]; 4] = [[0, 4, 1], [1, 5, 2], [2, 6, 3], [3, 7, 0]];

/// (i, j) index of each Q9 node in the tensor grid of 1D nodes (-1, 0, 1).
const NODE_IJ: [(usize, usize); 9] = [
    (0, 0),
    (2, 0),
    (2, 2),
    (0, 2),
    (1, 0),
    (2, 1),
    (1, 2),
    (0, 1),
    (1, 1),
];

/// Q9 node index at each tensor-grid position: `GRID[i][j]` is the node at (xi, eta) =
/// (-1 + i, -1 + j).
pub const GRID: [[usize; 3]; 3] = [[0, 7, 3], [4, 8, 6], [1, 5, 2]];

/// Derivatives of the 1D quadratic Lagrange basis at its own nodes (-1, 0, 1):
/// `D3[m][i] = l_i'(x_m)`.
const D3: [[f64; 3]; 3] = [[-1.5, 2.0, -0.5], [-0.5, 0.0, 0.5], [0.5, -2.0, 1.5]];

/// Jacobian determinants `det(dx / d(xi, eta))` of the Q9 map of the nodal coordinates `x`
/// ((r, z), um) at the 9 nodes themselves (um^2), in node order. Between the Gauss points an
/// element can fold (a mid-side node pushed past a corner) while every Gauss point keeps a
/// positive Jacobian; the nodal values see it.
pub fn nodal_jacobians(x: &[[f64; 2]; 9]) -> [f64; 9] {
    let mut det = [0.0; 9];
    for (k, &(ik, jk)) in NODE_IJ.iter().enumerate() {
        let mut dxi = [0.0; 2];
        let mut deta = [0.0; 2];
        for m in 0..3 {
            let a = x[GRID[m][jk]];
            let b = x[GRID[ik][m]];
            for c in 0..2 {
                dxi[c] += D3[ik][m] * a[c];
                deta[c] += D3[jk][m] * b[c];
            }
        }
        det[k] = dxi[0] * deta[1] - dxi[1] * deta[0];
    }
    det
}

/// Three-point Gauss-Legendre rule on [-1, 1]: (abscissa, weight).
pub const GAUSS3: [(f64, f64); 3] = [
    (-0.774_596_669_241_483_4, 5.0 / 9.0),
    (0.0, 8.0 / 9.0),
    (0.774_596_669_241_483_4, 5.0 / 9.0),
];

/// 1D quadratic Lagrange basis on nodes (-1, 0, 1): values and derivatives.
#[inline]
pub fn lagrange3(x: f64) -> ([f64; 3], [f64; 3]) {
    (
        [0.5 * x * (x - 1.0), 1.0 - x * x, 0.5 * x * (x + 1.0)],
        [x - 0.5, -2.0 * x, x + 0.5],
    )
}

/// Q9 shape functions at (xi, eta): values (9) and derivatives (9 x [d/dxi, d/deta]).
#[inline]
pub fn q9(xi: f64, eta: f64) -> ([f64; 9], [[f64; 2]; 9]) {
    let (lx, dx) = lagrange3(xi);
    let (ly, dy) = lagrange3(eta);
    let mut n = [0.0; 9];
    let mut dn = [[0.0; 2]; 9];
    for (a, &(i, j)) in NODE_IJ.iter().enumerate() {
        n[a] = lx[i] * ly[j];
        dn[a] = [dx[i] * ly[j], lx[i] * dy[j]];
    }
    (n, dn)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nodal_jacobians_match_the_shape_function_derivatives() {
        // a curved, skewed element: the values from `q9` at the nodes
        let x: [[f64; 2]; 9] = [
            [1.0, 0.0],
            [3.0, 0.2],
            [3.3, 2.1],
            [0.8, 2.4],
            [2.1, -0.2],
            [3.4, 1.0],
            [2.0, 2.5],
            [0.7, 1.1],
            [2.0, 1.0],
        ];
        let det = nodal_jacobians(&x);
        for (k, &(i, j)) in NODE_IJ.iter().enumerate() {
            let (_, dn) = q9(i as f64 - 1.0, j as f64 - 1.0);
            let mut jac = [[0.0; 2]; 2];
            for a in 0..9 {
                for c in 0..2 {
                    jac[c][0] += x[a][c] * dn[a][0];
                    jac[c][1] += x[a][c] * dn[a][1];
                }
            }
            let expected = jac[0][0] * jac[1][1] - jac[0][1] * jac[1][0];
            assert!(
                (det[k] - expected).abs() < 1e-13,
                "{k}: {} {expected}",
                det[k]
            );
            assert!(det[k] > 0.0);
        }
        // push the mid-side node 4 past corner 1: the element folds at node 1
        let mut folded = x;
        folded[4] = [3.3, -0.1];
        let det = nodal_jacobians(&folded);
        assert!(det[1] < 0.0, "{det:?}");
        for k in 0..9 {
            assert_eq!(GRID[NODE_IJ[k].0][NODE_IJ[k].1], k);
        }
    }

    #[test]
    fn partition_of_unity_and_nodal_interpolation() {
        let nodes = [
            (-1.0, -1.0),
            (1.0, -1.0),
            (1.0, 1.0),
            (-1.0, 1.0),
            (0.0, -1.0),
            (1.0, 0.0),
            (0.0, 1.0),
            (-1.0, 0.0),
            (0.0, 0.0),
        ];
        for (a, &(x, y)) in nodes.iter().enumerate() {
            let (n, _) = q9(x, y);
            for (b, v) in n.iter().enumerate() {
                let expected = if a == b { 1.0 } else { 0.0 };
                assert!((v - expected).abs() < 1e-14);
            }
        }
        let (n, dn) = q9(0.3, -0.7);
        assert!((n.iter().sum::<f64>() - 1.0).abs() < 1e-14);
        assert!(dn.iter().map(|d| d[0]).sum::<f64>().abs() < 1e-14);
        assert!(dn.iter().map(|d| d[1]).sum::<f64>().abs() < 1e-14);
    }
}
