//! Smoothing kernels W(r, h) in 2D (PHYSICS.md, "Kernels").
//!
//! Each kernel is a small `Copy` struct holding its h-dependent constants, so the
//! neighbour loops are monomorphised per kernel (no branch per pair). Every kernel
//! offers `w(r)` (1/m^2) and `grad_factor(r)` = (dW/dr) / r (1/m^4), so that
//! grad_a W_ab = grad_factor(|r_ab|) * r_ab without ever dividing by |r_ab| = 0.

use super::lanes::{LaneMask, Lanes};
use serde::{Deserialize, Serialize};
use std::f32::consts::PI;

/// The kernels a scene may choose (`kernel = "..."`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum KernelKind {
    /// The seed's truncated Gaussian, support 3h (seed eq 17 and 46).
    Gaussian,
    /// Cubic B-spline, support 2h (Monaghan & Lattanzio 1985).
    CubicSpline,
    /// Wendland C2, support 2h (Wendland 1995; Dehnen & Aly 2012).
    #[default]
    WendlandC2,
}

impl KernelKind {
    pub const ALL: [KernelKind; 3] = [KernelKind::Gaussian, KernelKind::CubicSpline, KernelKind::WendlandC2];

    /// Support radius in units of h (kappa).
    pub fn support_over_h(self) -> f32 {
        match self {
            KernelKind::Gaussian => 3.0,
            KernelKind::CubicSpline | KernelKind::WendlandC2 => 2.0,
        }
    }

    /// W(r) in 1/m^2 of this kernel at smoothing length `h` (m), for a single value
    /// outside the passes (they build the kernel once, `with_kernel!`).
    pub fn w_at(self, h: f32, r: f32) -> f32 {
        crate::with_kernel!(self, h, |k| k.w(r))
    }

    pub fn name(self) -> &'static str {
        match self {
            KernelKind::Gaussian => "gaussian",
            KernelKind::CubicSpline => "cubic-spline",
            KernelKind::WendlandC2 => "wendland-c2",
        }
    }
}

/// A kernel with its constants for one smoothing length h (m).
pub trait Kernel: Copy + Send + Sync {
    /// Support radius kappa * h (m).
    fn support(&self) -> f32;
    /// W(r) in 1/m^2.
    fn w(&self, r: f32) -> f32;
    /// (dW/dr) / r in 1/m^4; finite at r = 0.
    fn grad_factor(&self, r: f32) -> f32;
    /// (W(r), (dW/dr) / r) together, for loops that need both (they share q).
    #[inline(always)]
    fn w_and_grad_factor(&self, r: f32) -> (f32, f32) {
        (self.w(r), self.grad_factor(r))
    }
    /// `w` of a lane vector of distances: lane i is `w(r_i)`, bit for bit. Kernels with
    /// a branch-free form override it; the default evaluates lane by lane.
    #[inline(always)]
    fn w_lanes<S: Lanes>(&self, r: S) -> S {
        r.map(|r| self.w(r))
    }
    /// `grad_factor` of a lane vector of distances: lane i is `grad_factor(r_i)`, bit for bit.
    #[inline(always)]
    fn grad_factor_lanes<S: Lanes>(&self, r: S) -> S {
        r.map(|r| self.grad_factor(r))
    }
    /// `w_and_grad_factor` of a lane vector of distances, lane by lane.
    #[inline(always)]
    fn w_and_grad_factor_lanes<S: Lanes>(&self, r: S) -> (S, S) {
        (self.w_lanes(r), self.grad_factor_lanes(r))
    }
}

/// Seed Gaussian (eq 17, PHYSICS.md): W = (exp(-q^2) - exp(-9)) / (pi h^2 (1 - 10 exp(-9))), q < 3.
#[derive(Debug, Clone, Copy)]
pub struct Gaussian {
    inv_h2: f32,
    norm: f32,      // 1 / (pi h^2 (1 - 10 e^-9))
    grad_norm: f32, // -2 / (pi h^4 (1 - 10 e^-9)), eq 46
    support: f32,
}

impl Gaussian {
    pub fn new(h: f32) -> Self {
        let e9 = (-9.0f32).exp();
        let denom = PI * h * h * (1.0 - 10.0 * e9);
        Self { inv_h2: 1.0 / (h * h), norm: 1.0 / denom, grad_norm: -2.0 / (denom * h * h), support: 3.0 * h }
    }
}

impl Kernel for Gaussian {
    #[inline(always)]
    fn support(&self) -> f32 {
        self.support
    }
    #[inline(always)]
    fn w(&self, r: f32) -> f32 {
        if r >= self.support {
            return 0.0;
        }
        let q2 = r * r * self.inv_h2;
        ((-q2).exp() - (-9.0f32).exp()) * self.norm
    }
    #[inline(always)]
    fn grad_factor(&self, r: f32) -> f32 {
        if r >= self.support {
            return 0.0;
        }
        let q2 = r * r * self.inv_h2;
        self.grad_norm * (-q2).exp()
    }
}

/// Cubic spline (Monaghan & Lattanzio 1985), sigma = 10 / (7 pi h^2), support 2h.
#[derive(Debug, Clone, Copy)]
pub struct CubicSpline {
    inv_h: f32,
    sigma: f32,
    sigma_over_h2: f32,
    support: f32,
}

impl CubicSpline {
    pub fn new(h: f32) -> Self {
        let sigma = 10.0 / (7.0 * PI * h * h);
        Self { inv_h: 1.0 / h, sigma, sigma_over_h2: sigma / (h * h), support: 2.0 * h }
    }
}

impl Kernel for CubicSpline {
    #[inline(always)]
    fn support(&self) -> f32 {
        self.support
    }
    #[inline(always)]
    fn w(&self, r: f32) -> f32 {
        let q = r * self.inv_h;
        if q < 1.0 {
            self.sigma * (1.0 - 1.5 * q * q + 0.75 * q * q * q)
        } else if q < 2.0 {
            let t = 2.0 - q;
            self.sigma * 0.25 * t * t * t
        } else {
            0.0
        }
    }
    #[inline(always)]
    fn grad_factor(&self, r: f32) -> f32 {
        let q = r * self.inv_h;
        if q < 1.0 {
            // dW/dq = sigma (-3 q + 2.25 q^2); divided by r = q h: sigma (-3 + 2.25 q) / h^2
            self.sigma_over_h2 * (-3.0 + 2.25 * q)
        } else if q < 2.0 {
            let t = 2.0 - q;
            // dW/dq = -0.75 sigma (2 - q)^2; q >= 1 here, so dividing by q is safe
            -0.75 * self.sigma_over_h2 * t * t / q
        } else {
            0.0
        }
    }
}

/// Wendland C2 in 2D, sigma = 7 / (4 pi h^2): W = sigma (1 - q/2)^4 (2q + 1), q < 2.
#[derive(Debug, Clone, Copy)]
pub struct WendlandC2 {
    inv_h: f32,
    sigma: f32,
    grad_coeff: f32, // -5 sigma / h^2
    support: f32,
}

impl WendlandC2 {
    pub fn new(h: f32) -> Self {
        let sigma = 7.0 / (4.0 * PI * h * h);
        Self { inv_h: 1.0 / h, sigma, grad_coeff: -5.0 * sigma / (h * h), support: 2.0 * h }
    }
}

impl Kernel for WendlandC2 {
    #[inline(always)]
    fn support(&self) -> f32 {
        self.support
    }
    #[inline(always)]
    fn w(&self, r: f32) -> f32 {
        let q = r * self.inv_h;
        if q >= 2.0 {
            return 0.0;
        }
        let t = 1.0 - 0.5 * q;
        let t2 = t * t;
        self.sigma * t2 * t2 * (2.0 * q + 1.0)
    }
    #[inline(always)]
    fn grad_factor(&self, r: f32) -> f32 {
        let q = r * self.inv_h;
        if q >= 2.0 {
            return 0.0;
        }
        // dW/dq = -5 sigma q (1 - q/2)^3, so (dW/dr)/r = -5 sigma (1 - q/2)^3 / h^2
        let t = 1.0 - 0.5 * q;
        self.grad_coeff * t * t * t
    }
    #[inline(always)]
    fn w_and_grad_factor(&self, r: f32) -> (f32, f32) {
        let q = r * self.inv_h;
        if q >= 2.0 {
            return (0.0, 0.0);
        }
        let t = 1.0 - 0.5 * q;
        let t2 = t * t;
        (self.sigma * t2 * t2 * (2.0 * q + 1.0), self.grad_coeff * t * t * t)
    }
    // The same expressions on lanes, q >= 2 selected to 0 (as the scalar early return;
    // a NaN q stays NaN in both).
    #[inline(always)]
    fn w_lanes<S: Lanes>(&self, r: S) -> S {
        self.w_and_grad_factor_lanes(r).0
    }
    #[inline(always)]
    fn grad_factor_lanes<S: Lanes>(&self, r: S) -> S {
        let q = r * S::splat(self.inv_h);
        let t = S::splat(1.0) - S::splat(0.5) * q;
        q.ge(S::splat(2.0)).select(S::zero(), S::splat(self.grad_coeff) * t * t * t)
    }
    #[inline(always)]
    fn w_and_grad_factor_lanes<S: Lanes>(&self, r: S) -> (S, S) {
        let q = r * S::splat(self.inv_h);
        let t = S::splat(1.0) - S::splat(0.5) * q;
        let t2 = t * t;
        let outside = q.ge(S::splat(2.0));
        let w = S::splat(self.sigma) * t2 * t2 * (S::splat(2.0) * q + S::splat(1.0));
        let gf = S::splat(self.grad_coeff) * t * t * t;
        (outside.select(S::zero(), w), outside.select(S::zero(), gf))
    }
}

/// Calls `$body` with `$k` bound to the concrete kernel for `$kind` and `$h`,
/// so a pass is written once and compiled once per kernel.
#[macro_export]
macro_rules! with_kernel {
    ($kind:expr, $h:expr, |$k:ident| $body:expr) => {
        match $kind {
            $crate::sim::kernel::KernelKind::Gaussian => {
                let $k = $crate::sim::kernel::Gaussian::new($h);
                $body
            }
            $crate::sim::kernel::KernelKind::CubicSpline => {
                let $k = $crate::sim::kernel::CubicSpline::new($h);
                $body
            }
            $crate::sim::kernel::KernelKind::WendlandC2 => {
                let $k = $crate::sim::kernel::WendlandC2::new($h);
                $body
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::lanes::F4;

    /// The lane kernels (four lanes, and eight where the CPU has AVX) are the scalar
    /// kernels lane by lane, bit for bit.
    #[test]
    fn four_lane_kernels_match_scalar_bit_for_bit() {
        fn check<K: Kernel>(k: K) {
            let s = k.support();
            for i in 0..200 {
                let r = [i as f32 / 199.0 * 1.1 * s, (i as f32 * 0.37) % s, s, 0.0];
                let v = F4::from_array(r);
                let (w, g) = k.w_and_grad_factor_lanes(v);
                let (w1, g1) = (k.w_lanes(v).to_array(), k.grad_factor_lanes(v).to_array());
                for l in 0..4 {
                    assert_eq!(w.to_array()[l].to_bits(), k.w(r[l]).to_bits(), "w({})", r[l]);
                    assert_eq!(g.to_array()[l].to_bits(), k.grad_factor(r[l]).to_bits(), "grad_factor({})", r[l]);
                    assert_eq!(w1[l].to_bits(), k.w(r[l]).to_bits());
                    assert_eq!(g1[l].to_bits(), k.grad_factor(r[l]).to_bits());
                }
            }
        }
        check(WendlandC2::new(0.13));
        check(CubicSpline::new(0.13));
        check(Gaussian::new(0.13));
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn eight_lane_kernels_match_scalar_bit_for_bit() {
        use crate::sim::lanes::F8;
        if !std::arch::is_x86_feature_detected!("avx") {
            eprintln!("SKIP: this CPU has no AVX");
            return;
        }
        fn check<K: Kernel>(k: K) {
            let s = k.support();
            for i in 0..200 {
                let r: [f32; 8] = std::array::from_fn(|l| ((i * 8 + l) as f32 * 0.37) % (1.1 * s));
                let (w, g) = k.w_and_grad_factor_lanes(F8::from_array(r));
                for (l, &rl) in r.iter().enumerate() {
                    assert_eq!(w.to_array()[l].to_bits(), k.w(rl).to_bits(), "w({rl})");
                    assert_eq!(g.to_array()[l].to_bits(), k.grad_factor(rl).to_bits(), "grad_factor({rl})");
                }
            }
        }
        check(WendlandC2::new(0.13));
        check(CubicSpline::new(0.13));
        check(Gaussian::new(0.13));
    }
}
