//! # oocyte
//!
//! Mechanical profiling of cells by indentation: the facade of the workspace and the home of
//! the `oocyte` command-line tool.
//!
//! - [`constitutive`]: the Transient Network Theory material law and the material-point driver.
//! - [`calib`]: the stable API: scenes, simulations, calibrations.
//! - [`files`]: reading inputs with one-line errors and writing outputs atomically.
//!
//! Units everywhere: length um, time s, stress kPa, force nN, rates 1/s.
//!
//! ```
//! use oocyte::constitutive::{driver, Material};
//! let m = Material::neo_hookean(1.0, 100.0)?;
//! let p = driver::PointProtocol { path: driver::LoadPath::SimpleShear { rate: 0.1 }, t_end: 1.0, hold: 0.0, dt: 1.0 };
//! let run = driver::run_point(&m, &p, &driver::DriverOptions::default())?;
//! assert!((run.samples[1].stress[(0, 1)] - 0.1).abs() < 1e-6);
//! # Ok::<(), oocyte::constitutive::TntError>(())
//! ```

pub use calib;
pub use calib::files;
pub use calib::tnt_constitutive as constitutive;
