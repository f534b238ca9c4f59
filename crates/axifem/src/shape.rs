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
