//! Bright-field oocyte scenes with known geometry, for the measurement accuracy tests.
//!
//! Written on its own (it shares no code or parameters with `tests/common/mod.rs`): a
//! scene is described in micrometres, rendered by supersampling, blurred by a Gaussian
//! point-spread function, lit unevenly, given noise and quantised to 8 or 16 bits.
//!
//! What a scene holds, from the outside in:
//! - background, optionally a holding pipette (two dark parallel walls around a lumen)
//!   whose tip touches the cell;
//! - the zona's outer boundary at `outer_um`, either a plain step or a dark halo line of
//!   width `halo_um` centred on it;
//! - the zona (grey) down to the dark band of the perivitelline space and the oolemma,
//!   `band_um` wide and centred at `outer_um - zona_um` (the inner radius of the truth):
//!   the perivitelline space and, on its inner side, a slightly darker oolemma line;
//! - polar bodies (disks 5-10 um in radius, bright or dark, with a dark rim) in the
//!   perivitelline space against the zona;
//! - the cytoplasm, with a granular texture.

#![allow(dead_code)]

use image::{ImageBuffer, Luma};

/// The float image the measurement takes (`[0, 1]`).
pub type Gray = ImageBuffer<Luma<f32>, Vec<f32>>;

/// PCG32 (XSH-RR), O'Neill 2014: a small seeded generator for test scenes.
#[derive(Clone, Debug)]
pub struct Pcg32 {
    state: u64,
    inc: u64,
}

impl Pcg32 {
    pub fn new(seed: u64, stream: u64) -> Self {
        let mut g = Self {
            state: 0,
            inc: (stream << 1) | 1,
        };
        g.next_u32();
        g.state = g.state.wrapping_add(seed);
        g.next_u32();
        g
    }

    pub fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.state = old
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(self.inc);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        let rot = (old >> 59) as u32;
        xorshifted.rotate_right(rot)
    }

    /// Uniform in `[0, 1)`.
    pub fn unit(&mut self) -> f64 {
        let hi = (self.next_u32() as u64) << 21;
        let lo = (self.next_u32() >> 11) as u64;
        (hi | lo) as f64 / (1u64 << 53) as f64
    }

    pub fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.unit()
    }

    /// Standard normal (Marsaglia's polar method).
    pub fn gauss(&mut self) -> f64 {
        loop {
            let u = 2.0 * self.unit() - 1.0;
            let v = 2.0 * self.unit() - 1.0;
            let s = u * u + v * v;
            if s > 0.0 && s < 1.0 {
                return u * (-2.0 * s.ln() / s).sqrt();
            }
        }
    }
}

/// A polar body: a disk in the perivitelline space, touching the zona from inside.
#[derive(Clone, Debug)]
pub struct PolarBody {
    /// Direction from the cell centre, rad (image axes: x right, y down).
    pub angle: f64,
    /// Radius, um.
    pub radius_um: f64,
    /// Interior intensity.
    pub level: f64,
}

/// A holding pipette along a direction from the cell centre, its tip touching the zona.
#[derive(Clone, Debug)]
pub struct Pipette {
    /// Direction of the pipette axis from the cell centre, rad.
    pub angle: f64,
    /// Half-width of the lumen, um.
    pub lumen_um: f64,
    /// Wall thickness, um.
    pub wall_um: f64,
    /// Wall intensity.
    pub wall: f64,
    /// Lumen intensity.
    pub lumen: f64,
}

/// Output sample format.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Depth {
    Eight,
    /// 16-bit samples with this full scale (4095 for a 12-bit camera, 65535 for full range).
    Sixteen(u16),
}

/// A scene and its ground truth.
#[derive(Clone, Debug)]
pub struct BrightField {
    pub width: u32,
    pub height: u32,
    /// um per px.
    pub pixel_um: f64,
    /// Cell centre, px (pixel centres at integers).
    pub center_px: [f64; 2],
    /// Outer radius of the zona (centre of the halo line when there is one), um.
    pub outer_um: f64,
    /// Zona thickness, from the outer radius to the middle of the inner dark band, um.
    pub zona_um: f64,
    /// Width of the perivitelline space + oolemma band, um.
    pub band_um: f64,
    /// Width of the dark halo line on the outer boundary; `None`: a plain step.
    pub halo_um: Option<f64>,
    pub background: f64,
    pub halo: f64,
    pub zona: f64,
    pub band: f64,
    /// Extra darkness of the oolemma line on the band's inner side.
    pub oolemma_dark: f64,
    pub cytoplasm: f64,
    /// Amplitude of the granular texture of the cytoplasm.
    pub granules: f64,
    /// Gaussian PSF sigma, px.
    pub psf_px: f64,
    /// Noise sigma as a fraction of the contrast (background minus the darkest level).
    pub noise: f64,
    /// Linear illumination change across the image (fraction), and its direction (rad).
    pub tilt: (f64, f64),
    /// Radial fall-off of the illumination at the image corners (fraction).
    pub vignette: f64,
    pub polar_bodies: Vec<PolarBody>,
    pub pipette: Option<Pipette>,
    pub depth: Depth,
    pub seed: u64,
}

/// Difficulty classes of the accuracy tests.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Look {
    /// Step at the outer boundary, the inner dark band, light noise.
    Clean,
    /// A dark halo line on the outer boundary.
    Halo,
    /// Halo, written as 16-bit samples (12-bit or full range).
    Deep,
    /// Halo and one or two polar bodies.
    PolarBody,
    /// Halo and a holding pipette.
    Pipette,
    /// Halo, noise up to 15 % of the contrast, strong uneven illumination, a polar body.
    Noisy,
}

impl Look {
    pub const ALL: [Look; 6] = [
        Look::Clean,
        Look::Halo,
        Look::Deep,
        Look::PolarBody,
        Look::Pipette,
        Look::Noisy,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Look::Clean => "clean",
            Look::Halo => "halo",
            Look::Deep => "16-bit",
            Look::PolarBody => "polar body",
            Look::Pipette => "pipette",
            Look::Noisy => "strong noise",
        }
    }
}

impl BrightField {
    /// A random scene of the given look; the same `(look, seed)` gives the same scene.
    pub fn random(look: Look, seed: u64) -> Self {
        let class = Look::ALL.iter().position(|&l| l == look).unwrap_or(0) as u64;
        let mut g = Pcg32::new(splitmix(seed.wrapping_add(class << 40)), 11);
        let pixel_um = g.range(0.3, 1.0);
        let outer_um = g.range(60.0, 90.0);
        let zona_um = g.range(8.0, 20.0);
        let band_um = g.range(1.5, 4.0).min(0.4 * zona_um);
        let r_px = outer_um / pixel_um;
        let margin = g.range(0.2, 0.45) * r_px + 12.0;
        let side = (2.0 * (r_px + margin)).ceil();
        let width = (side * g.range(1.0, 1.25)).ceil() as u32;
        let height = (side * g.range(1.0, 1.15)).ceil() as u32;
        // Anywhere that keeps the whole cell plus 16 px in the frame.
        let keep = r_px + 16.0;
        let cx = g.range(keep, width as f64 - 1.0 - keep);
        let cy = g.range(keep, height as f64 - 1.0 - keep);
        let background = g.range(0.7, 0.85);
        let contrast = g.range(0.35, 0.5);
        let halo_px = g.range(2.0, 5.0);
        let mut s = Self {
            width,
            height,
            pixel_um,
            center_px: [cx, cy],
            outer_um,
            zona_um,
            band_um,
            halo_um: Some(halo_px * pixel_um),
            background,
            halo: background - contrast * g.range(0.8, 1.0),
            zona: background - contrast * g.range(0.15, 0.35),
            band: background - contrast * g.range(0.75, 0.9),
            oolemma_dark: contrast * g.range(0.0, 0.1),
            cytoplasm: background - contrast * g.range(0.4, 0.6),
            granules: contrast * g.range(0.05, 0.15),
            psf_px: g.range(0.8, 1.8),
            noise: g.range(0.01, 0.03),
            tilt: (g.range(0.0, 0.12), g.range(0.0, std::f64::consts::TAU)),
            vignette: g.range(0.0, 0.08),
            polar_bodies: Vec::new(),
            pipette: None,
            depth: Depth::Eight,
            seed,
        };
        let polar = |g: &mut Pcg32| PolarBody {
            angle: g.range(0.0, std::f64::consts::TAU),
            radius_um: g.range(5.0, 10.0),
            level: if g.unit() < 0.5 {
                background - contrast * g.range(0.0, 0.15)
            } else {
                background - contrast * g.range(0.6, 0.8)
            },
        };
        match look {
            Look::Clean => s.halo_um = None,
            Look::Halo => {}
            Look::Deep => {
                s.depth = if g.unit() < 0.5 {
                    Depth::Sixteen(4095)
                } else {
                    Depth::Sixteen(65535)
                };
            }
            Look::PolarBody => {
                let n = 1 + (g.unit() < 0.5) as usize;
                for _ in 0..n {
                    let p = polar(&mut g);
                    s.polar_bodies.push(p);
                }
            }
            Look::Pipette => {
                let wall = background - contrast * g.range(0.7, 1.0);
                let lumen = background - contrast * g.range(-0.05, 0.1);
                s.pipette = Some(Pipette {
                    angle: g.range(0.0, std::f64::consts::TAU),
                    lumen_um: g.range(8.0, 15.0),
                    wall_um: g.range(4.0, 12.0),
                    wall,
                    lumen,
                });
            }
            Look::Noisy => {
                s.noise = g.range(0.1, 0.15);
                s.tilt = (g.range(0.2, 0.35), g.range(0.0, std::f64::consts::TAU));
                s.vignette = g.range(0.1, 0.25);
                let p = polar(&mut g);
                s.polar_bodies.push(p);
            }
        }
        s
    }

    /// Outer radius, px.
    pub fn outer_px(&self) -> f64 {
        self.outer_um / self.pixel_um
    }

    /// Inner radius (middle of the perivitelline + oolemma band), px.
    pub fn inner_px(&self) -> f64 {
        (self.outer_um - self.zona_um) / self.pixel_um
    }

    /// Intensity of the ideal (unblurred, evenly lit) scene at `(x, y)` um from the centre.
    fn ideal(&self, x: f64, y: f64) -> f64 {
        let rho = x.hypot(y);
        let r_in = self.outer_um - self.zona_um;
        let band_out = r_in + 0.5 * self.band_um;
        let band_in = r_in - 0.5 * self.band_um;
        // Polar bodies sit in the perivitelline space, over the band and the cytoplasm.
        for p in &self.polar_bodies {
            let d = band_out - p.radius_um;
            let (px, py) = (d * p.angle.cos(), d * p.angle.sin());
            let e = (x - px).hypot(y - py);
            if e < p.radius_um {
                let rim = 0.6;
                return if e > p.radius_um - rim {
                    self.band
                } else {
                    p.level
                };
            }
        }
        if let Some(halo) = self.halo_um
            && (rho - self.outer_um).abs() < 0.5 * halo
        {
            return self.halo;
        }
        if rho >= self.outer_um {
            if let Some(p) = &self.pipette {
                let (c, s) = (p.angle.cos(), p.angle.sin());
                let along = x * c + y * s;
                let across = (-x * s + y * c).abs();
                let tip = (self.outer_um.powi(2) - p.lumen_um.powi(2)).max(0.0).sqrt();
                if along >= tip {
                    if across < p.lumen_um {
                        return p.lumen;
                    }
                    if across < p.lumen_um + p.wall_um {
                        return p.wall;
                    }
                }
            }
            return self.background;
        }
        if rho >= band_out {
            return self.zona;
        }
        if rho >= band_in {
            let oolemma = 0.6f64.min(0.5 * self.band_um);
            return if rho < band_in + oolemma {
                self.band - self.oolemma_dark
            } else {
                self.band
            };
        }
        self.cytoplasm
    }

    /// Renders the scene as the float image the measurement reads (quantised to the depth).
    pub fn render(&self) -> Gray {
        let (w, h) = (self.width as usize, self.height as usize);
        let mut g = Pcg32::new(splitmix(self.seed ^ 0x5eed), 3);
        // Granules: value noise on a 1.2 um lattice, smoothly interpolated.
        let lat = 1.2 / self.pixel_um;
        let (gw, gh) = (
            (w as f64 / lat).ceil() as usize + 2,
            (h as f64 / lat).ceil() as usize + 2,
        );
        let lattice: Vec<f64> = (0..gw * gh).map(|_| g.range(-1.0, 1.0)).collect();
        let granule = |x: f64, y: f64| {
            let (u, v) = (x / lat, y / lat);
            let (i, j) = (u.floor() as usize, v.floor() as usize);
            let (fu, fv) = (u - i as f64, v - j as f64);
            let sm = |t: f64| t * t * (3.0 - 2.0 * t);
            let (su, sv) = (sm(fu), sm(fv));
            let at = |a: usize, b: usize| lattice[(b.min(gh - 1)) * gw + a.min(gw - 1)];
            (1.0 - sv) * ((1.0 - su) * at(i, j) + su * at(i + 1, j))
                + sv * ((1.0 - su) * at(i, j + 1) + su * at(i + 1, j + 1))
        };
        let r_cyt = self.outer_um - self.zona_um - 0.5 * self.band_um;
        let n = 4usize;
        let mut img = vec![0.0f64; w * h];
        for py in 0..h {
            for px in 0..w {
                let mut acc = 0.0;
                for j in 0..n {
                    for i in 0..n {
                        let x = px as f64 - 0.5 + (i as f64 + 0.5) / n as f64;
                        let y = py as f64 - 0.5 + (j as f64 + 0.5) / n as f64;
                        acc += self.ideal(
                            (x - self.center_px[0]) * self.pixel_um,
                            (y - self.center_px[1]) * self.pixel_um,
                        );
                    }
                }
                let mut v = acc / (n * n) as f64;
                let rho = (px as f64 - self.center_px[0]).hypot(py as f64 - self.center_px[1])
                    * self.pixel_um;
                if rho < r_cyt - 1.0 {
                    v += self.granules * granule(px as f64, py as f64);
                }
                img[py * w + px] = v;
            }
        }
        let img = gaussian(&img, w, h, self.psf_px);
        let contrast = self.background - self.halo.min(self.band - self.oolemma_dark);
        let (tilt, dir) = self.tilt;
        let diag = (w as f64).hypot(h as f64) / 2.0;
        let full = match self.depth {
            Depth::Eight => 255.0,
            Depth::Sixteen(f) => f as f64,
        };
        let container = match self.depth {
            Depth::Eight => 255.0,
            Depth::Sixteen(_) => 65535.0,
        };
        ImageBuffer::from_fn(self.width, self.height, |px, py| {
            let (dx, dy) = (px as f64 - w as f64 / 2.0, py as f64 - h as f64 / 2.0);
            let lin = 1.0 + tilt * (dx * dir.cos() + dy * dir.sin()) / (2.0 * diag);
            let vig = 1.0 - self.vignette * (dx.hypot(dy) / diag).powi(2);
            let v =
                img[py as usize * w + px as usize] * lin * vig + self.noise * contrast * g.gauss();
            let q = (v * full).round().clamp(0.0, full);
            Luma([(q / container) as f32])
        })
    }

    /// The rendered image as 16-bit samples (for [`Depth::Sixteen`]) or 8-bit, ready to
    /// be saved.
    pub fn to_u16(img: &Gray) -> ImageBuffer<Luma<u16>, Vec<u16>> {
        ImageBuffer::from_fn(img.width(), img.height(), |x, y| {
            Luma([(img.get_pixel(x, y).0[0] as f64 * 65535.0).round() as u16])
        })
    }

    pub fn to_u8(img: &Gray) -> ImageBuffer<Luma<u8>, Vec<u8>> {
        ImageBuffer::from_fn(img.width(), img.height(), |x, y| {
            Luma([(img.get_pixel(x, y).0[0] as f64 * 255.0).round() as u8])
        })
    }
}

/// SplitMix64 finaliser: decorrelates nearby seeds.
fn splitmix(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Separable Gaussian blur with clamped borders.
fn gaussian(src: &[f64], w: usize, h: usize, sigma: f64) -> Vec<f64> {
    if sigma <= 0.0 {
        return src.to_vec();
    }
    let r = (3.5 * sigma).ceil() as isize;
    let k: Vec<f64> = (-r..=r)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let norm: f64 = k.iter().sum();
    let k: Vec<f64> = k.iter().map(|v| v / norm).collect();
    let mut tmp = vec![0.0; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut s = 0.0;
            for (t, kv) in k.iter().enumerate() {
                let xx = (x as isize + t as isize - r).clamp(0, w as isize - 1) as usize;
                s += kv * src[y * w + xx];
            }
            tmp[y * w + x] = s;
        }
    }
    let mut out = vec![0.0; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut s = 0.0;
            for (t, kv) in k.iter().enumerate() {
                let yy = (y as isize + t as isize - r).clamp(0, h as isize - 1) as usize;
                s += kv * tmp[yy * w + x];
            }
            out[y * w + x] = s;
        }
    }
    out
}
