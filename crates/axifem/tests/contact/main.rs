//! Rigid indenters and exact frictionless contact (issue 5): Hertz, and exactness of the
//! Lagrange-multiplier active set (zero gap at active nodes, non-negative multipliers,
//! equilibrium with the support).

mod hertz;
