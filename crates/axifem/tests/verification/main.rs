//! Verification against closed forms (one binary, one module per reference).
#[path = "../common/mod.rs"]
mod common;

mod lame_thick_sphere;
mod neo_hookean_sphere;
mod patch_test;
