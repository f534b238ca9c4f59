//! Parameter spaces over any scene (`calib::dataset::apply_space`): the oocyte's names as
//! before, scene keys given by a space's `sets` (regions, network indices, ties), the errors,
//! and a dataset forward run on a one-body sphere whose force scales with its moduli.

use calib::Scene;
use calib::dataset::{Template, apply, apply_space, check_templates, forward};
use calib::scene::IndenterSpec;
use calib::surrogate::{OutputRequest, ParameterPoint, ParameterSpace};
use calib::tnt_constitutive::spec::{KineticsSpec, MaterialSpec, NetworkSpec, VolumetricSpec};

/// A one-body elastic sphere (R = 50 um) pressed 2 um by a flat plate, coarse mesh.
const SPHERE: &str = r#"
[geometry]
kind = "sphere"
radius_um = 50.0

[mesh]
preset = "fast"

[[material]]
region = "body"
volumetric = { kind = "compressible", bulk_kpa = 10.0 }
networks = [
  { kind = "static", shear_kpa = 1.0 },
  { kind = "dynamic", shear_kpa = 0.3, rate_per_s = 1.0 },
  { kind = "dynamic", shear_kpa = 0.2, rate_per_s = 0.1, kinetics = { law = "bell", force_scale = 0.5 } },
]

[indenter]
kind = "flat"

[support]
kind = "symmetry"

[protocol]
depth_um = 2.0
rate_um_per_s = 1.0
hold_s = 0.0
sample_dt_s = 0.5
"#;

fn sphere() -> Scene {
    Scene::from_toml_str(SPHERE, "sphere.toml".as_ref()).unwrap()
}

fn space(toml: &str) -> ParameterSpace {
    ParameterSpace::from_toml_str(toml).unwrap()
}

fn body(s: &Scene) -> &MaterialSpec {
    s.materials
        .iter()
        .find(|m| m.region.as_deref() == Some("body"))
        .unwrap()
}

/// The oocyte's names go where they always went, with or without a space.
#[test]
fn oocyte_names_unchanged() {
    let scene = Scene::default_oocyte(IndenterSpec::Flat);
    let space = ParameterSpace::oocyte_default();
    let point = space.point(3, &[1.1, 0.4, 0.2, 30.0, 0.05, 2.0]).unwrap();
    let a = apply(&scene, &point).unwrap();
    let b = apply_space(&scene, &point, &space).unwrap();
    assert_eq!(a, b);
    let zona = a
        .materials
        .iter()
        .find(|m| m.region.as_deref() == Some("zona"))
        .unwrap();
    assert_eq!(zona.networks[0], NetworkSpec::Static { shear_kpa: 1.1 });
    assert!(matches!(
        zona.networks[1],
        NetworkSpec::Dynamic { shear_kpa, rate_per_s, .. } if shear_kpa == 0.4 && rate_per_s == 0.2
    ));
    assert!(matches!(
        zona.volumetric,
        VolumetricSpec::Compressible { bulk_kpa, .. } if bulk_kpa == 30.0
    ));
}

/// `sets`: keys by network kind and index, ties by factor, Bell's force scale, bulk.
#[test]
fn scene_keys_indices_and_ties() {
    let sp = space(
        r#"
        [[parameters]]
        name = "G"
        low = 0.1
        high = 10.0
        sets = [{ region = "body", key = "static.shear_kpa" },
                { region = "body", key = "bulk_kpa", factor = 10.0 }]
        [[parameters]]
        name = "k2"
        low = 0.01
        high = 10.0
        sets = [{ region = "body", key = "dynamic[1].rate_per_s" },
                { region = "body", key = "dynamic.rate_per_s", factor = 0.5 }]
        [[parameters]]
        name = "s"
        low = 0.1
        high = 2.0
        scale = "linear"
        sets = [{ region = "body", key = "dynamic[1].force_scale" }]
        "#,
    );
    let p = sp.point(0, &[2.0, 0.8, 1.5]).unwrap();
    let s = apply_space(&sphere(), &p, &sp).unwrap();
    let m = body(&s);
    assert_eq!(m.networks[0], NetworkSpec::Static { shear_kpa: 2.0 });
    assert!(matches!(
        m.volumetric,
        VolumetricSpec::Compressible { bulk_kpa, .. } if bulk_kpa == 20.0
    ));
    // the first dynamic network: rate 0.5 x 0.8, modulus untouched
    assert_eq!(
        m.networks[1],
        NetworkSpec::Dynamic {
            shear_kpa: 0.3,
            rate_per_s: 0.4,
            kinetics: None
        }
    );
    assert_eq!(
        m.networks[2],
        NetworkSpec::Dynamic {
            shear_kpa: 0.2,
            rate_per_s: 0.8,
            kinetics: Some(KineticsSpec::Bell { force_scale: 1.5 })
        }
    );
}

/// Every wrong target says which parameter and what the scene lacks.
#[test]
fn wrong_targets_are_refused_with_the_reason() {
    let case = |sets: &str| {
        let sp = space(&format!(
            "[[parameters]]\nname = \"x\"\nlow = 0.1\nhigh = 1.0\nsets = [{sets}]\n"
        ));
        let p = sp.point(0, &[0.5]).unwrap();
        apply_space(&sphere(), &p, &sp).unwrap_err()
    };
    let e = case(r#"{ region = "zona", key = "static.shear_kpa" }"#);
    assert!(e.contains("`x`") && e.contains("no region \"zona\""), "{e}");
    for key in [
        "shear_kpa",
        "dynamic[a].rate_per_s",
        "dynamic[1.rate_per_s",
        "static.rate_per_s",
    ] {
        let e = case(&format!(r#"{{ region = "body", key = "{key}" }}"#));
        assert!(
            e.contains(key) && e.contains("dynamic[1].rate_per_s"),
            "{e}"
        );
    }
    let e = case(r#"{ region = "body", key = "dynamic[2].shear_kpa" }"#);
    assert!(e.contains("no dynamic network number 3"), "{e}");
    let e = case(r#"{ region = "body", key = "static[1].shear_kpa" }"#);
    assert!(e.contains("no static network number 2"), "{e}");
    let e = case(r#"{ region = "body", key = "dynamic.force_scale" }"#);
    assert!(e.contains("Bell kinetics"), "{e}");
    // a name without sets must be one of the oocyte's
    let sp = space("[[parameters]]\nname = \"G\"\nlow = 0.1\nhigh = 1.0\n");
    let e = apply_space(&sphere(), &sp.point(0, &[0.5]).unwrap(), &sp).unwrap_err();
    assert!(
        e.contains("unknown parameter `G`") && e.contains("sets"),
        "{e}"
    );
    // a factor must be finite and positive, a region and a key given
    for bad in [
        r#"{ region = "body", key = "bulk_kpa", factor = 0.0 }"#,
        r#"{ region = "", key = "bulk_kpa" }"#,
    ] {
        let text = format!("[[parameters]]\nname = \"x\"\nlow = 0.1\nhigh = 1.0\nsets = [{bad}]\n");
        let e = ParameterSpace::from_toml_str(&text)
            .unwrap_err()
            .to_string();
        assert!(e.contains("`x`") && e.contains("factor > 0"), "{e}");
    }
}

/// The dataset forward model on a one-body sphere: with `kappa` tied to `G` (K = 10 G) and
/// the networks' moduli scaled too, a hyperelastic body under a prescribed travel gives a
/// force proportional to the moduli: doubling `G` doubles every sample.
#[test]
fn sphere_dataset_forward_scales_with_the_modulus() {
    let mut scene = sphere();
    // elastic: the dynamic networks removed
    scene.materials[0].networks.truncate(1);
    let template = Template {
        name: "sphere".into(),
        scene,
    };
    let sp = space(
        r#"
        [[parameters]]
        name = "G"
        low = 0.1
        high = 10.0
        unit = "kPa"
        sets = [{ region = "body", key = "static.shear_kpa" },
                { region = "body", key = "bulk_kpa", factor = 10.0 }]
        "#,
    );
    let outputs = OutputRequest::default();
    check_templates(std::slice::from_ref(&template), &outputs, &sp).unwrap();
    let run = |g: f64| {
        let point: ParameterPoint = sp.point(0, &[g]).unwrap();
        forward(std::slice::from_ref(&template), &outputs, &sp, &point).unwrap()
    };
    let (a, b) = (run(1.0), run(2.0));
    let (fa, fb) = (
        &a.histories["sphere"].force_nn,
        &b.histories["sphere"].force_nn,
    );
    assert_eq!(fa.len(), 5);
    let peak = fa.iter().fold(0.0f64, |m, f| m.max(f.abs()));
    assert!(peak > 1.0, "peak {peak} nN");
    for (x, y) in fa.iter().zip(fb) {
        assert!((y - 2.0 * x).abs() <= 1e-6 * peak, "{x} {y}");
    }
}
