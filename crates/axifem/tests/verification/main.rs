//! Verification against closed forms (one binary, one module per reference).
#[path = "../common/mod.rs"]
mod common;

mod homogeneous_relaxation;
mod incompressible_limit;
mod lame_thick_sphere;
mod mesh_convergence;
mod neo_hookean_sphere;
mod patch_test;
mod sls_sphere_correspondence;
