//! Limits of the TNT law with closed-form answers: neo-Hookean (static network), standard
//! linear solid / Maxwell (small strain), stiff and slow kinetics, convergence order in dt.

#[path = "../common/mod.rs"]
mod common;

mod convergence;
mod direct_eq1;
mod exponential;
mod kinetics_extremes;
mod neo_hookean;
mod sls;
mod sls_random;
