//! VTK export read back by an independent reader (vtkio).

use oocyte_geom::vtk::{Field, VTK_BIQUADRATIC_QUAD, write_vtu};
use oocyte_geom::{MeshPreset, Section, oocyte};
use vtkio::model::{Attribute, CellType, DataSet, VertexNumbers};

#[test]
fn vtu_round_trips_through_vtkio() {
    let m = oocyte(75.0, 15.0, Section::Quarter, &MeshPreset::Fast.options()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cell.vtu");
    let u: Vec<[f64; 2]> = m.nodes.iter().map(|x| [0.1 * x[0], -0.2 * x[1]]).collect();
    let area: Vec<f64> = (0..m.n_elements()).map(|e| m.element_area(e)).collect();
    write_vtu(
        &path,
        &m,
        &[Field::vector2("displacement", &u)],
        &[Field::scalar("area_um2", &area)],
    )
    .unwrap();
    // No temporary file left behind.
    let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(names.len(), 1);

    let vtk = vtkio::Vtk::import(&path).unwrap();
    let DataSet::UnstructuredGrid { pieces, .. } = vtk.data else {
        panic!("not an unstructured grid");
    };
    let piece = pieces[0].load_piece_data(None).unwrap();
    let pts: Vec<f64> = piece.points.cast_into().unwrap();
    assert_eq!(pts.len(), 3 * m.n_nodes());
    for (i, x) in m.nodes.iter().enumerate() {
        assert!((pts[3 * i] - x[0]).abs() < 1e-12 * 75.0);
        assert!((pts[3 * i + 1] - x[1]).abs() < 1e-12 * 75.0);
        assert_eq!(pts[3 * i + 2], 0.0);
    }
    assert_eq!(piece.cells.types.len(), m.n_elements());
    assert!(
        piece
            .cells
            .types
            .iter()
            .all(|t| *t == CellType::BiquadraticQuad)
    );
    assert_eq!(CellType::BiquadraticQuad as u8, VTK_BIQUADRATIC_QUAD);
    let (conn, offsets) = match piece.cells.cell_verts {
        VertexNumbers::XML {
            connectivity,
            offsets,
        } => (connectivity, offsets),
        VertexNumbers::Legacy { .. } => panic!("legacy layout"),
    };
    assert_eq!(offsets.len(), m.n_elements());
    assert_eq!(offsets[m.n_elements() - 1] as usize, 9 * m.n_elements());
    for (e, el) in m.elements.iter().enumerate() {
        for k in 0..9 {
            assert_eq!(conn[9 * e + k] as usize, el[k]);
        }
    }
    let find = |attrs: &[Attribute], name: &str| -> Vec<f64> {
        for a in attrs {
            if let Attribute::DataArray(d) = a
                && d.name == name
            {
                return d.data.clone().cast_into().unwrap();
            }
        }
        panic!("no array {name}");
    };
    let disp = find(&piece.data.point, "displacement");
    assert_eq!(disp.len(), 3 * m.n_nodes());
    assert!((disp[3 * 5] - u[5][0]).abs() < 1e-12 && (disp[3 * 5 + 1] - u[5][1]).abs() < 1e-12);
    let areas = find(&piece.data.cell, "area_um2");
    assert!((areas[7] - area[7]).abs() < 1e-9 * area[7]);
    let regions = find(&piece.data.cell, "region");
    assert_eq!(regions[0] as usize, m.element_regions[0]);
    let total: f64 = areas.iter().sum();
    // Quarter disk area pi R^2 / 4.
    let exact = std::f64::consts::PI * 75.0 * 75.0 / 4.0;
    assert!((total - exact).abs() < 1e-4 * exact, "{total} vs {exact}");
}

#[test]
fn wrong_field_length_is_rejected_and_nothing_is_written() {
    let m = oocyte(75.0, 15.0, Section::Quarter, &MeshPreset::Fast.options()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.vtu");
    let e = write_vtu(&path, &m, &[Field::scalar("p", &[1.0, 2.0])], &[]).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "VTK field `p` has 2 values, expected {} (point data)",
            m.n_nodes()
        )
    );
    assert!(!path.exists());
    let e = write_vtu(&dir.path().join("missing/x.vtu"), &m, &[], &[]).unwrap_err();
    assert!(e.to_string().starts_with("cannot create `"), "{e}");
}
