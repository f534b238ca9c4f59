//! Rigid indenters and exact frictionless contact: Hertz, Lee-Radok, exactness of
//! the Lagrange-multiplier active set (zero gap at active nodes, non-negative multipliers,
//! equilibrium with the support), mesh convergence, plate supports and hard cases.

mod common;
mod convergence;
mod exactness;
mod gap_tolerance;
mod hard;
mod hertz;
mod lee_radok;
mod methods;
mod plate;
mod rewind;
mod sharp_newton;
