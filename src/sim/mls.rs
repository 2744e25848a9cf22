//! The first-order (linear) moving-least-squares fit of a particle field about a point:
//! the corrected kernel interpolation of Liu & Liu (2006, "Restoring particle
//! consistency in smoothed particle hydrodynamics", Appl. Numer. Math. 56) that the
//! mDBC ghost nodes use (English et al. 2022, "Modified dynamic boundary conditions
//! (mDBC) for general-purpose SPH", Comp. Part. Mech. 9, eq 10-12). Fit
//! f(x) ~ f0 + g . (x - x0) to the particles b within the kernel support of x0, weighted
//! by V_b W(|x_b - x0|) (V_b = m_b / rho_b): it reproduces a linear field exactly even
//! where a wall or the free surface cuts the support, where the Shepard sum
//! sum V W f / sum V W is off by the field's gradient times the support's offset.
//! Used by the point probes (`probe::point`), the pressure-noise measure and mDBC.

/// The fit's relative determinant det(M) / (sum w)^3 (offsets in units of h) below
/// which the linear fit is refused as ill-conditioned and the Shepard sum used. On a
/// square lattice with Wendland C2 at h = 1.3 dx: a full support gives 0.077, a point
/// on a wall face 0.017, a film two particles thick 0.033, the quarter support at a
/// corner 0.0036 (Shepard), one row of particles 0. At 1e-4 the dam break's corner
/// fits amplified the noise of a thin jet into wall densities that threw particles
/// through the wall (sphlab run dam-break-lobovsky with boundary.model = "mdbc" and
/// viscosity_factor 0.25-0.5); at 1e-2 the same runs are smooth.
/// The GPU's copy is `MLS_SINGULAR_FIT` in shaders/common.wgsl (tests/shader_validation.rs
/// pins them equal).
pub const SINGULAR_FIT: f64 = 1e-2;

/// The weighted moments of a linear fit about one point x0: with w = V_b W(|x_b - x0|),
/// d = (x_b - x0) / h, sums of w, w d, w d d^T, w f and w f d, and the counts of fluid
/// and wall particles within support. A backend's reduction produces these (the GPU
/// in f32 partials, added in f64).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MlsSums {
    /// m^2 (sum of V_b W, dimensionless)
    pub w: f64,
    pub wx: f64,
    pub wy: f64,
    pub wxx: f64,
    pub wxy: f64,
    pub wyy: f64,
    pub f: f64,
    pub fx: f64,
    pub fy: f64,
    /// Fluid particles within the support.
    pub count: f64,
    /// Wall particles within the support.
    pub walls: f64,
}

impl MlsSums {
    /// One particle at offset `d` (in units of h) with weight `w` and value `f`.
    #[inline]
    pub fn add(&mut self, d: [f64; 2], w: f64, f: f64) {
        let [x, y] = d;
        self.w += w;
        self.wx += w * x;
        self.wy += w * y;
        self.wxx += w * x * x;
        self.wxy += w * x * y;
        self.wyy += w * y * y;
        self.f += w * f;
        self.fx += w * f * x;
        self.fy += w * f * y;
        self.count += 1.0;
    }

    /// One wall particle: as [`MlsSums::add`], counted apart.
    #[inline]
    pub fn add_wall(&mut self, d: [f64; 2], w: f64, f: f64) {
        self.add(d, w, f);
        self.count -= 1.0;
        self.walls += 1.0;
    }

    /// Adds another set of sums (a partial of a reduction).
    pub fn merge(&mut self, o: &MlsSums) {
        self.w += o.w;
        self.wx += o.wx;
        self.wy += o.wy;
        self.wxx += o.wxx;
        self.wxy += o.wxy;
        self.wyy += o.wyy;
        self.f += o.f;
        self.fx += o.fx;
        self.fy += o.fy;
        self.count += o.count;
        self.walls += o.walls;
    }

    /// From the 11 leading values of a GPU partial (the order of the fields).
    pub fn from_slice(v: &[f32]) -> Self {
        let g = |i: usize| v[i] as f64;
        MlsSums { w: g(0), wx: g(1), wy: g(2), wxx: g(3), wxy: g(4), wyy: g(5), f: g(6), fx: g(7), fy: g(8), count: g(9), walls: g(10) }
    }

    /// The value at the point: the linear fit's f0, the Shepard sum where the fit is
    /// singular, 0 with no particle in support.
    pub fn value(&self) -> f64 {
        self.fit().map_or(0.0, |(f0, _)| f0)
    }

    /// The linear fit (f0, grad f in units of f per h), or the Shepard sum with a zero
    /// gradient where the fit is singular; None with no fluid particle in support.
    pub fn fit(&self) -> Option<(f64, [f64; 2])> {
        if self.count < 1.0 || self.w <= 0.0 {
            return None;
        }
        let shepard = Some((self.f / self.w, [0.0, 0.0]));
        if self.count + self.walls < 3.0 {
            return shepard;
        }
        // [w wx wy; wx wxx wxy; wy wxy wyy] [f0 gx gy]^T = [f fx fy]^T, by Cramer's rule.
        let (a, b, c) = (self.w, self.wx, self.wy);
        let (d, e, g) = (self.wxx, self.wxy, self.wyy);
        let det = a * (d * g - e * e) - b * (b * g - e * c) + c * (b * e - d * c);
        if !(det / (a * a * a) > SINGULAR_FIT) {
            return shepard;
        }
        let (f, fx, fy) = (self.f, self.fx, self.fy);
        let f0 = f * (d * g - e * e) - b * (fx * g - e * fy) + c * (fx * e - d * fy);
        let gx = a * (fx * g - e * fy) - f * (b * g - e * c) + c * (b * fy - fx * c);
        let gy = a * (d * fy - fx * e) - b * (b * fy - fx * c) + f * (b * e - d * c);
        Some((f0 / det, [gx / det, gy / det]))
    }
}
