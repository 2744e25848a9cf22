//! SIMD lanes for the neighbour loops: four f32 lanes ([`F4`], SSE2 on x86_64, part of
//! every x86_64 CPU, so no `target-cpu` flag is needed; a plain array elsewhere) and,
//! on x86_64 CPUs that have AVX (detected at run time, [`wide`]), eight ([`F8`]).
//!
//! Each operation is the IEEE f32 operation of the scalar code applied lane by lane
//! (exact sqrt and division, no FMA, no reciprocal estimates), so every lane of a pair
//! term equals the scalar code's bit for bit; only the order of the final sums over
//! pairs differs from the scalar loops. The pair loops are written once over
//! [`Lanes`] and keep four-lane accumulators at either width: an eight-lane group's
//! terms are added low half then high half ([`Lanes::add_to`]), which is the order in
//! which the four-lane loop adds the same two groups of four, so the eight-lane loops'
//! results are the four-lane loops' bit for bit (`tests` below, and the pair loops'
//! own tests in `forces.rs` and `density_rate.rs`). Which width runs changes speed,
//! never a result.

use std::ops::{Add, Div, Mul, Sub};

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
    pub struct F4(pub(super) __m128);

    /// A lane mask (all ones or all zeros per lane).
    #[derive(Clone, Copy, Debug)]
    pub struct M4(pub(super) __m128);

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

/// A vector of f32 lanes as the pair loops use it (implemented by [`F4`] and [`F8`]).
pub trait Lanes: Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> {
    /// The lane mask of the same width.
    type Mask: LaneMask<Self>;
    /// Pairs per group.
    const WIDTH: usize;
    fn splat(x: f32) -> Self;
    fn zero() -> Self;
    fn sqrt(self) -> Self;
    fn abs(self) -> Self;
    /// Lane-wise `f32::max(acc, self)` for a non-NaN `acc` (as [`F4::max_into`]).
    fn max_into(self, acc: Self) -> Self;
    /// Lane-wise `f32::min(self, o)` for lanes that are not NaN.
    fn min(self, o: Self) -> Self;
    fn lt(self, o: Self) -> Self::Mask;
    fn ge(self, o: Self) -> Self::Mask;
    /// `f` lane by lane (the kernels without a lane form).
    fn map(self, f: impl Fn(f32) -> f32) -> Self;
    /// `acc + self` into a four-lane accumulator: for eight lanes `(acc + low) + high`,
    /// the high half skipped when `high` is false (a last group of at most four pairs).
    fn add_to(self, acc: F4, high: bool) -> F4;
    /// `acc - self`, as `add_to`.
    fn sub_from(self, acc: F4, high: bool) -> F4;
    /// `max_into` a four-lane accumulator, as `add_to`.
    fn max_into4(self, acc: F4, high: bool) -> F4;
}

/// A lane mask (all ones or all zeros per lane).
pub trait LaneMask<F>: Copy {
    /// Lane-wise `if mask { a } else { b }`.
    fn select(self, a: F, b: F) -> F;
    /// Lane-wise `if mask { a } else { 0 }`.
    fn keep(self, a: F) -> F;
}

impl Lanes for F4 {
    type Mask = M4;
    const WIDTH: usize = 4;
    #[inline(always)]
    fn splat(x: f32) -> Self {
        F4::splat(x)
    }
    #[inline(always)]
    fn zero() -> Self {
        F4::zero()
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        F4::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        F4::abs(self)
    }
    #[inline(always)]
    fn max_into(self, acc: Self) -> Self {
        F4::max_into(self, acc)
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        F4::min(self, o)
    }
    #[inline(always)]
    fn lt(self, o: Self) -> M4 {
        F4::lt(self, o)
    }
    #[inline(always)]
    fn ge(self, o: Self) -> M4 {
        F4::ge(self, o)
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f32) -> f32) -> Self {
        F4::from_array(self.to_array().map(f))
    }
    #[inline(always)]
    fn add_to(self, acc: F4, _high: bool) -> F4 {
        acc + self
    }
    #[inline(always)]
    fn sub_from(self, acc: F4, _high: bool) -> F4 {
        acc - self
    }
    #[inline(always)]
    fn max_into4(self, acc: F4, _high: bool) -> F4 {
        F4::max_into(self, acc)
    }
}

impl LaneMask<F4> for M4 {
    #[inline(always)]
    fn select(self, a: F4, b: F4) -> F4 {
        M4::select(self, a, b)
    }
    #[inline(always)]
    fn keep(self, a: F4) -> F4 {
        M4::keep(self, a)
    }
}

/// Whether the pair loops run eight lanes wide: the CPU has AVX and the environment
/// does not ask for four (`SPHLAB_CPU_LANES=4`, to measure or check one against the
/// other). Detected once per process.
pub fn wide() -> bool {
    static WIDE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *WIDE.get_or_init(|| {
        let asked_four = std::env::var("SPHLAB_CPU_LANES").is_ok_and(|v| v.trim() == "4");
        #[cfg(target_arch = "x86_64")]
        let avx = std::arch::is_x86_feature_detected!("avx");
        #[cfg(not(target_arch = "x86_64"))]
        let avx = false;
        avx && !asked_four
    })
}

/// The lane width the pair loops run at in this process (4 or 8), for reports.
pub fn width() -> usize {
    if wide() {
        8
    } else {
        4
    }
}

#[cfg(target_arch = "x86_64")]
pub use avx::{F8, M8};

/// The AVX lanes. An `F8` is only ever made inside a function compiled with
/// `#[target_feature(enable = "avx")]` that is entered after [`wide`] found AVX (the
/// pair loops' `*_avx` entry points), where these `#[inline(always)]` methods are
/// inlined and their intrinsics with them.
#[cfg(target_arch = "x86_64")]
#[allow(unused_unsafe)]
mod avx {
    use super::{LaneMask, Lanes, F4, M4};
    use std::arch::x86_64::*;
    use std::ops::{Add, Div, Mul, Sub};

    #[derive(Clone, Copy, Debug)]
    pub struct F8(__m256);

    /// A lane mask (all ones or all zeros per lane).
    #[derive(Clone, Copy, Debug)]
    pub struct M8(__m256);

    // SAFETY (every `unsafe` below): AVX is present wherever an F8 exists (module doc).
    impl F8 {
        /// Lanes 0-3 from `lo`, 4-7 from `hi`.
        #[inline(always)]
        pub fn from_halves(lo: F4, hi: F4) -> Self {
            F8(unsafe { _mm256_set_m128(hi.0, lo.0) })
        }
        #[inline(always)]
        pub fn lo(self) -> F4 {
            F4(unsafe { _mm256_castps256_ps128(self.0) })
        }
        #[inline(always)]
        pub fn hi(self) -> F4 {
            F4(unsafe { _mm256_extractf128_ps::<1>(self.0) })
        }
        #[inline(always)]
        pub fn to_array(self) -> [f32; 8] {
            let mut a = [0.0f32; 8];
            // SAFETY: writes the eight f32 of `a`.
            unsafe { _mm256_storeu_ps(a.as_mut_ptr(), self.0) };
            a
        }
        #[inline(always)]
        pub fn from_array(a: [f32; 8]) -> Self {
            // SAFETY: reads the eight f32 of `a`.
            F8(unsafe { _mm256_loadu_ps(a.as_ptr()) })
        }
    }

    impl M8 {
        #[inline(always)]
        pub fn from_halves(lo: M4, hi: M4) -> Self {
            M8(unsafe { _mm256_set_m128(hi.0, lo.0) })
        }
    }

    impl Lanes for F8 {
        type Mask = M8;
        const WIDTH: usize = 8;
        #[inline(always)]
        fn splat(x: f32) -> Self {
            F8(unsafe { _mm256_set1_ps(x) })
        }
        #[inline(always)]
        fn zero() -> Self {
            F8(unsafe { _mm256_setzero_ps() })
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            F8(unsafe { _mm256_sqrt_ps(self.0) })
        }
        #[inline(always)]
        fn abs(self) -> Self {
            F8(unsafe { _mm256_andnot_ps(_mm256_set1_ps(-0.0), self.0) })
        }
        #[inline(always)]
        fn max_into(self, acc: Self) -> Self {
            // VMAXPS returns its second operand when either is NaN, as MAXPS.
            F8(unsafe { _mm256_max_ps(self.0, acc.0) })
        }
        #[inline(always)]
        fn min(self, o: Self) -> Self {
            F8(unsafe { _mm256_min_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn lt(self, o: Self) -> M8 {
            // The ordered predicates of F4's CMPLTPS and (swapped CMPLEPS) CMPGE: false for NaN.
            M8(unsafe { _mm256_cmp_ps::<_CMP_LT_OS>(self.0, o.0) })
        }
        #[inline(always)]
        fn ge(self, o: Self) -> M8 {
            M8(unsafe { _mm256_cmp_ps::<_CMP_GE_OS>(self.0, o.0) })
        }
        #[inline(always)]
        fn map(self, f: impl Fn(f32) -> f32) -> Self {
            F8::from_array(self.to_array().map(f))
        }
        #[inline(always)]
        fn add_to(self, acc: F4, high: bool) -> F4 {
            let acc = acc + self.lo();
            if high {
                acc + self.hi()
            } else {
                acc
            }
        }
        #[inline(always)]
        fn sub_from(self, acc: F4, high: bool) -> F4 {
            let acc = acc - self.lo();
            if high {
                acc - self.hi()
            } else {
                acc
            }
        }
        #[inline(always)]
        fn max_into4(self, acc: F4, high: bool) -> F4 {
            let acc = self.lo().max_into(acc);
            if high {
                self.hi().max_into(acc)
            } else {
                acc
            }
        }
    }

    impl LaneMask<F8> for M8 {
        #[inline(always)]
        fn select(self, a: F8, b: F8) -> F8 {
            F8(unsafe { _mm256_or_ps(_mm256_and_ps(self.0, a.0), _mm256_andnot_ps(self.0, b.0)) })
        }
        #[inline(always)]
        fn keep(self, a: F8) -> F8 {
            F8(unsafe { _mm256_and_ps(self.0, a.0) })
        }
    }

    macro_rules! binop {
        ($tr:ident, $f:ident, $intr:ident) => {
            impl $tr for F8 {
                type Output = F8;
                #[inline(always)]
                fn $f(self, o: F8) -> F8 {
                    F8(unsafe { $intr(self.0, o.0) })
                }
            }
        };
    }
    binop!(Add, add, _mm256_add_ps);
    binop!(Sub, sub, _mm256_sub_ps);
    binop!(Mul, mul, _mm256_mul_ps);
    binop!(Div, div, _mm256_div_ps);
}

#[cfg(test)]
mod tests {
    use super::*;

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
            same(M4::first(n).keep(nb), portable::M4::first(n).keep(pb));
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
