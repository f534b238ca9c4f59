//! A closed-form forward model for development and tests: **not the oocyte simulator**.
//!
//! It stands in for the finite element model until that exists, with the same interface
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
//! Templates: `"flat"` only (other names are reported as failures, which exercises the
//! failure path of the dataset runner). Units: um, s, kPa, nN.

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
    /// DESIGN.md's default: 10 um at 1 um/s, 50 s hold, every 0.5 s.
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
            if template != "flat" {
                return Err(format!(
                    "toy model: unknown scene template `{template}` (the toy has only `flat`)"
                ));
            }
            let mut h = self.clean_history(&p);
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

    /// Lee-Radok flat punch (REFERENCES.md): the closed form against a direct quadrature of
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
            assert_relative_eq!(sls_flat_punch(t, gs, gd, k, &pr), quad, max_relative = 1e-10);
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
        assert_relative_eq!(h.force_nn[20], 160.0 * (phi * hz + 0.01 * hc), max_relative = 1e-12);
    }
}
