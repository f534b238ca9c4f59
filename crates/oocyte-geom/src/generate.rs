//! Structured, graded Q9 meshes of spherical cells (O-grid / butterfly topology).
//!
//! The cross-section is split into a rectangular **core block** touching the axis
//! (`[0, a] x [-a, a]` for a half section, `[0, a] x [0, a]` for a quarter, with
//! `a = core_block_fraction * R_inner`) and a **ring** around it whose angular lines run from the
//! core boundary to the outer circle. The ring is cut into concentric layers (zona and
//! cytoplasm for an oocyte); every layer boundary is a true circle and every node on it,
//! mid-side nodes included, lies on the circle. No element is degenerate at the axis or
//! at the centre.
//!
//! Grading: along the outer surface the element size grows from
//! [`MeshOptions::size_at_pole_um`] at the top pole `(0, R)` geometrically with ratio
//! [`MeshOptions::growth`] up to [`MeshOptions::size_far_um`] (with ratio
//! [`MeshOptions::refine_growth`] inside an optional refined zone of extent
//! [`MeshOptions::refine_radius_um`] around the pole); through the thickness the
//! same size law applies with depth below the top pole, blended toward a uniform layer
//! spacing away from the pole. The core boundary is divided uniformly, so the ring relaxes
//! the surface grading inward.

use std::collections::BTreeMap;
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

use serde::{Deserialize, Serialize};

use crate::error::{GeomError, Result, finite, positive};
use crate::mesh::{BoundaryEdge, Mesh, q9};

/// Which part of the axisymmetric cross-section is meshed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Section {
    /// Polar angle 0..pi from the top pole (whole cell; pipette or plate support).
    #[default]
    Half,
    /// Polar angle 0..pi/2, the upper half `z >= 0` (symmetry-plane support at `z = 0`).
    Quarter,
}

/// The body to mesh.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Body {
    /// One homogeneous sphere, region `"body"`.
    Sphere {
        /// Radius R, um.
        radius_um: f64,
    },
    /// Zona pellucida shell (region `"zona"`) of thickness h around a cytoplasm core
    /// (region `"cytoplasm"`), conforming at the interface radius `R - h`.
    Oocyte {
        /// Outer radius R, um.
        radius_um: f64,
        /// Zona thickness h, um, `0 < h < R`.
        zona_thickness_um: f64,
    },
    /// Two-layer sphere (paper section 6.2): a core (region `"core"`) of radius
    /// `core_fraction * R` inside a shell (region `"shell"`).
    TwoLayer {
        /// Outer radius R, um.
        radius_um: f64,
        /// Core radius over R, in (0, 1); the paper uses 0.8.
        core_fraction: f64,
    },
}

impl Body {
    /// Outer radius R, um.
    pub fn radius_um(&self) -> f64 {
        match *self {
            Body::Sphere { radius_um }
            | Body::Oocyte { radius_um, .. }
            | Body::TwoLayer { radius_um, .. } => radius_um,
        }
    }

    /// Checks the dimensions; returns `(R, Some(interface radius))`.
    fn check(&self) -> Result<(f64, Option<f64>)> {
        match *self {
            Body::Sphere { radius_um } => Ok((positive("radius_um", radius_um)?, None)),
            Body::Oocyte {
                radius_um,
                zona_thickness_um,
            } => {
                let r = positive("radius_um", radius_um)?;
                let h = positive("zona_thickness_um", zona_thickness_um)?;
                if h >= r {
                    return Err(GeomError::ZonaTooThick {
                        zona_thickness_um: h,
                        radius_um: r,
                    });
                }
                Ok((r, Some(r - h)))
            }
            Body::TwoLayer {
                radius_um,
                core_fraction,
            } => {
                let r = positive("radius_um", radius_um)?;
                finite("core_fraction", core_fraction)?;
                if !(core_fraction > 0.0 && core_fraction < 1.0) {
                    return Err(GeomError::OutOfRange {
                        name: "core_fraction",
                        value: core_fraction,
                        expected: "must be in (0, 1), e.g. 0.8".into(),
                    });
                }
                Ok((r, Some(core_fraction * r)))
            }
        }
    }

    fn region_names(&self) -> (&'static str, &'static str) {
        match self {
            Body::Sphere { .. } => ("body", "body"),
            Body::Oocyte { .. } => ("zona", "cytoplasm"),
            Body::TwoLayer { .. } => ("shell", "core"),
        }
    }
}

/// Named size presets, tuned for the default oocyte (R = 75 um, zona 15 um).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MeshPreset {
    /// Coarse, for smoke tests and quick looks.
    Fast,
    /// Default: within 1 % of `Reference` on the default flat scene with 3738 dofs for the
    /// default oocyte (pole 1 um, far 12 um, growth 1.3, 3 zona layers). For a sphere
    /// indenter calib adds a contact-zone refinement (`calib::Scene::mesh_options`).
    Balanced,
    /// Several times `Balanced`, for convergence checks.
    Reference,
}

impl MeshPreset {
    /// Parses `"fast"`, `"balanced"` or `"reference"`.
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "fast" => Ok(Self::Fast),
            "balanced" => Ok(Self::Balanced),
            "reference" => Ok(Self::Reference),
            _ => Err(GeomError::UnknownPreset { name: name.into() }),
        }
    }

    /// The preset's options for the default oocyte (R = 75 um).
    pub fn options(self) -> MeshOptions {
        let base = MeshOptions::default();
        match self {
            Self::Fast => MeshOptions {
                size_at_pole_um: 2.5,
                size_far_um: 12.0,
                growth: 1.35,
                zona_layers: 2,
                ..base
            },
            Self::Balanced => base,
            Self::Reference => MeshOptions {
                size_at_pole_um: 0.5,
                size_far_um: 4.0,
                growth: 1.12,
                zona_layers: 6,
                ..base
            },
        }
    }

    /// The preset's options with every length scaled by `radius_um / 75` (so the element
    /// counts stay those of the default oocyte for any radius).
    pub fn options_for_radius(self, radius_um: f64) -> MeshOptions {
        let s = radius_um / 75.0;
        let o = self.options();
        MeshOptions {
            size_at_pole_um: o.size_at_pole_um * s,
            size_far_um: o.size_far_um * s,
            far_cap_radius_um: o.far_cap_radius_um * s,
            top_cap_radius_um: o.top_cap_radius_um * s,
            refine_radius_um: o.refine_radius_um * s,
            ..o
        }
    }
}

/// Mesh size and topology controls. `Default` is the `balanced` preset (no refined zone).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MeshOptions {
    /// Element size (um) at the top pole, along the surface and through the thickness.
    /// Default 1.0.
    pub size_at_pole_um: f64,
    /// Largest element size (um) away from the pole. Default 12.0. Must be >= the pole size.
    pub size_far_um: f64,
    /// Geometric growth ratio of consecutive element sizes, in [1, 3], outside the refined
    /// zone. Default 1.3.
    pub growth: f64,
    /// Extent (um, arc length from the top pole along the outer surface) of the refined
    /// zone: within it the surface element sizes grow from the pole size with
    /// [`MeshOptions::refine_growth`] instead of [`MeshOptions::growth`] (1 keeps the pole
    /// size), then with `growth` up to the far size. Through the thickness the sizes follow
    /// the pole size and `growth` as without a zone. 0 (default) means no refined zone. Set
    /// it to about the largest contact radius of a small indenter. With a zone the side
    /// block may have half as many elements as the top block (O-grid core cells of aspect up
    /// to 4 instead of 2), so that the zone does not refine the whole side and core.
    pub refine_radius_um: f64,
    /// Growth ratio inside the refined zone, in [1, 3]. Default 1.15. Unused when
    /// [`MeshOptions::refine_radius_um`] is 0.
    pub refine_growth: f64,
    /// Minimum number of elements through the zona (outer shell); more are used when the
    /// grading asks. Default 3.
    pub zona_layers: usize,
    /// Radius (um, measured from the axis) of the clamped cap at the far pole: the
    /// `"far_cap"` edge set holds the outer edges of the lower half with every node at
    /// `r <= far_cap_radius_um`; a node is placed exactly at that radius. Default 20.0
    /// (the pipette's inner radius). Half sections only.
    pub far_cap_radius_um: f64,
    /// Radius (um, from the axis) of the `"top_cap"` edge set: outer edges of the upper
    /// half with every node at `r <= top_cap_radius_um`. Default 20.0.
    pub top_cap_radius_um: f64,
    /// Half-size of the O-grid core block over the innermost layer's radius, in
    /// [0.3, 0.7]. Default 0.5.
    pub core_block_fraction: f64,
    /// Element order: 2 (Q9, the default) or 1. Both generate the same 9-node mesh; with 1
    /// the solver reads each element as four bilinear sub-elements of half its size (axifem's
    /// `ElementOrder::Linear`: same nodes and dofs, one order less accurate).
    pub order: u8,
}

impl Default for MeshOptions {
    fn default() -> Self {
        Self {
            size_at_pole_um: 1.0,
            size_far_um: 12.0,
            growth: 1.3,
            refine_radius_um: 0.0,
            refine_growth: 1.15,
            zona_layers: 3,
            far_cap_radius_um: 20.0,
            top_cap_radius_um: 20.0,
            core_block_fraction: 0.5,
            order: 2,
        }
    }
}

impl MeshOptions {
    /// Uniform size `size_um` everywhere (growth 1), other fields default.
    pub fn uniform(size_um: f64) -> Self {
        Self {
            size_at_pole_um: size_um,
            size_far_um: size_um,
            growth: 1.0,
            ..Self::default()
        }
    }

    /// Checks every field; the error names the field and its allowed range.
    pub fn validate(&self) -> Result<()> {
        let pole = positive("size_at_pole_um", self.size_at_pole_um)?;
        let far = positive("size_far_um", self.size_far_um)?;
        if far < pole {
            return Err(GeomError::OutOfRange {
                name: "size_far_um",
                value: far,
                expected: format!("must be >= size_at_pole_um = {pole}"),
            });
        }
        for (name, g) in [
            ("growth", self.growth),
            ("refine_growth", self.refine_growth),
        ] {
            let g = finite(name, g)?;
            if !(1.0..=3.0).contains(&g) {
                return Err(GeomError::OutOfRange {
                    name,
                    value: g,
                    expected: "must be in [1, 3] (1.1 to 1.4 is typical)".into(),
                });
            }
        }
        if self.zona_layers == 0 || self.zona_layers > 100 {
            return Err(GeomError::OutOfRange {
                name: "zona_layers",
                value: self.zona_layers as f64,
                expected: "must be in 1..=100".into(),
            });
        }
        for (name, v) in [
            ("refine_radius_um", self.refine_radius_um),
            ("far_cap_radius_um", self.far_cap_radius_um),
            ("top_cap_radius_um", self.top_cap_radius_um),
        ] {
            finite(name, v)?;
            if v < 0.0 {
                return Err(GeomError::OutOfRange {
                    name,
                    value: v,
                    expected: "must be >= 0".into(),
                });
            }
        }
        let c = finite("core_block_fraction", self.core_block_fraction)?;
        if !(0.3..=0.7).contains(&c) {
            return Err(GeomError::OutOfRange {
                name: "core_block_fraction",
                value: c,
                expected: "must be in [0.3, 0.7]".into(),
            });
        }
        if !(1..=2).contains(&self.order) {
            return Err(GeomError::UnsupportedOrder { order: self.order });
        }
        Ok(())
    }
}

/// The scene file's `[mesh]` table: a preset, optionally overridden field by field.
///
/// `size_um` sets a uniform size (pole = far = `size_um`, growth 1) before the other
/// overrides apply. Without a preset, `balanced` is used, scaled to the radius.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MeshSpec {
    /// `"fast"`, `"balanced"` or `"reference"`.
    pub preset: Option<String>,
    /// Uniform element size, um.
    pub size_um: Option<f64>,
    /// Overrides [`MeshOptions::order`] (1 or 2).
    pub order: Option<u8>,
    /// Overrides [`MeshOptions::size_at_pole_um`].
    pub size_at_pole_um: Option<f64>,
    /// Overrides [`MeshOptions::size_far_um`].
    pub size_far_um: Option<f64>,
    /// Overrides [`MeshOptions::growth`].
    pub growth: Option<f64>,
    /// Overrides [`MeshOptions::zona_layers`].
    pub zona_layers: Option<usize>,
    /// Overrides [`MeshOptions::refine_radius_um`].
    pub refine_radius_um: Option<f64>,
    /// Overrides [`MeshOptions::refine_growth`].
    pub refine_growth: Option<f64>,
    /// Overrides [`MeshOptions::far_cap_radius_um`].
    pub far_cap_radius_um: Option<f64>,
    /// Overrides [`MeshOptions::top_cap_radius_um`].
    pub top_cap_radius_um: Option<f64>,
    /// Not a meshing option: elements with a node closer than this to the axis (um) are
    /// read by the solver as four bilinear sub-elements (order 1) whatever `order`; `None`
    /// (the default) leaves the choice to the solver's caller (`calib::simulate` falls back
    /// to the indenter radius when a Q9 run under a deep sphere fails). Checked >= 0 by
    /// [`MeshSpec::resolve`].
    pub linear_axis_radius_um: Option<f64>,
    /// Not a meshing option: the element size of the contact zone under a small sphere
    /// indenter as a fraction of its radius, read by `calib::Scene::mesh_options` (which
    /// sets the refined zone from it); `None` keeps the preset's own (`balanced` 0.15,
    /// `reference` 0.075, `fast` none). Checked in (0, 1] by [`MeshSpec::resolve`].
    pub tip_size_fraction: Option<f64>,
}

impl MeshSpec {
    /// Resolves to validated options for a cell of outer radius `radius_um` (preset lengths
    /// scaled by `radius_um / 75`, explicit lengths taken as given).
    pub fn resolve(&self, radius_um: f64) -> Result<MeshOptions> {
        positive("radius_um", radius_um)?;
        let preset = match &self.preset {
            Some(p) => MeshPreset::from_name(p)?,
            None => MeshPreset::Balanced,
        };
        let mut o = preset.options_for_radius(radius_um);
        if let Some(s) = self.size_um {
            let base = MeshOptions::uniform(s);
            o.size_at_pole_um = base.size_at_pole_um;
            o.size_far_um = base.size_far_um;
            o.growth = base.growth;
        }
        if let Some(v) = self.order {
            o.order = v;
        }
        if let Some(v) = self.size_at_pole_um {
            o.size_at_pole_um = v;
        }
        if let Some(v) = self.size_far_um {
            o.size_far_um = v;
        }
        if let Some(v) = self.growth {
            o.growth = v;
        }
        if let Some(v) = self.zona_layers {
            o.zona_layers = v;
        }
        if let Some(v) = self.refine_radius_um {
            o.refine_radius_um = v;
        }
        if let Some(v) = self.refine_growth {
            o.refine_growth = v;
        }
        if let Some(v) = self.far_cap_radius_um {
            o.far_cap_radius_um = v;
        }
        if let Some(v) = self.top_cap_radius_um {
            o.top_cap_radius_um = v;
        }
        if let Some(v) = self.linear_axis_radius_um {
            finite("linear_axis_radius_um", v)?;
            if v < 0.0 {
                return Err(GeomError::OutOfRange {
                    name: "linear_axis_radius_um",
                    value: v,
                    expected: "must be >= 0 (um; 0: no linear elements)".into(),
                });
            }
        }
        if let Some(v) = self.tip_size_fraction {
            finite("tip_size_fraction", v)?;
            if !(v > 0.0 && v <= 1.0) {
                return Err(GeomError::OutOfRange {
                    name: "tip_size_fraction",
                    value: v,
                    expected: "must be in (0, 1] (a fraction of the indenter radius)".into(),
                });
            }
        }
        o.validate()?;
        Ok(o)
    }
}

/// Size law along the distance `x` from the top pole (arc length on the surface, depth
/// through the thickness): `h(x) = s0 + k1 x` inside the refined zone `x <= xr` (`k1 =
/// refine_growth - 1`), then `h(xr) + k (x - xr)` (`k = growth - 1`), capped at `s1`
/// everywhere (piecewise geometric growth of consecutive element sizes); and its
/// element-count function `phi(x) = integral_0^x dt / h(t)`.
#[derive(Debug, Clone)]
struct SizeLaw {
    s0: f64,
    /// Linear pieces `(x_start, h_start, slope)`, in order, the last one of slope 0 (`s1`).
    pieces: Vec<(f64, f64, f64)>,
}

impl SizeLaw {
    fn new(o: &MeshOptions) -> Self {
        let (s0, s1) = (o.size_at_pole_um, o.size_far_um);
        let mut pieces = Vec::new();
        let (mut x, mut h) = (0.0, s0);
        let mut push = |len: f64, k: f64, x: &mut f64, h: &mut f64| {
            if *h >= s1 || len <= 0.0 {
                return;
            }
            let to_cap = if k < 1e-12 {
                f64::INFINITY
            } else {
                (s1 - *h) / k
            };
            pieces.push((*x, *h, k));
            let l = len.min(to_cap);
            if l.is_infinite() {
                *x = f64::INFINITY;
                return;
            }
            *x += l;
            *h = if l == to_cap { s1 } else { *h + k * l };
        };
        push(o.refine_radius_um, o.refine_growth - 1.0, &mut x, &mut h);
        push(f64::INFINITY, o.growth - 1.0, &mut x, &mut h);
        if h >= s1 {
            pieces.push((x, s1, 0.0));
        }
        Self { s0, pieces }
    }

    /// Index of the piece holding `x`.
    fn piece(&self, x: f64) -> usize {
        self.pieces.iter().rposition(|p| p.0 <= x).unwrap_or(0)
    }

    /// Local size h(x), um.
    fn size(&self, x: f64) -> f64 {
        let (x0, h0, k) = self.pieces[self.piece(x)];
        h0 + k * (x - x0)
    }

    /// `integral_{x0}^{x} dt / (h0 + k (t - x0))`.
    fn piece_phi(&(x0, h0, k): &(f64, f64, f64), x: f64) -> f64 {
        if k < 1e-12 {
            (x - x0) / h0
        } else {
            (k * (x - x0) / h0).ln_1p() / k
        }
    }

    fn phi(&self, x: f64) -> f64 {
        let i = self.piece(x);
        let mut p = 0.0;
        for w in self.pieces[..=i].windows(2) {
            p += Self::piece_phi(&w[0], w[1].0);
        }
        p + Self::piece_phi(&self.pieces[i], x)
    }

    fn phi_inv(&self, p: f64) -> f64 {
        let mut acc = 0.0;
        for (i, piece) in self.pieces.iter().enumerate() {
            let full = match self.pieces.get(i + 1) {
                Some(next) => Self::piece_phi(piece, next.0),
                None => f64::INFINITY,
            };
            if p - acc <= full {
                let (x0, h0, k) = *piece;
                let q = p - acc;
                return if k < 1e-12 {
                    x0 + q * h0
                } else {
                    x0 + h0 * (k * q).exp_m1() / k
                };
            }
            acc += full;
        }
        f64::INFINITY
    }

    /// Element count for `[x0, x1]`, at least `min`.
    fn count(&self, x0: f64, x1: f64, min: usize) -> usize {
        let c = (self.phi(x1) - self.phi(x0) - 1e-9).ceil();
        (c.max(0.0) as usize).max(min)
    }

    /// `2n + 1` positions (nodes and arithmetic midpoints) of `n` graded elements on
    /// `[x0, x1]`, endpoints exact.
    fn distribute(&self, x0: f64, x1: f64, n: usize) -> Vec<f64> {
        let (p0, p1) = (self.phi(x0), self.phi(x1));
        let mut nodes: Vec<f64> = (0..=n)
            .map(|k| self.phi_inv(p0 + (p1 - p0) * k as f64 / n as f64))
            .collect();
        nodes[0] = x0;
        nodes[n] = x1;
        with_midpoints(&nodes)
    }
}

/// `2n + 1` positions on `[0, len]` (from the far pole) of `n` elements whose sizes shrink
/// geometrically from about `s_last` at `len` toward the pole (uniform when `n * s_last`
/// does not exceed `len`), with a node moved to `yc` when `0 < yc < len`.
fn far_block(len: f64, n: usize, s_last: f64, yc: f64) -> Vec<f64> {
    let nf = n as f64;
    // Sizes s_last * q^(n - i), i = 0..n, from the pole; sum = len fixes q in (0, 1].
    let sum = |q: f64| (1..=n).map(|i| s_last * q.powi(i as i32)).sum::<f64>();
    let sizes: Vec<f64> = if nf * s_last <= len || n == 1 {
        vec![len / nf; n]
    } else {
        let (mut lo, mut hi) = (1e-6, 1.0);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if sum(mid) > len {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        let q = 0.5 * (lo + hi);
        (0..n).map(|i| s_last * q.powi((n - i) as i32)).collect()
    };
    let mut y = vec![0.0];
    for sz in &sizes {
        let last = y[y.len() - 1];
        y.push(last + sz);
    }
    let scale = len / y[n];
    for v in &mut y {
        *v *= scale;
    }
    y[n] = len;
    if n >= 2 && yc > 1e-9 * len && yc < len * (1.0 - 1e-9) {
        let k = (1..n)
            .min_by(|&a, &b| (y[a] - yc).abs().total_cmp(&(y[b] - yc).abs()))
            .unwrap_or(1);
        let yk = y[k];
        for v in &mut y {
            *v = if *v <= yk {
                *v * yc / yk
            } else {
                yc + (*v - yk) * (len - yc) / (len - yk)
            };
        }
        y[k] = yc;
        y[n] = len;
    }
    with_midpoints(&y)
}

/// Nodes `x_0..x_n` -> `x_0, (x_0+x_1)/2, x_1, ...` (length `2n + 1`).
fn with_midpoints(nodes: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(2 * nodes.len() - 1);
    for w in nodes.windows(2) {
        out.push(w[0]);
        out.push(0.5 * (w[0] + w[1]));
    }
    if let Some(&l) = nodes.last() {
        out.push(l);
    }
    out
}

fn uniform(n: usize) -> Vec<f64> {
    (0..=2 * n).map(|k| k as f64 / (2 * n) as f64).collect()
}

/// Unit vector at polar angle `theta` from the top pole, `(sin, cos)`, exact at the poles
/// and the equator.
fn unit(theta: f64) -> [f64; 2] {
    if theta == 0.0 {
        [0.0, 1.0]
    } else if theta == PI {
        [0.0, -1.0]
    } else if theta == FRAC_PI_2 {
        [1.0, 0.0]
    } else {
        [theta.sin(), theta.cos()]
    }
}

/// One ring layer: radial parameter arrays (length `2n + 1`, 0 at the inner boundary, 1
/// at the outer) at the pole and uniform, its outer radius, and its region.
struct Layer {
    n: usize,
    pole: Vec<f64>,
    flat: Vec<f64>,
    outer_radius: f64,
    inner_radius: Option<f64>,
    region: usize,
}

/// The largest mesh [`generate`] builds, in nodes (2 dofs each): a million dofs, 30 times
/// the reference preset of the default sharp scene (32 354 dofs) and beyond what a direct
/// solve on one machine handles in reasonable time.
pub const MAX_NODES: usize = 500_000;

/// Generates the mesh of `body` over `section` with `options`.
///
/// Returns a mesh that passes [`Mesh::validate`], with the sets documented on [`Mesh`].
pub fn generate(body: &Body, section: Section, options: &MeshOptions) -> Result<Mesh> {
    options.validate()?;
    let (radius, interface) = body.check()?;
    if section == Section::Half && options.far_cap_radius_um >= radius {
        return Err(GeomError::OutOfRange {
            name: "far_cap_radius_um",
            value: options.far_cap_radius_um,
            expected: format!("must be < the radius {radius} um"),
        });
    }
    let law = SizeLaw::new(options);
    // Through the thickness the refined zone does not apply (it is a surface resolution for
    // the contact edge; depth grading follows the pole size and `growth`).
    let dlaw = SizeLaw::new(&MeshOptions {
        refine_radius_um: 0.0,
        ..*options
    });
    let (outer_name, inner_name) = body.region_names();
    let regions: Vec<String> = if outer_name == inner_name {
        vec![outer_name.to_string()]
    } else {
        vec![outer_name.to_string(), inner_name.to_string()]
    };
    let inner_region = regions.len() - 1;
    let inner_circle = interface.unwrap_or(radius);
    let a = options.core_block_fraction * inner_circle;

    // Angular distribution on the outer surface (arc length x = R theta from the top pole).
    let theta_max = match section {
        Section::Half => PI,
        Section::Quarter => FRAC_PI_2,
    };
    let arc = |t: f64| radius * t;
    let n1 = law.count(0.0, arc(FRAC_PI_4), 1);
    let mut thetas: Vec<f64> = law
        .distribute(0.0, arc(FRAC_PI_4), n1)
        .into_iter()
        .map(|x| x / radius)
        .collect();
    // The side block has at least as many elements as the top block (core cells of aspect
    // <= 2), or half as many with a refined zone (aspect <= 4: the zone's many top-block
    // elements would otherwise refine the whole side and core).
    let side_min = if options.refine_radius_um > 0.0 {
        n1.div_ceil(2)
    } else {
        n1
    };
    let n2 = match section {
        Section::Half => law.count(arc(FRAC_PI_4), arc(3.0 * FRAC_PI_4), side_min),
        Section::Quarter => law.count(arc(FRAC_PI_4), arc(FRAC_PI_2), side_min.div_ceil(2)),
    };
    let side_end = match section {
        Section::Half => 3.0 * FRAC_PI_4,
        Section::Quarter => FRAC_PI_2,
    };
    let side = law.distribute(arc(FRAC_PI_4), arc(side_end), n2);
    thetas.extend(side[1..].iter().map(|x| x / radius));
    if section == Section::Half {
        // Bottom block: n1 elements (shared with the core's bottom edge). Sizes fall
        // linearly from the side block's last size toward the far pole so that exactly n1
        // fit; a node is moved onto the far-cap angle when it falls inside the block.
        // Work in arc length y from the far pole, then flip.
        let len = arc(FRAC_PI_4);
        let s_last = side[side.len() - 1] - side[side.len() - 3];
        let yc = (options.far_cap_radius_um / radius).asin() * radius;
        let ys = far_block(len, n1, s_last, yc);
        thetas.extend(ys.iter().rev().skip(1).map(|y| PI - y / radius));
    }
    let n_ang = (thetas.len() - 1) / 2;
    if let Some(t) = thetas.last_mut() {
        *t = theta_max;
    }

    // Core block: [0, a] x [z0, a], n1 x n2 elements, uniform.
    let z0 = match section {
        Section::Half => -a,
        Section::Quarter => 0.0,
    };
    let (cr, cz) = (2 * n1 + 1, 2 * n2 + 1);
    let core_pt = |ir: usize, iz: usize| -> [f64; 2] {
        let r = a * ir as f64 / (2 * n1) as f64;
        let z = z0 + (a - z0) * iz as f64 / (2 * n2) as f64;
        [r, z]
    };
    // Ring index I on the core boundary -> core grid index.
    let boundary = |i: usize| -> (usize, usize) {
        if i <= 2 * n1 {
            (i, 2 * n2)
        } else if i <= 2 * n1 + 2 * n2 {
            (2 * n1, 2 * n2 - (i - 2 * n1))
        } else {
            (2 * n1 - (i - 2 * n1 - 2 * n2), 0)
        }
    };

    // Radial layers, innermost first; grading by depth below the top pole.
    let mut layers: Vec<Layer> = Vec::new();
    let depth_total = radius - a;
    match interface {
        None => {
            let n = dlaw.count(0.0, depth_total, 2);
            let d = dlaw.distribute(0.0, depth_total, n);
            layers.push(Layer {
                n,
                pole: d.iter().rev().map(|&x| 1.0 - x / depth_total).collect(),
                flat: uniform(n),
                outer_radius: radius,
                inner_radius: None,
                region: 0,
            });
        }
        Some(ri) => {
            let h = radius - ri;
            let n_out = dlaw.count(0.0, h, options.zona_layers);
            let n_in = dlaw.count(h, depth_total, 2);
            let d_in = dlaw.distribute(h, depth_total, n_in);
            layers.push(Layer {
                n: n_in,
                pole: d_in
                    .iter()
                    .rev()
                    .map(|&x| 1.0 - (x - h) / (ri - a))
                    .collect(),
                flat: uniform(n_in),
                outer_radius: ri,
                inner_radius: None,
                region: inner_region,
            });
            let d_out = dlaw.distribute(0.0, h, n_out);
            layers.push(Layer {
                n: n_out,
                pole: d_out.iter().rev().map(|&x| 1.0 - x / h).collect(),
                flat: uniform(n_out),
                outer_radius: radius,
                inner_radius: Some(ri),
                region: 0,
            });
        }
    }
    let n_rad: usize = layers.iter().map(|l| l.n).sum();
    // Refuse a mesh too large for one machine before allocating it.
    let nodes = (cr * cz).saturating_add((2 * n_ang + 1).saturating_mul(2 * n_rad));
    if nodes > MAX_NODES {
        return Err(GeomError::OutOfRange {
            name: "size_at_pole_um",
            value: options.size_at_pole_um,
            expected: format!(
                "gives about {nodes} nodes on a body of radius {radius} um, more than the \
                 {MAX_NODES} this generator builds: use larger elements"
            ),
        });
    }

    // Nodes: core grid first, then ring rows J = 1..=2 n_rad.
    let n_core_nodes = cr * cz;
    let width = 2 * n_ang + 1;
    let mut nodes: Vec<[f64; 2]> = Vec::with_capacity(n_core_nodes + 2 * n_rad * width);
    for iz in 0..cz {
        for ir in 0..cr {
            nodes.push(core_pt(ir, iz));
        }
    }
    let p_in: Vec<[f64; 2]> = (0..width)
        .map(|i| {
            let (ir, iz) = boundary(i);
            core_pt(ir, iz)
        })
        .collect();
    // Blend weight of the pole-graded radial spacing (1) against the uniform one (0):
    // chosen so that the first radial size under the surface follows the local surface
    // size, then smoothed (smoothstep), so elements stay close to square.
    let outer_layer = &layers[layers.len() - 1];
    let flat_first = (outer_layer.outer_radius
        - outer_layer.inner_radius.unwrap_or(radius - depth_total))
        / outer_layer.n as f64;
    let weight: Vec<f64> = thetas
        .iter()
        .map(|&t| {
            if flat_first <= law.s0 {
                return 0.0;
            }
            let x = ((flat_first - law.size(radius * t)) / (flat_first - law.s0)).clamp(0.0, 1.0);
            x * x * (3.0 - 2.0 * x)
        })
        .collect();
    for layer in &layers {
        for jl in 1..=2 * layer.n {
            for i in 0..width {
                let s = weight[i] * layer.pole[jl] + (1.0 - weight[i]) * layer.flat[jl];
                let u = unit(thetas[i]);
                let p = match layer.inner_radius {
                    None => {
                        let q = [layer.outer_radius * u[0], layer.outer_radius * u[1]];
                        [
                            (1.0 - s) * p_in[i][0] + s * q[0],
                            (1.0 - s) * p_in[i][1] + s * q[1],
                        ]
                    }
                    Some(r0) => {
                        let rho = r0 + s * (layer.outer_radius - r0);
                        [rho * u[0], rho * u[1]]
                    }
                };
                nodes.push(p);
            }
        }
    }
    let ring_node = |i: usize, j: usize| -> usize {
        if j == 0 {
            let (ir, iz) = boundary(i);
            iz * cr + ir
        } else {
            n_core_nodes + (j - 1) * width + i
        }
    };
    let mut elements = Vec::new();
    let mut element_regions = Vec::new();
    let core_node = |ir: usize, iz: usize| iz * cr + ir;
    for ez in 0..n2 {
        for er in 0..n1 {
            elements.push(q9::grid_element(core_node, 2 * er, 2 * ez));
            element_regions.push(inner_region);
        }
    }
    let mut row_start = Vec::new(); // first element of each ring row
    let mut j0 = 0;
    for layer in &layers {
        for _ in 0..layer.n {
            row_start.push(elements.len());
            for ei in 0..n_ang {
                elements.push(q9::grid_element(ring_node, 2 * ei, j0));
                element_regions.push(layer.region);
            }
            j0 += 2;
        }
    }

    // Edge sets.
    let mut edge_sets: BTreeMap<String, Vec<BoundaryEdge>> = BTreeMap::new();
    let top_row = row_start[n_rad - 1];
    let jt = 2 * n_rad;
    let outer: Vec<BoundaryEdge> = (0..n_ang)
        .map(|ei| BoundaryEdge {
            element: top_row + ei,
            side: 2,
            nodes: [
                ring_node(2 * ei, jt),
                ring_node(2 * ei + 1, jt),
                ring_node(2 * ei + 2, jt),
            ],
        })
        .collect();
    if interface.is_some() {
        let row = row_start[layers[0].n];
        let ji = 2 * layers[0].n;
        let edges = (0..n_ang)
            .map(|ei| BoundaryEdge {
                element: row + ei,
                side: 0,
                nodes: [
                    ring_node(2 * ei, ji),
                    ring_node(2 * ei + 1, ji),
                    ring_node(2 * ei + 2, ji),
                ],
            })
            .collect();
        edge_sets.insert("interface".into(), edges);
    }
    let tol = 1e-9 * radius;
    let cap = |pred: &dyn Fn([f64; 2]) -> bool| -> Vec<BoundaryEdge> {
        outer
            .iter()
            .copied()
            .filter(|e| e.nodes.iter().all(|&k| pred(nodes[k])))
            .collect()
    };
    let top_cap_r = options.top_cap_radius_um;
    edge_sets.insert(
        "top_cap".into(),
        cap(&|x| x[1] > 0.0 && x[0] <= top_cap_r + tol),
    );
    match section {
        Section::Half => {
            let c = options.far_cap_radius_um;
            edge_sets.insert("far_cap".into(), cap(&|x| x[1] < 0.0 && x[0] <= c + tol));
        }
        Section::Quarter => {
            let mut eq: Vec<BoundaryEdge> = (0..n1)
                .map(|er| BoundaryEdge {
                    element: er,
                    side: 0,
                    nodes: [
                        core_node(2 * er, 0),
                        core_node(2 * er + 1, 0),
                        core_node(2 * er + 2, 0),
                    ],
                })
                .collect();
            let il = 2 * n_ang;
            for (row, &start) in row_start.iter().enumerate() {
                eq.push(BoundaryEdge {
                    element: start + n_ang - 1,
                    side: 1,
                    nodes: [
                        ring_node(il, 2 * row),
                        ring_node(il, 2 * row + 1),
                        ring_node(il, 2 * row + 2),
                    ],
                });
            }
            edge_sets.insert("equator".into(), eq);
        }
    }
    edge_sets.insert("outer".into(), outer);

    let mut mesh = Mesh {
        nodes,
        elements,
        element_regions,
        regions,
        node_sets: BTreeMap::new(),
        edge_sets,
    };
    mesh.rebuild_derived_node_sets();
    Ok(mesh)
}

/// One-body sphere of radius `radius_um` (region `"body"`).
pub fn sphere(radius_um: f64, section: Section, options: &MeshOptions) -> Result<Mesh> {
    generate(&Body::Sphere { radius_um }, section, options)
}

/// Oocyte: zona (thickness `zona_thickness_um`) around the cytoplasm, outer radius
/// `radius_um`; regions `"zona"` and `"cytoplasm"`.
pub fn oocyte(
    radius_um: f64,
    zona_thickness_um: f64,
    section: Section,
    options: &MeshOptions,
) -> Result<Mesh> {
    generate(
        &Body::Oocyte {
            radius_um,
            zona_thickness_um,
        },
        section,
        options,
    )
}

/// Two-layer sphere: core of radius `core_fraction * radius_um` (region `"core"`) in a
/// shell (region `"shell"`).
pub fn two_layer(
    radius_um: f64,
    core_fraction: f64,
    section: Section,
    options: &MeshOptions,
) -> Result<Mesh> {
    generate(
        &Body::TwoLayer {
            radius_um,
            core_fraction,
        },
        section,
        options,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn size_law_pieces_count_and_invert() {
        let o = MeshOptions {
            size_at_pole_um: 0.3,
            size_far_um: 12.0,
            growth: 1.3,
            refine_radius_um: 6.0,
            refine_growth: 1.1,
            ..MeshOptions::default()
        };
        let law = SizeLaw::new(&o);
        // h: 0.3 + 0.1 x up to 6 um (0.9 um), then 0.9 + 0.3 (x - 6) up to 12 um at 43 um.
        assert!((law.size(0.0) - 0.3).abs() < 1e-12);
        assert!((law.size(6.0) - 0.9).abs() < 1e-12);
        assert!((law.size(10.0) - 2.1).abs() < 1e-12);
        assert!((law.size(100.0) - 12.0).abs() < 1e-12);
        // phi' = 1 / h (central differences) and phi_inv inverts phi.
        for x in [0.5, 3.0, 5.9, 6.1, 20.0, 42.9, 43.1, 80.0] {
            let d = 1e-6;
            let dphi = (law.phi(x + d) - law.phi(x - d)) / (2.0 * d);
            assert!((dphi * law.size(x) - 1.0).abs() < 1e-6, "x {x}: {dphi}");
            assert!(
                (law.phi_inv(law.phi(x)) - x).abs() < 1e-9 * x.max(1.0),
                "x {x}"
            );
        }
        // Closed form of the zone's count: ln(1 + 0.1 * 6 / 0.3) / 0.1.
        assert!((law.phi(6.0) - 3f64.ln() / 0.1).abs() < 1e-12);
        // Without a zone and with growth 1 the law is uniform.
        let u = SizeLaw::new(&MeshOptions::uniform(2.0));
        assert!((u.phi(10.0) - 5.0).abs() < 1e-12 && (u.phi_inv(5.0) - 10.0).abs() < 1e-12);
        let g1 = SizeLaw::new(&MeshOptions {
            growth: 1.0,
            ..MeshOptions::default()
        });
        assert!((g1.phi(7.0) - 7.0).abs() < 1e-12 && (g1.size(1e3) - 1.0).abs() < 1e-12);
    }
}
