#![doc = include_str!("../README.md")]
#![deny(missing_docs)]
#![forbid(unsafe_code)]
// `!(x > 0.0)` is deliberate throughout: it rejects NaN as well as non-positive values.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Element kernels index several fixed-size arrays with the same node/dof index.
#![allow(clippy::needless_range_loop)]

pub mod bc;
pub mod contact;
pub mod dense;
pub mod element;
pub mod error;
pub mod material;
pub mod mesh;
pub mod output;
pub mod shape;
mod solver;
pub mod sparse;

pub use bc::{Component, Condition, History, NodalConstraint};
pub use error::{Error, Result};
pub use material::{Constitutive, NeoHookean, StressTangent};
pub use mesh::{BoundaryEdge, Mesh, MeshExt};
pub use output::{RunOutput, Sample, SolverStats, SurfaceSnapshot, TangentAccount};
pub use shape::ElementOrder;
pub use solver::{
    ActiveSet, ElementChoice, FormulationOptions, NewtonOptions, NoActiveSet, NodalTerm, Outputs,
    Parallelism, RegionFormulation, Sampling, Simulation, SolverOptions, StateView, StepOptions,
    StepReport,
};
