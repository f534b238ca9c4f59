//! Scene text shared by the calib integration tests.

/// The default oocyte (R = 75 um, zona 15 um, 20 um pipette) on the fast mesh at
/// `[g_zs, g_zd, k_z, kappa_z, g_c, k_c]` (kPa, 1/s), pressed by `indenter` (the body of an
/// `[indenter]` table) 10 um at 1 um/s, held `hold_s`, sampled every 0.5 s.
pub fn oocyte_scene(p: [f64; 6], indenter: &str, hold_s: f64) -> String {
    let [g_zs, g_zd, k_z, kappa_z, g_c, k_c] = p;
    format!(
        r#"
[geometry]
kind = "oocyte"
radius_um = 75.0
zona_thickness_um = 15.0
[mesh]
preset = "fast"
[[material]]
region = "zona"
volumetric = {{ kind = "compressible", bulk_kpa = {kappa_z:?} }}
networks = [
  {{ kind = "static",  shear_kpa = {g_zs:?} }},
  {{ kind = "dynamic", shear_kpa = {g_zd:?}, rate_per_s = {k_z:?} }},
]
[[material]]
region = "cytoplasm"
volumetric = {{ kind = "incompressible" }}
networks = [ {{ kind = "dynamic", shear_kpa = {g_c:?}, rate_per_s = {k_c:?} }} ]
[indenter]
{indenter}
[support]
kind = "pipette"
inner_radius_um = 20.0
[protocol]
depth_um = 10.0
rate_um_per_s = 1.0
hold_s = {hold_s:?}
sample_dt_s = 0.5
"#
    )
}
