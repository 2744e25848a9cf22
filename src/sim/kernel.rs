//! Smoothing kernels W(r, h) in 2D (docs/physics.md, "Kernels").
//!
//! Each kernel is a small `Copy` struct holding its h-dependent constants, so the
//! neighbour loops are monomorphised per kernel (no branch per pair). Every kernel
//! offers `w(r)` (1/m^2) and `grad_factor(r)` = (dW/dr) / r (1/m^4), so that
//! grad_a W_ab = grad_factor(|r_ab|) * r_ab without ever dividing by |r_ab| = 0.

use serde::{Deserialize, Serialize};
use std::f32::consts::PI;
use x4::F4;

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
    /// `w` of four distances: lane i is `w(r_i)`, bit for bit. Kernels with a
    /// branch-free form override it; the default evaluates lane by lane.
    #[inline(always)]
    fn w_x4(&self, r: F4) -> F4 {
        F4::from_array(r.to_array().map(|r| self.w(r)))
    }
    /// `grad_factor` of four distances: lane i is `grad_factor(r_i)`, bit for bit.
    #[inline(always)]
    fn grad_factor_x4(&self, r: F4) -> F4 {
        F4::from_array(r.to_array().map(|r| self.grad_factor(r)))
    }
    /// `w_and_grad_factor` of four distances, lane by lane.
    #[inline(always)]
    fn w_and_grad_factor_x4(&self, r: F4) -> (F4, F4) {
        (self.w_x4(r), self.grad_factor_x4(r))
    }
}

/// Seed Gaussian (eq 17, docs/physics.md): W = (exp(-q^2) - exp(-9)) / (pi h^2 (1 - 10 exp(-9))), q < 3.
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
    // The same expressions four lanes at a time, q >= 2 selected to 0 (as the scalar
    // early return; a NaN q stays NaN in both).
    #[inline(always)]
    fn w_x4(&self, r: F4) -> F4 {
        self.w_and_grad_factor_x4(r).0
    }
    #[inline(always)]
    fn grad_factor_x4(&self, r: F4) -> F4 {
        let q = r * F4::splat(self.inv_h);
        let t = F4::splat(1.0) - F4::splat(0.5) * q;
        q.ge(F4::splat(2.0)).select(F4::zero(), F4::splat(self.grad_coeff) * t * t * t)
    }
    #[inline(always)]
    fn w_and_grad_factor_x4(&self, r: F4) -> (F4, F4) {
        let q = r * F4::splat(self.inv_h);
        let t = F4::splat(1.0) - F4::splat(0.5) * q;
        let t2 = t * t;
        let outside = q.ge(F4::splat(2.0));
        let w = F4::splat(self.sigma) * t2 * t2 * (F4::splat(2.0) * q + F4::splat(1.0));
        let gf = F4::splat(self.grad_coeff) * t * t * t;
        (outside.select(F4::zero(), w), outside.select(F4::zero(), gf))
    }
}

/// dx^2 sum_ij W(|(i, j)| dx) over a square lattice of spacing dx (self included):
/// what the summation density (eq 8) reads on the lattice a scene starts from, over
/// rho0. 1 up to the kernel's quadrature error (Wendland C2: 1.0105 at h = 1.3 dx,
/// 1.0051 at 1.5 dx; the Gaussian: 1 to 4e-5).
pub fn lattice_sum(kind: KernelKind, h: f32, dx: f32) -> f64 {
    crate::with_kernel!(kind, h, |k| {
        let reach = (k.support() / dx).ceil() as i32;
        let mut sum = 0.0f64;
        for i in -reach..=reach {
            for j in -reach..=reach {
                let r = dx * ((i * i + j * j) as f32).sqrt();
                if r < k.support() {
                    sum += k.w(r) as f64;
                }
            }
        }
        sum * (dx as f64) * (dx as f64)
    })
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

/// Four f32 lanes, for the neighbour loops that take four pairs at a time: SSE2
/// `__m128` on x86_64 (part of every x86_64 CPU, so no `target-cpu` flag is needed),
/// a plain array on other targets. Each operation is the IEEE f32 operation of the
/// scalar code applied lane by lane (exact sqrt and division, no FMA, no reciprocal
/// estimates), so every lane of a pair term equals the scalar code's bit for bit;
/// only the order of the final sums over pairs changes.
pub mod x4 {
    pub use imp::{F4, M4};

    #[cfg(target_arch = "x86_64")]
    use sse2 as imp;

    #[cfg(not(target_arch = "x86_64"))]
    use portable as imp;

    /// The SSE2 lanes. SSE2 is in the x86_64 baseline, so its intrinsics are always
    /// available (the `unsafe` blocks only satisfy toolchains before safe intrinsics).
    #[cfg(target_arch = "x86_64")]
    #[allow(unused_unsafe)]
    mod sse2 {
        use std::arch::x86_64::*;
        use std::ops::{Add, Div, Mul, Sub};

        #[derive(Clone, Copy, Debug)]
        pub struct F4(__m128);

        /// A lane mask (all ones or all zeros per lane).
        #[derive(Clone, Copy, Debug)]
        pub struct M4(__m128);

        impl F4 {
            #[inline(always)]
            pub fn splat(x: f32) -> Self {
                Self(unsafe { _mm_set1_ps(x) })
            }
            #[inline(always)]
            pub fn zero() -> Self {
                Self(unsafe { _mm_setzero_ps() })
            }
            #[inline(always)]
            pub fn from_array(a: [f32; 4]) -> Self {
                // SAFETY: reads the four f32 of `a`.
                Self(unsafe { _mm_loadu_ps(a.as_ptr()) })
            }
            #[inline(always)]
            pub fn to_array(self) -> [f32; 4] {
                let mut a = [0.0f32; 4];
                // SAFETY: writes the four f32 of `a`.
                unsafe { _mm_storeu_ps(a.as_mut_ptr(), self.0) };
                a
            }
            /// Rows r0..r3 of a 4x4 matrix in, its columns out: lane i of column j is r_i[j].
            #[inline(always)]
            pub fn transpose(r0: &[f32; 4], r1: &[f32; 4], r2: &[f32; 4], r3: &[f32; 4]) -> [F4; 4] {
                // SAFETY: each load reads the four f32 of one row.
                unsafe {
                    let (a, b, c, d) =
                        (_mm_loadu_ps(r0.as_ptr()), _mm_loadu_ps(r1.as_ptr()), _mm_loadu_ps(r2.as_ptr()), _mm_loadu_ps(r3.as_ptr()));
                    let (t0, t1) = (_mm_unpacklo_ps(a, b), _mm_unpacklo_ps(c, d)); // a0 b0 a1 b1, c0 d0 c1 d1
                    let (t2, t3) = (_mm_unpackhi_ps(a, b), _mm_unpackhi_ps(c, d)); // a2 b2 a3 b3, c2 d2 c3 d3
                    [F4(_mm_movelh_ps(t0, t1)), F4(_mm_movehl_ps(t1, t0)), F4(_mm_movelh_ps(t2, t3)), F4(_mm_movehl_ps(t3, t2))]
                }
            }
            #[inline(always)]
            pub fn sqrt(self) -> Self {
                Self(unsafe { _mm_sqrt_ps(self.0) })
            }
            #[inline(always)]
            pub fn abs(self) -> Self {
                Self(unsafe { _mm_andnot_ps(_mm_set1_ps(-0.0), self.0) })
            }
            /// Lane-wise `f32::max(acc, self)` for a non-NaN `acc`: a NaN lane of `self` keeps `acc`.
            #[inline(always)]
            pub fn max_into(self, acc: Self) -> Self {
                // MAXPS returns its second operand when either is NaN.
                Self(unsafe { _mm_max_ps(self.0, acc.0) })
            }
            /// Lane-wise `f32::min(self, o)` for lanes that are not NaN.
            #[inline(always)]
            pub fn min(self, o: Self) -> Self {
                Self(unsafe { _mm_min_ps(self.0, o.0) })
            }
            #[inline(always)]
            pub fn lt(self, o: Self) -> M4 {
                M4(unsafe { _mm_cmplt_ps(self.0, o.0) })
            }
            #[inline(always)]
            pub fn ge(self, o: Self) -> M4 {
                M4(unsafe { _mm_cmpge_ps(self.0, o.0) })
            }
            /// Lane 0 + lane 1 + lane 2 + lane 3, as (l0 + l1) + (l2 + l3).
            #[inline(always)]
            pub fn sum(self) -> f32 {
                let [a, b, c, d] = self.to_array();
                (a + b) + (c + d)
            }
            /// The largest lane (lanes are not NaN).
            #[inline(always)]
            pub fn max_lane(self) -> f32 {
                let [a, b, c, d] = self.to_array();
                a.max(b).max(c.max(d))
            }
        }

        impl M4 {
            /// The first `n` lanes (n <= 4).
            #[inline(always)]
            pub fn first(n: usize) -> Self {
                const ONE: f32 = f32::from_bits(u32::MAX);
                const T: [f32; 8] = [ONE, ONE, ONE, ONE, 0.0, 0.0, 0.0, 0.0];
                // SAFETY: 4 - n.min(4) + 4 <= 8, so the load stays inside T.
                M4(unsafe { _mm_loadu_ps(T.as_ptr().add(4 - n.min(4))) })
            }
            /// Lane-wise `if mask { a } else { b }`.
            #[inline(always)]
            pub fn select(self, a: F4, b: F4) -> F4 {
                F4(unsafe { _mm_or_ps(_mm_and_ps(self.0, a.0), _mm_andnot_ps(self.0, b.0)) })
            }
            /// Lane-wise `if mask { a } else { 0 }`.
            #[inline(always)]
            pub fn keep(self, a: F4) -> F4 {
                F4(unsafe { _mm_and_ps(self.0, a.0) })
            }
        }

        macro_rules! binop {
            ($tr:ident, $f:ident, $intr:ident) => {
                impl $tr for F4 {
                    type Output = F4;
                    #[inline(always)]
                    fn $f(self, o: F4) -> F4 {
                        F4(unsafe { $intr(self.0, o.0) })
                    }
                }
            };
        }
        binop!(Add, add, _mm_add_ps);
        binop!(Sub, sub, _mm_sub_ps);
        binop!(Mul, mul, _mm_mul_ps);
        binop!(Div, div, _mm_div_ps);
    }

    /// The portable lanes: the same operations on `[f32; 4]` (compiled on every target,
    /// so the tests can hold the two implementations against each other).
    #[cfg_attr(target_arch = "x86_64", allow(dead_code))]
    pub(crate) mod portable {
        use std::ops::{Add, Div, Mul, Sub};

        #[derive(Clone, Copy, Debug)]
        pub struct F4([f32; 4]);

        #[derive(Clone, Copy, Debug)]
        pub struct M4([bool; 4]);

        impl F4 {
            #[inline(always)]
            pub fn splat(x: f32) -> Self {
                Self([x; 4])
            }
            #[inline(always)]
            pub fn zero() -> Self {
                Self([0.0; 4])
            }
            #[inline(always)]
            pub fn from_array(a: [f32; 4]) -> Self {
                Self(a)
            }
            #[inline(always)]
            pub fn to_array(self) -> [f32; 4] {
                self.0
            }
            #[inline(always)]
            pub fn transpose(r0: &[f32; 4], r1: &[f32; 4], r2: &[f32; 4], r3: &[f32; 4]) -> [F4; 4] {
                std::array::from_fn(|j| F4([r0[j], r1[j], r2[j], r3[j]]))
            }
            #[inline(always)]
            pub fn sqrt(self) -> Self {
                Self(self.0.map(f32::sqrt))
            }
            #[inline(always)]
            pub fn abs(self) -> Self {
                Self(self.0.map(f32::abs))
            }
            #[inline(always)]
            pub fn max_into(self, acc: Self) -> Self {
                Self(std::array::from_fn(|i| acc.0[i].max(self.0[i])))
            }
            #[inline(always)]
            pub fn min(self, o: Self) -> Self {
                Self(std::array::from_fn(|i| self.0[i].min(o.0[i])))
            }
            #[inline(always)]
            pub fn lt(self, o: Self) -> M4 {
                M4(std::array::from_fn(|i| self.0[i] < o.0[i]))
            }
            #[inline(always)]
            pub fn ge(self, o: Self) -> M4 {
                M4(std::array::from_fn(|i| self.0[i] >= o.0[i]))
            }
            #[inline(always)]
            pub fn sum(self) -> f32 {
                let [a, b, c, d] = self.0;
                (a + b) + (c + d)
            }
            #[inline(always)]
            pub fn max_lane(self) -> f32 {
                let [a, b, c, d] = self.0;
                a.max(b).max(c.max(d))
            }
        }

        impl M4 {
            #[inline(always)]
            pub fn first(n: usize) -> Self {
                M4(std::array::from_fn(|i| i < n))
            }
            #[inline(always)]
            pub fn select(self, a: F4, b: F4) -> F4 {
                F4(std::array::from_fn(|i| if self.0[i] { a.0[i] } else { b.0[i] }))
            }
            #[inline(always)]
            pub fn keep(self, a: F4) -> F4 {
                self.select(a, F4::zero())
            }
        }

        macro_rules! binop {
            ($tr:ident, $f:ident, $op:tt) => {
                impl $tr for F4 {
                    type Output = F4;
                    #[inline(always)]
                    fn $f(self, o: F4) -> F4 {
                        F4(std::array::from_fn(|i| self.0[i] $op o.0[i]))
                    }
                }
            };
        }
        binop!(Add, add, +);
        binop!(Sub, sub, -);
        binop!(Mul, mul, *);
        binop!(Div, div, /);
    }
}

#[cfg(test)]
mod tests {
    use super::x4::portable;
    use super::*;

    /// The four-lane kernels are the scalar kernels lane by lane, bit for bit, and the
    /// portable lanes compute what the SSE2 lanes compute.
    #[test]
    fn four_lane_kernels_match_scalar_bit_for_bit() {
        fn check<K: Kernel>(k: K) {
            let s = k.support();
            for i in 0..200 {
                let r = [i as f32 / 199.0 * 1.1 * s, (i as f32 * 0.37) % s, s, 0.0];
                let v = F4::from_array(r);
                let (w, g) = k.w_and_grad_factor_x4(v);
                let (w1, g1) = (k.w_x4(v).to_array(), k.grad_factor_x4(v).to_array());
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

    #[test]
    fn portable_lanes_match_the_native_ones() {
        let (a, b) = ([1.5f32, -0.0, 3.0e-3, f32::NAN], [0.7f32, 2.0, -4.0, 1.0]);
        let (na, nb) = (F4::from_array(a), F4::from_array(b));
        let (pa, pb) = (portable::F4::from_array(a), portable::F4::from_array(b));
        let same = |n: F4, p: portable::F4| {
            let (n, p) = (n.to_array(), p.to_array());
            assert!(n.iter().zip(&p).all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan())), "{n:?} vs {p:?}");
        };
        same(na + nb, pa + pb);
        same(na - nb, pa - pb);
        same(na * nb, pa * pb);
        same(na / nb, pa / pb);
        same(nb.abs().sqrt(), pb.abs().sqrt());
        same(na.abs(), pa.abs());
        same(na.max_into(nb), pa.max_into(pb));
        same(na.lt(nb).select(na, nb), pa.lt(pb).select(pa, pb));
        same(na.ge(nb).keep(na), pa.ge(pb).keep(pa));
        for n in 0..=4 {
            same(x4::M4::first(n).keep(nb), portable::M4::first(n).keep(pb));
        }
        assert_eq!(nb.sum().to_bits(), pb.sum().to_bits());
        assert_eq!(nb.max_lane(), pb.max_lane());
        let rows = [[1.0f32, 2.0, 3.0, 4.0], [5.0, 6.0, 7.0, 8.0], [9.0, 10.0, 11.0, 12.0], [13.0, 14.0, 15.0, 16.0]];
        let (tn, tp) =
            (F4::transpose(&rows[0], &rows[1], &rows[2], &rows[3]), portable::F4::transpose(&rows[0], &rows[1], &rows[2], &rows[3]));
        for j in 0..4 {
            same(tn[j], tp[j]);
            assert_eq!(tn[j].to_array(), [rows[0][j], rows[1][j], rows[2][j], rows[3][j]]);
        }
    }
}
