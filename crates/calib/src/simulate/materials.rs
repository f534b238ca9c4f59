//! Stage 2, the materials: one `[[material]]` per region of the mesh.

use std::sync::Arc;

use axifem::Constitutive;
use tnt_constitutive::Network;

use crate::error::Result;
use crate::scene::Scene;

/// The regions' materials, with what the later stages need of them.
pub(super) struct Materials {
    /// (region, material), in the mesh's region order.
    pub by_region: Vec<(String, Arc<dyn Constitutive>)>,
    /// The fastest force-free detachment rate (1/s) of any dynamic network, for the ramp's
    /// step cap (0 without one).
    pub fastest_rate: f64,
    /// The largest initial shear modulus (kPa), for the penalty stiffness.
    pub max_shear_kpa: f64,
}

impl Materials {
    /// The materials of `regions` (a region without a material is refused by the scene).
    pub(super) fn build(scene: &Scene, regions: &[String]) -> Result<Self> {
        let mut by_region: Vec<(String, Arc<dyn Constitutive>)> = Vec::new();
        let mut fastest_rate = 0.0f64;
        for region in regions {
            let material = scene
                .material(region)?
                .with_network_update(scene.solver.network_update.unwrap_or_default().into());
            for network in material.networks() {
                if let Network::Dynamic { kinetics, .. } = network {
                    fastest_rate = fastest_rate.max(kinetics.base_rate());
                }
            }
            by_region.push((region.clone(), Arc::new(material)));
        }
        let max_shear_kpa = by_region
            .iter()
            .map(|(_, m)| m.initial_shear_modulus())
            .fold(0.0f64, f64::max);
        Ok(Materials {
            by_region,
            fastest_rate,
            max_shear_kpa,
        })
    }

    /// The (region, material) pairs as `Simulation::try_new` takes them.
    pub(super) fn refs(&self) -> Vec<(&str, Arc<dyn Constitutive>)> {
        self.by_region
            .iter()
            .map(|(n, m)| (n.as_str(), m.clone()))
            .collect()
    }
}
