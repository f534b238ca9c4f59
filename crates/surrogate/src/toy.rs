//! A closed-form forward model for development and tests: **not the oocyte simulator**.
//!
//! It stands in for the finite element model in development and tests, with the same interface
//! (`Fn(&ParameterPoint) -> Result<SampleOutputs, String>`). What it is, exactly:
//!
//! * Protocol: ramp `d(t) = v t` to depth `D` (time `T = D / v`), then hold for `t_hold`,
//!   sampled every `dt` from t = 0 (defaults 10 um, 1 um/s, 50 s, 0.5 s: 121 samples).
//! * Lee-Radok flat punch (rigid cylinder of radius `a` on an incompressible linear
//!   viscoelastic half-space, contact radius constant):
//!   $F(t) = 8 a \int_0^t G(t - s)\, \dot d(s)\, ds$. For a standard linear solid
//!   $G(t) = G_s + G_d e^{-k t}$ and the ramp-hold above, with $H(t)$ the integral:
//!   $H = v\,[G_s t + G_d (1 - e^{-k t})/k]$ for $t \le T$ and
//!   $H = v\,[G_s T + G_d e^{-k (t - T)} (1 - e^{-k T})/k]$ after ([`sls_flat_punch`]).
//! * The "zona" term: `H` with (g_zs, g_zd, k_z), times a weak compressibility softening
//!   $\varphi = 1 - c_\kappa G_0 / (G_0 + \kappa_z)$, $G_0 = g_{zs} + g_{zd}$ (default
//!   $c_\kappa = 0.05$: at most 5 %, and a pure scale factor, so it is confounded with the
//!   moduli: kappa_z is not identifiable from the force by construction).
//! * The "cytoplasm" term: a Maxwell element (G_s = 0, G_d = g_c, k = k_c) with load share
//!   $w_c$ (default 0.01), i.e. a small additive force.
//! * Total $F = 8 a [\varphi H_{zona} + w_c H_{cyto}]$ plus Gaussian noise of standard
//!   deviation `noise_relative * max F` per sample after t = 0 (default 0.2 %), seeded by the
//!   sample id, so that effects far below the noise carry no information.
//!
//! * Template `"sharp"`: Lee-Radok for a rigid sphere (Hertz, radius 5 um on the 75 um cell,
//!   $R_{eff} = 1 / (1/5 + 1/75)$ um):
//!   $F(t) = \tfrac{16}{3} \sqrt{R_{eff}} \int_0^t G(t-s)\, \tfrac{d}{ds} d(s)^{3/2} ds$
//!   ([`sls_sphere`]; the exponential part integrated sample to sample with 8 panels of
//!   5-point Gauss-Legendre in $u = \sqrt{s}$, exact recurrence for the decay), with a stronger
//!   compressibility weight (0.3: a local probe of the zona) and a smaller cytoplasm share
//!   (0.2 %), so that flat + sharp together carry some information on kappa_z.
//!
//! Other template names are reported as failures (which exercises the failure path of the
//! dataset runner). Units: um, s, kPa, nN.

use crate::dataset::{ForceHistory, SampleOutputs};
use crate::rng::Rng;
use crate::space::ParameterPoint;

/// Ramp-and-hold indentation protocol.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Protocol {
    /// Final depth, um.
    pub depth_um: f64,
    /// Ramp rate, um/s.
    pub rate_um_per_s: f64,
    /// Hold duration after the ramp, s.
    pub hold_s: f64,
    /// Sampling interval, s.
    pub sample_dt_s: f64,
}

impl Default for Protocol {
    /// The default protocol: 10 um at 1 um/s, 50 s hold, every 0.5 s.
    fn default() -> Self {
        Protocol {
            depth_um: 10.0,
            rate_um_per_s: 1.0,
            hold_s: 50.0,
            sample_dt_s: 0.5,
        }
    }
}

impl Protocol {
    /// End of the ramp, s.
    pub fn ramp_end_s(&self) -> f64 {
        self.depth_um / self.rate_um_per_s
    }

    /// Sample times 0, dt, ..., ramp end + hold (s).
    pub fn times_s(&self) -> Vec<f64> {
        let end = self.ramp_end_s() + self.hold_s;
        let n = (end / self.sample_dt_s + 1e-9).floor() as usize;
        (0..=n).map(|i| i as f64 * self.sample_dt_s).collect()
    }

    /// Indenter depth at `t`, um.
    pub fn depth_at(&self, t: f64) -> f64 {
        (self.rate_um_per_s * t.max(0.0)).min(self.depth_um)
    }
}

/// Lee-Radok hereditary integral for the flat punch, $H(t) = \int_0^t G(t-s) \dot d(s) ds$
/// (kPa um), for $G(t) = G_s + G_d e^{-k t}$ under `protocol`. The force is $8 a H$ (nN).
pub fn sls_flat_punch(t: f64, g_s: f64, g_d: f64, k: f64, protocol: &Protocol) -> f64 {
    let v = protocol.rate_um_per_s;
    let t_ramp = protocol.ramp_end_s();
    // (1 - e^{-k x}) / k, exact as k -> 0.
    let relax = |x: f64| {
        if k * x < 1e-12 {
            x
        } else {
            -(-k * x).exp_m1() / k
        }
    };
    if t <= 0.0 {
        0.0
    } else if t <= t_ramp {
        v * (g_s * t + g_d * relax(t))
    } else {
        v * (g_s * t_ramp + g_d * (-k * (t - t_ramp)).exp() * relax(t_ramp))
    }
}

/// Lee-Radok hereditary integral for a rigid sphere, $\int_0^t G(t-s) \frac{d}{ds}
/// d(s)^{3/2} ds$ (kPa um^1.5), for $G(t) = G_s + G_d e^{-k t}$ under `protocol`, at each of
/// `times` (increasing, from >= 0). The force is $\frac{16}{3}\sqrt{R_{eff}}$ times this (nN).
pub fn sls_sphere(times: &[f64], g_s: f64, g_d: f64, k: f64, protocol: &Protocol) -> Vec<f64> {
    // 5-point Gauss-Legendre on [-1, 1].
    const X: [f64; 5] = [
        -0.906_179_845_938_664,
        -0.538_469_310_105_683_1,
        0.0,
        0.538_469_310_105_683_1,
        0.906_179_845_938_664,
    ];
    const W: [f64; 5] = [
        0.236_926_885_056_189_1,
        0.478_628_670_499_366_5,
        0.568_888_888_888_888_9,
        0.478_628_670_499_366_5,
        0.236_926_885_056_189_1,
    ];
    let v = protocol.rate_um_per_s;
    let t_ramp = protocol.ramp_end_s();
    // J(t) = int_0^min(t, T) e^{-k (t - s)} s^(1/2) ds, by J(t') = e^{-k (t' - t)} J(t) + increment.
    let mut j = 0.0;
    let mut t_prev = 0.0;
    times
        .iter()
        .map(|&t| {
            let t = t.max(0.0);
            j *= (-k * (t - t_prev)).exp();
            let (a, b) = (t_prev.min(t_ramp), t.min(t_ramp));
            if b > a {
                // s = u^2: int_{sqrt a}^{sqrt b} e^{-k (t - u^2)} 2 u^2 du.
                // 8 panels of 5-point Gauss-Legendre per sample interval.
                let (ua, ub) = (a.sqrt(), b.sqrt());
                const PANELS: usize = 8;
                for p in 0..PANELS {
                    let u0 = ua + (ub - ua) * p as f64 / PANELS as f64;
                    let u1 = ua + (ub - ua) * (p + 1) as f64 / PANELS as f64;
                    let (mid, half) = (0.5 * (u0 + u1), 0.5 * (u1 - u0));
                    j += half
                        * X.iter()
                            .zip(W)
                            .map(|(x, w)| {
                                let u = mid + half * x;
                                w * (-k * (t - u * u)).exp() * 2.0 * u * u
                            })
                            .sum::<f64>();
                }
            }
            t_prev = t;
            let d = t.min(t_ramp);
            g_s * v.powf(1.5) * d.powf(1.5) + g_d * 1.5 * v.powf(1.5) * j
        })
        .collect()
}

/// Effective radius of the sharp template: 5 um sphere on a 75 um cell, um.
pub const SHARP_R_EFF_UM: f64 = 1.0 / (1.0 / 5.0 + 1.0 / 75.0);

/// The toy forward model (see the module docs for the exact formula).
#[derive(Debug, Clone, PartialEq)]
pub struct ToyModel {
    /// Indentation protocol.
    pub protocol: Protocol,
    /// Flat punch radius `a`, um (default 20).
    pub punch_radius_um: f64,
    /// Compressibility softening weight $c_\kappa$ (default 0.05).
    pub compressibility_weight: f64,
    /// Cytoplasm load share $w_c$ (default 0.01).
    pub cytoplasm_share: f64,
    /// Noise standard deviation relative to the peak force (default 0.002).
    pub noise_relative: f64,
    /// Seed of the noise (combined with the sample id).
    pub noise_seed: u64,
    /// Compressibility weight of the sharp template (default 0.3).
    pub sharp_compressibility_weight: f64,
    /// Cytoplasm load share of the sharp template (default 0.002).
    pub sharp_cytoplasm_share: f64,
}

impl Default for ToyModel {
    fn default() -> Self {
        ToyModel {
            protocol: Protocol::default(),
            punch_radius_um: 20.0,
            compressibility_weight: 0.05,
            cytoplasm_share: 0.01,
            noise_relative: 0.002,
            noise_seed: 0x70_79,
            sharp_compressibility_weight: 0.3,
            sharp_cytoplasm_share: 0.002,
        }
    }
}

impl ToyModel {
    /// Noise-free force history (nN) at the protocol's times for the oocyte parameters
    /// `g_zs, g_zd, k_z, kappa_z, g_c, k_c` (kPa, 1/s).
    pub fn clean_history(&self, p: &[f64; 6]) -> ForceHistory {
        let [g_zs, g_zd, k_z, kappa_z, g_c, k_c] = *p;
        let g0 = g_zs + g_zd;
        let phi = 1.0 - self.compressibility_weight * g0 / (g0 + kappa_z);
        let a8 = 8.0 * self.punch_radius_um;
        let times = self.protocol.times_s();
        let forces = times
            .iter()
            .map(|&t| {
                a8 * (phi * sls_flat_punch(t, g_zs, g_zd, k_z, &self.protocol)
                    + self.cytoplasm_share * sls_flat_punch(t, 0.0, g_c, k_c, &self.protocol))
            })
            .collect();
        ForceHistory {
            time_s: times,
            force_nn: forces,
        }
    }

    /// Noise-free sharp (sphere) history, nN, for the same parameters.
    pub fn clean_sharp_history(&self, p: &[f64; 6]) -> ForceHistory {
        let [g_zs, g_zd, k_z, kappa_z, g_c, k_c] = *p;
        let g0 = g_zs + g_zd;
        let phi = 1.0 - self.sharp_compressibility_weight * g0 / (g0 + kappa_z);
        let c = 16.0 / 3.0 * SHARP_R_EFF_UM.sqrt();
        let times = self.protocol.times_s();
        let zona = sls_sphere(&times, g_zs, g_zd, k_z, &self.protocol);
        let cyto = sls_sphere(&times, 0.0, g_c, k_c, &self.protocol);
        let forces = zona
            .iter()
            .zip(&cyto)
            .map(|(z, c_)| c * (phi * z + self.sharp_cytoplasm_share * c_))
            .collect();
        ForceHistory {
            time_s: times,
            force_nn: forces,
        }
    }

    /// The forward model for the dataset runner: the `"flat"` history with noise.
    /// Needs the oocyte parameter names; errors name what is missing.
    pub fn forward(&self, point: &ParameterPoint) -> Result<SampleOutputs, String> {
        self.forward_templates(point, &["flat".to_string()])
    }

    /// As [`ToyModel::forward`] for the given template names (only `"flat"` exists).
    pub fn forward_templates(
        &self,
        point: &ParameterPoint,
        templates: &[String],
    ) -> Result<SampleOutputs, String> {
        let names = ["g_zs", "g_zd", "k_z", "kappa_z", "g_c", "k_c"];
        let mut p = [0.0; 6];
        for (v, n) in p.iter_mut().zip(names) {
            *v = point.get(n).map_err(|e| e.to_string())?;
        }
        let mut out = SampleOutputs::default();
        for (ti, template) in templates.iter().enumerate() {
            let mut h = match template.as_str() {
                "flat" => self.clean_history(&p),
                "sharp" => self.clean_sharp_history(&p),
                _ => {
                    return Err(format!(
                        "toy model: unknown scene template `{template}` (the toy has `flat` and `sharp`)"
                    ));
                }
            };
            let peak = h.force_nn.iter().fold(0.0f64, |m, f| m.max(f.abs()));
            let sigma = self.noise_relative * peak;
            let mut rng = Rng::with_stream(self.noise_seed ^ (ti as u64) << 32, point.id);
            for f in h.force_nn.iter_mut().skip(1) {
                *f += sigma * rng.normal();
            }
            out.histories.insert(template.clone(), h);
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// Lee-Radok flat punch (docs/references.md): the closed form against a direct quadrature of
    /// F = 8 a int_0^t G(t - s) d'(s) ds (composite Simpson, 20000 intervals).
    #[test]
    fn lee_radok_flat_punch_closed_form_matches_quadrature() {
        let pr = Protocol::default();
        let (gs, gd, k) = (1.3, 0.51, 1.0 / 8.9);
        for &t in &[0.5f64, 3.0, 10.0, 10.5, 25.0, 60.0] {
            let upper = t.min(pr.ramp_end_s());
            let n = 20_000;
            let h = upper / n as f64;
            let f = |s: f64| (gs + gd * (-k * (t - s)).exp()) * pr.rate_um_per_s;
            let mut sum = f(0.0) + f(upper);
            for i in 1..n {
                sum += f(i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
            }
            let quad = sum * h / 3.0;
            assert_relative_eq!(
                sls_flat_punch(t, gs, gd, k, &pr),
                quad,
                max_relative = 1e-10
            );
        }
        // Elastic limit (k -> 0 keeps G_d): F = 8 a (G_s + G_d) d.
        assert_relative_eq!(
            sls_flat_punch(5.0, 1.0, 0.5, 0.0, &pr),
            1.5 * 5.0,
            max_relative = 1e-12
        );
        // Long hold relaxes to the static modulus: H -> G_s D.
        assert_relative_eq!(
            sls_flat_punch(1e4, 1.3, 0.51, 1.0, &pr),
            13.0,
            max_relative = 1e-12
        );
    }

    /// Lee-Radok sphere (docs/references.md): the sample-to-sample Gauss-Legendre recurrence
    /// against composite Simpson in u = sqrt(s) over the whole history (40000 intervals),
    /// and the elastic limit F = (16/3) G sqrt(R) d^(3/2).
    #[test]
    fn lee_radok_sphere_matches_quadrature_and_hertz() {
        let pr = Protocol::default();
        let times = pr.times_s();
        for &(gs, gd, k) in &[(1.3, 0.51, 1.0 / 8.9), (0.2, 4.0, 2.0), (8.0, 0.05, 0.02)] {
            let h = sls_sphere(&times, gs, gd, k, &pr);
            for &i in &[1usize, 7, 20, 21, 40, 120] {
                let t: f64 = times[i];
                let b = t.min(pr.ramp_end_s()).sqrt();
                let n = 40_000;
                let du = b / n as f64;
                let f = |u: f64| (-k * (t - u * u)).exp() * 2.0 * u * u;
                let mut sum = f(0.0) + f(b);
                for m in 1..n {
                    sum += f(m as f64 * du) * if m % 2 == 1 { 4.0 } else { 2.0 };
                }
                let j = sum * du / 3.0;
                let d = t.min(pr.ramp_end_s());
                let want = gs * d.powf(1.5) + gd * 1.5 * j;
                assert_relative_eq!(h[i], want, max_relative = 1e-9);
            }
        }
        let h = sls_sphere(&times, 1.0, 0.5, 0.0, &pr);
        assert_relative_eq!(h[8], 1.5 * 4f64.powf(1.5), max_relative = 1e-12);
    }

    #[test]
    fn toy_history_has_121_samples_and_paper_scale() {
        let m = ToyModel::default();
        let h = m.clean_history(&[1.3, 0.51, 1.0 / 8.9, 50.0, 0.1, 1.0]);
        assert_eq!(h.time_s.len(), 121);
        assert_relative_eq!(h.time_s[120], 60.0);
        // Peak at the end of the ramp: 8 a [phi H_z + w_c H_c], by hand:
        let hz = 1.3 * 10.0 + 0.51 * 8.9 * (1.0 - (-10.0f64 / 8.9).exp());
        let phi = 1.0 - 0.05 * 1.81 / 51.81;
        let hc = 0.1 * (1.0 - (-10.0f64).exp());
        assert_relative_eq!(
            h.force_nn[20],
            160.0 * (phi * hz + 0.01 * hc),
            max_relative = 1e-12
        );
    }
}
