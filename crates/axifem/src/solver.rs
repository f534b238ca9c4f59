//! The simulation: model set-up, assembly, Newton with line search, augmented-Lagrangian
//! incompressibility, and adaptive time stepping over a protocol.

use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;

use crate::bc::{Condition, History, NodalConstraint};
use crate::element::{
    self, ElementGeometry, ElementInput, ElementMatrix, ElementOutput, NDOF, Volumetric,
};
use crate::error::{Error, Result};
use crate::material::Constitutive;
use crate::mesh::Mesh;
use crate::output::{RunOutput, Sample, SolverStats, SurfaceSnapshot};
use crate::shape::{ElementOrder, SIDE_NODES};
use crate::sparse::{Cholesky, Pattern};

/// Serial or rayon-parallel element loop (the sparse solves are single-threaded).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Parallelism {
    /// One thread (use this when running one simulation per core).
    #[default]
    Serial,
    /// Element loop on a dedicated rayon pool of `threads` threads (0: rayon's global pool).
    Rayon {
        /// Threads (0 = global pool).
        threads: usize,
    },
}

/// Which element formulation compressible regions get.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum ElementChoice {
    /// Mixed u-p when bulk/shear >= `mixed_threshold`, displacement otherwise.
    #[default]
    Auto,
    /// Displacement elements for every compressible region (to show locking).
    Displacement,
    /// Mixed u-p for every region.
    Mixed,
}

/// Element formulation options.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FormulationOptions {
    /// Compressible regions with bulk/shear at or above this get mixed elements
    /// (default 2, i.e. Poisson ratio >= 0.29: below it displacement Q9 elements agree with
    /// the mixed ones within 0.3 % on the bonded-compression test; at 3 they are 0.6 % and at
    /// 10 already 2.8 % too stiff; see the README).
    pub mixed_threshold: f64,
    /// Override of the automatic choice.
    pub choice: ElementChoice,
    /// Augmented-Lagrangian penalty of incompressible regions, as a multiple of the
    /// instantaneous shear modulus (default 1e3).
    pub penalty_factor: f64,
    /// Uzawa stops when every element's projected |J - 1| (P1 coefficients) is below this
    /// (default 1e-8: on the default oocyte scenes, balanced mesh, the forces differ from
    /// those at 1e-10 by at most 1.4e-7 relative; flat: 88 instead of 216 multiplier updates,
    /// about 10 % less CPU time; sharp: unchanged time).
    pub constraint_tolerance: f64,
    /// Maximum Uzawa (multiplier) updates per Newton solve sequence of one active set, i.e.
    /// per step and contact pass (default 25).
    pub max_uzawa: usize,
    /// Newton solves between multiplier updates stop at this multiple of the Newton
    /// tolerance (default 1e4); the final solve of a step uses the full tolerance.
    pub uzawa_newton_factor: f64,
    /// Displacement order on the 9 nodes of each element (default quadratic, Q9; linear:
    /// four Q4 sub-elements on the same nodes, [`ElementOrder`]).
    #[serde(default)]
    pub order: ElementOrder,
    /// Elements with a node at `r <` this (um) are [`ElementOrder::Linear`] whatever
    /// `order` (default `None`: none). Under a sphere pressed deeper than about 1.7 radii
    /// into a soft layer, the Q9 surface element at the axis collapses (its mid-side node
    /// drifts to the quarter point, where the edge map is singular, and the tangent loses
    /// definiteness); bilinear sub-elements there do not (README, "Element order").
    #[serde(default)]
    pub linear_axis_radius: Option<f64>,
}

impl Default for FormulationOptions {
    fn default() -> Self {
        FormulationOptions {
            mixed_threshold: 2.0,
            choice: ElementChoice::Auto,
            penalty_factor: 1e3,
            constraint_tolerance: 1e-8,
            max_uzawa: 25,
            uzawa_newton_factor: 1e4,
            order: ElementOrder::Quadratic,
            linear_axis_radius: None,
        }
    }
}

/// Newton options.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NewtonOptions {
    /// Iteration limit per solve (default 25).
    pub max_iterations: usize,
    /// Converged when max |residual| over free dofs <= `relative_tolerance` x the largest
    /// nodal force (internal, external or reaction) (default 1e-8: the default flat and sharp
    /// scenes' forces are within 1.1e-7 and 5e-9 relative of those at 1e-12, which takes
    /// 44-51 % more Newton iterations; `accuracy_cost` in calib measures the knob) ...
    pub relative_tolerance: f64,
    /// ... or below this absolute floor in units of G_max L^2 (default 1e-13), or below the
    /// round-off floor `10 eps_machine L k_max` of a contact hook's largest nodal stiffness.
    pub absolute_tolerance: f64,
    /// Backtracking line search on the residual norm (default true).
    pub line_search: bool,
    /// Maximum halvings of the step (default 8).
    pub max_backtracks: usize,
    /// Modified Newton: the last factorization is reused (also across Uzawa passes and
    /// steps, while the constrained dofs are unchanged, their frames turned by less than
    /// 1e-2 and their pending motion below 1e-8 of the mesh size) as long as each iteration
    /// reduces the max residual at least by this factor; otherwise the next iteration gets a
    /// fresh tangent. 0 gives full Newton (default 0.1). Convergence is checked on the true
    /// residual either way, so this changes the cost, not the solution.
    pub tangent_reuse_ratio: f64,
}

impl Default for NewtonOptions {
    fn default() -> Self {
        NewtonOptions {
            max_iterations: 25,
            relative_tolerance: 1e-8,
            absolute_tolerance: 1e-13,
            line_search: true,
            max_backtracks: 8,
            tangent_reuse_ratio: 0.1,
        }
    }
}

/// Adaptive time-step options (s).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StepOptions {
    /// First step (default 0.1 s).
    pub dt_initial: f64,
    /// Smallest step before giving up (default 1e-8 s).
    pub dt_min: f64,
    /// Largest step (default 1 s).
    pub dt_max: f64,
    /// Growth factor after an easy step (default 1.5).
    pub growth: f64,
    /// A step is easy if Newton needed at most this many iterations (default 5).
    pub easy_iterations: usize,
    /// Extrapolate the previous step's motion as the predictor (default true).
    pub extrapolate: bool,
}

impl Default for StepOptions {
    fn default() -> Self {
        StepOptions {
            dt_initial: 0.1,
            dt_min: 1e-8,
            dt_max: 1.0,
            growth: 1.5,
            easy_iterations: 5,
            extrapolate: true,
        }
    }
}

/// All solver options.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct SolverOptions {
    /// Element formulation.
    pub formulation: FormulationOptions,
    /// Newton.
    pub newton: NewtonOptions,
    /// Time steps.
    pub steps: StepOptions,
    /// Element-loop parallelism.
    pub parallelism: Parallelism,
}

/// What to record during [`Simulation::run`].
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Outputs {
    /// Times (s) at which samples are taken; the solver steps on them exactly. The run ends
    /// at the last one.
    pub sample_times: Vec<f64>,
    /// Node sets whose total reaction force (nN) is recorded at each sample.
    pub reaction_sets: Vec<String>,
    /// Edge sets whose deformed node coordinates are recorded ...
    pub surfaces: Vec<String>,
    /// ... at these times (must be sample times to be hit exactly; others are skipped).
    pub surface_times: Vec<f64>,
}

/// View of the state given to an [`ActiveSet`].
#[derive(Debug)]
pub struct StateView<'a> {
    /// Target time of the step (s).
    pub time: f64,
    /// Reference nodal coordinates (r, z), um.
    pub reference: &'a [[f64; 2]],
    /// Nodal displacements (u_r, u_z interleaved), um.
    pub displacement: &'a [f64],
    /// Internal minus external nodal force (global frame, nN): the reaction at constrained dofs.
    pub residual: &'a [f64],
    /// True after a converged Newton solve, false at the start of a step.
    pub converged: bool,
    /// Largest constrained motion (um) a converged Newton solve may leave pending: the
    /// accuracy to which it holds the constraints (`1e-13` of the mesh length scale). A
    /// hook that checks its constraints after a solve must not ask for less, or it would
    /// repeat the same solve for ever.
    pub constraint_tolerance: f64,
}

/// A force, and its stiffness, that an [`ActiveSet`] adds at one node at every assembly
/// (penalty contact, or the curvature term of a constraint on a curved surface).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodalTerm {
    /// Node index.
    pub node: usize,
    /// Force on the body, global (r, z) components, nN (a ring force: `2 pi r` included).
    pub force: [f64; 2],
    /// Its stiffness `-d force / d u`, global frame, nN/um (symmetrised on assembly).
    pub stiffness: [[f64; 2]; 2],
}

/// Hook that chooses nodal constraints in rotated frames and adds nodal contact forces
/// (contact active sets, penalty and augmented-Lagrangian contact).
pub trait ActiveSet {
    /// Called at the start of every step attempt (`converged == false`) and after every
    /// converged Newton solve. Rewrites `constraints`; returns true if they changed, in which
    /// case the step's Newton solve is repeated with the new set.
    fn update(&mut self, view: &StateView<'_>, constraints: &mut Vec<NodalConstraint>) -> bool;

    /// Called at every assembly before the element loop with the iterate `view.displacement`
    /// (`view.residual` is that of the previous assembly). May move the frames and values of
    /// `constraints` with the iterate (a constraint on a curved surface follows its node
    /// inside the Newton loop); returns true if it changed them. Default: no change.
    fn refresh(&mut self, _view: &StateView<'_>, _constraints: &mut Vec<NodalConstraint>) -> bool {
        false
    }

    /// Called at every assembly after the element loop (`view.residual` holds the internal
    /// minus external element forces, global frame, nN): pushes nodal forces and their
    /// stiffness onto `terms` (cleared by the caller). Default: none.
    fn nodal_terms(&mut self, _view: &StateView<'_>, _terms: &mut Vec<NodalTerm>) {}
}

/// No extra constraints.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoActiveSet;

impl ActiveSet for NoActiveSet {
    fn update(&mut self, _view: &StateView<'_>, _constraints: &mut Vec<NodalConstraint>) -> bool {
        false
    }
}

/// How one region is discretised.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RegionFormulation {
    /// Displacement elements.
    Displacement,
    /// Mixed u-p, compressible volumetric law, condensed (no stored unknowns).
    Mixed,
    /// Mixed u-p with exact incompressibility (augmented Lagrangian, penalty in kPa).
    Incompressible {
        /// Penalty modulus (kPa).
        penalty: f64,
    },
}

#[derive(Debug, Clone)]
struct PrescribedDof {
    dof: usize,
    history: Option<usize>,
}

#[derive(Debug, Clone)]
struct PressureLoad {
    edges: Vec<(usize, usize)>,
    history: History,
}

/// Report of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport {
    /// Newton iterations (all Uzawa and active-set passes).
    pub iterations: usize,
    /// Most iterations of one Newton solve in the step.
    pub max_solve_iterations: usize,
    /// Multiplier updates.
    pub uzawa: usize,
}

/// An axisymmetric finite-strain simulation of one scene.
pub struct Simulation {
    mesh: Mesh,
    materials: Vec<Arc<dyn Constitutive>>,
    formulations: Vec<RegionFormulation>,
    geometry: Vec<ElementGeometry>,
    options: SolverOptions,
    // internal state (only for laws with state)
    state_offset: Vec<usize>,
    state_n: Vec<f64>,
    state_new: Vec<f64>,
    /// Per-step material cache ([`Constitutive::prepare_step`]), (quadrature points) x `step_cache_len` per
    /// element from `cache_offset[e]`, valid for `state_n`, `u_n` and the step `cache_dt`.
    cache_offset: Vec<usize>,
    step_cache: Vec<f64>,
    // multipliers of incompressible elements
    lambda_index: Vec<usize>,
    lambda_n: Vec<[f64; 3]>,
    lambda_prev: Vec<[f64; 3]>,
    lambda: Vec<[f64; 3]>,
    // kinematics
    time: f64,
    dt_prev: f64,
    u: Vec<f64>,
    u_n: Vec<f64>,
    u_prev: Vec<f64>,
    // conditions
    prescribed: Vec<PrescribedDof>,
    histories: Vec<History>,
    pressures: Vec<PressureLoad>,
    element_loads: Vec<Vec<(usize, usize)>>,
    extra: Vec<NodalConstraint>,
    terms: Vec<NodalTerm>,
    /// Nodes carrying a nodal stiffness in the last assembled tangent (a change makes a
    /// reused factorization stale: a penalty node entering or leaving contact).
    term_nodes: Vec<usize>,
    /// round-off floor of the residual (nN) from the hook's nodal stiffness (penalty)
    term_floor: f64,
    // per step constraint data (local frames)
    frame: Vec<Option<[f64; 2]>>,
    fixed: Vec<bool>,
    target: Vec<f64>,
    // linear algebra
    pattern: Pattern,
    values: Vec<f64>,
    cholesky: Option<Cholesky>,
    /// `cholesky` holds a factorized tangent of the current constraint set.
    factor_valid: bool,
    /// The constraint set (fixed dofs, nodal frames) of the factorized tangent.
    factor_fixed: Vec<bool>,
    factor_frame: Vec<Option<[f64; 2]>>,
    /// Per incompressible element, `G` of [`ElementOutput::pressure_coupling`].
    pressure_coupling: Vec<nalgebra::SMatrix<f64, 3, NDOF>>,
    residual: Vec<f64>,
    external: Vec<f64>,
    rhs: Vec<f64>,
    outputs: Vec<ElementOutput>,
    element_mean_stress: Vec<[f64; 3]>,
    element_dilatation: Vec<[f64; 3]>,
    pool: Option<rayon::ThreadPool>,
    g_ref: f64,
    length: f64,
    /// 1, or larger during intermediate Uzawa passes (loose inner solves).
    tolerance_factor: f64,
    stats: SolverStats,
}

impl std::fmt::Debug for Simulation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Simulation")
            .field("nodes", &self.mesh.nodes.len())
            .field("elements", &self.mesh.elements.len())
            .field("time", &self.time)
            .finish_non_exhaustive()
    }
}

impl Simulation {
    /// Builds a simulation: one material per region name, the boundary conditions and loads.
    /// The axis (node set `"axis"`, and any node at r = 0) gets u_r = 0 automatically.
    pub fn try_new(
        mesh: Mesh,
        materials: &[(&str, Arc<dyn Constitutive>)],
        conditions: &[Condition],
        options: SolverOptions,
    ) -> Result<Simulation> {
        mesh.validate()?;
        check_options(&options)?;
        let known = mesh.regions.join(", ");
        let mut region_material: Vec<Option<Arc<dyn Constitutive>>> =
            vec![None; mesh.regions.len()];
        for (name, m) in materials {
            let idx = mesh.regions.iter().position(|r| r == name).ok_or_else(|| {
                Error::UnknownRegion {
                    region: name.to_string(),
                    known: known.clone(),
                }
            })?;
            region_material[idx] = Some(m.clone());
        }
        let mut mats = Vec::with_capacity(mesh.regions.len());
        for (i, m) in region_material.into_iter().enumerate() {
            match m {
                Some(m) => mats.push(m),
                None => {
                    // a region without elements may stay empty
                    if mesh.element_regions.contains(&i) {
                        return Err(Error::MissingMaterial {
                            region: mesh.regions[i].clone(),
                        });
                    }
                    mats.push(Arc::new(crate::material::NeoHookean {
                        shear_modulus: 1.0,
                        bulk_modulus: Some(1.0),
                    }));
                }
            }
        }
        let fo = options.formulation;
        let mut g_ref: f64 = 0.0;
        let mut formulations = Vec::with_capacity(mats.len());
        for m in &mats {
            let g = m.initial_shear_modulus();
            if !(g > 0.0) || !g.is_finite() {
                return Err(Error::InvalidParameter {
                    name: "shear_modulus",
                    value: g,
                    reason: "instantaneous shear modulus must be > 0",
                });
            }
            g_ref = g_ref.max(g);
            let f = if m.is_incompressible() {
                RegionFormulation::Incompressible {
                    penalty: fo.penalty_factor * g,
                }
            } else {
                let k = m.bulk_modulus().unwrap_or(0.0);
                match fo.choice {
                    ElementChoice::Displacement => RegionFormulation::Displacement,
                    ElementChoice::Mixed => RegionFormulation::Mixed,
                    ElementChoice::Auto if k / g >= fo.mixed_threshold => RegionFormulation::Mixed,
                    ElementChoice::Auto => RegionFormulation::Displacement,
                }
            };
            formulations.push(f);
        }
        let mut geometry = Vec::with_capacity(mesh.elements.len());
        for (e, conn) in mesh.elements.iter().enumerate() {
            let x: [[f64; 2]; 9] = std::array::from_fn(|a| mesh.nodes[conn[a]]);
            let order = if fo
                .linear_axis_radius
                .is_some_and(|r| x.iter().any(|p| p[0] < r))
            {
                ElementOrder::Linear
            } else {
                fo.order
            };
            geometry.push(ElementGeometry::with_order(&x, order).ok_or_else(|| {
                Error::InvalidMesh {
                    reason: format!(
                        "element {e} has a non-positive Jacobian or a Gauss point at r <= 0"
                    ),
                }
            })?);
        }
        // internal state and multipliers: only where declared
        let mut state_offset = Vec::with_capacity(mesh.elements.len() + 1);
        let mut off = 0;
        let mut lambda_index = vec![usize::MAX; mesh.elements.len()];
        let mut n_lambda = 0;
        for (e, &reg) in mesh.element_regions.iter().enumerate() {
            state_offset.push(off);
            off += geometry[e].qp.len() * mats[reg].state_len();
            if matches!(formulations[reg], RegionFormulation::Incompressible { .. }) {
                lambda_index[e] = n_lambda;
                n_lambda += 1;
            }
        }
        state_offset.push(off);
        let mut cache_offset = Vec::with_capacity(mesh.elements.len() + 1);
        let mut cache_len = 0;
        for (e, &reg) in mesh.element_regions.iter().enumerate() {
            cache_offset.push(cache_len);
            cache_len += geometry[e].qp.len() * mats[reg].step_cache_len();
        }
        cache_offset.push(cache_len);
        let mut state_n = vec![0.0; off];
        for (e, &reg) in mesh.element_regions.iter().enumerate() {
            let ns = mats[reg].state_len();
            if ns > 0 {
                for k in 0..geometry[e].qp.len() {
                    let s = state_offset[e] + k * ns;
                    mats[reg].init_state(&mut state_n[s..s + ns]);
                }
            }
        }
        let state_new = state_n.clone();
        // conditions
        let n_nodes = mesh.nodes.len();
        let length = mesh.length_scale();
        let mut prescribed: Vec<PrescribedDof> = Vec::new();
        let mut histories = Vec::new();
        let mut pressures = Vec::new();
        let mut seen = vec![false; 2 * n_nodes];
        let mut add = |dof: usize, history: Option<usize>, prescribed: &mut Vec<PrescribedDof>| {
            if let Some(p) = prescribed.iter_mut().find(|p| p.dof == dof) {
                // the later condition wins
                p.history = history;
            } else {
                prescribed.push(PrescribedDof { dof, history });
            }
            seen[dof] = true;
        };
        let axis_tol = 1e-12 * length;
        for (i, p) in mesh.nodes.iter().enumerate() {
            if p[0] <= axis_tol {
                add(2 * i, None, &mut prescribed);
            }
        }
        if let Some(axis) = mesh.node_sets.get("axis") {
            for &i in axis {
                add(2 * i, None, &mut prescribed);
            }
        }
        for c in conditions {
            match c {
                Condition::Fixed {
                    node_set,
                    component,
                }
                | Condition::Prescribed {
                    node_set,
                    component,
                    ..
                } => {
                    let set =
                        mesh.node_sets
                            .get(node_set)
                            .ok_or_else(|| Error::UnknownNodeSet {
                                name: node_set.clone(),
                            })?;
                    let h = if let Condition::Prescribed { displacement, .. } = c {
                        histories.push(displacement.clone());
                        Some(histories.len() - 1)
                    } else {
                        None
                    };
                    for &i in set {
                        add(2 * i + component.offset(), h, &mut prescribed);
                    }
                }
                Condition::Pressure { edge_set, pressure } => {
                    let set =
                        mesh.edge_sets
                            .get(edge_set)
                            .ok_or_else(|| Error::UnknownEdgeSet {
                                name: edge_set.clone(),
                            })?;
                    pressures.push(PressureLoad {
                        edges: set.iter().map(|e| (e.element, e.side as usize)).collect(),
                        history: pressure.clone(),
                    });
                }
            }
        }
        let mut element_loads = vec![Vec::new(); mesh.elements.len()];
        for (l, p) in pressures.iter().enumerate() {
            for &(e, s) in &p.edges {
                element_loads[e].push((l, s));
            }
        }
        let pattern = Pattern::new(n_nodes, &mesh.elements)?;
        let values = vec![0.0; pattern.nnz()];
        let pool = match options.parallelism {
            Parallelism::Rayon { threads } if threads > 0 => Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .map_err(|e| Error::InvalidParameter {
                        name: "threads",
                        value: threads as f64,
                        reason: if e.to_string().is_empty() {
                            "thread pool"
                        } else {
                            "thread pool could not be built"
                        },
                    })?,
            ),
            _ => None,
        };
        let n_el = mesh.elements.len();
        let outputs = match options.parallelism {
            Parallelism::Serial => vec![ElementOutput::default()],
            Parallelism::Rayon { .. } => vec![ElementOutput::default(); n_el],
        };
        let stats = SolverStats {
            dofs: 2 * n_nodes,
            elements: n_el,
            mixed_elements: mesh
                .element_regions
                .iter()
                .filter(|&&r| !matches!(formulations[r], RegionFormulation::Displacement))
                .count(),
            pressure_unknowns: 3 * n_lambda,
            internal_variables: off,
            nonzeros: pattern.nnz(),
            ..Default::default()
        };
        Ok(Simulation {
            materials: mats,
            formulations,
            geometry,
            options,
            state_offset,
            state_n,
            state_new,
            cache_offset,
            step_cache: vec![0.0; cache_len],
            lambda_index,
            lambda_n: vec![[0.0; 3]; n_lambda],
            lambda_prev: vec![[0.0; 3]; n_lambda],
            lambda: vec![[0.0; 3]; n_lambda],
            time: 0.0,
            dt_prev: 0.0,
            u: vec![0.0; 2 * n_nodes],
            u_n: vec![0.0; 2 * n_nodes],
            u_prev: vec![0.0; 2 * n_nodes],
            prescribed,
            histories,
            pressures,
            element_loads,
            extra: Vec::new(),
            terms: Vec::new(),
            term_nodes: Vec::new(),
            term_floor: 0.0,
            frame: vec![None; n_nodes],
            fixed: vec![false; 2 * n_nodes],
            target: vec![0.0; 2 * n_nodes],
            values,
            cholesky: None,
            factor_valid: false,
            factor_fixed: Vec::new(),
            factor_frame: Vec::new(),
            pressure_coupling: vec![nalgebra::SMatrix::zeros(); n_lambda],
            residual: vec![0.0; 2 * n_nodes],
            external: vec![0.0; 2 * n_nodes],
            rhs: vec![0.0; 2 * n_nodes],
            outputs,
            element_mean_stress: vec![[0.0; 3]; n_el],
            element_dilatation: vec![[0.0; 3]; n_el],
            pattern,
            pool,
            g_ref,
            length,
            tolerance_factor: 1.0,
            stats,
            mesh,
        })
    }

    /// The mesh.
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }
    /// Current time (s) of the last converged state.
    pub fn time(&self) -> f64 {
        self.time
    }
    /// Nodal displacements of the last converged state, (u_r, u_z) interleaved (um), 2 x n_nodes.
    pub fn displacement(&self) -> &[f64] {
        &self.u_n
    }
    /// Formulation of each region.
    pub fn region_formulations(&self) -> &[RegionFormulation] {
        &self.formulations
    }
    /// Replaces the time-step options for the next [`Simulation::run_with`] (for example a
    /// smaller `dt_max` while a load changes quickly against the materials' rates, and the
    /// default for a hold). Errors, leaving the options unchanged, on an invalid set (the
    /// checks of [`Simulation::try_new`]).
    ///
    /// ```
    /// use axifem::{Mesh, Simulation, SolverOptions, StepOptions};
    /// use std::sync::Arc;
    /// use tnt_constitutive::{Material, Network, Volumetric};
    ///
    /// let mesh = Mesh::rectangle(0.0, 1.0, 0.0, 1.0, 1, 1).unwrap();
    /// let body = Material::try_new(
    ///     Volumetric::quadratic(10.0),
    ///     vec![Network::Static { shear_modulus: 1.0 }],
    /// )
    /// .unwrap();
    /// let mut sim =
    ///     Simulation::try_new(mesh, &[("body", Arc::new(body))], &[], SolverOptions::default())
    ///         .unwrap();
    /// let capped = StepOptions { dt_initial: 0.01, dt_max: 0.05, ..StepOptions::default() };
    /// sim.set_step_options(capped).unwrap();
    /// let bad = StepOptions { dt_max: 0.001, ..capped }; // below dt_initial
    /// assert!(sim.set_step_options(bad).is_err());
    /// ```
    pub fn set_step_options(&mut self, steps: StepOptions) -> Result<()> {
        let options = SolverOptions {
            steps,
            ..self.options
        };
        check_options(&options)?;
        self.options = options;
        Ok(())
    }

    /// Solver statistics so far.
    pub fn stats(&self) -> &SolverStats {
        &self.stats
    }
    /// Deformed nodal coordinates (r, z), um.
    pub fn deformed_nodes(&self) -> Vec<[f64; 2]> {
        self.mesh
            .nodes
            .iter()
            .enumerate()
            .map(|(i, p)| [p[0] + self.u_n[2 * i], p[1] + self.u_n[2 * i + 1]])
            .collect()
    }
    /// Deformed coordinates of an edge set's nodes, ordered along the set (um).
    pub fn deformed_surface(&self, edge_set: &str) -> Result<Vec<[f64; 2]>> {
        let ids = self.mesh.ordered_edge_nodes(edge_set)?;
        Ok(ids
            .iter()
            .map(|&i| {
                [
                    self.mesh.nodes[i][0] + self.u_n[2 * i],
                    self.mesh.nodes[i][1] + self.u_n[2 * i + 1],
                ]
            })
            .collect())
    }
    /// Internal minus external nodal force at the last converged state, global frame (nN):
    /// at constrained dofs this is the force the constraint applies to the body.
    pub fn nodal_residual(&self) -> &[f64] {
        &self.residual
    }
    /// Total reaction (r, z) in nN on a node set: the force the constraints apply to the
    /// body there, with the 2 pi r weighting (an indenter pushing down gives a negative z).
    pub fn reaction(&self, node_set: &str) -> Result<[f64; 2]> {
        let set = self
            .mesh
            .node_sets
            .get(node_set)
            .ok_or_else(|| Error::UnknownNodeSet {
                name: node_set.to_string(),
            })?;
        let mut f = [0.0; 2];
        for &i in set {
            f[0] += self.residual[2 * i];
            f[1] += self.residual[2 * i + 1];
        }
        Ok(f)
    }
    /// Multiplier of a nodal constraint: the residual's component along `normal` (nN).
    pub fn nodal_reaction(&self, node: usize, normal: [f64; 2]) -> f64 {
        self.residual[2 * node] * normal[0] + self.residual[2 * node + 1] * normal[1]
    }
    /// Mean stress (kPa, tension positive) on the P1 modes [1, (R-Rc)/h, (Z-Zc)/h] of each
    /// element (zeros for displacement elements).
    pub fn element_mean_stress(&self) -> &[[f64; 3]] {
        &self.element_mean_stress
    }
    /// Projected dilatation theta - 1 of each mixed element (P1 coefficients).
    pub fn element_dilatation(&self) -> &[[f64; 3]] {
        &self.element_dilatation
    }
    /// Internal variables of the last converged state, flat: per element, per quadrature point
    /// (9, or 16 for a linear element), `state_len` values.
    pub fn internal_state(&self) -> &[f64] {
        &self.state_n
    }
    /// Replaces the extra nodal constraints (rotated frames) used from the next step on.
    pub fn set_nodal_constraints(&mut self, constraints: Vec<NodalConstraint>) {
        self.extra = constraints;
    }

    /// Cauchy stress (rr, zz, tt, rz; kPa) at the Gauss points of every element (9, or 16
    /// for [`ElementOrder::Linear`], in the order of [`ElementGeometry::qp`]), at the last
    /// converged state.
    pub fn gauss_point_stress(&self) -> Vec<Vec<[f64; 4]>> {
        let mut out = Vec::with_capacity(self.mesh.elements.len());
        for (e, conn) in self.mesh.elements.iter().enumerate() {
            let reg = self.mesh.element_regions[e];
            let m = &self.materials[reg];
            let ns = m.state_len();
            let u: [f64; NDOF] = std::array::from_fn(|i| self.u_n[2 * conn[i / 2] + i % 2]);
            let mut res = vec![[0.0; 4]; self.geometry[e].qp.len()];
            let mixed = !matches!(self.formulations[reg], RegionFormulation::Displacement);
            let p = self.element_mean_stress[e];
            for (k, q) in self.geometry[e].qp.iter().enumerate() {
                let f = element::deformation_gradient(q, &u);
                // the converged state already holds the stress at t_n: evaluate with dt = 0
                let s0 = &self.state_n
                    [self.state_offset[e] + k * ns..self.state_offset[e] + (k + 1) * ns];
                let mut s1 = s0.to_vec();
                let r = if mixed {
                    m.update_networks(&f, &f, 0.0, s0, &mut s1)
                } else {
                    m.update(&f, &f, 0.0, s0, &mut s1)
                };
                let Ok(r) = r else { continue };
                let pm = if mixed {
                    q.psi[0] * p[0] + q.psi[1] * p[1] + q.psi[2] * p[2]
                } else {
                    0.0
                };
                res[k] = [
                    r.stress[(0, 0)] + pm,
                    r.stress[(1, 1)] + pm,
                    r.stress[(2, 2)] + pm,
                    r.stress[(0, 1)],
                ];
            }
            out.push(res);
        }
        out
    }

    /// Assembles the internal force and the constrained tangent at the last converged state
    /// with the constraints of time `t` and step `dt` (s); returns the max free residual (nN).
    /// For benchmarks and diagnostics; `step` does this internally.
    pub fn assemble_tangent(&mut self, t: f64, dt: f64) -> Result<f64> {
        self.set_constraints(t)?;
        self.prepare_step_cache(dt)?;
        self.u.copy_from_slice(&self.u_n);
        Ok(self.assemble(t, dt, true, &mut NoActiveSet)?.0)
    }

    /// Numeric Cholesky factorization of the last assembled tangent (symbolic analysis on
    /// the first call). For benchmarks and diagnostics.
    pub fn factorize_tangent(&mut self) -> Result<()> {
        if self.cholesky.is_none() {
            self.cholesky = Some(Cholesky::analyse(&self.pattern)?);
            self.stats.symbolic_factorizations += 1;
        }
        self.factor_valid = false;
        match self.cholesky.as_mut() {
            Some(c) => c.factorize(&self.pattern, &self.values),
            None => Err(Error::Factorization {
                reason: "no symbolic factorization".into(),
            }),
        }
    }

    /// Fills the material step cache for a step `dt` (s) from the converged state.
    fn prepare_step_cache(&mut self, dt: f64) -> Result<()> {
        for (e, conn) in self.mesh.elements.iter().enumerate() {
            let (c0, c1) = (self.cache_offset[e], self.cache_offset[e + 1]);
            if c0 == c1 {
                continue;
            }
            let m = &self.materials[self.mesh.element_regions[e]];
            let (nc, ns) = (m.step_cache_len(), m.state_len());
            let s0 = self.state_offset[e];
            let u_n: [f64; NDOF] = std::array::from_fn(|i| self.u_n[2 * conn[i / 2] + i % 2]);
            for (k, q) in self.geometry[e].qp.iter().enumerate() {
                let f_n = element::deformation_gradient(q, &u_n);
                m.prepare_step(
                    &f_n,
                    dt,
                    &self.state_n[s0 + k * ns..s0 + (k + 1) * ns],
                    &mut self.step_cache[c0 + k * nc..c0 + (k + 1) * nc],
                )
                .map_err(material_error(e))?;
            }
        }
        Ok(())
    }

    /// Writes `state_new` at the current iterate (the accepted solution of a step `dt`, s):
    /// the assemblies evaluate the material as trials without keeping the new state.
    fn accept_state(&mut self, dt: f64) -> Result<()> {
        for (e, conn) in self.mesh.elements.iter().enumerate() {
            let (s0, s1) = (self.state_offset[e], self.state_offset[e + 1]);
            if s0 == s1 {
                continue;
            }
            let reg = self.mesh.element_regions[e];
            let m = &self.materials[reg];
            let mixed = !matches!(self.formulations[reg], RegionFormulation::Displacement);
            let (nc, ns) = (m.step_cache_len(), m.state_len());
            let c0 = self.cache_offset[e];
            let reads_start = m.prepared_reads_step_start();
            let u: [f64; NDOF] = std::array::from_fn(|i| self.u[2 * conn[i / 2] + i % 2]);
            let u_n: [f64; NDOF] = std::array::from_fn(|i| self.u_n[2 * conn[i / 2] + i % 2]);
            for (k, q) in self.geometry[e].qp.iter().enumerate() {
                let f = element::deformation_gradient(q, &u);
                let f_n = if reads_start {
                    element::deformation_gradient(q, &u_n)
                } else {
                    nalgebra::Matrix3::identity()
                };
                m.update_prepared(
                    &f_n,
                    &f,
                    dt,
                    &self.state_n[s0 + k * ns..s0 + (k + 1) * ns],
                    &self.step_cache[c0 + k * nc..c0 + (k + 1) * nc],
                    Some(&mut self.state_new[s0 + k * ns..s0 + (k + 1) * ns]),
                    mixed,
                    None,
                )
                .map_err(material_error(e))?;
            }
        }
        Ok(())
    }

    fn set_constraints(&mut self, t: f64) -> Result<()> {
        let r = self.set_constraints_inner(t);
        // a factorization stays usable (modified Newton, checked on the true residual) for the
        // same constrained dofs in frames turned by at most FRAME_REUSE_TOLERANCE
        let tol = FRAME_REUSE_TOLERANCE;
        let close = |a: &Option<[f64; 2]>, b: &Option<[f64; 2]>| match (a, b) {
            (None, None) => true,
            (Some(a), Some(b)) => (a[0] - b[0]).abs().max((a[1] - b[1]).abs()) <= tol,
            _ => false,
        };
        self.factor_valid &= r.is_ok()
            && self.fixed == self.factor_fixed
            && self
                .frame
                .iter()
                .zip(&self.factor_frame)
                .all(|(a, b)| close(a, b));
        r
    }

    fn set_constraints_inner(&mut self, t: f64) -> Result<()> {
        self.fixed.iter_mut().for_each(|x| *x = false);
        self.frame.iter_mut().for_each(|x| *x = None);
        for p in &self.prescribed {
            self.fixed[p.dof] = true;
            self.target[p.dof] = p.history.map_or(0.0, |h| self.histories[h].at(t));
        }
        for c in &self.extra {
            let n = c.normal;
            let len = (n[0] * n[0] + n[1] * n[1]).sqrt();
            if c.node >= self.mesh.nodes.len() || !(len > 0.0) {
                return Err(Error::InvalidParameter {
                    name: "nodal_constraint",
                    value: c.node as f64,
                    reason: "node out of range or zero normal",
                });
            }
            let n = [n[0] / len, n[1] / len];
            let (dr, dz) = (2 * c.node, 2 * c.node + 1);
            // global constraints on this node must align with the rotated frame (n, t), t = (n_z, -n_r)
            let (gr, gz) = (self.fixed[dr], self.fixed[dz]);
            let (tr, tz) = (self.target[dr], self.target[dz]);
            self.frame[c.node] = Some(n);
            self.fixed[dr] = true; // local dof 0: normal
            self.target[dr] = c.value;
            self.fixed[dz] = false;
            if gr || gz {
                // t = (n_z, -n_r): t . u = n_z u_r - n_r u_z
                if gr && !gz && n[0].abs() < 1e-12 {
                    self.fixed[dz] = true;
                    self.target[dz] = n[1] * tr;
                } else if gz && !gr && n[1].abs() < 1e-12 {
                    self.fixed[dz] = true;
                    self.target[dz] = -n[0] * tz;
                } else {
                    return Err(Error::InvalidParameter {
                        name: "nodal_constraint",
                        value: c.node as f64,
                        reason: "a rotated constraint conflicts with a fixed component of the node",
                    });
                }
            }
        }
        Ok(())
    }

    /// Current value of a local-frame dof of `u`.
    #[inline]
    fn local_value(&self, u: &[f64], dof: usize) -> f64 {
        let node = dof / 2;
        match self.frame[node] {
            None => u[dof],
            Some(n) => {
                let (ur, uz) = (u[2 * node], u[2 * node + 1]);
                if dof.is_multiple_of(2) {
                    n[0] * ur + n[1] * uz
                } else {
                    n[1] * ur - n[0] * uz
                }
            }
        }
    }

    /// Assembles the residual (global frame), and with `tangent` the constrained system
    /// (local frames) into `values` / `rhs`. Returns (max free residual, force scale, max pending).
    fn assemble(
        &mut self,
        t: f64,
        dt: f64,
        tangent: bool,
        hook: &mut dyn ActiveSet,
    ) -> Result<(f64, f64, f64)> {
        let clock = Instant::now();
        let moved = {
            let view = StateView {
                time: t,
                reference: &self.mesh.nodes,
                displacement: &self.u,
                residual: &self.residual,
                converged: false,
                constraint_tolerance: self.constraint_tolerance(),
            };
            hook.refresh(&view, &mut self.extra)
        };
        if moved {
            self.set_constraints(t)?;
        }
        self.residual.iter_mut().for_each(|x| *x = 0.0);
        self.external.iter_mut().for_each(|x| *x = 0.0);
        if tangent {
            self.values.iter_mut().for_each(|x| *x = 0.0);
        }
        let pressures: Vec<f64> = self.pressures.iter().map(|p| p.history.at(t)).collect();
        let n_el = self.mesh.elements.len();
        let mut material_seconds = 0.0;
        let mut coupling = std::mem::take(&mut self.rhs);
        coupling.iter_mut().for_each(|x| *x = 0.0);
        // pending increments of constrained local dofs
        let pending = std::mem::take(&mut self.target);
        let pend: Vec<f64> = (0..pending.len())
            .map(|d| {
                if self.fixed[d] {
                    pending[d] - self.local_value(&self.u, d)
                } else {
                    0.0
                }
            })
            .collect();
        match self.options.parallelism {
            Parallelism::Serial => {
                let mut out = std::mem::take(&mut self.outputs[0]);
                let mut state_new = std::mem::take(&mut self.state_new);
                for e in 0..n_el {
                    let st = &mut state_new[self.state_offset[e]..self.state_offset[e + 1]];
                    let r = self.eval_element(e, dt, tangent, &pressures, &mut out, st);
                    if let Err(err) = r {
                        self.outputs[0] = out;
                        self.state_new = state_new;
                        self.target = pending;
                        self.rhs = coupling;
                        return Err(err);
                    }
                    material_seconds += out.material_seconds;
                    self.scatter(e, &mut out, tangent, &pend, &mut coupling);
                }
                self.state_new = state_new;
                self.outputs[0] = out;
            }
            Parallelism::Rayon { .. } => {
                let mut outs = std::mem::take(&mut self.outputs);
                let mut state_new = std::mem::take(&mut self.state_new);
                let result = {
                    let mut slices: Vec<&mut [f64]> = Vec::with_capacity(n_el);
                    let mut rest: &mut [f64] = &mut state_new;
                    for e in 0..n_el {
                        let len = self.state_offset[e + 1] - self.state_offset[e];
                        let (a, b) = rest.split_at_mut(len);
                        slices.push(a);
                        rest = b;
                    }
                    let this = &*self;
                    let pr = &pressures;
                    let work = || {
                        outs.par_iter_mut()
                            .zip(slices.into_par_iter())
                            .enumerate()
                            .try_for_each(|(e, (out, st))| {
                                this.eval_element(e, dt, tangent, pr, out, st)
                            })
                    };
                    match &self.pool {
                        Some(pool) => pool.install(work),
                        None => work(),
                    }
                };
                self.state_new = state_new;
                if let Err(err) = result {
                    self.outputs = outs;
                    self.target = pending;
                    self.rhs = coupling;
                    return Err(err);
                }
                for (e, out) in outs.iter_mut().enumerate() {
                    material_seconds += out.material_seconds;
                    self.scatter(e, out, tangent, &pend, &mut coupling);
                }
                self.outputs = outs;
            }
        }
        self.add_nodal_terms(t, tangent, &pend, &mut coupling, hook);
        // residual norms and right-hand side in local frames
        let mut rmax: f64 = 0.0;
        let mut fscale: f64 = 0.0;
        let mut pmax: f64 = 0.0;
        for node in 0..self.mesh.nodes.len() {
            let (dr, dz) = (2 * node, 2 * node + 1);
            let (rr, rz) = (self.residual[dr], self.residual[dz]);
            let (lr, lz) = match self.frame[node] {
                None => (rr, rz),
                Some(n) => (n[0] * rr + n[1] * rz, n[1] * rr - n[0] * rz),
            };
            fscale = fscale
                .max(self.external[dr].abs())
                .max(self.external[dz].abs());
            for (d, l) in [(dr, lr), (dz, lz)] {
                if self.fixed[d] {
                    fscale = fscale.max(l.abs());
                    pmax = pmax.max(pend[d].abs());
                } else {
                    rmax = rmax.max(l.abs());
                }
            }
            // (residual-only passes: no coupling terms, the constrained rows as last scaled)
            for (d, l) in [(dr, lr), (dz, lz)] {
                coupling[d] = if self.fixed[d] {
                    pend[d]
                } else {
                    -l + coupling[d]
                };
            }
        }
        if !tangent {
            for d in 0..self.pattern.n {
                if self.fixed[d] {
                    coupling[d] *= self.values[self.pattern.diag_slot[d]];
                }
            }
        } else {
            // constrained dofs: unit rows scaled to the diagonal
            let mut scale: f64 = 0.0;
            for d in 0..self.pattern.n {
                if !self.fixed[d] {
                    scale = scale.max(self.values[self.pattern.diag_slot[d]].abs());
                }
            }
            if !(scale > 0.0) {
                scale = 1.0;
            }
            for d in 0..self.pattern.n {
                if self.fixed[d] {
                    self.values[self.pattern.diag_slot[d]] = scale;
                    coupling[d] *= scale;
                }
            }
        }
        self.target = pending;
        self.rhs = coupling;
        if !rmax.is_finite() || !fscale.is_finite() {
            return Err(Error::NonFinite { what: "residual" });
        }
        self.stats.assembly_seconds += clock.elapsed().as_secs_f64();
        // one element in MATERIAL_TIMING_STRIDE was timed
        let timed = n_el.div_ceil(element::MATERIAL_TIMING_STRIDE).max(1);
        self.stats.material_seconds += material_seconds * n_el as f64 / timed as f64;
        self.stats.assemblies += 1;
        Ok((rmax, fscale, pmax))
    }

    /// Adds the hook's nodal forces (to the residual and the external force) and their
    /// stiffness (rotated to the node's frame, free dofs only; constrained columns move to
    /// the right-hand side) after the element loop.
    fn add_nodal_terms(
        &mut self,
        t: f64,
        tangent: bool,
        pend: &[f64],
        coupling: &mut [f64],
        hook: &mut dyn ActiveSet,
    ) {
        let mut terms = std::mem::take(&mut self.terms);
        terms.clear();
        {
            let view = StateView {
                time: t,
                reference: &self.mesh.nodes,
                displacement: &self.u,
                residual: &self.residual,
                converged: false,
                constraint_tolerance: self.constraint_tolerance(),
            };
            hook.nodal_terms(&view, &mut terms);
        }
        // a reused factorization is stale once the nodes carrying stiffness change
        let stiff = |t: &&NodalTerm| t.stiffness.iter().flatten().any(|k| *k != 0.0);
        if !terms
            .iter()
            .filter(stiff)
            .map(|t| t.node)
            .eq(self.term_nodes.iter().copied())
        {
            if tangent {
                self.term_nodes.clear();
                self.term_nodes
                    .extend(terms.iter().filter(stiff).map(|t| t.node));
            } else {
                self.factor_valid = false;
            }
        }
        // a nodal stiffness k resolves forces no finer than k x the round-off of positions
        let kmax = terms.iter().fold(0.0f64, |m, t| {
            m.max(t.stiffness[0][0].abs()).max(t.stiffness[1][1].abs())
        });
        self.term_floor = 10.0 * f64::EPSILON * self.length * kmax;
        for term in &terms {
            let (dr, dz) = (2 * term.node, 2 * term.node + 1);
            self.residual[dr] -= term.force[0];
            self.residual[dz] -= term.force[1];
            self.external[dr] += term.force[0];
            self.external[dz] += term.force[1];
            if !tangent {
                continue;
            }
            let k = term.stiffness;
            let off = 0.5 * (k[0][1] + k[1][0]);
            let mut kl = [[k[0][0], off], [off, k[1][1]]];
            if let Some(n) = self.frame[term.node] {
                // K' = Q K Q^T, rows of Q: the local axes (n, t) in global components
                let q = [[n[0], n[1]], [n[1], -n[0]]];
                let qk: [[f64; 2]; 2] = std::array::from_fn(|i| {
                    std::array::from_fn(|j| q[i][0] * kl[0][j] + q[i][1] * kl[1][j])
                });
                kl = std::array::from_fn(|i| {
                    std::array::from_fn(|j| qk[i][0] * q[j][0] + qk[i][1] * q[j][1])
                });
            }
            let dofs = [dr, dz];
            for i in 0..2 {
                if self.fixed[dofs[i]] {
                    continue;
                }
                for j in 0..2 {
                    if self.fixed[dofs[j]] {
                        coupling[dofs[i]] -= kl[i][j] * pend[dofs[j]];
                    }
                }
            }
            let slot = self.pattern.diag_slot[dr];
            if !self.fixed[dr] {
                self.values[slot] += kl[0][0];
            }
            if !self.fixed[dz] {
                // the node's own block: (dr, dr), (dz, dr) and (dz, dz) in the lower triangle
                self.values[self.pattern.diag_slot[dz]] += kl[1][1];
                if !self.fixed[dr] {
                    self.values[slot + 1] += kl[1][0];
                }
            }
        }
        self.terms = terms;
    }

    /// Evaluates element `e` (material, volume treatment, pressure loads) into `out`.
    fn eval_element(
        &self,
        e: usize,
        dt: f64,
        tangent: bool,
        pressures: &[f64],
        out: &mut ElementOutput,
        state_new: &mut [f64],
    ) -> Result<()> {
        let conn = &self.mesh.elements[e];
        let reg = self.mesh.element_regions[e];
        let u: [f64; NDOF] = std::array::from_fn(|i| self.u[2 * conn[i / 2] + i % 2]);
        let u_n: [f64; NDOF] = std::array::from_fn(|i| self.u_n[2 * conn[i / 2] + i % 2]);
        let volumetric = match self.formulations[reg] {
            RegionFormulation::Displacement => Volumetric::Displacement,
            RegionFormulation::Mixed => Volumetric::Mixed,
            RegionFormulation::Incompressible { penalty } => Volumetric::Augmented {
                penalty,
                lambda: self.lambda[self.lambda_index[e]],
            },
        };
        let (s0, s1) = (self.state_offset[e], self.state_offset[e + 1]);
        let input = ElementInput {
            geometry: &self.geometry[e],
            material: self.materials[reg].as_ref(),
            volumetric,
            u: &u,
            u_n: &u_n,
            dt,
            state_n: &self.state_n[s0..s1],
            step_cache: Some(&self.step_cache[self.cache_offset[e]..self.cache_offset[e + 1]]),
            // iterates are trials: the state of the accepted one is written by accept_state
            write_state: false,
            tangent,
            time_material: e.is_multiple_of(element::MATERIAL_TIMING_STRIDE),
        };
        element::evaluate(&input, state_new, out).map_err(|f| match f {
            element::ElementFailure::Inverted { jacobian } => Error::ElementInverted {
                element: e,
                jacobian,
            },
            element::ElementFailure::Material(m) => Error::Material {
                element: e,
                reason: m.reason,
            },
        })?;
        // pressure loads on this element's sides
        for &(l, side) in &self.element_loads[e] {
            let p = pressures[l];
            if p != 0.0 {
                pressure_side(&self.geometry[e], &u, side, p, out, tangent);
            }
        }
        Ok(())
    }

    fn scatter(
        &mut self,
        e: usize,
        out: &mut ElementOutput,
        tangent: bool,
        pend: &[f64],
        coupling: &mut [f64],
    ) {
        let conn = self.mesh.elements[e];
        self.element_mean_stress[e] = out.mean_stress;
        self.element_dilatation[e] = out.dilatation;
        if self.lambda_index[e] != usize::MAX {
            self.pressure_coupling[self.lambda_index[e]] = out.pressure_coupling;
        }
        let g: [usize; NDOF] = std::array::from_fn(|i| 2 * conn[i / 2] + i % 2);
        for i in 0..NDOF {
            self.residual[g[i]] += out.residual[i];
            self.external[g[i]] += out.external[i];
        }
        if !tangent {
            return;
        }
        // rotate rows/columns of nodes with a frame: K' = T^T K T
        let km: &mut ElementMatrix = &mut out.matrix;
        for a in 0..9 {
            if let Some(n) = self.frame[conn[a]] {
                let q = [[n[0], n[1]], [n[1], -n[0]]]; // rows: local axes (n, t) in global components
                let (i0, i1) = (2 * a, 2 * a + 1);
                for j in 0..NDOF {
                    let (x, y) = (km[(i0, j)], km[(i1, j)]);
                    km[(i0, j)] = q[0][0] * x + q[0][1] * y;
                    km[(i1, j)] = q[1][0] * x + q[1][1] * y;
                }
                for j in 0..NDOF {
                    let (x, y) = (km[(j, i0)], km[(j, i1)]);
                    km[(j, i0)] = q[0][0] * x + q[0][1] * y;
                    km[(j, i1)] = q[1][0] * x + q[1][1] * y;
                }
            }
        }
        let fixed = &self.fixed;
        for i in 0..NDOF {
            if fixed[g[i]] {
                continue;
            }
            for j in 0..NDOF {
                if fixed[g[j]] && pend[g[j]] != 0.0 {
                    coupling[g[i]] -= km[(i, j)] * pend[g[j]];
                }
            }
        }
        let slots = &self.pattern.element_slots[e];
        let mut k = 0;
        for i in 0..NDOF {
            let fi = fixed[g[i]];
            for j in 0..=i {
                if !fi && !fixed[g[j]] {
                    let v = if i == j {
                        km[(i, i)]
                    } else {
                        0.5 * (km[(i, j)] + km[(j, i)])
                    };
                    self.values[slots[k] as usize] += v;
                }
                k += 1;
            }
        }
    }
}

/// Follower pressure `p` on side `side` of an element: residual -F_ext with
/// F_ext = -p int N (z', -r') 2 pi r dxi (current configuration, outward normal of a
/// counter-clockwise side), and the symmetric tangent of the enclosed-volume potential
/// W = -p pi int r^2 z' dxi (exact when the loaded chain ends on the axis or on nodes with
/// prescribed u_z; see the README).
fn pressure_side(
    geometry: &ElementGeometry,
    u: &[f64; NDOF],
    side: usize,
    p: f64,
    out: &mut ElementOutput,
    tangent: bool,
) {
    let order = geometry.order;
    let loc = SIDE_NODES[side];
    let x: [[f64; 2]; 3] = std::array::from_fn(|k| {
        let a = loc[k];
        [
            geometry.nodes[a][0] + u[2 * a],
            geometry.nodes[a][1] + u[2 * a + 1],
        ]
    });
    let two_pi = 2.0 * std::f64::consts::PI;
    for &(s, w) in order.rule() {
        let (n, dn) = order.basis(s);
        let (mut r, mut dr, mut dz) = (0.0, 0.0, 0.0);
        for k in 0..3 {
            r += n[k] * x[k][0];
            dr += dn[k] * x[k][0];
            dz += dn[k] * x[k][1];
        }
        for a in 0..3 {
            let fa_r = -p * n[a] * dz * two_pi * r * w;
            let fa_z = p * n[a] * dr * two_pi * r * w;
            let (ia, _) = (loc[a], 0);
            out.residual[2 * ia] -= fa_r;
            out.residual[2 * ia + 1] -= fa_z;
            out.external[2 * ia] += fa_r;
            out.external[2 * ia + 1] += fa_z;
            if tangent {
                for b in 0..3 {
                    let ib = loc[b];
                    let c = p * std::f64::consts::PI * w;
                    out.matrix[(2 * ia, 2 * ib)] += c * 2.0 * n[a] * n[b] * dz;
                    out.matrix[(2 * ia, 2 * ib + 1)] += c * 2.0 * r * n[a] * dn[b];
                    out.matrix[(2 * ia + 1, 2 * ib)] += c * 2.0 * r * dn[a] * n[b];
                }
            }
        }
    }
}

/// A factorized tangent stays in use (modified Newton) while every nodal frame's unit normal
/// differs from the one it was factorized in by at most this (per component, ~0.6 degrees):
/// a constraint that follows its node on a curved indenter turns its frame at every iterate.
const FRAME_REUSE_TOLERANCE: f64 = 1e-2;

/// ... and while the pending motion of constrained dofs (which a residual-only assembly
/// leaves out of the free right-hand side) is at most this times the mesh length scale.
const PENDING_REUSE_TOLERANCE: f64 = 1e-8;

/// The error of a failed material update in element `e`.
fn material_error(e: usize) -> impl Fn(crate::material::MaterialFailure) -> Error {
    move |f| Error::Material {
        element: e,
        reason: f.reason,
    }
}

fn check_options(o: &SolverOptions) -> Result<()> {
    let linear_axis = o.formulation.linear_axis_radius.unwrap_or(0.0);
    let checks: [(&'static str, f64, bool, &'static str); 10] = [
        (
            "linear_axis_radius",
            linear_axis,
            linear_axis >= 0.0,
            "must be >= 0 um",
        ),
        (
            "mixed_threshold",
            o.formulation.mixed_threshold,
            o.formulation.mixed_threshold > 0.0,
            "must be > 0",
        ),
        (
            "penalty_factor",
            o.formulation.penalty_factor,
            o.formulation.penalty_factor > 0.0,
            "must be > 0",
        ),
        (
            "constraint_tolerance",
            o.formulation.constraint_tolerance,
            o.formulation.constraint_tolerance > 0.0,
            "must be > 0",
        ),
        (
            "relative_tolerance",
            o.newton.relative_tolerance,
            o.newton.relative_tolerance > 0.0,
            "must be > 0",
        ),
        (
            "tangent_reuse_ratio",
            o.newton.tangent_reuse_ratio,
            (0.0..1.0).contains(&o.newton.tangent_reuse_ratio),
            "must be in [0, 1)",
        ),
        (
            "dt_initial",
            o.steps.dt_initial,
            o.steps.dt_initial > 0.0,
            "must be > 0",
        ),
        (
            "dt_min",
            o.steps.dt_min,
            o.steps.dt_min > 0.0 && o.steps.dt_min <= o.steps.dt_initial,
            "must be in (0, dt_initial]",
        ),
        (
            "dt_max",
            o.steps.dt_max,
            o.steps.dt_max >= o.steps.dt_initial,
            "must be >= dt_initial",
        ),
        (
            "growth",
            o.steps.growth,
            o.steps.growth >= 1.0,
            "must be >= 1",
        ),
    ];
    for (name, value, ok, reason) in checks {
        if !ok || !value.is_finite() {
            return Err(Error::InvalidParameter {
                name,
                value,
                reason,
            });
        }
    }
    Ok(())
}

impl Simulation {
    /// Largest pending constrained motion (um) at a converged solve.
    fn constraint_tolerance(&self) -> f64 {
        1e-13 * self.length
    }

    fn force_tolerance(&self, fscale: f64) -> f64 {
        let o = self.options.newton;
        (self.tolerance_factor * o.relative_tolerance * fscale)
            .max(o.absolute_tolerance * self.g_ref * self.length * self.length)
            .max(self.term_floor)
    }

    /// (max free residual, force scale, max pending) and the right-hand side of a
    /// residual-only pass from the current `residual` (as [`Self::assemble`] computes them).
    fn residual_norms(&mut self) -> Result<(f64, f64, f64)> {
        let (mut rmax, mut fscale, mut pmax) = (0.0f64, 0.0f64, 0.0f64);
        for node in 0..self.mesh.nodes.len() {
            let (dr, dz) = (2 * node, 2 * node + 1);
            let (rr, rz) = (self.residual[dr], self.residual[dz]);
            let (lr, lz) = match self.frame[node] {
                None => (rr, rz),
                Some(n) => (n[0] * rr + n[1] * rz, n[1] * rr - n[0] * rz),
            };
            fscale = fscale
                .max(self.external[dr].abs())
                .max(self.external[dz].abs());
            for (d, l) in [(dr, lr), (dz, lz)] {
                if self.fixed[d] {
                    let pend = self.pending(d);
                    fscale = fscale.max(l.abs());
                    pmax = pmax.max(pend.abs());
                    self.rhs[d] = pend * self.values[self.pattern.diag_slot[d]];
                } else {
                    rmax = rmax.max(l.abs());
                    self.rhs[d] = -l;
                }
            }
        }
        if !rmax.is_finite() || !fscale.is_finite() {
            return Err(Error::NonFinite { what: "residual" });
        }
        Ok((rmax, fscale, pmax))
    }

    fn pending(&self, d: usize) -> f64 {
        if self.fixed[d] {
            self.target[d] - self.local_value(&self.u, d)
        } else {
            0.0
        }
    }

    /// Newton solve at time `t` (step `dt`) from the current `u`, constraints set.
    /// Returns the iterations made.
    /// With `residual_current`, `residual` already holds the residual at `u` (after a
    /// multiplier update) and is not assembled again unless a tangent is needed.
    fn newton(
        &mut self,
        t: f64,
        dt: f64,
        trace: &mut Vec<f64>,
        residual_current: bool,
        hook: &mut dyn ActiveSet,
    ) -> Result<usize> {
        let o = self.options.newton;
        let disp_tol = self.constraint_tolerance();
        // modified Newton: keep the last factorization (same constrained dofs, frames within
        // FRAME_REUSE_TOLERANCE, pending constrained motion below PENDING_REUSE_TOLERANCE)
        // while it contracts the residual by `tangent_reuse_ratio`
        let pending_max = (0..self.pattern.n).fold(0.0f64, |m, d| m.max(self.pending(d).abs()));
        let pend_tol = PENDING_REUSE_TOLERANCE * self.length;
        let mut fresh = !self.factor_valid || pending_max > pend_tol;
        let (mut rmax, mut fscale, mut pmax) = if residual_current && !fresh {
            self.residual_norms()?
        } else {
            self.assemble(t, dt, fresh, hook)?
        };
        // a constraint that followed its node (curved contact) invalidates the factorization
        if !self.factor_valid && !fresh {
            fresh = true;
            (rmax, fscale, pmax) = self.assemble(t, dt, true, hook)?;
        }
        let n = self.pattern.n;
        let mut du = vec![0.0; n];
        let mut u0 = vec![0.0; n];
        trace.clear();
        trace.push(rmax);
        for it in 0..o.max_iterations {
            if pmax <= disp_tol && rmax <= self.force_tolerance(fscale) {
                return Ok(it);
            }
            if self.cholesky.is_none() {
                let clock = Instant::now();
                self.cholesky = Some(Cholesky::analyse(&self.pattern)?);
                self.stats.symbolic_factorizations += 1;
                self.stats.factorization_seconds += clock.elapsed().as_secs_f64();
            }
            let Some(chol) = self.cholesky.as_mut() else {
                return Err(Error::Factorization {
                    reason: "no symbolic factorization".into(),
                });
            };
            if fresh {
                let clock = Instant::now();
                // A tangent that is not positive definite (a non-positive pivot: a softening
                // material or contact curvature far from equilibrium) is shifted on its free
                // diagonal by 1e-6, 1e-4, 1e-2 of the largest entry: Newton on the exact residual
                // with a damped tangent, instead of a cut-back.
                let mut shift = 0;
                self.factor_valid = false;
                while let Err(e) = chol.factorize(&self.pattern, &self.values) {
                    if shift == 3 || !matches!(e, Error::Factorization { .. }) {
                        return Err(e);
                    }
                    let slots = &self.pattern.diag_slot;
                    let dmax = (0..n)
                        .filter(|&d| !self.fixed[d])
                        .fold(0.0f64, |m, d| m.max(self.values[slots[d]].abs()));
                    let delta = dmax * 10f64.powi(-6 + 2 * shift);
                    for d in (0..n).filter(|&d| !self.fixed[d]) {
                        self.values[slots[d]] += delta;
                    }
                    shift += 1;
                    self.stats.factorizations += 1;
                }
                self.stats.factorizations += 1;
                self.stats.factorization_seconds += clock.elapsed().as_secs_f64();
                self.factor_valid = true;
                self.factor_fixed.clone_from(&self.fixed);
                self.factor_frame.clone_from(&self.frame);
            }
            let clock = Instant::now();
            du.copy_from_slice(&self.rhs);
            chol.solve(&mut du)?;
            self.stats.solve_seconds += clock.elapsed().as_secs_f64();
            for (d, x) in du.iter_mut().enumerate() {
                if self.fixed[d] {
                    *x = self.pending(d);
                }
            }
            for (node, fr) in self.frame.iter().enumerate() {
                if let Some(nv) = fr {
                    let (a, b) = (du[2 * node], du[2 * node + 1]);
                    du[2 * node] = a * nv[0] + b * nv[1];
                    du[2 * node + 1] = a * nv[1] - b * nv[0];
                }
            }
            if du.iter().any(|x| !x.is_finite()) {
                return Err(Error::NonFinite {
                    what: "Newton increment",
                });
            }
            let dnorm = du.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            u0.copy_from_slice(&self.u);
            let r0 = rmax;
            let constrained_step = pmax > disp_tol;
            // slope of the energy along du: s(alpha) = du . R(u0 + alpha du)
            let s0: f64 = du.iter().zip(&self.residual).map(|(a, b)| a * b).sum();
            let mut alpha = 1.0;
            let mut backtracks = 0;
            loop {
                for ((u, a), d) in self.u.iter_mut().zip(&u0).zip(&du) {
                    *u = a + alpha * d;
                }
                match self.assemble(t, dt, false, hook) {
                    Ok((r, f, p)) => {
                        let s1: f64 = du.iter().zip(&self.residual).map(|(a, b)| a * b).sum();
                        let accept = !o.line_search
                            || constrained_step
                            || r <= self.force_tolerance(f)
                            || backtracks >= o.max_backtracks
                            || (s1.abs() <= 0.8 * s0.abs() && r < 1e3 * r0)
                            || r <= 0.5 * r0;
                        if accept {
                            rmax = r;
                            fscale = f;
                            pmax = p;
                            break;
                        }
                        // secant on the slope (s changes sign at the energy minimum along du)
                        let next = if s0 != s1 {
                            alpha * s0 / (s0 - s1)
                        } else {
                            0.5 * alpha
                        };
                        alpha = if next.is_finite() {
                            next.clamp(0.1 * alpha, 0.9 * alpha)
                        } else {
                            0.5 * alpha
                        };
                    }
                    Err(
                        Error::ElementInverted { .. }
                        | Error::NonFinite { .. }
                        | Error::Material { .. },
                    ) if backtracks < o.max_backtracks => {
                        alpha *= 0.5;
                    }
                    Err(e) => return Err(e),
                }
                backtracks += 1;
            }
            self.stats.newton_iterations += 1;
            self.stats.line_search_backtracks += backtracks;
            trace.push(rmax);
            // the next iteration (if any) with the tangent here unless this one contracted well
            fresh = backtracks > 0
                || pmax > pend_tol
                || !self.factor_valid
                || !(rmax <= o.tangent_reuse_ratio * r0);
            if fresh && !(pmax <= disp_tol && rmax <= self.force_tolerance(fscale)) {
                (rmax, fscale, pmax) = self.assemble(t, dt, true, hook)?;
            }
            // round-off floor: the increment no longer moves anything
            if alpha == 1.0
                && dnorm <= 1e-14 * self.length
                && pmax <= disp_tol
                && rmax <= 1e3 * self.force_tolerance(fscale)
            {
                return Ok(it + 1);
            }
        }
        if pmax <= disp_tol && rmax <= self.force_tolerance(fscale) {
            return Ok(o.max_iterations);
        }
        Err(Error::NewtonDiverged {
            time: t,
            iterations: o.max_iterations,
            residual: rmax,
        })
    }

    fn restore(&mut self) {
        self.factor_valid = false;
        self.u.copy_from_slice(&self.u_n);
        self.lambda.copy_from_slice(&self.lambda_n);
    }

    /// One step from the current time to `t_new` (s): predictor, Newton, multiplier
    /// (Uzawa) updates of incompressible elements, and active-set passes of `hook`. On
    /// failure the last converged state is kept.
    pub fn step(&mut self, t_new: f64, hook: &mut dyn ActiveSet) -> Result<StepReport> {
        let mut trace = Vec::new();
        self.step_traced(t_new, hook, &mut trace)
    }

    /// As [`Simulation::step`], also returning in `trace` the residual norms (nN, max over
    /// free dofs) of the step's first Newton solve, one per iteration (convergence studies).
    pub fn step_traced(
        &mut self,
        t_new: f64,
        hook: &mut dyn ActiveSet,
        trace: &mut Vec<f64>,
    ) -> Result<StepReport> {
        let dt = t_new - self.time;
        if !(dt > 0.0) || !t_new.is_finite() {
            return Err(Error::InvalidParameter {
                name: "t_new",
                value: t_new,
                reason: "must be finite and after the current time",
            });
        }
        let r = self.step_inner(t_new, dt, hook, trace);
        if r.is_err() {
            self.restore();
        }
        r
    }

    fn step_inner(
        &mut self,
        t_new: f64,
        dt: f64,
        hook: &mut dyn ActiveSet,
        trace: &mut Vec<f64>,
    ) -> Result<StepReport> {
        self.prepare_step_cache(dt)?;
        self.u.copy_from_slice(&self.u_n);
        if self.options.steps.extrapolate && self.dt_prev > 0.0 {
            let s = dt / self.dt_prev;
            for ((u, a), b) in self.u.iter_mut().zip(&self.u_n).zip(&self.u_prev) {
                *u += s * (a - b);
            }
        }
        self.lambda.copy_from_slice(&self.lambda_n);
        if self.options.steps.extrapolate && self.dt_prev > 0.0 {
            let s = dt / self.dt_prev;
            for ((l, a), b) in self
                .lambda
                .iter_mut()
                .zip(&self.lambda_n)
                .zip(&self.lambda_prev)
            {
                for c in 0..3 {
                    l[c] += s * (a[c] - b[c]);
                }
            }
        }
        {
            let view = StateView {
                time: t_new,
                reference: &self.mesh.nodes,
                displacement: &self.u,
                residual: &self.residual,
                converged: false,
                constraint_tolerance: self.constraint_tolerance(),
            };
            hook.update(&view, &mut self.extra);
        }
        self.set_constraints(t_new)?;
        let fo = self.options.formulation;
        let (mut iterations, mut uzawa, mut passes, mut max_solve) = (0, 0, 0, 0);
        // the Uzawa budget is per active-set pass: a new set restarts the multiplier updates
        let mut pass_uzawa = 0;
        // With incompressible regions, the Newton solves between multiplier updates are only
        // converged loosely (`uzawa_newton_factor` x the tolerance); the last one fully.
        let mut loose = !self.lambda.is_empty();
        let mut residual_current = false;
        loop {
            let mut scratch = Vec::new();
            let tr = if uzawa == 0 && passes == 0 {
                &mut *trace
            } else {
                &mut scratch
            };
            self.tolerance_factor = if loose { fo.uzawa_newton_factor } else { 1.0 };
            let result = self.newton(t_new, dt, tr, residual_current, hook);
            residual_current = false;
            self.tolerance_factor = 1.0;
            let it = result?;
            iterations += it;
            max_solve = max_solve.max(it);
            if !self.lambda.is_empty() {
                let mut viol: f64 = 0.0;
                for (e, &li) in self.lambda_index.iter().enumerate() {
                    if li != usize::MAX {
                        viol = self.element_dilatation[e]
                            .iter()
                            .fold(viol, |m, x| m.max(x.abs()));
                    }
                }
                if viol > fo.constraint_tolerance {
                    if pass_uzawa >= fo.max_uzawa {
                        return Err(Error::ConstraintNotConverged {
                            time: t_new,
                            updates: uzawa,
                            violation: viol,
                        });
                    }
                    for (e, &li) in self.lambda_index.iter().enumerate() {
                        if li != usize::MAX {
                            // the residual is linear in the multipliers: R += G^T dlambda
                            let p = self.element_mean_stress[e];
                            let l = self.lambda[li];
                            let d = nalgebra::Vector3::new(p[0] - l[0], p[1] - l[1], p[2] - l[2]);
                            let dr = self.pressure_coupling[li].transpose() * d;
                            let conn = &self.mesh.elements[e];
                            for (i, x) in dr.iter().enumerate() {
                                self.residual[2 * conn[i / 2] + i % 2] += x;
                            }
                            self.element_mean_stress[e] = std::array::from_fn(|c| p[c] + d[c]);
                            self.lambda[li] = p;
                        }
                    }
                    residual_current = true;
                    uzawa += 1;
                    pass_uzawa += 1;
                    self.stats.uzawa_updates += 1;
                    // near the tolerance, loose solves would limit the attainable |J - 1|
                    if viol < 1e3 * fo.constraint_tolerance {
                        loose = false;
                    }
                    continue;
                }
                if loose {
                    loose = false;
                    continue;
                }
            }
            let changed = {
                let view = StateView {
                    time: t_new,
                    reference: &self.mesh.nodes,
                    displacement: &self.u,
                    residual: &self.residual,
                    converged: true,
                    constraint_tolerance: self.constraint_tolerance(),
                };
                hook.update(&view, &mut self.extra)
            };
            if changed {
                passes += 1;
                pass_uzawa = 0;
                self.stats.active_set_passes += 1;
                if passes > 100 {
                    return Err(Error::ActiveSetNotConverged {
                        time: t_new,
                        passes,
                    });
                }
                self.set_constraints(t_new)?;
                continue;
            }
            break;
        }
        // accept
        self.accept_state(dt)?;
        std::mem::swap(&mut self.u_prev, &mut self.u_n);
        self.u_n.copy_from_slice(&self.u);
        std::mem::swap(&mut self.state_n, &mut self.state_new);
        std::mem::swap(&mut self.lambda_prev, &mut self.lambda_n);
        self.lambda_n.copy_from_slice(&self.lambda);
        self.dt_prev = dt;
        self.time = t_new;
        self.stats.steps += 1;
        self.stats.free_dofs = self.fixed.iter().filter(|f| !**f).count();
        Ok(StepReport {
            iterations,
            max_solve_iterations: max_solve,
            uzawa,
        })
    }

    /// Runs the protocol to the last sample time with adaptive steps (cut-back by 4 on
    /// failure, growth after easy steps), stepping exactly on sample times and on the kinks
    /// of every history. See [`Simulation::run_with`] for an active-set hook.
    pub fn run(&mut self, outputs: &Outputs) -> Result<RunOutput> {
        self.run_with(outputs, &mut NoActiveSet)
    }

    /// [`Simulation::run`] with an active-set hook (contact).
    pub fn run_with(&mut self, outputs: &Outputs, hook: &mut dyn ActiveSet) -> Result<RunOutput> {
        let wall = Instant::now();
        for w in outputs.sample_times.windows(2) {
            if !(w[1] > w[0]) {
                return Err(Error::InvalidParameter {
                    name: "sample_times",
                    value: w[1],
                    reason: "must increase strictly",
                });
            }
        }
        if let Some(&t0) = outputs.sample_times.first()
            && (!(t0 >= self.time) || !t0.is_finite())
        {
            return Err(Error::InvalidParameter {
                name: "sample_times",
                value: t0,
                reason: "must be finite and not before the current time",
            });
        }
        for name in &outputs.reaction_sets {
            if !self.mesh.node_sets.contains_key(name) {
                return Err(Error::UnknownNodeSet { name: name.clone() });
            }
        }
        for name in &outputs.surfaces {
            if !self.mesh.edge_sets.contains_key(name) {
                return Err(Error::UnknownEdgeSet { name: name.clone() });
            }
        }
        let t_end = outputs.sample_times.last().copied().unwrap_or(self.time);
        let mut breaks: Vec<(f64, bool)> =
            outputs.sample_times.iter().map(|&t| (t, true)).collect();
        for h in self
            .histories
            .iter()
            .map(|h| h.breakpoints())
            .chain(self.pressures.iter().map(|p| p.history.breakpoints()))
        {
            for &t in h {
                if t > self.time && t < t_end && !outputs.sample_times.contains(&t) {
                    breaks.push((t, false));
                }
            }
        }
        breaks.sort_by(|a, b| a.0.total_cmp(&b.0));
        breaks.dedup_by(|a, b| a.0 == b.0);
        let so = self.options.steps;
        let mut dt = so.dt_initial;
        let mut out = RunOutput {
            reaction_sets: outputs.reaction_sets.clone(),
            ..Default::default()
        };
        let mut last_error = String::new();
        for &(tb, is_sample) in &breaks {
            while self.time < tb {
                let mut t_try = (self.time + dt).min(tb);
                if tb - t_try < 0.2 * dt {
                    t_try = tb;
                }
                match self.step(t_try, hook) {
                    Ok(rep) => {
                        if rep.max_solve_iterations <= so.easy_iterations {
                            dt = (dt * so.growth).min(so.dt_max);
                        }
                    }
                    Err(e @ Error::InvalidParameter { .. }) => return Err(e),
                    Err(e) => {
                        self.stats.cutbacks += 1;
                        last_error = e.to_string();
                        dt = 0.25 * (t_try - self.time);
                        if dt < so.dt_min {
                            return Err(Error::StepFailed {
                                time: self.time,
                                dt,
                                reason: last_error,
                            });
                        }
                    }
                }
            }
            if is_sample {
                let mut reactions = Vec::with_capacity(outputs.reaction_sets.len());
                for name in &outputs.reaction_sets {
                    reactions.push(self.reaction(name)?);
                }
                out.samples.push(Sample {
                    time: tb,
                    reactions,
                });
                if outputs.surface_times.contains(&tb) {
                    for name in &outputs.surfaces {
                        out.surfaces.push(SurfaceSnapshot {
                            time: tb,
                            edge_set: name.clone(),
                            points: self.deformed_surface(name)?,
                        });
                    }
                }
            }
        }
        let _ = last_error;
        self.stats.wall_seconds += wall.elapsed().as_secs_f64();
        out.stats = self.stats.clone();
        Ok(out)
    }
}
