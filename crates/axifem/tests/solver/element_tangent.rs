//! Element tangent = Jacobian of the element residual (central finite differences), for
//! displacement, mixed and augmented-Lagrangian elements, elastic and viscoelastic (TNT
//! dynamic network, dt > 0) laws, on a distorted element touching the axis, for both element
//! orders.

use axifem::ElementOrder;
use axifem::element::{ElementGeometry, ElementInput, ElementOutput, NDOF, Volumetric, evaluate};
use axifem::material::Constitutive;
use tnt_constitutive::{Kinetics, Material, Network, Volumetric as Vol};

fn element_nodes() -> [[f64; 2]; 9] {
    let mut x = [
        [0.0, 0.0],
        [1.0, 0.1],
        [1.1, 1.2],
        [0.0, 1.0],
        [0.5, 0.0],
        [1.08, 0.62],
        [0.55, 1.13],
        [0.0, 0.5],
        [0.52, 0.57],
    ];
    x[8][0] += 0.03;
    x
}

fn check(material: &dyn Constitutive, volumetric: Volumetric, dt: f64, order: ElementOrder) -> f64 {
    let mut u = [0.0; NDOF];
    for (i, v) in u.iter_mut().enumerate() {
        *v = 0.04 * ((i as f64) * 1.37).sin();
    }
    check_order(&element_nodes(), u, material, volumetric, dt, order)
}

fn check_at(
    nodes: &[[f64; 2]; 9],
    u: [f64; NDOF],
    material: &dyn Constitutive,
    volumetric: Volumetric,
    dt: f64,
) -> f64 {
    check_order(nodes, u, material, volumetric, dt, ElementOrder::Quadratic)
}

fn check_order(
    nodes: &[[f64; 2]; 9],
    mut u: [f64; NDOF],
    material: &dyn Constitutive,
    volumetric: Volumetric,
    dt: f64,
    order: ElementOrder,
) -> f64 {
    let g = ElementGeometry::with_order(nodes, order).unwrap();
    let nq = g.qp.len();
    for a in [0, 3, 7] {
        u[2 * a] = 0.0; // axis nodes
    }
    let u_n: [f64; NDOF] = std::array::from_fn(|i| 0.5 * u[i]);
    let ns = material.state_len();
    let mut state_n = vec![0.0; nq * ns];
    for k in 0..nq {
        material.init_state(&mut state_n[k * ns..(k + 1) * ns]);
    }
    // the solver's path: the material's per-step cache, prepared once from u_n
    let nc = material.step_cache_len();
    let mut cache = vec![f64::NAN; nq * nc];
    for (k, q) in g.qp.iter().enumerate() {
        let f_n = axifem::element::deformation_gradient(q, &u_n);
        material
            .prepare_step(
                &f_n,
                dt,
                &state_n[k * ns..(k + 1) * ns],
                &mut cache[k * nc..(k + 1) * nc],
            )
            .unwrap();
    }
    let mut st = state_n.clone();
    let eval_with =
        |u: &[f64; NDOF], st: &mut [f64], out: &mut ElementOutput, tangent: bool, cached: bool| {
            let input = ElementInput {
                geometry: &g,
                material,
                volumetric,
                u,
                u_n: &u_n,
                dt,
                state_n: &state_n,
                step_cache: cached.then_some(&cache[..]),
                // the finite-difference residuals as trial evaluations (no state kept)
                write_state: tangent,
                tangent,
                time_material: false,
            };
            evaluate(&input, st, out).unwrap();
        };
    let eval = |u: &[f64; NDOF], st: &mut [f64], out: &mut ElementOutput, tangent: bool| {
        eval_with(u, st, out, tangent, true)
    };
    let mut out = ElementOutput::default();
    eval(&u, &mut st, &mut out, true);
    let k = out.matrix;
    // a law with a symmetric tangent gives a symmetric element tangent (one triangle
    // integrated and mirrored, plus the volumetric part G^T V G)
    if material.has_symmetric_tangent() {
        assert!((k - k.transpose()).amax() <= 1e-13 * k.amax());
    }
    // mixed: G from the kinematics alone is the tangent evaluation's, to the bit
    if !matches!(volumetric, Volumetric::Displacement) {
        assert_eq!(
            axifem::element::pressure_coupling(&g, &u),
            out.pressure_coupling
        );
    }
    // with and without the cache: the same residual, tangent and new state to round-off
    let mut plain = ElementOutput::default();
    let mut st_plain = state_n.clone();
    eval_with(&u, &mut st_plain, &mut plain, true, false);
    let rs = plain.residual.amax();
    assert!((plain.residual - out.residual).amax() <= 1e-13 * rs);
    assert!((plain.matrix - k).amax() <= 1e-13 * k.amax());
    for (a, b) in st.iter().zip(&st_plain) {
        assert!((a - b).abs() <= 1e-14 * b.abs().max(1.0));
    }
    let h = 1e-6;
    let mut worst: f64 = 0.0;
    let scale = k.amax();
    for j in 0..NDOF {
        let (mut up, mut um) = (u, u);
        up[j] += h;
        um[j] -= h;
        let (mut op, mut om) = (ElementOutput::default(), ElementOutput::default());
        eval(&up, &mut st, &mut op, false);
        eval(&um, &mut st, &mut om, false);
        for i in 0..NDOF {
            let fd = (op.residual[i] - om.residual[i]) / (2.0 * h);
            worst = worst.max((fd - k[(i, j)]).abs() / scale);
        }
    }
    worst
}

#[test]
fn element_tangent_matches_finite_differences() {
    let zona = Material::try_new(
        Vol::quadratic(30.0),
        vec![
            Network::Static { shear_modulus: 1.3 },
            Network::Dynamic {
                shear_modulus: 0.51,
                kinetics: Kinetics::Constant {
                    detachment_rate: 0.112,
                },
            },
        ],
    )
    .unwrap();
    let cytoplasm = Material::try_new(
        Vol::Incompressible,
        vec![Network::Dynamic {
            shear_modulus: 0.1,
            kinetics: Kinetics::Constant {
                detachment_rate: 1.0,
            },
        }],
    )
    .unwrap();
    let zona_static = Material::neo_hookean(1.3, 30.0).unwrap();
    let cases: [(&str, &dyn Constitutive, Volumetric, f64); 6] = [
        (
            "mixed, neo-Hookean (axifem)",
            &axifem::NeoHookean {
                shear_modulus: 1.0,
                bulk_modulus: Some(30.0),
            },
            Volumetric::Mixed,
            0.0,
        ),
        (
            "mixed, neo-Hookean (tnt)",
            &zona_static,
            Volumetric::Mixed,
            0.0,
        ),
        (
            "displacement, zona, dt = 0.5",
            &zona,
            Volumetric::Displacement,
            0.5,
        ),
        ("mixed, zona, dt = 0.5", &zona, Volumetric::Mixed, 0.5),
        (
            "augmented, cytoplasm, dt = 0.3",
            &cytoplasm,
            Volumetric::Augmented {
                penalty: 100.0,
                lambda: [0.2, -0.1, 0.05],
            },
            0.3,
        ),
        (
            "mixed, neo-Hookean",
            &axifem::NeoHookean {
                shear_modulus: 1.0,
                bulk_modulus: Some(1e3),
            },
            Volumetric::Mixed,
            0.0,
        ),
    ];
    for order in [ElementOrder::Quadratic, ElementOrder::Linear] {
        let (mut low, mut high) = (f64::INFINITY, 0.0f64);
        for (name, m, v, dt) in cases {
            let err = check(m, v, dt, order);
            println!("{name}, {order:?}: max |K - FD| / max |K| = {err:.2e}");
            (low, high) = (low.min(err), high.max(err));
            assert!(err < 1e-7, "{name}, {order:?}: {err}");
        }
        let element = match order {
            ElementOrder::Quadratic => "Q9",
            ElementOrder::Linear => "linear",
        };
        println!(
            "| element tangent vs central differences, {element} (six laws: displacement, mixed, augmented; TNT with dt > 0) | max relative error {low:.0e} to {high:.0e} |"
        );
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(24))]
    /// Random distortions of the element and random displacement fields (|u| <= 0.05 of the
    /// element size), mixed zona element with dt > 0: the tangent is the residual's Jacobian.
    #[test]
    fn mixed_tangent_is_the_jacobian_for_random_states(
        shift in proptest::collection::vec(-0.08f64..0.08, 18),
        disp in proptest::collection::vec(-0.05f64..0.05, 18),
    ) {
        let mut x = element_nodes();
        for a in 4..9 {
            x[a][0] += shift[2 * a];
            x[a][1] += shift[2 * a + 1];
        }
        x[1][1] += shift[2];
        x[2][0] += shift[4];
        let mut u: [f64; NDOF] = std::array::from_fn(|i| disp[i]);
        for a in [0, 3, 7] {
            u[2 * a] = 0.0; // axis nodes, as `check_at` sets them
        }
        // a state folded at a node is rejected by `evaluate` (FOLD_RATIO): no tangent to check
        let g = ElementGeometry::new(&x).unwrap();
        proptest::prop_assume!(
            g.min_nodal_jacobian_ratio(&u) > axifem::element::FOLD_RATIO + 0.01
        );
        let zona = Material::try_new(
            Vol::quadratic(30.0),
            vec![Network::Static { shear_modulus: 1.3 }, Network::Dynamic { shear_modulus: 0.51, kinetics: Kinetics::Constant { detachment_rate: 0.5 } }],
        )
        .unwrap();
        let err = check_at(&x, u, &zona, Volumetric::Mixed, 0.2);
        proptest::prop_assert!(err < 1e-6, "{}", err);
    }
}
