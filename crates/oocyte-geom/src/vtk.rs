//! VTK XML unstructured-grid (`.vtu`, ASCII) export for ParaView and meshio.
//!
//! Points are written in 3D as `(r, z, 0)`; each Q9 is a `VTK_BIQUADRATIC_QUAD` (type 28),
//! whose node order (corners counter-clockwise, mid-sides 0-1, 1-2, 2-3, 3-0, centre) is
//! the order of [`crate::Mesh`]. A cell-data array `region` (Int32, index into
//! [`crate::Mesh::regions`]) is always written. Files are written to a temporary name in the
//! same directory and renamed, so a partial file never looks complete.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use crate::error::{GeomError, Result};
use crate::mesh::Mesh;

/// VTK cell type of a 9-node quadrilateral.
pub const VTK_BIQUADRATIC_QUAD: u8 = 28;

/// A named data array: `values` has `components` numbers per point (or cell), row-major,
/// shape `(n, components)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    /// Array name shown in ParaView.
    pub name: String,
    /// Components per entry (1 scalar, 3 vector, 9 tensor).
    pub components: usize,
    /// Values, shape `(n, components)` flattened.
    pub values: Vec<f64>,
}

impl Field {
    /// A scalar field, one value per point or cell.
    pub fn scalar(name: &str, values: &[f64]) -> Self {
        Self {
            name: name.into(),
            components: 1,
            values: values.to_vec(),
        }
    }

    /// An in-plane vector field `(r, z)` written as 3 components `(r, z, 0)` so that
    /// ParaView's "Warp By Vector" works.
    pub fn vector2(name: &str, values: &[[f64; 2]]) -> Self {
        Self {
            name: name.into(),
            components: 3,
            values: values.iter().flat_map(|v| [v[0], v[1], 0.0]).collect(),
        }
    }
}

fn check(fields: &[Field], n: usize, location: &'static str) -> Result<()> {
    for f in fields {
        let expected = n * f.components;
        if f.components == 0 || f.values.len() != expected {
            return Err(GeomError::FieldLength {
                name: f.name.clone(),
                len: f.values.len(),
                expected,
                location,
            });
        }
    }
    Ok(())
}

fn data_array(out: &mut String, f: &Field) {
    let _ = write!(
        out,
        "        <DataArray type=\"Float64\" Name=\"{}\" NumberOfComponents=\"{}\" format=\"ascii\">\n          ",
        xml_escape(&f.name),
        f.components
    );
    for (i, v) in f.values.iter().enumerate() {
        let v = if v.is_finite() { *v } else { f64::NAN };
        let _ = write!(out, "{v:e}");
        out.push(if (i + 1) % 9 == 0 { '\n' } else { ' ' });
    }
    out.push_str("\n        </DataArray>\n");
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The `.vtu` document as a string (see [`write_vtu`]).
pub fn vtu_string(mesh: &Mesh, point_data: &[Field], cell_data: &[Field]) -> Result<String> {
    check(point_data, mesh.nodes.len(), "point data")?;
    check(cell_data, mesh.elements.len(), "cell data")?;
    let mut s = String::with_capacity(64 * mesh.nodes.len() + 128 * mesh.elements.len());
    s.push_str("<?xml version=\"1.0\"?>\n");
    s.push_str("<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n");
    s.push_str("  <UnstructuredGrid>\n");
    let _ = writeln!(
        s,
        "    <Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">",
        mesh.nodes.len(),
        mesh.elements.len()
    );
    if !point_data.is_empty() {
        s.push_str("      <PointData>\n");
        for f in point_data {
            data_array(&mut s, f);
        }
        s.push_str("      </PointData>\n");
    }
    s.push_str("      <CellData>\n");
    s.push_str("        <DataArray type=\"Int32\" Name=\"region\" format=\"ascii\">\n          ");
    for (i, r) in mesh.element_regions.iter().enumerate() {
        let _ = write!(s, "{r}");
        s.push(if (i + 1) % 20 == 0 { '\n' } else { ' ' });
    }
    s.push_str("\n        </DataArray>\n");
    for f in cell_data {
        data_array(&mut s, f);
    }
    s.push_str("      </CellData>\n");
    s.push_str("      <Points>\n");
    let pts = Field {
        name: "Points".into(),
        components: 3,
        values: mesh.nodes.iter().flat_map(|x| [x[0], x[1], 0.0]).collect(),
    };
    data_array(&mut s, &pts);
    s.push_str("      </Points>\n      <Cells>\n");
    s.push_str("        <DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n");
    for el in &mesh.elements {
        s.push_str("          ");
        for (k, n) in el.iter().enumerate() {
            let _ = write!(s, "{n}");
            s.push(if k == 8 { '\n' } else { ' ' });
        }
    }
    s.push_str("        </DataArray>\n");
    s.push_str("        <DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n          ");
    for e in 0..mesh.elements.len() {
        let _ = write!(s, "{}", 9 * (e + 1));
        s.push(if (e + 1) % 20 == 0 { '\n' } else { ' ' });
    }
    s.push_str("\n        </DataArray>\n");
    s.push_str("        <DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n          ");
    for e in 0..mesh.elements.len() {
        let _ = write!(s, "{VTK_BIQUADRATIC_QUAD}");
        s.push(if (e + 1) % 40 == 0 { '\n' } else { ' ' });
    }
    s.push_str(
        "\n        </DataArray>\n      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n",
    );
    Ok(s)
}

/// Writes `mesh` with `point_data` (one entry per node) and `cell_data` (one per element)
/// to `path` atomically (temporary file in the same directory, then rename).
pub fn write_vtu(
    path: &Path,
    mesh: &Mesh,
    point_data: &[Field],
    cell_data: &[Field],
) -> Result<()> {
    let text = vtu_string(mesh, point_data, cell_data)?;
    write_atomic(path, text.as_bytes())
}

/// Writes `bytes` to `path` through a temporary sibling file and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let tmp: PathBuf = path.with_file_name(format!(".{name}.tmp{}", std::process::id()));
    let io = |action: &'static str, p: &Path| {
        let p = p.to_path_buf();
        move |source| GeomError::Io {
            action,
            path: p,
            source,
        }
    };
    let result = (|| {
        let mut f = std::fs::File::create(&tmp).map_err(io("create", &tmp))?;
        f.write_all(bytes).map_err(io("write", &tmp))?;
        f.sync_all().map_err(io("write", &tmp))?;
        std::fs::rename(&tmp, path).map_err(io("rename", path))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}
