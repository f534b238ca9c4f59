//! Synthetic bright-field images of an oocyte for the measurement tests.

#![allow(dead_code)]

use image::{ImageBuffer, Luma};

pub type Gray = ImageBuffer<Luma<f32>, Vec<f32>>;

/// xorshift64* with Box-Muller normals: a seeded, dependency-free RNG.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// What to draw. Intensities in [0, 1]; bright background as in bright-field.
#[derive(Clone, Debug)]
pub struct Scene {
    pub size: [u32; 2],
    pub center: [f64; 2],
    pub r_out: f64,
    /// Inner radius; `None` draws a plain disk (no zona).
    pub r_in: Option<f64>,
    pub background: f64,
    pub zona: f64,
    pub cytoplasm: f64,
    /// Amplitude of the granular cytoplasm texture.
    pub texture: f64,
    /// Relative illumination change across the width.
    pub gradient: f64,
    /// Standard deviation of additive Gaussian noise.
    pub noise: f64,
    /// Optical blur (Gaussian sigma, px).
    pub blur: f32,
    pub pipette: bool,
    /// Put the pipette below the cell (at the far pole) instead of on the left.
    pub pipette_at_bottom: bool,
    pub polar_body: bool,
    pub debris: bool,
    /// Optional indentation: the outer boundary is cut flat at `z = r_out - depth` above the
    /// centre (a flat punch), the cut region becomes background.
    pub flat_indent_px: Option<f64>,
    pub seed: u64,
}

impl Default for Scene {
    fn default() -> Self {
        Self {
            size: [320, 320],
            center: [160.4, 155.8],
            r_out: 110.3,
            r_in: Some(88.7),
            background: 0.78,
            zona: 0.5,
            cytoplasm: 0.62,
            texture: 0.0,
            gradient: 0.0,
            noise: 0.0,
            blur: 1.2,
            pipette: false,
            pipette_at_bottom: false,
            polar_body: false,
            debris: false,
            flat_indent_px: None,
            seed: 7,
        }
    }
}

impl Scene {
    pub fn realistic() -> Self {
        Self {
            texture: 0.04,
            gradient: 0.3,
            noise: 0.02,
            blur: 1.5,
            pipette: true,
            polar_body: true,
            debris: true,
            ..Self::default()
        }
    }

    pub fn render(&self) -> Gray {
        let [w, h] = self.size;
        let mut rng = Rng(self.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1);
        // Granular texture: blurred white noise.
        let tex_raw: Gray = ImageBuffer::from_fn(w, h, |_, _| Luma([rng.normal() as f32]));
        let tex = imageproc::filter::gaussian_blur_f32(&tex_raw, 1.5);
        let debris: Vec<[f64; 2]> = if self.debris {
            let mut v = Vec::new();
            while v.len() < 6 {
                let p = [rng.uniform() * w as f64, rng.uniform() * h as f64];
                let d = (p[0] - self.center[0]).hypot(p[1] - self.center[1]);
                if d > self.r_out + 12.0 {
                    v.push(p);
                }
            }
            v
        } else {
            Vec::new()
        };
        let r_in = self.r_in.unwrap_or(0.0);
        let pb = {
            let a: f64 = 0.9;
            let d = r_in + 3.0;
            [self.center[0] + d * a.cos(), self.center[1] - d * a.sin()]
        };
        let shade = |x: f64, y: f64| -> f64 {
            if self.pipette {
                let (along, across) = if self.pipette_at_bottom {
                    (self.center[1] + self.r_out - 8.0 - y, x - self.center[0])
                } else {
                    (x - (self.center[0] - self.r_out + 8.0), y - self.center[1])
                };
                let inside = along < 0.0;
                if inside && across.abs() < 30.0 {
                    return 0.3;
                }
            }
            if self.polar_body && (x - pb[0]).hypot(y - pb[1]) < 8.0 {
                return 0.7;
            }
            let d = (x - self.center[0]).hypot(y - self.center[1]);
            let cut = self
                .flat_indent_px
                .is_some_and(|dep| self.center[1] - y > self.r_out - dep);
            if d > self.r_out || cut {
                if debris.iter().any(|p| (x - p[0]).hypot(y - p[1]) < 3.0) {
                    return 0.35;
                }
                return self.background;
            }
            if d > r_in { self.zona } else { self.cytoplasm }
        };
        let ss = 4;
        let img: Gray = ImageBuffer::from_fn(w, h, |px, py| {
            let mut s = 0.0;
            for j in 0..ss {
                for i in 0..ss {
                    let x = px as f64 + (i as f64 + 0.5) / ss as f64 - 0.5;
                    let y = py as f64 + (j as f64 + 0.5) / ss as f64 - 0.5;
                    s += shade(x, y);
                }
            }
            let mut v = s / (ss * ss) as f64;
            let d = (px as f64 - self.center[0]).hypot(py as f64 - self.center[1]);
            if d < r_in - 2.0 {
                v += self.texture * tex.get_pixel(px, py).0[0] as f64 * 2.0;
            }
            Luma([v as f32])
        });
        let img = if self.blur > 0.0 {
            imageproc::filter::gaussian_blur_f32(&img, self.blur)
        } else {
            img
        };
        ImageBuffer::from_fn(w, h, |x, y| {
            let illum = 1.0 + self.gradient * (x as f64 - w as f64 / 2.0) / w as f64;
            let v = img.get_pixel(x, y).0[0] as f64 * illum + self.noise * rng.normal();
            Luma([v.clamp(0.0, 1.0) as f32])
        })
    }
}

pub fn to_u16(img: &Gray) -> ImageBuffer<Luma<u16>, Vec<u16>> {
    ImageBuffer::from_fn(img.width(), img.height(), |x, y| {
        Luma([(img.get_pixel(x, y).0[0] * 65535.0).round() as u16])
    })
}

pub fn to_u8(img: &Gray) -> ImageBuffer<Luma<u8>, Vec<u8>> {
    ImageBuffer::from_fn(img.width(), img.height(), |x, y| {
        Luma([(img.get_pixel(x, y).0[0] * 255.0).round() as u8])
    })
}
