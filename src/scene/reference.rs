//! The built-in scenes' reference answers: the drop's exact ODE, rho0 g depth, and
//! Martin & Moyce's (1952) measured surge front.

/// Exact solution of Monaghan's (1994) elliptical drop (PHYSICS.md, "Validation cases"):
/// da/dt = -A a, db/dt = A b, dA/dt = A^2 (a^2 - b^2) / (a^2 + b^2), a along x, b along y,
/// a(0) = b(0) = R, A(0) = A0; centre pressure p_c = 0.5 rho0 a^2 (A^2 - dA/dt).
#[derive(Debug, Clone, Copy)]
pub struct DropExact {
    pub radius: f64,
    pub a0: f64,
    pub rest_density: f64,
}

/// The exact drop state at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DropState {
    /// Semi-axis along x (the minor one for A0 > 0), m.
    pub a: f64,
    /// Semi-axis along y (the major one for A0 > 0), m.
    pub b: f64,
    /// Velocity-gradient amplitude A, 1/s.
    pub amp: f64,
    /// Pressure at the centre, Pa.
    pub centre_pressure: f64,
}

impl DropExact {
    fn rhs(y: [f64; 3]) -> [f64; 3] {
        let [a, b, amp] = y;
        let damp = amp * amp * (a * a - b * b) / (a * a + b * b);
        [-amp * a, amp * b, damp]
    }

    /// Integrates the ODE with classical RK4 to time `t` (s). Step 1e-7 s: A dt <= 1e-4,
    /// so the RK4 error (~(A dt)^4 per unit time) is far below f32 precision.
    pub fn at(&self, t: f64) -> DropState {
        let steps = ((t / 1e-7).ceil() as usize).max(1);
        let h = t / steps as f64;
        let mut y = [self.radius, self.radius, self.a0];
        for _ in 0..steps {
            let k1 = Self::rhs(y);
            let k2 = Self::rhs(std::array::from_fn(|i| y[i] + 0.5 * h * k1[i]));
            let k3 = Self::rhs(std::array::from_fn(|i| y[i] + 0.5 * h * k2[i]));
            let k4 = Self::rhs(std::array::from_fn(|i| y[i] + h * k3[i]));
            for i in 0..3 {
                y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        let [a, b, amp] = y;
        let damp = Self::rhs(y)[2];
        DropState { a, b, amp, centre_pressure: 0.5 * self.rest_density * a * a * (amp * amp - damp) }
    }
}

/// Hydrostatic pressure rho0 g depth, Pa.
pub fn hydrostatic_pressure(rest_density: f64, g: f64, depth: f64) -> f64 {
    rest_density * g * depth
}

/// Martin & Moyce (1952), "An experimental study of the collapse of liquid columns on a
/// rigid horizontal plane", Phil. Trans. R. Soc. Lond. A 244, 312-324, Figure 3: the
/// surge front of a column with n^2 = height/width = 2, width a = 2.25 in.
/// Pairs (T, Z) with T = t sqrt(2 g / a) and Z = x / a (x: front distance from the wall
/// behind the column). Values as digitised by PySPH (pypr/pysph,
/// `pysph/examples/db_exp_data.py`, `mm_data_2`), kept up to Z ~ 4, the far wall here.
pub const MARTIN_MOYCE_N2_2: [(f64, f64); 6] =
    [(0.832, 1.217), (1.219, 1.474), (1.997, 2.292), (2.547, 2.995), (3.345, 4.134), (4.034, 4.944)];

/// Linear interpolation in a table of (x, y) sorted by x; None outside its range.
pub fn interpolate(table: &[(f64, f64)], x: f64) -> Option<f64> {
    let first = table.first()?;
    let last = table.last()?;
    if x < first.0 || x > last.0 {
        return None;
    }
    table.windows(2).find(|w| x <= w[1].0).map(|w| {
        let (x0, y0) = w[0];
        let (x1, y1) = w[1];
        y0 + (y1 - y0) * (x - x0) / (x1 - x0)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drop_ode_matches_monaghan_1994_values() {
        // The seed quotes Monaghan (1994): b = 1.0831 at 0.8 ms, 1.4392 at 3.8 ms.
        let exact = DropExact { radius: 1.0, a0: 100.0, rest_density: 1000.0 };
        let s = exact.at(0.0008);
        assert!((s.b - 1.0831).abs() < 2e-4, "b(0.8 ms) = {}", s.b);
        let s = exact.at(0.0038);
        assert!((s.b - 1.4392).abs() < 2e-4, "b(3.8 ms) = {}", s.b);
        assert!((s.a * s.b - 1.0).abs() < 1e-9, "a b = {}", s.a * s.b);
        let s0 = exact.at(0.0);
        assert!((s0.centre_pressure - 5.0e6).abs() < 1.0);
    }

    #[test]
    fn interpolation_is_linear_and_bounded() {
        let t = [(0.0, 0.0), (1.0, 2.0), (3.0, 4.0)];
        assert_eq!(interpolate(&t, 0.5), Some(1.0));
        assert_eq!(interpolate(&t, 2.0), Some(3.0));
        assert_eq!(interpolate(&t, 3.5), None);
    }
}
