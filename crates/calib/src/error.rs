//! The crate's error type.

use thiserror::Error;

use std::path::PathBuf;

use crate::files::FileError;

/// Everything that can go wrong in `calib`. Each message is one line that names the key
/// (`section.key`) and says what a valid value is.
#[derive(Debug, Error)]
pub enum Error {
    /// Reading, parsing or writing a file.
    #[error(transparent)]
    File(#[from] FileError),
    /// An experiment file or its metadata is invalid (the message says what to fix).
    #[error(transparent)]
    Experiment(#[from] ExperimentError),
    /// A scene value is out of range or inconsistent with another.
    #[error("{key} = {value}: {requirement}")]
    Invalid {
        /// `section.key`, e.g. `protocol.depth_um`.
        key: String,
        /// The value given, as written.
        value: String,
        /// What a valid value is.
        requirement: String,
    },
    /// A `[[material]]` table is invalid.
    #[error("material for region \"{region}\": {source}")]
    Material {
        /// Its region.
        region: String,
        /// The material error (names the key inside the table).
        source: tnt_constitutive::TntError,
    },
    /// The finite element solver failed (the message says where and why).
    #[error("simulation failed: {0}")]
    Solver(#[from] axifem::Error),
    /// The solver failed with a sphere indenter pressed deeper than 1.5 radii, where the
    /// surface mesh under the tip can fold (node-to-surface contact with quadratic surface
    /// edges; see docs/verification.md, "Known limits, measured").
    #[error(
        "simulation failed: {source}; the sphere indenter (radius_um = {radius_um}) was \
         {depth_um:.3} um deep, more than 1.5 times its radius, where the surface mesh under \
         the tip can fold (sooner in a soft, nearly incompressible layer): use a smaller \
         protocol.depth_um or a larger radius (a finer [mesh] reaches somewhat deeper)"
    )]
    DeepSphere {
        /// The solver's error.
        source: axifem::Error,
        /// Indenter radius, um.
        radius_um: f64,
        /// Depth at the last converged state, um.
        depth_um: f64,
    },
    /// A run that failed deep under a sphere ([`Error::DeepSphere`]) was repeated with the
    /// elements within one indenter radius of the axis bilinear (`[mesh]
    /// linear_axis_radius_um`, [`crate::simulate()`]), and that failed too.
    #[error(
        "{first}; repeated with the elements within {radius_um} um of the axis bilinear \
         ([mesh] linear_axis_radius_um), it failed too: {retry}"
    )]
    FallbackFailed {
        /// The first (Q9) run's error.
        first: Box<Error>,
        /// The repeated run's error.
        retry: Box<Error>,
        /// The linear zone's radius, um.
        radius_um: f64,
    },
    /// A sphere indenter went through the surface between its nodes (node-to-surface
    /// contact constrains only the nodes): deeper than [`crate::simulate::EDGE_OVERRUN_RADII`]
    /// of its radius at some sample. The surface under the tip was too coarse for the
    /// deformation, and the forces from there on are wrong (measured: 20-64 % low).
    #[error(
        "the sphere indenter (radius_um = {radius_um}) passed {penetration_um:.3} um into the \
         surface between its nodes at t = {time_s} s (depth {depth_um:.3} um): the surface \
         mesh under the tip is too coarse for this deformation and the forces from there on \
         are wrong; use a finer [mesh] (preset \"balanced\" refines the tip) or a smaller \
         protocol.depth_um"
    )]
    EdgeOverrun {
        /// Indenter radius, um.
        radius_um: f64,
        /// Largest penetration between nodes at that sample, um.
        penetration_um: f64,
        /// The first sample time with the overrun, s.
        time_s: f64,
        /// Depth at that sample, um.
        depth_um: f64,
    },
    /// The scene asks for something this version cannot simulate yet.
    #[error("{key} = {value}: {reason}")]
    Unsupported {
        /// `section.key`.
        key: String,
        /// The value given.
        value: String,
        /// Why, and what to use instead.
        reason: String,
    },
    /// An option of a calibration or a command is invalid (named as on the command line).
    #[error("{option} {value}: {requirement}")]
    Option {
        /// The option, e.g. `--fix`.
        option: String,
        /// The value given.
        value: String,
        /// What a valid value is.
        requirement: String,
    },
    /// A trained model directory cannot be read.
    #[error(
        "model {}: {source} (a directory written by `oocyte train`, e.g. models/oocyte-flat)",
        dir.display()
    )]
    Model {
        /// The directory.
        dir: std::path::PathBuf,
        /// What the surrogate crate reported.
        source: Box<surrogate::Error>,
    },
    /// A scene file of a trained model directory (`scene_<history>.toml`,
    /// [`crate::calibrate::ModelScenes`]) cannot be read, is not a valid scene, or does not
    /// fit the history it belongs to.
    #[error("{}", model_scene_message(.file, .history, .source))]
    ModelScene {
        /// The scene file.
        file: PathBuf,
        /// The history (template name) it is the scene of.
        history: String,
        /// What is wrong with it.
        source: Box<Error>,
    },
    /// The surrogate network failed (a model that does not fit its inputs, a bad dataset).
    #[error(transparent)]
    Surrogate(Box<surrogate::Error>),
    /// A folder given as a batch of experiments holds none.
    #[error("{}: no *.csv experiments in this folder", .0.display())]
    NoExperiments(std::path::PathBuf),
    /// Geometry or mesh options are invalid, or a mesh cannot be built or read.
    #[error("{context}: {source}")]
    Geometry {
        /// Which section, e.g. `mesh` or `geometry.mesh_file`.
        context: String,
        /// The geometry error.
        source: oocyte_geom::GeomError,
    },
}

impl From<surrogate::Error> for Error {
    fn from(e: surrogate::Error) -> Self {
        Error::Surrogate(Box::new(e))
    }
}

/// The one line of [`Error::ModelScene`]: the file first (a read or parse error names it
/// already), what is wrong, and what to do.
fn model_scene_message(file: &std::path::Path, history: &str, source: &Error) -> String {
    let what = match source {
        Error::File(FileError::Read { .. } | FileError::Toml { .. }) => source.to_string(),
        _ => format!("{}: {source}", file.display()),
    };
    format!(
        "{what}; it is the scene of the model's history `{history}`, written by `oocyte \
         train`: fix it so that `oocyte simulate` accepts it (docs/scene.md), or train the \
         model again"
    )
}

/// `Result` with this crate's [`enum@Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

pub(crate) fn invalid(key: &str, value: impl ToString, requirement: impl Into<String>) -> Error {
    Error::Invalid {
        key: key.to_string(),
        value: value.to_string(),
        requirement: requirement.into(),
    }
}

/// What is wrong with an experiment file; every message is one line naming the file and
/// saying what to fix.
#[derive(Debug, Error)]
pub enum ExperimentError {
    /// The file cannot be read.
    #[error("{path}: cannot read: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Wrong or missing header.
    #[error(
        "{path}: header is `{found}`: expected `time_s,depth_um,force_nN` (or `time_s,position_um,force_nN` for raw indenter positions)"
    )]
    Header {
        /// The file.
        path: PathBuf,
        /// The first non-comment line.
        found: String,
    },
    /// Too few data rows.
    #[error("{path}: {rows} data rows: need at least {needed} rows of time_s,depth_um,force_nN")]
    TooShort {
        /// The file.
        path: PathBuf,
        /// Rows found.
        rows: usize,
        /// Rows needed.
        needed: usize,
    },
    /// A cell is not a number, or a row has the wrong number of cells.
    #[error("{path}:{line}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// Time does not increase.
    #[error(
        "{path}:{line}: time {time} s is not after the previous row's {previous} s: rows must be in strictly increasing time"
    )]
    TimeOrder {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// This row's time, s.
        time: f64,
        /// The previous row's time, s.
        previous: f64,
    },
    /// Magnitudes suggest a unit other than the one the column names.
    #[error("{path}: {message}")]
    Units {
        /// The file.
        path: PathBuf,
        /// Which column, what was seen and the conversion to apply.
        message: String,
    },
    /// A contour file or folder cannot be used.
    #[error("{path}: {message}")]
    Contour {
        /// The file or folder.
        path: PathBuf,
        /// What is wrong and what to do.
        message: String,
    },
    /// No contact could be found in the force signal.
    #[error("{path}: no contact found: {message}")]
    NoContact {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// A metadata value is invalid.
    #[error("{origin}: {key} = {value}: {requirement}")]
    Metadata {
        /// Where it came from (a file, a flag, an image).
        origin: String,
        /// The key.
        key: String,
        /// The value as given.
        value: String,
        /// What a valid value is.
        requirement: String,
    },
    /// The sidecar TOML file is malformed.
    #[error(transparent)]
    Sidecar(#[from] crate::files::FileError),
    /// Measuring the geometry from an image failed.
    #[error("{path}: {source}")]
    Image {
        /// The image.
        path: PathBuf,
        /// The measurement error.
        source: oocyte_geom::GeomError,
    },
}
