//! Stage 1, the mesh: the scene's `[geometry]` and `[mesh]` as an oocyte-geom mesh.

use oocyte_geom::{Body, MeshOptions, Section};

use crate::error::{Error, Result};
use crate::scene::{GeometrySpec, Scene, SupportSpec};

/// The mesh options the scene resolves to and the mesh of its geometry: the half
/// cross-section, or the upper quarter when the support is the symmetry plane.
pub(super) fn build(scene: &Scene) -> Result<(MeshOptions, oocyte_geom::Mesh)> {
    let section = match scene.support {
        SupportSpec::Symmetry => Section::Quarter,
        _ => Section::Half,
    };
    let options = scene.mesh_options().map_err(geometry_error("mesh"))?;
    let mesh = match &scene.geometry {
        GeometrySpec::Oocyte {
            radius_um,
            zona_thickness_um,
        } => oocyte_geom::generate(
            &Body::Oocyte {
                radius_um: *radius_um,
                zona_thickness_um: *zona_thickness_um,
            },
            section,
            &options,
        ),
        GeometrySpec::Sphere { radius_um } => oocyte_geom::generate(
            &Body::Sphere {
                radius_um: *radius_um,
            },
            section,
            &options,
        ),
        GeometrySpec::Mesh { mesh_file, .. } => oocyte_geom::gmsh::read_msh(mesh_file),
    }
    .map_err(geometry_error("geometry"))?;
    Ok((options, mesh))
}

/// The element order of the options as axifem's, refused with the mesh's error otherwise.
pub(super) fn element_order(options: &MeshOptions) -> Result<axifem::ElementOrder> {
    axifem::ElementOrder::from_degree(u32::from(options.order)).ok_or_else(|| Error::Geometry {
        context: "mesh".into(),
        source: oocyte_geom::GeomError::UnsupportedOrder {
            order: options.order,
        },
    })
}

fn geometry_error(context: &'static str) -> impl Fn(oocyte_geom::GeomError) -> Error {
    move |source| Error::Geometry {
        context: context.to_string(),
        source,
    }
}
