//! The mesh type (Q9 elements in the (r, z) half-plane) and small structured generators.
//!
//! The field layout is the one of `oocyte_geom::Mesh`, so meshes from oocyte-geom convert
//! field by field. Coordinates are reference (undeformed) positions in um, `r >= 0`.

use std::collections::BTreeMap;

use crate::error::{Error, Result};
use crate::shape::{SIDE_NODES, q9};

/// One side of one element on a boundary.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct BoundaryEdge {
    /// Element index.
    pub element: usize,
    /// Side 0..4 of the element (see [`crate::shape::SIDE_NODES`]).
    pub side: u8,
    /// Global node indices (start, mid, end) along the edge set's direction.
    pub nodes: [usize; 3],
}

/// Q9 mesh of an axisymmetric cross-section.
///
/// Shapes: `nodes` (n_nodes) of (r, z) in um; `elements` (n_elements) of 9 node indices in
/// counter-clockwise Q9 order; `element_regions` (n_elements) indices into `regions`.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Mesh {
    /// Reference nodal coordinates (r, z), um.
    pub nodes: Vec<[f64; 2]>,
    /// Q9 connectivity, counter-clockwise in (r, z).
    pub elements: Vec<[usize; 9]>,
    /// Region index of each element.
    pub element_regions: Vec<usize>,
    /// Region names (e.g. "zona", "cytoplasm", "body").
    pub regions: Vec<String>,
    /// Named node sets (e.g. "axis", "outer", "far_cap", "equator").
    pub node_sets: BTreeMap<String, Vec<usize>>,
    /// Named edge sets (e.g. "outer", ordered from the top pole; "inner"; "far_cap").
    pub edge_sets: BTreeMap<String, Vec<BoundaryEdge>>,
}

impl From<oocyte_geom::BoundaryEdge> for BoundaryEdge {
    fn from(e: oocyte_geom::BoundaryEdge) -> Self {
        BoundaryEdge {
            element: e.element,
            side: e.side,
            nodes: e.nodes,
        }
    }
}

/// Field-by-field conversion from oocyte-geom's mesh (same layout).
impl From<oocyte_geom::Mesh> for Mesh {
    fn from(m: oocyte_geom::Mesh) -> Self {
        Mesh {
            nodes: m.nodes,
            elements: m.elements,
            element_regions: m.element_regions,
            regions: m.regions,
            node_sets: m.node_sets,
            edge_sets: m
                .edge_sets
                .into_iter()
                .map(|(k, v)| (k, v.into_iter().map(BoundaryEdge::from).collect()))
                .collect(),
        }
    }
}

impl Mesh {
    /// Checks indices, lengths and that every element has a positive Jacobian at its
    /// 3 x 3 Gauss points.
    pub fn validate(&self) -> Result<()> {
        let n = self.nodes.len();
        if self.elements.is_empty() {
            return Err(Error::InvalidMesh {
                reason: "no elements".into(),
            });
        }
        if self.element_regions.len() != self.elements.len() {
            return Err(Error::InvalidMesh {
                reason: format!(
                    "{} elements but {} element regions",
                    self.elements.len(),
                    self.element_regions.len()
                ),
            });
        }
        for (i, p) in self.nodes.iter().enumerate() {
            if !p[0].is_finite() || !p[1].is_finite() || p[0] < -1e-9 {
                return Err(Error::InvalidMesh {
                    reason: format!("node {i} at ({}, {}) (need finite, r >= 0)", p[0], p[1]),
                });
            }
        }
        for (e, conn) in self.elements.iter().enumerate() {
            if let Some(&bad) = conn.iter().find(|&&a| a >= n) {
                return Err(Error::InvalidMesh {
                    reason: format!("element {e} references node {bad} of {n}"),
                });
            }
            if self.element_regions[e] >= self.regions.len() {
                return Err(Error::InvalidMesh {
                    reason: format!("element {e} has region index {}", self.element_regions[e]),
                });
            }
            for &(xi, _) in &crate::shape::GAUSS3 {
                for &(eta, _) in &crate::shape::GAUSS3 {
                    let (_, dn) = q9(xi, eta);
                    let mut jac = [[0.0; 2]; 2];
                    for (a, d) in dn.iter().enumerate() {
                        let x = self.nodes[conn[a]];
                        for c in 0..2 {
                            jac[c][0] += x[c] * d[0];
                            jac[c][1] += x[c] * d[1];
                        }
                    }
                    let det = jac[0][0] * jac[1][1] - jac[0][1] * jac[1][0];
                    if det <= 0.0 || !det.is_finite() {
                        return Err(Error::InvalidMesh {
                            reason: format!(
                                "element {e} has Jacobian {det:e} at a Gauss point (nodes must be counter-clockwise in (r, z))"
                            ),
                        });
                    }
                }
            }
        }
        for (name, set) in &self.node_sets {
            if let Some(&bad) = set.iter().find(|&&a| a >= n) {
                return Err(Error::InvalidMesh {
                    reason: format!("node set `{name}` references node {bad} of {n}"),
                });
            }
        }
        for (name, set) in &self.edge_sets {
            for edge in set {
                if edge.element >= self.elements.len() || edge.side > 3 {
                    return Err(Error::InvalidMesh {
                        reason: format!(
                            "edge set `{name}` references element {} side {}",
                            edge.element, edge.side
                        ),
                    });
                }
            }
        }
        Ok(())
    }

    /// Largest extent of the bounding box (um): the length scale of the mesh.
    pub fn length_scale(&self) -> f64 {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in &self.nodes {
            for c in 0..2 {
                lo[c] = lo[c].min(p[c]);
                hi[c] = hi[c].max(p[c]);
            }
        }
        (hi[0] - lo[0]).max(hi[1] - lo[1]).max(f64::MIN_POSITIVE)
    }

    /// Node indices of an edge set, ordered along the set (start of the first edge to the
    /// end of the last), shared end nodes once.
    pub fn ordered_edge_nodes(&self, edge_set: &str) -> Result<Vec<usize>> {
        let edges = self
            .edge_sets
            .get(edge_set)
            .ok_or_else(|| Error::UnknownEdgeSet {
                name: edge_set.to_string(),
            })?;
        let mut out: Vec<usize> = Vec::with_capacity(2 * edges.len() + 1);
        for edge in edges {
            let [a, m, b] = edge.nodes;
            match out.last().copied() {
                None => out.extend([a, m, b]),
                Some(last) if last == a => out.extend([m, b]),
                Some(last) if last == b => out.extend([m, a]),
                Some(_) => out.extend([a, m, b]),
            }
        }
        Ok(out)
    }

    /// Structured mesh of the rectangle [r0, r1] x [z0, z1] with `nr` x `nz` Q9 elements, one
    /// region `"body"`. Node sets: `"left"`, `"right"`, `"bottom"`, `"top"` (and `"axis"` when
    /// `r0 == 0`); edge sets of the same four sides, bottom and top ordered by increasing r,
    /// left and right by increasing z.
    pub fn rectangle(r0: f64, r1: f64, z0: f64, z1: f64, nr: usize, nz: usize) -> Result<Mesh> {
        if !(r0 >= 0.0 && r1 > r0 && z1 > z0 && nr > 0 && nz > 0) {
            return Err(Error::InvalidMesh {
                reason: "rectangle needs 0 <= r0 < r1, z0 < z1, nr, nz >= 1".into(),
            });
        }
        structured(
            nr,
            nz,
            |s, t| [r0 + (r1 - r0) * s, z0 + (z1 - z0) * t],
            r0 == 0.0,
        )
    }

    /// Structured mesh of a thick spherical shell a <= rho <= b, polar angle phi (from the +z
    /// axis) in [0, pi/2] (`half == false`, quarter: equator plane z = 0) or [0, pi] (half),
    /// `n_theta` elements along phi and `n_radial` through the thickness, region `"body"`.
    /// Node sets: `"axis"`, `"inner"`, `"outer"`, `"equator"` (quarter only); edge sets
    /// `"inner"`, `"outer"` (ordered from the top pole) and `"equator"`.
    pub fn spherical_shell(
        a: f64,
        b: f64,
        n_radial: usize,
        n_theta: usize,
        half: bool,
    ) -> Result<Mesh> {
        if !(a > 0.0 && b > a && n_radial > 0 && n_theta > 0) {
            return Err(Error::InvalidMesh {
                reason: "shell needs 0 < a < b and n_radial, n_theta >= 1".into(),
            });
        }
        let phi_max = if half {
            std::f64::consts::PI
        } else {
            std::f64::consts::FRAC_PI_2
        };
        // s along phi (0 at the top pole), t along rho (0 at the inner surface).
        let mut mesh = structured(
            n_theta,
            n_radial,
            |s, t| {
                let phi = phi_max * s;
                let rho = a + (b - a) * t;
                [rho * phi.sin(), rho * phi.cos()]
            },
            false,
        )?;
        let rename = |m: &mut Mesh, from: &str, to: &str| {
            if let Some(v) = m.node_sets.remove(from) {
                m.node_sets.insert(to.to_string(), v);
            }
            if let Some(v) = m.edge_sets.remove(from) {
                m.edge_sets.insert(to.to_string(), v);
            }
        };
        rename(&mut mesh, "bottom", "inner");
        rename(&mut mesh, "top", "outer");
        rename(&mut mesh, "left", "axis");
        if half {
            let mut axis = mesh.node_sets.remove("axis").unwrap_or_default();
            axis.extend(mesh.node_sets.remove("right").unwrap_or_default());
            mesh.node_sets.insert("axis".into(), axis);
            mesh.edge_sets.remove("right");
        } else {
            rename(&mut mesh, "right", "equator");
        }
        mesh.edge_sets.remove("axis");
        // snap axis and equator nodes exactly
        for name in ["axis", "equator"] {
            if let Some(set) = mesh.node_sets.get(name) {
                for &i in set {
                    if name == "axis" {
                        mesh.nodes[i][0] = 0.0;
                    } else {
                        mesh.nodes[i][1] = 0.0;
                    }
                }
            }
        }
        Ok(mesh)
    }
}

/// Structured Q9 grid of the unit square mapped by `map(s, t)`; s counter-clockwise first axis.
fn structured(
    ns: usize,
    nt: usize,
    map: impl Fn(f64, f64) -> [f64; 2],
    axis_left: bool,
) -> Result<Mesh> {
    let (ms, mt) = (2 * ns + 1, 2 * nt + 1);
    let id = |i: usize, j: usize| j * ms + i;
    let mut nodes = Vec::with_capacity(ms * mt);
    for j in 0..mt {
        for i in 0..ms {
            nodes.push(map(i as f64 / (ms - 1) as f64, j as f64 / (mt - 1) as f64));
        }
    }
    let mut elements = Vec::with_capacity(ns * nt);
    for ej in 0..nt {
        for ei in 0..ns {
            let (i, j) = (2 * ei, 2 * ej);
            elements.push([
                id(i, j),
                id(i + 2, j),
                id(i + 2, j + 2),
                id(i, j + 2),
                id(i + 1, j),
                id(i + 2, j + 1),
                id(i + 1, j + 2),
                id(i, j + 1),
                id(i + 1, j + 1),
            ]);
        }
    }
    let mut node_sets = BTreeMap::new();
    node_sets.insert(
        "bottom".to_string(),
        (0..ms).map(|i| id(i, 0)).collect::<Vec<_>>(),
    );
    node_sets.insert(
        "top".to_string(),
        (0..ms).map(|i| id(i, mt - 1)).collect::<Vec<_>>(),
    );
    node_sets.insert(
        "left".to_string(),
        (0..mt).map(|j| id(0, j)).collect::<Vec<_>>(),
    );
    node_sets.insert(
        "right".to_string(),
        (0..mt).map(|j| id(ms - 1, j)).collect::<Vec<_>>(),
    );
    if axis_left {
        let axis = node_sets["left"].clone();
        node_sets.insert("axis".to_string(), axis);
    }
    let el = |ei: usize, ej: usize| ej * ns + ei;
    let mut edge_sets = BTreeMap::new();
    let side_edge = |e: usize, side: u8, reverse: bool| {
        let c = elements[e];
        let s = SIDE_NODES[side as usize];
        let nodes = if reverse {
            [c[s[2]], c[s[1]], c[s[0]]]
        } else {
            [c[s[0]], c[s[1]], c[s[2]]]
        };
        BoundaryEdge {
            element: e,
            side,
            nodes,
        }
    };
    edge_sets.insert(
        "bottom".to_string(),
        (0..ns)
            .map(|i| side_edge(el(i, 0), 0, false))
            .collect::<Vec<_>>(),
    );
    edge_sets.insert(
        "top".to_string(),
        (0..ns)
            .map(|i| side_edge(el(i, nt - 1), 2, true))
            .collect::<Vec<_>>(),
    );
    edge_sets.insert(
        "right".to_string(),
        (0..nt)
            .map(|j| side_edge(el(ns - 1, j), 1, false))
            .collect::<Vec<_>>(),
    );
    edge_sets.insert(
        "left".to_string(),
        (0..nt)
            .map(|j| side_edge(el(0, j), 3, true))
            .collect::<Vec<_>>(),
    );
    let mesh = Mesh {
        nodes,
        element_regions: vec![0; elements.len()],
        elements,
        regions: vec!["body".to_string()],
        node_sets,
        edge_sets,
    };
    mesh.validate()?;
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shell_sets_and_area() {
        let m = Mesh::spherical_shell(1.0, 2.0, 2, 4, false).unwrap();
        assert_eq!(m.elements.len(), 8);
        assert!(m.node_sets["axis"].iter().all(|&i| m.nodes[i][0] == 0.0));
        assert!(m.node_sets["equator"].iter().all(|&i| m.nodes[i][1] == 0.0));
        let outer = m.ordered_edge_nodes("outer").unwrap();
        assert_eq!(outer.len(), 9);
        // ordered from the top pole
        assert!(m.nodes[outer[0]][0].abs() < 1e-12 && (m.nodes[outer[0]][1] - 2.0).abs() < 1e-12);
        assert!(Mesh::rectangle(0.0, 1.0, 0.0, 1.0, 0, 1).is_err());
    }
}
