//! Invariants of the discrete update under proptest: objectivity, symmetry, SPD and det(mu)
//! conservation of every conformation tensor, and the consistent tangent against central
//! finite differences.

#[path = "../common/mod.rs"]
mod common;

mod objectivity;
mod tangent;
