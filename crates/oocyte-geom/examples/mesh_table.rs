//! Element counts and quality of oocyte meshes (default oocyte R = 75 um, zona 15 um, half
//! section) for presets and `[mesh]`-style overrides.
//!
//! ```text
//! cargo run --release -p oocyte-geom --example mesh_table -- \
//!     preset=fast preset=balanced "preset=balanced,refine_radius_um=6,size_at_pole_um=0.3"
//! ```
//!
//! Each argument is one mesh: comma-separated `key=value` pairs with the keys of the scene
//! file's `[mesh]` table (`preset`, `size_um`, `size_at_pole_um`, `size_far_um`, `growth`,
//! `zona_layers`, `refine_radius_um`, `refine_growth`). Without arguments: the three presets.
//! Prints one markdown row per mesh: elements, nodes, dofs, min scaled Jacobian, max aspect.

use oocyte_geom::{MeshSpec, Section, oocyte};

fn parse(arg: &str) -> Result<MeshSpec, String> {
    let mut spec = MeshSpec::default();
    for pair in arg.split(',').filter(|p| !p.is_empty()) {
        let (k, v) = pair
            .split_once('=')
            .ok_or_else(|| format!("`{pair}`: expected key=value"))?;
        let num = || {
            v.parse::<f64>()
                .map_err(|e| format!("`{k}` = `{v}`: not a number ({e})"))
        };
        match k {
            "preset" => spec.preset = Some(v.to_string()),
            "size_um" => spec.size_um = Some(num()?),
            "size_at_pole_um" => spec.size_at_pole_um = Some(num()?),
            "size_far_um" => spec.size_far_um = Some(num()?),
            "growth" => spec.growth = Some(num()?),
            "refine_radius_um" => spec.refine_radius_um = Some(num()?),
            "refine_growth" => spec.refine_growth = Some(num()?),
            "zona_layers" => {
                spec.zona_layers = Some(
                    v.parse()
                        .map_err(|e| format!("`zona_layers` = `{v}`: {e}"))?,
                )
            }
            _ => return Err(format!("unknown key `{k}`")),
        }
    }
    Ok(spec)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    if args.is_empty() {
        args = ["fast", "balanced", "reference"]
            .iter()
            .map(|p| format!("preset={p}"))
            .collect();
    }
    println!("| mesh | elements | nodes | dofs | min scaled Jacobian | max aspect |");
    println!("|---|---|---|---|---|---|");
    for a in &args {
        let options = parse(a)?.resolve(75.0)?;
        let q = oocyte(75.0, 15.0, Section::Half, &options)?.quality();
        println!(
            "| {a} | {} | {} | {} | {:.3} | {:.2} |",
            q.n_elements, q.n_nodes, q.n_dofs, q.min_scaled_jacobian, q.max_aspect_ratio
        );
    }
    Ok(())
}
