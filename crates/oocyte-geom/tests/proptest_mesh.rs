//! Property tests: every valid geometry and option set gives a valid mesh with the exact
//! volume, sets on their circles and the axis exact.

use std::f64::consts::PI;

use oocyte_geom::{Body, MeshOptions, Section, generate};
use proptest::prelude::*;

/// Valid bodies: radius 5..200 um, zona 5%..50% of R, two-layer core 0.3..0.95.
fn body() -> impl Strategy<Value = Body> {
    (5.0f64..200.0, 0.05f64..0.5, 0usize..3).prop_map(|(r, f, kind)| match kind {
        0 => Body::Sphere { radius_um: r },
        1 => Body::Oocyte {
            radius_um: r,
            zona_thickness_um: f * r,
        },
        _ => Body::TwoLayer {
            radius_um: r,
            core_fraction: 0.3 + f * 1.3,
        },
    })
}

/// Valid options relative to the radius (keeps meshes small enough to be quick).
fn options(radius: f64) -> impl Strategy<Value = MeshOptions> {
    (
        0.05f64..0.15,
        0.1f64..1.0,
        1.0f64..1.5,
        1usize..5,
        0.3f64..0.7,
        0.0f64..0.6,
        (0.0f64..0.15, 1.0f64..1.3),
    )
        .prop_map(
            move |(far, pole, growth, layers, core, cap, (zone, zg))| MeshOptions {
                size_far_um: far * radius,
                size_at_pole_um: pole * far * radius,
                growth,
                // A refined zone in two cases out of three.
                refine_radius_um: if zone < 0.05 { 0.0 } else { zone * radius },
                refine_growth: zg,
                zona_layers: layers,
                core_block_fraction: core,
                far_cap_radius_um: cap * radius,
                top_cap_radius_um: cap * radius,
                order: 2,
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn generated_meshes_are_valid(
        (b, o) in body().prop_flat_map(|b| (Just(b), options(b.radius_um()))),
        quarter in any::<bool>(),
    ) {
        let section = if quarter { Section::Quarter } else { Section::Half };
        let m = generate(&b, section, &o).unwrap();
        prop_assert!(m.validate().is_ok());
        let q = m.quality();
        // Over this whole domain the floor is low: a zona or outer layer of 5-6% of R with one
        // element layer, a core block fraction of 0.3-0.4 and a pole size near 0.005 R gives
        // 0.07-0.26 (measured with 800 cases); the presets on the default oocyte give
        // 0.67-0.71. Valid (positive) everywhere is the property asserted here.
        prop_assert!(q.min_scaled_jacobian > 0.03, "{q:?}");
        let r = b.radius_um();
        let full = 4.0 / 3.0 * PI * r.powi(3) * if quarter { 0.5 } else { 1.0 };
        prop_assert!((m.volume() - full).abs() < 2e-4 * full, "volume {} vs {full}", m.volume());
        for p in m.edge_set_polyline("outer", None).unwrap() {
            prop_assert!((p[0].hypot(p[1]) - r).abs() < 1e-9 * r);
        }
        for &i in m.node_set("axis").unwrap() {
            prop_assert!(m.nodes[i][0] == 0.0);
        }
        if !quarter && o.far_cap_radius_um > 0.0 {
            let cap = m.edge_set_polyline("far_cap", None).unwrap();
            if let Some(first) = cap.first() {
                prop_assert!(first[0] <= o.far_cap_radius_um + 1e-9 * r);
            }
        }
    }
}
