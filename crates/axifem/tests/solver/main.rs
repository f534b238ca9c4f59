//! Solver-level tests: element consistency, Newton convergence, what a scene allocates,
//! rotated nodal constraints, adaptive stepping, error messages.
#[path = "../common/mod.rs"]
mod common;

mod active_set_hook;
mod element_tangent;
mod errors;
mod newton_convergence;
mod rotated_constraint;
mod scene_allocation;
mod time_stepping;
