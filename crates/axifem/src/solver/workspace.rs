//! The workspace: every buffer the assembly, the factorization and Newton write, sized
//! once from the model and reused by every step.

use crate::element::ElementOutput;
use crate::error::{Error, Result};
use crate::sparse::Cholesky;

use super::hook::NodalTerm;
use super::model::Model;
use super::options::{Parallelism, SolverOptions};

/// Buffers and the numeric half of the linear algebra.
pub(crate) struct Workspace {
    /// Per-step material cache (flat, [`Model::cache_offset`]), valid for the converged
    /// state and the step of the last `prepare_step_cache`.
    pub(crate) step_cache: Vec<f64>,
    /// Tangent values on [`Model::pattern`] (lower triangle, local frames).
    pub(crate) values: Vec<f64>,
    /// Symbolic analysis (once) and numeric factorization of the tangent.
    pub(crate) cholesky: Option<Cholesky>,
    /// `cholesky` holds a factorized tangent of the current constraint set.
    pub(crate) factor_valid: bool,
    /// The constraint set (fixed dofs, nodal frames) of the factorized tangent.
    pub(crate) factor_fixed: Vec<bool>,
    pub(crate) factor_frame: Vec<Option<[f64; 2]>>,
    /// Internal minus external nodal force at the last assembly, global frame (nN).
    pub(crate) residual: Vec<f64>,
    /// External nodal force at the last assembly (loads and the hook's forces), nN.
    pub(crate) external: Vec<f64>,
    /// Right-hand side of the constrained system (local frames).
    pub(crate) rhs: Vec<f64>,
    /// Pending motion of each constrained dof at the last assembly (0 for free dofs), um.
    pub(crate) pending: Vec<f64>,
    /// Value of each pressure load at the assembly's time, kPa.
    pub(crate) load_values: Vec<f64>,
    /// Newton increment and the iterate it starts from.
    pub(crate) du: Vec<f64>,
    pub(crate) u0: Vec<f64>,
    /// Element outputs: one (serial loop) or one per element (rayon loop).
    pub(crate) outputs: Vec<ElementOutput>,
    /// Mean stress (P1 coefficients, kPa) and projected dilatation of each element at the
    /// last assembly.
    pub(crate) element_mean_stress: Vec<[f64; 3]>,
    pub(crate) element_dilatation: Vec<[f64; 3]>,
    /// The hook's nodal terms of the last assembly.
    pub(crate) terms: Vec<NodalTerm>,
    /// Nodes carrying a nodal stiffness in the last assembled tangent (a change makes a
    /// reused factorization stale: a penalty node entering or leaving contact).
    pub(crate) term_nodes: Vec<usize>,
    /// Round-off floor of the residual (nN) from the hook's nodal stiffness (penalty).
    pub(crate) term_floor: f64,
    /// 1, or larger during intermediate Uzawa passes (loose inner solves).
    pub(crate) tolerance_factor: f64,
    /// Dedicated rayon pool of the element loop, if asked for.
    pub(crate) pool: Option<rayon::ThreadPool>,
}

impl Workspace {
    /// Buffers for `model`; errors if a requested thread pool cannot be built.
    pub(crate) fn try_new(model: &Model, options: &SolverOptions) -> Result<Workspace> {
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
        let n_el = model.mesh.elements.len();
        let n_dofs = 2 * model.mesh.nodes.len();
        let outputs = match options.parallelism {
            Parallelism::Serial => vec![ElementOutput::default()],
            Parallelism::Rayon { .. } => vec![ElementOutput::default(); n_el],
        };
        Ok(Workspace {
            step_cache: vec![0.0; model.cache_len()],
            values: vec![0.0; model.pattern.nnz()],
            cholesky: None,
            factor_valid: false,
            factor_fixed: Vec::new(),
            factor_frame: Vec::new(),
            residual: vec![0.0; n_dofs],
            external: vec![0.0; n_dofs],
            rhs: vec![0.0; n_dofs],
            pending: vec![0.0; n_dofs],
            load_values: vec![0.0; model.pressures.len()],
            du: vec![0.0; model.pattern.n],
            u0: vec![0.0; model.pattern.n],
            outputs,
            element_mean_stress: vec![[0.0; 3]; n_el],
            element_dilatation: vec![[0.0; 3]; n_el],
            terms: Vec::new(),
            term_nodes: Vec::new(),
            term_floor: 0.0,
            tolerance_factor: 1.0,
            pool,
        })
    }
}
