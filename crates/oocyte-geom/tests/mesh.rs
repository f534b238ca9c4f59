//! Generated meshes: validity, exact geometry, sets, grading, presets and errors.

use std::f64::consts::PI;

use approx::assert_relative_eq;
use oocyte_geom::{
    Body, GeomError, Mesh, MeshOptions, MeshPreset, MeshSpec, Section, generate, oocyte, sphere,
    two_layer,
};

const R: f64 = 75.0;
const H: f64 = 15.0;

fn radius(x: [f64; 2]) -> f64 {
    x[0].hypot(x[1])
}

fn default_oocyte(section: Section) -> Mesh {
    oocyte(R, H, section, &MeshOptions::default()).expect("default oocyte meshes")
}

#[test]
fn every_generated_mesh_validates() {
    let opts = [
        MeshPreset::Fast.options(),
        MeshPreset::Balanced.options(),
        MeshOptions::uniform(6.0),
    ];
    for o in &opts {
        for s in [Section::Half, Section::Quarter] {
            for body in [
                Body::Sphere { radius_um: R },
                Body::Oocyte {
                    radius_um: R,
                    zona_thickness_um: H,
                },
                Body::TwoLayer {
                    radius_um: R,
                    core_fraction: 0.8,
                },
            ] {
                let m = generate(&body, s, o).expect("generates");
                m.validate().expect("valid");
                let q = m.quality();
                // Measured floor 0.497 (one-body sphere, half, balanced: the ring's skewed
                // cells next to the core's corner), 0.67-0.71 for the oocyte presets.
                assert!(q.min_scaled_jacobian > 0.45, "{body:?} {s:?}: {q:?}");
                assert!(q.max_aspect_ratio < 6.0, "{body:?} {s:?}: {q:?}");
            }
        }
    }
}

#[test]
fn volumes_match_the_spheres() {
    let m = default_oocyte(Section::Half);
    let full = 4.0 / 3.0 * PI * R.powi(3);
    let cyto = 4.0 / 3.0 * PI * (R - H).powi(3);
    assert_relative_eq!(m.volume(), full, max_relative = 1e-5);
    // Region volumes separately.
    let mut sub = m.clone();
    let k = sub.region_index("cytoplasm").unwrap();
    let keep: Vec<usize> = (0..sub.elements.len())
        .filter(|&e| sub.element_regions[e] == k)
        .collect();
    sub.elements = keep.iter().map(|&e| m.elements[e]).collect();
    sub.element_regions = vec![k; keep.len()];
    assert_relative_eq!(sub.volume(), cyto, max_relative = 1e-5);
    let q = default_oocyte(Section::Quarter);
    assert_relative_eq!(q.volume(), 0.5 * full, max_relative = 1e-5);
}

#[test]
fn outer_and_interface_nodes_lie_on_their_circles_in_order() {
    for s in [Section::Half, Section::Quarter] {
        let m = default_oocyte(s);
        for (set, rho) in [("outer", R), ("interface", R - H)] {
            let poly = m.edge_set_polyline(set, None).unwrap();
            assert_eq!(poly[0], [0.0, rho], "{set} starts at the top pole");
            for p in &poly {
                assert_relative_eq!(radius(*p), rho, max_relative = 1e-12);
            }
            let angles: Vec<f64> = poly.iter().map(|p| p[0].atan2(p[1])).collect();
            assert!(angles.windows(2).all(|w| w[1] > w[0]), "{set} ordered");
            let last = *poly.last().unwrap();
            match s {
                Section::Half => assert_eq!(last, [0.0, -rho]),
                Section::Quarter => assert_eq!(last, [rho, 0.0]),
            }
        }
    }
}

#[test]
fn axis_set_is_exactly_the_nodes_at_r_zero() {
    let m = default_oocyte(Section::Half);
    let axis = m.node_set("axis").unwrap();
    assert!(axis.iter().all(|&i| m.nodes[i][0] == 0.0));
    let zs: Vec<f64> = axis.iter().map(|&i| m.nodes[i][1]).collect();
    assert!(zs.contains(&R) && zs.contains(&-R) && zs.contains(&0.0));
    // No other node sits at (numerically) r = 0.
    let near = m.nodes.iter().filter(|x| x[0].abs() < 1e-9).count();
    assert_eq!(near, axis.len());
}

#[test]
fn far_cap_ends_exactly_at_the_pipette_radius() {
    let m = default_oocyte(Section::Half);
    let cap = m.edge_set_polyline("far_cap", None).unwrap();
    assert_relative_eq!(cap[0][0], 20.0, epsilon = 1e-9);
    assert!(cap[0][1] < 0.0);
    assert_eq!(*cap.last().unwrap(), [0.0, -R]);
    let top = m.edge_set_polyline("top_cap", None).unwrap();
    assert_eq!(top[0], [0.0, R]);
    assert!(top.iter().all(|p| p[0] <= 20.0 + 1e-9 && p[1] > 0.0));
    assert!(!m.edge_sets.contains_key("equator"));
}

#[test]
fn quarter_equator_runs_from_the_centre_outward_at_z_zero() {
    let m = default_oocyte(Section::Quarter);
    let eq = m.edge_set_polyline("equator", None).unwrap();
    assert_eq!(eq[0], [0.0, 0.0]);
    assert_eq!(*eq.last().unwrap(), [R, 0.0]);
    assert!(eq.iter().all(|p| p[1] == 0.0));
    assert!(eq.windows(2).all(|w| w[1][0] > w[0][0]));
    assert!(!m.edge_sets.contains_key("far_cap"));
}

#[test]
fn grading_puts_small_elements_under_the_indenter() {
    let o = MeshOptions::default();
    let m = default_oocyte(Section::Half);
    let poly = m.edge_set_polyline("outer", None).unwrap();
    let seg = |k: usize| {
        let (a, b) = (poly[2 * k], poly[2 * k + 2]);
        (b[0] - a[0]).hypot(b[1] - a[1])
    };
    let first = seg(0);
    let n = (poly.len() - 1) / 2;
    assert!(
        (first - o.size_at_pole_um).abs() < 0.15 * o.size_at_pole_um,
        "pole element {first}"
    );
    let largest = (0..n).map(seg).fold(0.0, f64::max);
    assert!(
        largest > 4.0 * first && largest < 1.3 * o.size_far_um,
        "{largest}"
    );
    // Smooth growth: neighbour ratio bounded by the growth ratio (plus rounding slack).
    for k in 1..n {
        let ratio = seg(k) / seg(k - 1);
        assert!(
            ratio < 1.45 && ratio > 1.0 / 1.45,
            "edge {k}: ratio {ratio}"
        );
    }
    // Through the zona at the pole: the first element under the pole is about the pole size.
    let axis = m.node_set("axis").unwrap();
    let mut zs: Vec<f64> = axis.iter().map(|&i| m.nodes[i][1]).collect();
    zs.sort_by(f64::total_cmp);
    let n_z = zs.len();
    let radial = zs[n_z - 1] - zs[n_z - 3];
    assert!((radial - 1.0).abs() < 0.2, "radial pole size {radial}");
    // Several elements through the zona everywhere.
    let zona_nodes_on_axis = zs.iter().filter(|&&z| z >= R - H - 1e-9).count();
    assert!(zona_nodes_on_axis > 2 * o.zona_layers);
}

#[test]
fn presets_scale_the_dof_count() {
    let dofs = |p: MeshPreset| {
        oocyte(R, H, Section::Half, &p.options())
            .unwrap()
            .quality()
            .n_dofs
    };
    let (f, b, r) = (
        dofs(MeshPreset::Fast),
        dofs(MeshPreset::Balanced),
        dofs(MeshPreset::Reference),
    );
    assert!(f < b && b < r, "{f} {b} {r}");
    assert!(r >= 3 * b, "reference {r} vs balanced {b}");
    // The exact counts the presets are documented with (README, axifem accuracy table):
    // `fast` is the mesh of the shipped datasets and must not change.
    assert_eq!((f, b, r), (2198, 3738, 20390));
}

/// Outer-surface Q9 side lengths (corner to corner) from the top pole, with the arc length
/// of each side's start.
fn surface_sides(m: &Mesh) -> Vec<(f64, f64)> {
    let poly = m.edge_set_polyline("outer", None).unwrap();
    let mut out = Vec::new();
    let mut s = 0.0;
    for k in 0..(poly.len() - 1) / 2 {
        let (a, b) = (poly[2 * k], poly[2 * k + 2]);
        let len = (b[0] - a[0]).hypot(b[1] - a[1]);
        out.push((s, len));
        s += len;
    }
    out
}

#[test]
fn refined_zone_keeps_the_pole_size_along_the_surface_only() {
    let zone = MeshOptions {
        size_at_pole_um: 0.75,
        refine_radius_um: 6.0,
        refine_growth: 1.0,
        ..MeshOptions::default()
    };
    let plain = MeshOptions {
        size_at_pole_um: 0.75,
        ..MeshOptions::default()
    };
    let m = oocyte(R, H, Section::Half, &zone).unwrap();
    m.validate().unwrap();
    let sides = surface_sides(&m);
    // Inside the zone every side is the pole size (a plateau, refine_growth = 1) ...
    let inside: Vec<f64> = sides
        .iter()
        .filter(|(s, l)| s + l <= 6.0 + 1e-9)
        .map(|&(_, l)| l)
        .collect();
    assert!(inside.len() >= 7, "{} sides in the zone", inside.len());
    for l in &inside {
        assert!((l - 0.75).abs() < 0.03, "zone side {l}");
    }
    // ... then grows with at most `growth` (rounding slack) up to about the far size.
    for w in sides.windows(2).filter(|w| w[0].0 < 0.25 * PI * R) {
        let ratio = w[1].1 / w[0].1;
        assert!(
            ratio < 1.3 * 1.1 && ratio > 1.0 / 1.45,
            "ratio {ratio} at {}",
            w[0].0
        );
    }
    // Through the thickness nothing changes: the same nodes on the axis as without a zone.
    let m_plain = oocyte(R, H, Section::Half, &plain).unwrap();
    let axis_z = |m: &Mesh| {
        let mut z: Vec<f64> = m
            .node_set("axis")
            .unwrap()
            .iter()
            .map(|&i| m.nodes[i][1])
            // The ring above the O-grid core (core top at half the cytoplasm radius).
            .filter(|&z| z >= 0.5 * (R - H) - 1e-9)
            .collect();
        z.sort_by(f64::total_cmp);
        z
    };
    let (za, zb) = (axis_z(&m), axis_z(&m_plain));
    assert_eq!(za.len(), zb.len());
    for (a, b) in za.iter().zip(&zb) {
        assert!((a - b).abs() < 1e-9 * R, "{a} vs {b}");
    }
    // Quality: valid and not degenerate; the elements under the zone deep in the cytoplasm
    // are slender (fine angular, coarse radial spacing), measured max aspect 12.8-14.9.
    let q = m.quality();
    assert_eq!(q.n_dofs, 5906);
    assert!(q.min_scaled_jacobian > 0.45, "{q:?}");
    assert!(q.max_aspect_ratio < 16.0, "{q:?}");
    // The zone costs fewer dofs than refining the whole pole grading to 0.75 um would.
    assert!(q.n_dofs < m_plain.quality().n_dofs + 2500);
    // Quarter sections too.
    let mq = oocyte(R, H, Section::Quarter, &zone).unwrap();
    mq.validate().unwrap();
    assert!(mq.quality().min_scaled_jacobian > 0.45);
}

#[test]
fn refined_zone_with_growth_reaches_the_zone_edge_size() {
    // Sizes 0.3 um at the pole growing linearly (ratio 1.117 per element) to about 1 um at
    // 6 um, then with the outer growth.
    let o = MeshOptions {
        size_at_pole_um: 0.3,
        refine_radius_um: 6.0,
        refine_growth: 1.117,
        ..MeshOptions::default()
    };
    let m = oocyte(R, H, Section::Half, &o).unwrap();
    m.validate().unwrap();
    let sides = surface_sides(&m);
    assert!((sides[0].1 - 0.3).abs() < 0.05, "pole side {}", sides[0].1);
    let at_edge = sides
        .iter()
        .find(|(s, l)| s + 0.5 * l > 6.0)
        .map(|&(_, l)| l)
        .unwrap();
    assert!(
        (at_edge - 1.0).abs() < 0.2,
        "side at the zone edge {at_edge}"
    );
}

#[test]
fn two_layer_and_sphere_regions() {
    let m = two_layer(R, 0.8, Section::Half, &MeshOptions::default()).unwrap();
    assert_eq!(m.regions, ["shell", "core"]);
    let p = m.edge_set_polyline("interface", None).unwrap();
    assert!(p.iter().all(|x| (radius(*x) - 0.8 * R).abs() < 1e-9));
    let s = sphere(
        10.0,
        Section::Quarter,
        &MeshPreset::Balanced.options_for_radius(10.0),
    )
    .unwrap();
    assert_eq!(s.regions, ["body"]);
    assert!(!s.edge_sets.contains_key("interface"));
    s.validate().unwrap();
}

#[test]
fn spec_resolves_presets_and_overrides() {
    let spec: MeshSpec = serde_json::from_str(r#"{"preset": "reference", "growth": 1.2}"#).unwrap();
    let o = spec.resolve(R).unwrap();
    assert_eq!(
        o.size_at_pole_um,
        MeshPreset::Reference.options().size_at_pole_um
    );
    assert_eq!(o.growth, 1.2);
    let spec: MeshSpec = serde_json::from_str(r#"{"size_um": 5.0, "order": 2}"#).unwrap();
    let o = spec.resolve(R).unwrap();
    assert_eq!(
        (o.size_at_pole_um, o.size_far_um, o.growth),
        (5.0, 5.0, 1.0)
    );
    let m = oocyte(R, H, Section::Half, &o).unwrap();
    m.validate().unwrap();
    // Unknown keys are rejected by serde, naming the key.
    let spec: MeshSpec = serde_json::from_str(
        r#"{"preset": "fast", "refine_radius_um": 4.0, "refine_growth": 1.05}"#,
    )
    .unwrap();
    let o = spec.resolve(R).unwrap();
    assert_eq!((o.refine_radius_um, o.refine_growth), (4.0, 1.05));
    assert_eq!(MeshPreset::Fast.options().refine_radius_um, 0.0);
    for bad in [r#"{"refine_growth": 0.9}"#, r#"{"refine_radius_um": -1.0}"#] {
        let e = serde_json::from_str::<MeshSpec>(bad)
            .unwrap()
            .resolve(R)
            .unwrap_err()
            .to_string();
        assert!(e.contains("refine_"), "{e}");
    }
    let err = serde_json::from_str::<MeshSpec>(r#"{"presett": "fast"}"#).unwrap_err();
    assert!(err.to_string().contains("presett"));
}

#[test]
fn user_visible_errors() {
    let o = MeshOptions::default();
    let e = oocyte(75.0, 80.0, Section::Half, &o).unwrap_err();
    assert_eq!(
        e.to_string(),
        "zona thickness 80 um must be smaller than the radius 75 um (leave room for the cytoplasm)"
    );
    let e = oocyte(f64::NAN, 15.0, Section::Half, &o).unwrap_err();
    assert_eq!(
        e.to_string(),
        "`radius_um` must be a finite number, got NaN"
    );
    let e = sphere(-1.0, Section::Half, &o).unwrap_err();
    assert_eq!(
        e.to_string(),
        "`radius_um` = -1 is out of range: must be > 0"
    );
    let bad = MeshOptions {
        size_at_pole_um: 0.0,
        ..o
    };
    let e = sphere(R, Section::Half, &bad).unwrap_err();
    assert_eq!(
        e.to_string(),
        "`size_at_pole_um` = 0 is out of range: must be > 0"
    );
    let bad = MeshOptions {
        size_far_um: 0.5,
        ..o
    };
    let e = sphere(R, Section::Half, &bad).unwrap_err();
    assert_eq!(
        e.to_string(),
        "`size_far_um` = 0.5 is out of range: must be >= size_at_pole_um = 1"
    );
    let bad = MeshOptions { order: 3, ..o };
    let e = sphere(R, Section::Half, &bad).unwrap_err();
    assert_eq!(
        e.to_string(),
        "mesh order 3 is not supported: order = 2 (9-node quadrilaterals) or 1 (each read as four bilinear quadrilaterals)"
    );
    let e = MeshPreset::from_name("fine").unwrap_err();
    assert_eq!(
        e.to_string(),
        "unknown mesh preset `fine`: use \"fast\", \"balanced\" or \"reference\""
    );
    // a name with a line break stays one line in the message
    let e = MeshPreset::from_name("bala\nced").unwrap_err();
    assert_eq!(
        e.to_string(),
        "unknown mesh preset `bala\\nced`: use \"fast\", \"balanced\" or \"reference\""
    );
    let e = MeshSpec {
        preset: Some("coarse".into()),
        ..MeshSpec::default()
    }
    .resolve(R)
    .unwrap_err();
    assert!(matches!(e, GeomError::UnknownPreset { .. }));
    for bad in [0.0, -0.1, 1.5, f64::NAN] {
        let e = MeshSpec {
            tip_size_fraction: Some(bad),
            ..MeshSpec::default()
        }
        .resolve(R)
        .unwrap_err();
        assert!(e.to_string().contains("tip_size_fraction"), "{e}");
    }
    let ok = MeshSpec {
        tip_size_fraction: Some(0.2),
        ..MeshSpec::default()
    };
    assert!(ok.resolve(R).is_ok());
    let e = two_layer(R, 1.2, Section::Half, &o).unwrap_err();
    assert_eq!(
        e.to_string(),
        "`core_fraction` = 1.2 is out of range: must be in (0, 1), e.g. 0.8"
    );
    let bad = MeshOptions {
        far_cap_radius_um: 80.0,
        ..o
    };
    let e = sphere(R, Section::Half, &bad).unwrap_err();
    assert_eq!(
        e.to_string(),
        "`far_cap_radius_um` = 80 is out of range: must be < the radius 75 um"
    );
    let m = default_oocyte(Section::Half);
    let e = m.edge_set("rim").unwrap_err();
    assert!(
        e.to_string()
            .starts_with("mesh has no set named `rim` (available: ")
    );
    let e = m.region_index("nucleus").unwrap_err();
    assert_eq!(
        e.to_string(),
        "mesh has no region named `nucleus` (available: zona, cytoplasm)"
    );
}

#[test]
fn validate_rejects_inverted_and_inconsistent_meshes() {
    let m = default_oocyte(Section::Quarter);
    let mut bad = m.clone();
    let el = &mut bad.elements[0];
    el.swap(1, 3);
    el.swap(4, 7);
    el.swap(5, 6);
    let e = bad.validate().unwrap_err().to_string();
    assert!(e.starts_with("invalid mesh: element 0 has Jacobian"), "{e}");
    let mut bad = m.clone();
    bad.elements[3][2] = bad.nodes.len();
    assert!(
        bad.validate()
            .unwrap_err()
            .to_string()
            .contains("refers to node")
    );
    let mut bad = m.clone();
    if let Some(set) = bad.edge_sets.get_mut("outer") {
        set.swap(0, 1);
    }
    assert!(
        bad.validate()
            .unwrap_err()
            .to_string()
            .contains("edge set `outer`")
    );
}

#[test]
fn serde_round_trip() {
    let m = oocyte(R, H, Section::Quarter, &MeshPreset::Fast.options()).unwrap();
    let s = serde_json::to_string(&m).unwrap();
    let back: Mesh = serde_json::from_str(&s).unwrap();
    assert_eq!(back.elements, m.elements);
    assert_eq!(back.edge_sets, m.edge_sets);
    assert_eq!(back.node_sets, m.node_sets);
    assert_eq!(back.regions, m.regions);
    for (a, b) in back.nodes.iter().zip(&m.nodes) {
        assert_relative_eq!(a[0], b[0], epsilon = 1e-12);
        assert_relative_eq!(a[1], b[1], epsilon = 1e-12);
    }
}

/// A mesh too large for one machine is refused from its sizes, before anything is
/// allocated: 5 nm elements on the default oocyte would be about 5e8 nodes (tens of GB).
/// The limit is on nodes, so a mesh just under it still builds in the same code path.
#[test]
fn a_mesh_too_large_is_refused_before_it_is_built() {
    use oocyte_geom::{MAX_NODES, MeshOptions, Section, oocyte};
    let e = oocyte(75.0, 15.0, Section::Half, &MeshOptions::uniform(0.005)).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("size_at_pole_um") && msg.contains("nodes"),
        "{msg}"
    );
    assert!(msg.contains(&MAX_NODES.to_string()), "{msg}");
    // a uniform 0.5 um mesh (about 60 000 nodes) is below the limit and builds
    let m = oocyte(75.0, 15.0, Section::Half, &MeshOptions::uniform(0.5)).unwrap();
    assert!(m.nodes.len() > 10_000 && m.nodes.len() < MAX_NODES);
}
