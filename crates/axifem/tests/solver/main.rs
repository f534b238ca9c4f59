//! Solver-level tests: element consistency, Newton convergence, what a scene allocates,
//! rotated nodal constraints, adaptive stepping, the account of new tangents, error messages.
#[path = "../common/mod.rs"]
mod common;

mod active_set_hook;
mod element_tangent;
mod errors;
mod newton_convergence;
mod rotated_constraint;
mod scene_allocation;
mod tangent_reuse;
mod time_stepping;
