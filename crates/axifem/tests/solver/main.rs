//! Solver-level tests: element consistency, Newton convergence, what a scene allocates,
//! rotated nodal constraints.
#[path = "../common/mod.rs"]
mod common;

mod element_tangent;
mod newton_convergence;
mod rotated_constraint;
mod scene_allocation;
