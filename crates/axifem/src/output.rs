//! Results and solver statistics.

/// Counters and timings of a simulation (seconds are wall-clock, except `material_seconds`,
/// which sums the time spent in material updates over all threads).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SolverStats {
    /// Nodal dofs, 2 x nodes (constrained ones included: the pattern is fixed).
    pub dofs: usize,
    /// Unconstrained dofs at the last step.
    pub free_dofs: usize,
    /// Elements.
    pub elements: usize,
    /// Mixed u-p elements.
    pub mixed_elements: usize,
    /// Stored pressure unknowns (3 multipliers per exactly incompressible element).
    pub pressure_unknowns: usize,
    /// Stored internal variables (f64 per state, all quadrature points).
    pub internal_variables: usize,
    /// Nonzeros of the lower triangle of the tangent.
    pub nonzeros: usize,
    /// Converged steps.
    pub steps: usize,
    /// Newton iterations (factorizations + solves).
    pub newton_iterations: usize,
    /// Step cut-backs.
    pub cutbacks: usize,
    /// Augmented-Lagrangian multiplier updates.
    pub uzawa_updates: usize,
    /// Active-set passes (contact).
    pub active_set_passes: usize,
    /// Line-search halvings.
    pub line_search_backtracks: usize,
    /// Assemblies (residual + tangent).
    pub assemblies: usize,
    /// The assemblies that built a tangent, and why.
    #[serde(default)]
    pub tangents: TangentAccount,
    /// Symbolic analyses.
    pub symbolic_factorizations: usize,
    /// Numeric factorizations.
    pub factorizations: usize,
    /// Time in assembly (element loop + scatter), s.
    pub assembly_seconds: f64,
    /// The part of `assembly_seconds` in assemblies with a tangent, s.
    #[serde(default)]
    pub tangent_assembly_seconds: f64,
    /// Time in numeric (and symbolic) factorization, s.
    pub factorization_seconds: f64,
    /// Time in triangular solves, s.
    pub solve_seconds: f64,
    /// Time in material updates (summed over threads), s.
    pub material_seconds: f64,
    /// Wall time inside `run`, s.
    pub wall_seconds: f64,
}

/// How a run built its tangents. Newton reuses its last factorization (modified Newton)
/// until it has a reason for a new tangent; each new tangent is counted under the first
/// reason that holds, so that the three reasons add up to `assemblies` (in a run without
/// failed assemblies).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct TangentAccount {
    /// Assemblies that built the tangent too (the others built the residual alone).
    pub assemblies: usize,
    /// No usable factorization: the first solve, or the constrained dofs or their frames
    /// had changed (contact, a frame that followed its node on a curved indenter).
    pub for_constraints: usize,
    /// Constrained dofs still had motion pending (a prescribed increment, a contact target
    /// that moved), which a residual-only pass leaves out of the free right-hand side.
    pub for_motion: usize,
    /// The last iteration contracted the residual by less than
    /// [`crate::NewtonOptions::tangent_reuse_ratio`], or its line search backtracked.
    pub for_contraction: usize,
}

/// Recorded values at one sample time.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Sample {
    /// Time, s (exactly the requested sample time; interpolated between steps with
    /// [`crate::Sampling::Interpolated`]).
    pub time: f64,
    /// Total reaction (r, z) in nN on each requested node set (same order as
    /// `RunOutput::reaction_sets`): the force the constraints apply to the body.
    pub reactions: Vec<[f64; 2]>,
    /// The active-set hook's observed forces ([`crate::ActiveSet::observed_forces`], nN).
    #[serde(default)]
    pub observed: Vec<f64>,
}

/// Deformed coordinates of an edge set at one time.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SurfaceSnapshot {
    /// Time, s.
    pub time: f64,
    /// Edge set name.
    pub edge_set: String,
    /// Ordered (r, z) of the set's nodes, um.
    pub points: Vec<[f64; 2]>,
}

/// Everything [`crate::Simulation::run`] records.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunOutput {
    /// Node sets of `Sample::reactions`.
    pub reaction_sets: Vec<String>,
    /// One per sample time.
    pub samples: Vec<Sample>,
    /// Surfaces at the requested times.
    pub surfaces: Vec<SurfaceSnapshot>,
    /// Statistics at the end of the run (cumulative over the simulation).
    pub stats: SolverStats,
}
