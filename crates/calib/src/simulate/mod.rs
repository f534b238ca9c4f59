//! A scene, simulated: mesh, materials, supports, indenter contact, protocol, outputs.
//!
//! `simulate(&scene)` builds only what the scene declares: the mesh of its geometry (a half
//! cross-section, or the upper quarter with a symmetry support), one material per region,
//! the support (clamped pipette cap, a rigid plate in contact, or the symmetry plane), the
//! rigid indenter with exact contact, and the ramp-and-hold protocol; contours only at the
//! times asked, VTK only when asked.
//!
//! Stages, one module each: `mesh` (geometry and mesh options), `materials` (one per
//! region), `contact` (supports, indenter and plate obstacles, enforcement), `run` (the
//! schedule of times, what is recorded, ramp and hold with their step options), `post`
//! (contact diagnostics, force history, contours) and `result` (the output files).
//!
//! Outputs ([`SimulationResult::write`]): `force.csv` (`time_s,depth_um,force_nN`, a row at
//! t = 0 and every `sample_dt_s`), `summary.json`, `contour_<outer|interface>_t<time>.csv`
//! (`r_um,z_um`, from the top pole along the surface) and `fields_t<time>.vtu`.

mod contact;
mod materials;
mod mesh;
mod post;
mod result;
mod run;

use std::time::Instant;

use axifem::{History, MeshExt, Parallelism, Simulation, SolverOptions};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::scene::{ContactMethod, Scene};
use materials::Materials;
use run::Schedule;

/// Options of a simulation that are not part of the scene.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SimulationOptions {
    /// Element-loop parallelism (default serial: run one simulation per core).
    pub parallelism: Parallelism,
}

/// One sample of the force history.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ForceSample {
    /// Time from first contact, s.
    pub time_s: f64,
    /// Indenter travel beyond first contact, um.
    pub depth_um: f64,
    /// Indentation force, nN (positive when the indenter pushes).
    pub force_nn: f64,
}

/// A deformed surface at one time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Contour {
    /// `outer` or `interface`.
    pub name: String,
    /// Time, s.
    pub time_s: f64,
    /// Deformed (r, z), um, ordered from the top pole along the surface.
    pub points: Vec<[f64; 2]>,
}

/// What `summary.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Nodal dofs (2 per node).
    pub dofs: usize,
    /// Unconstrained dofs at the last step.
    pub free_dofs: usize,
    /// Elements.
    pub elements: usize,
    /// Converged time steps.
    pub steps: usize,
    /// Newton iterations in all.
    pub newton_iterations: usize,
    /// Step cut-backs.
    pub cutbacks: usize,
    /// Contact active-set passes (repeated solves).
    pub active_set_passes: usize,
    /// Multiplier (Uzawa) updates of incompressible regions.
    pub uzawa_updates: usize,
    /// Global assemblies (residual-only and with tangent).
    #[serde(default)]
    pub assemblies: usize,
    /// The assemblies that built a tangent, and why (the solver's account).
    #[serde(default)]
    pub tangents: axifem::TangentAccount,
    /// Numeric factorizations of the tangent (fewer than Newton iterations when the last
    /// factorization is reused).
    #[serde(default)]
    pub factorizations: usize,
    /// Internal variables stored (f64, all quadrature points).
    pub internal_variables: usize,
    /// Stored pressure unknowns.
    pub pressure_unknowns: usize,
    /// Wall time of the whole simulation (mesh to outputs), s.
    pub wall_seconds: f64,
    /// Time in assembly, s.
    pub assembly_seconds: f64,
    /// The part of `assembly_seconds` in the assemblies with a tangent, s.
    #[serde(default)]
    pub tangent_assembly_seconds: f64,
    /// Time in factorizations, s.
    pub factorization_seconds: f64,
    /// Time in the triangular solves (one per Newton iteration), s.
    #[serde(default)]
    pub solve_seconds: f64,
    /// Time in material updates (summed over threads), s.
    pub material_seconds: f64,
    /// Peak resident memory of the process, bytes, where known (Linux).
    pub peak_memory_bytes: Option<u64>,
    /// Contact method.
    pub contact: ContactMethod,
    /// Penalty stiffness `eps` of the `penalty` and `augmented` methods, kPa/um
    /// (`solver.penalty_factor x G_max / h`; absent for `lagrange`).
    #[serde(default)]
    pub penalty_stiffness_kpa_per_um: Option<f64>,
    /// Multiplier (Uzawa) updates of the `augmented` contact method (0 for the others).
    #[serde(default)]
    pub contact_updates: usize,
    /// Largest |gap| at a node in contact over the samples, um (Lagrange: round-off; penalty
    /// and augmented: their penetration).
    pub max_active_gap_um: f64,
    /// Largest penetration of any surface node into an obstacle over the samples, um
    /// (Lagrange: round-off, or an inactive node below the gap tolerance).
    pub max_penetration_um: f64,
    /// Largest penetration of the indenter into the surface between its nodes over the
    /// samples, um ([`axifem::contact::ContactRecord::max_edge_penetration`]).
    #[serde(default)]
    pub max_edge_penetration_um: f64,
    /// Smallest contact multiplier over the samples, nN (>= 0).
    pub min_multiplier_nn: f64,
    /// Largest |contact force - support reaction| / |force| over the samples.
    pub max_equilibrium_error: f64,
    /// Element order of the mesh (`[mesh] order`: 2, Q9, or 1, bilinear sub-elements).
    #[serde(default = "default_order")]
    pub element_order: u8,
    /// Elements with a node closer than this to the axis (um) were bilinear (`[mesh]
    /// linear_axis_radius_um`, or the fallback below); absent: none.
    #[serde(default)]
    pub linear_axis_radius_um: Option<f64>,
    /// Why the run was repeated with linear elements at the axis (the first run's error),
    /// when the scene did not set `linear_axis_radius_um` and a Q9 run under a sphere failed
    /// deep ([`Error::DeepSphere`]); the other statistics are the repeated run's.
    #[serde(default)]
    pub fallback: Option<String>,
    /// The output files [`SimulationResult::write`] writes beside `summary.json`: the
    /// complete set of this run ([`SimulationResult::file_names`]).
    #[serde(default)]
    pub files: Vec<String>,
}

fn default_order() -> u8 {
    2
}

/// The result of [`simulate`].
#[derive(Debug, Clone, PartialEq)]
pub struct SimulationResult {
    /// Force history, one row per sample from t = 0.
    pub force: Vec<ForceSample>,
    /// Contours at the requested times.
    pub contours: Vec<Contour>,
    /// Statistics.
    pub summary: Summary,
    /// The mesh and the final nodal displacements (u_r, u_z interleaved), for VTK.
    fields: Option<(oocyte_geom::Mesh, Vec<f64>, f64)>,
}

/// Simulates a validated scene.
///
/// A sphere indenter pressed deeper than about 1.7 radii into a soft, nearly incompressible
/// layer collapses the Q9 surface element at the axis ([`Error::DeepSphere`]). When the scene
/// sets neither `[mesh] linear_axis_radius_um` nor `order = 1`, such a failed run is repeated once with the
/// elements within one indenter radius of the axis read as bilinear sub-elements, which do
/// not collapse; [`Summary::fallback`] then says so (measured on the failing corners of the
/// default space: within 0.1 % of a converged linear reference; docs/verification.md, "Element
/// order"). Runs that converge are never repeated.
///
/// # Examples
///
/// The default oocyte under a flat indenter, on the `fast` mesh, pressed 2 um at 1 um/s and
/// held 1 s (a few hundred milliseconds with the optimised test profile):
///
/// ```
/// use calib::scene::{IndenterSpec, ProtocolSpec, Scene};
/// use calib::{SimulationOptions, simulate};
///
/// let mut scene = Scene::default_oocyte(IndenterSpec::Flat);
/// scene.mesh.preset = Some("fast".into());
/// scene.protocol = ProtocolSpec {
///     depth_um: 2.0,
///     rate_um_per_s: 1.0,
///     hold_s: 1.0,
///     sample_dt_s: 0.5,
/// };
/// let result = simulate(&scene, &SimulationOptions::default())?;
///
/// // A sample at t = 0 and every 0.5 s to the end of the 2 s ramp and 1 s hold.
/// assert_eq!(result.force.len(), scene.protocol.sample_count());
/// assert_eq!(result.force.len(), 7);
/// // No force at first contact; it rises through the ramp, and the depth follows the ramp.
/// assert_eq!(result.force[0].force_nn, 0.0);
/// for w in result.force[..=4].windows(2) {
///     assert!(w[1].force_nn > w[0].force_nn);
/// }
/// assert!((result.force[4].depth_um - 2.0).abs() < 1e-9);
/// // The hold relaxes the viscous networks: the force falls after the ramp.
/// assert!(result.force[6].force_nn < result.force[4].force_nn);
/// # Ok::<(), calib::Error>(())
/// ```
pub fn simulate(scene: &Scene, options: &SimulationOptions) -> Result<SimulationResult> {
    let wall = Instant::now();
    let linear_axis = scene.mesh.linear_axis_radius_um;
    match simulate_once(scene, options, linear_axis, wall) {
        // (an all-bilinear mesh, `order = 1`, has nothing to repeat)
        Err(first @ Error::DeepSphere { radius_um, .. })
            if linear_axis.is_none() && scene.mesh.order != Some(1) =>
        {
            match simulate_once(scene, options, Some(radius_um), wall) {
                Ok(mut run) => {
                    run.summary.fallback = Some(first.to_string());
                    Ok(run)
                }
                Err(retry) => Err(Error::FallbackFailed {
                    first: Box::new(first),
                    retry: Box::new(retry),
                    radius_um,
                }),
            }
        }
        other => other,
    }
}

/// One run of [`simulate`], with elements closer than `linear_axis` (um) to the axis read as
/// bilinear: the stages mesh, materials, supports and contact, run, post-processing.
fn simulate_once(
    scene: &Scene,
    options: &SimulationOptions,
    linear_axis: Option<f64>,
    wall: Instant,
) -> Result<SimulationResult> {
    scene.validate()?;
    let (mesh_options, geom_mesh) = mesh::build(scene)?;
    let materials = Materials::build(scene, &geom_mesh.regions)?;
    let (conditions, support_set) = contact::support(scene);
    let mesh: axifem::Mesh = geom_mesh.clone();
    let outer = mesh.ordered_edge_nodes("outer")?;
    let mut solver_options = SolverOptions {
        parallelism: options.parallelism,
        ..SolverOptions::default()
    };
    if let Some(tol) = scene.solver.newton_tolerance {
        solver_options.newton.relative_tolerance = tol;
    }
    // [mesh] order: the generated (or read) 9-node mesh, read as Q9 or as bilinear sub-elements
    solver_options.formulation.order = mesh::element_order(&mesh_options)?;
    solver_options.formulation.linear_axis_radius = linear_axis.filter(|&r| r > 0.0);
    let mut sim = Simulation::try_new(mesh, &materials.refs(), &conditions, solver_options)?;
    // [indenter] + [protocol]
    let p = &scene.protocol;
    let travel = History::try_new(&[(0.0, 0.0), (p.ramp_s(), p.depth_um)])?;
    let nodes = sim.mesh().nodes.clone();
    let (mut contact, stiffness) = contact::build(
        scene,
        &nodes,
        outer,
        travel.clone(),
        materials.max_shear_kpa,
    )?;
    let schedule = Schedule::new(scene);
    let outputs = run::outputs(scene, &sim, &schedule, support_set);
    let run = run::run(
        scene,
        &mut sim,
        &mut contact,
        &outputs,
        (solver_options.steps, materials.fastest_rate),
        &travel,
    )?;
    let diagnostics = post::contact_diagnostics(scene, &contact)?;
    let (force, max_equilibrium_error) = post::force_history(scene, &run, &schedule, &travel);
    let contours = post::contours(&run);
    let st = &run.stats;
    let summary = Summary {
        dofs: st.dofs,
        free_dofs: st.free_dofs,
        elements: st.elements,
        steps: st.steps,
        newton_iterations: st.newton_iterations,
        cutbacks: st.cutbacks,
        active_set_passes: st.active_set_passes,
        uzawa_updates: st.uzawa_updates,
        assemblies: st.assemblies,
        tangents: st.tangents,
        factorizations: st.factorizations,
        internal_variables: st.internal_variables,
        pressure_unknowns: st.pressure_unknowns,
        wall_seconds: wall.elapsed().as_secs_f64(),
        assembly_seconds: st.assembly_seconds,
        tangent_assembly_seconds: st.tangent_assembly_seconds,
        factorization_seconds: st.factorization_seconds,
        solve_seconds: st.solve_seconds,
        material_seconds: st.material_seconds,
        peak_memory_bytes: result::peak_memory_bytes(),
        contact: scene.solver.contact,
        penalty_stiffness_kpa_per_um: stiffness,
        contact_updates: contact.multiplier_updates(),
        max_active_gap_um: diagnostics.max_active_gap_um,
        max_penetration_um: diagnostics.max_penetration_um,
        max_edge_penetration_um: diagnostics.max_edge_penetration_um,
        min_multiplier_nn: diagnostics.min_multiplier_nn,
        max_equilibrium_error,
        element_order: mesh_options.order,
        linear_axis_radius_um: solver_options.formulation.linear_axis_radius,
        fallback: None,
        files: Vec::new(),
    };
    let fields = scene
        .output
        .vtk
        .then(|| (geom_mesh, sim.displacement().to_vec(), sim.time()));
    let mut result = SimulationResult {
        force,
        contours,
        summary,
        fields,
    };
    result.summary.files = result.file_names();
    Ok(result)
}

/// The overrun limit a run is checked against ([`axifem::contact::EDGE_OVERRUN_RADII`]).
pub use axifem::contact::EDGE_OVERRUN_RADII;
pub use run::{DEEP_SPHERE_RADII, INTERPOLATED_DT_MAX_S};
