//! Kernel property tests, stamped on every kernel (docs/physics.md "Kernels"): zero outside
//! the support, non-negative, integrates to 1 in 2D, gradient matches finite differences.

use sphlab::sim::kernel::{CubicSpline, Gaussian, Kernel, KernelKind, WendlandC2};

fn for_each_kernel(h: f32, mut f: impl FnMut(&str, &dyn Fn(f32) -> f32, &dyn Fn(f32) -> f32, f32)) {
    let g = Gaussian::new(h);
    f("gaussian", &|r| g.w(r), &|r| g.grad_factor(r), g.support());
    let c = CubicSpline::new(h);
    f("cubic-spline", &|r| c.w(r), &|r| c.grad_factor(r), c.support());
    let w = WendlandC2::new(h);
    f("wendland-c2", &|r| w.w(r), &|r| w.grad_factor(r), w.support());
}

#[test]
fn support_matches_kernel_kind() {
    let h = 0.13;
    for kind in KernelKind::ALL {
        let expected = kind.support_over_h() * h;
        let support = sphlab::with_kernel!(kind, h, |k| k.support());
        assert!((support - expected).abs() < 1e-6, "{kind:?}");
    }
}

#[test]
fn zero_outside_support_and_non_negative_inside() {
    for h in [0.01f32, 0.65, 2.0] {
        for_each_kernel(h, |name, w, grad, support| {
            for r in [support, support * 1.0001, support * 1.5, support * 10.0] {
                assert_eq!(w(r), 0.0, "{name} h={h}: W({r}) outside the support");
                assert_eq!(grad(r), 0.0, "{name} h={h}: grad W({r}) outside the support");
            }
            for i in 0..1000 {
                let r = support * i as f32 / 1000.0;
                assert!(w(r) >= 0.0, "{name} h={h}: W({r}) = {} < 0", w(r));
                assert!(grad(r) <= 0.0, "{name} h={h}: W must not increase with r (r = {r})");
                assert!(grad(r).is_finite(), "{name}: grad factor at r = {r}");
            }
        });
    }
}

#[test]
fn integrates_to_one_in_2d() {
    for h in [0.05f32, 1.3] {
        for_each_kernel(h, |name, w, _, support| {
            // Midpoint rule in f64 over the radial integral of W 2 pi r dr.
            let n = 200_000;
            let dr = support as f64 / n as f64;
            let integral: f64 = (0..n)
                .map(|i| {
                    let r = (i as f64 + 0.5) * dr;
                    w(r as f32) as f64 * 2.0 * std::f64::consts::PI * r * dr
                })
                .sum();
            assert!((integral - 1.0).abs() < 1e-4, "{name} h={h}: integral = {integral}");
        });
    }
}

#[test]
fn gradient_matches_finite_differences() {
    let h = 1.0f32;
    for_each_kernel(h, |name, w, grad, support| {
        for i in 1..60 {
            let r = support * i as f32 / 60.0;
            let e = 1e-3 * h;
            // dW/dr from central differences; grad_factor is (dW/dr) / r.
            let fd = (w(r + e) as f64 - w(r - e) as f64) / (2.0 * e as f64);
            let analytic = grad(r) as f64 * r as f64;
            let scale = (grad(0.5 * support) as f64 * 0.5 * support as f64).abs();
            assert!((fd - analytic).abs() < 2e-3 * scale, "{name}: r = {r}: finite difference {fd} vs analytic {analytic}");
        }
    });
}
