//! The built-in scenes' reference answers: the drop's exact ODE, rho0 g depth,
//! Martin & Moyce's (1952) measured surge fronts and residual column height, and
//! Lobovsky et al.'s (2014) wall pressures.

/// Exact solution of Monaghan's (1994) elliptical drop (docs/physics.md, "Validation cases"):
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

    /// One classical RK4 step of length `h` (s).
    fn rk4(y: [f64; 3], h: f64) -> [f64; 3] {
        let k1 = Self::rhs(y);
        let k2 = Self::rhs(std::array::from_fn(|i| y[i] + 0.5 * h * k1[i]));
        let k3 = Self::rhs(std::array::from_fn(|i| y[i] + 0.5 * h * k2[i]));
        let k4 = Self::rhs(std::array::from_fn(|i| y[i] + h * k3[i]));
        std::array::from_fn(|i| y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
    }

    /// The state of the ODE's variables (a, b, A).
    fn state(&self, y: [f64; 3]) -> DropState {
        let [a, b, amp] = y;
        let damp = Self::rhs(y)[2];
        DropState { a, b, amp, centre_pressure: 0.5 * self.rest_density * a * a * (amp * amp - damp) }
    }

    /// Integrates the ODE with classical RK4 from 0 to time `t` (s). Step 1e-7 s:
    /// A dt <= 1e-4, so the RK4 error (~(A dt)^4 per unit time) is far below f32
    /// precision. A run's rows use [`DropCursor`], which does not start again each time.
    pub fn at(&self, t: f64) -> DropState {
        let steps = ((t / 1e-7).ceil() as usize).max(1);
        let h = t / steps as f64;
        let mut y = [self.radius, self.radius, self.a0];
        for _ in 0..steps {
            y = Self::rk4(y, h);
        }
        self.state(y)
    }
}

/// The drop's exact ODE integrated forward: each call continues from the last time asked
/// (restarting from t = 0 only when asked for an earlier time), so a run's probe rows cost
/// the integration of its end time once, not once per row. Same RK4 and step bound as
/// [`DropExact::at`].
#[derive(Debug, Clone)]
pub struct DropCursor {
    exact: DropExact,
    t: f64,
    y: [f64; 3],
    /// RK4 steps taken so far (what the forward integration saves, tested).
    pub rk4_steps: u64,
}

impl DropCursor {
    pub fn new(exact: DropExact) -> Self {
        Self { exact, t: 0.0, y: [exact.radius, exact.radius, exact.a0], rk4_steps: 0 }
    }

    /// The exact state at `t` (s).
    pub fn at(&mut self, t: f64) -> DropState {
        if t < self.t {
            *self = Self { rk4_steps: self.rk4_steps, ..Self::new(self.exact) };
        }
        let span = t - self.t;
        let steps = (span / 1e-7).ceil() as usize;
        if steps > 0 {
            let h = span / steps as f64;
            for _ in 0..steps {
                self.y = DropExact::rk4(self.y, h);
            }
            self.rk4_steps += steps as u64;
        }
        self.t = t;
        self.exact.state(self.y)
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

/// Martin & Moyce (1952), the square column (n^2 = 1, a = 2.25 in): the surge front,
/// pairs (T, Z) with T = n t sqrt(g/a) = t sqrt(g/a) and Z = x/a. Their measurement
/// lists the times at which the front passed marks a quarter inch apart (Z = 1 + k/9,
/// a = 2.25 in). Values as tabulated in JAX-SPH's validation data (tumaer/jax-sph,
/// `validation/ref/dambreak_data.py`, `time_front`, `y_front`).
pub const MARTIN_MOYCE_N2_1: [(f64, f64); 20] = [
    (0.43, 1.11),
    (0.62, 1.22),
    (0.80, 1.44),
    (0.97, 1.67),
    (1.14, 1.89),
    (1.29, 2.11),
    (1.45, 2.33),
    (1.62, 2.56),
    (1.76, 2.78),
    (1.93, 3.00),
    (2.07, 3.22),
    (2.24, 3.44),
    (2.40, 3.67),
    (2.54, 3.89),
    (2.71, 4.11),
    (2.87, 4.33),
    (3.04, 4.56),
    (3.21, 4.78),
    (3.29, 4.89),
    (3.32, 5.00),
];

/// Martin & Moyce (1952), the square column (n^2 = 1, a = 2.25 in): the residual column
/// height at the wall behind it, pairs (tau, H) with tau = t sqrt(g/a) and
/// H = eta / (n^2 a) (eta: the water's height at that wall), the times at which it fell
/// past quarter-inch marks (H = 1 - k/9). Same source as [`MARTIN_MOYCE_N2_1`]
/// (`time_height`, `y_height`; the ninths there rounded to 0.11).
pub const MARTIN_MOYCE_N2_1_COLUMN: [(f64, f64); 9] =
    [(0.0, 1.0), (0.80, 0.89), (1.29, 0.78), (1.74, 0.67), (2.15, 0.56), (2.57, 0.44), (3.08, 0.33), (4.27, 0.22), (6.29, 0.11)];

/// Martin & Moyce (1952): the residual column of the n^2 = 2 column (a = 2.25 in, 4.5 in
/// high) at the wall behind it, pairs (tau, H) with tau = t sqrt(g/a) and
/// H = eta / (n^2 a), the times at which it fell past quarter-inch marks (H = 1 - k/18,
/// so +-0.03 of reading resolution). Values as tabulated in the validation data of the
/// solver Ocellaris, which cites the paper's Tables 2 and 6 (that these heights are
/// Table 6 is a reading of that) and reads the simulated eta as the highest
/// free-surface point at that wall.
pub const MARTIN_MOYCE_N2_2_COLUMN: [(f64, f64); 17] = [
    (0.56, 0.94),
    (0.77, 0.89),
    (0.93, 0.83),
    (1.08, 0.78),
    (1.28, 0.72),
    (1.46, 0.67),
    (1.66, 0.61),
    (1.84, 0.56),
    (2.00, 0.50),
    (2.21, 0.44),
    (2.45, 0.39),
    (2.70, 0.33),
    (3.06, 0.28),
    (3.44, 0.22),
    (4.20, 0.17),
    (5.25, 0.11),
    (7.40, 0.06),
];

/// The window of tau = t sqrt(g/a) over which the residual column is scored (the
/// target: within 5 % on average over tau = 0.56-3.06).
pub const COLUMN_HEIGHT_WINDOW: (f64, f64) = (0.56, 3.06);

/// Martin & Moyce's measurements for one column shape.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MartinMoyce {
    /// n^2 = height / width of the column.
    pub n2: f64,
    /// (T = n t sqrt(g/a), Z = x/a).
    pub front: &'static [(f64, f64)],
    /// (tau = t sqrt(g/a), eta / (n^2 a)), where digitised.
    pub column: Option<&'static [(f64, f64)]>,
}

/// Martin & Moyce's data for a column of height/width `n2`, where this project holds
/// them (n^2 = 1 and 2, to 0.1 %); None for any other shape.
pub fn martin_moyce(n2: f64) -> Option<MartinMoyce> {
    let near = |x: f64| (n2 / x - 1.0).abs() < 1e-3;
    if near(2.0) {
        Some(MartinMoyce { n2: 2.0, front: &MARTIN_MOYCE_N2_2, column: Some(&MARTIN_MOYCE_N2_2_COLUMN) })
    } else if near(1.0) {
        Some(MartinMoyce { n2: 1.0, front: &MARTIN_MOYCE_N2_1, column: Some(&MARTIN_MOYCE_N2_1_COLUMN) })
    } else {
        None
    }
}

/// Lobovsky, Botia-Vera, Castellana, Mas-Soler & Souto-Iglesias (2014), "Experimental
/// investigation of dynamic pressure loads during dam break", J. Fluids Struct. 48,
/// 407-434: water H = 300 mm high and 600 mm wide against the left wall of a 1610 mm
/// tank, pressure sensors on the downstream wall. Pairs (t sqrt(g/H), p / (rho g H)),
/// as digitised by PySPH (pypr/pysph, `pysph/examples/db_exp_data.py`,
/// `lobovsky_exp_data_p1`, `_p3`, `_p4`; Lobovsky et al. 2014 say why the time
/// scale is sqrt(g/H), not the docstring's sqrt(2g/H)). Sensor heights 3, 30, 80 mm. P2
/// (15 mm) is not in this data set.
pub const LOBOVSKY_2014_P1: [(f64, f64); 61] = [
    (0.081, 0.023),
    (0.247, 0.020),
    (0.412, 0.017),
    (0.578, 0.014),
    (0.743, 0.011),
    (0.909, 0.008),
    (1.074, 0.005),
    (1.239, 0.002),
    (1.405, 0.000),
    (1.570, 0.003),
    (1.736, 0.006),
    (1.901, 0.009),
    (2.066, 0.012),
    (2.232, 0.015),
    (2.382, 0.004),
    (2.427, 0.173),
    (2.427, 0.364),
    (2.435, 1.612),
    (2.435, 1.260),
    (2.435, 0.908),
    (2.435, 0.556),
    (2.435, 1.973),
    (2.450, 2.843),
    (2.450, 2.499),
    (2.498, 2.040),
    (2.564, 1.953),
    (2.630, 1.725),
    (2.675, 1.551),
    (2.758, 1.335),
    (2.829, 1.202),
    (2.924, 1.062),
    (3.089, 0.883),
    (3.170, 0.832),
    (3.255, 0.775),
    (3.420, 0.718),
    (3.585, 0.689),
    (3.751, 0.707),
    (3.916, 0.644),
    (4.082, 0.599),
    (4.247, 0.555),
    (4.413, 0.559),
    (4.578, 0.532),
    (4.743, 0.578),
    (4.909, 0.607),
    (5.074, 0.573),
    (5.240, 0.531),
    (5.405, 0.544),
    (5.571, 0.579),
    (5.736, 0.621),
    (5.901, 0.793),
    (5.974, 0.909),
    (6.067, 0.816),
    (6.232, 0.839),
    (6.307, 0.794),
    (6.398, 0.824),
    (6.495, 0.790),
    (6.563, 0.766),
    (6.649, 0.696),
    (6.729, 0.700),
    (6.886, 0.651),
    (6.982, 0.618),
];
pub const LOBOVSKY_2014_P3: [(f64, f64); 119] = [
    (0.098, 0.006),
    (0.200, 0.007),
    (0.303, 0.007),
    (0.405, 0.007),
    (0.508, 0.006),
    (0.610, 0.007),
    (0.713, 0.007),
    (0.816, 0.007),
    (0.918, 0.007),
    (1.021, 0.007),
    (1.123, 0.007),
    (1.226, 0.007),
    (1.328, 0.007),
    (1.431, 0.007),
    (1.534, 0.007),
    (1.636, 0.007),
    (1.739, 0.007),
    (1.841, 0.007),
    (1.944, 0.007),
    (2.046, 0.007),
    (2.149, 0.007),
    (2.251, 0.007),
    (2.354, 0.007),
    (2.461, 0.006),
    (2.516, 0.083),
    (2.524, 0.201),
    (2.531, 0.286),
    (2.538, 0.395),
    (2.545, 0.495),
    (2.547, 0.568),
    (2.559, 0.668),
    (2.564, 0.778),
    (2.573, 0.891),
    (2.583, 0.995),
    (2.592, 1.092),
    (2.599, 1.193),
    (2.610, 1.291),
    (2.624, 1.372),
    (2.671, 1.495),
    (2.774, 1.518),
    (2.848, 1.480),
    (2.890, 1.395),
    (2.937, 1.306),
    (2.988, 1.219),
    (3.039, 1.131),
    (3.086, 1.051),
    (3.119, 0.962),
    (3.151, 0.872),
    (3.193, 0.779),
    (3.254, 0.693),
    (3.342, 0.625),
    (3.445, 0.616),
    (3.548, 0.572),
    (3.650, 0.572),
    (3.753, 0.592),
    (3.858, 0.577),
    (3.900, 0.538),
    (3.933, 0.642),
    (3.954, 0.599),
    (4.008, 0.564),
    (4.060, 0.540),
    (4.133, 0.507),
    (4.162, 0.606),
    (4.200, 0.512),
    (4.250, 0.564),
    (4.275, 0.681),
    (4.296, 0.618),
    (4.358, 0.597),
    (4.405, 0.581),
    (4.450, 0.603),
    (4.491, 0.551),
    (4.509, 0.605),
    (4.533, 0.655),
    (4.566, 0.649),
    (4.611, 0.642),
    (4.650, 0.623),
    (4.666, 0.597),
    (4.713, 0.568),
    (4.775, 0.558),
    (4.816, 0.571),
    (4.866, 0.590),
    (4.918, 0.611),
    (5.021, 0.591),
    (5.123, 0.597),
    (5.226, 0.571),
    (5.329, 0.576),
    (5.431, 0.592),
    (5.534, 0.600),
    (5.636, 0.623),
    (5.739, 0.644),
    (5.824, 0.687),
    (5.884, 0.776),
    (5.900, 0.824),
    (5.932, 0.874),
    (5.953, 0.927),
    (5.975, 0.863),
    (6.025, 0.796),
    (6.083, 0.831),
    (6.134, 0.853),
    (6.158, 0.896),
    (6.229, 0.869),
    (6.258, 0.902),
    (6.275, 0.850),
    (6.300, 0.805),
    (6.336, 0.837),
    (6.391, 0.811),
    (6.440, 0.803),
    (6.508, 0.798),
    (6.538, 0.762),
    (6.558, 0.727),
    (6.608, 0.696),
    (6.650, 0.759),
    (6.684, 0.710),
    (6.747, 0.647),
    (6.774, 0.806),
    (6.814, 0.710),
    (6.844, 0.626),
    (6.916, 0.636),
    (6.966, 0.649),
];
pub const LOBOVSKY_2014_P4: [(f64, f64); 58] = [
    (0.086, 0.003),
    (0.252, 0.002),
    (0.418, 0.002),
    (0.584, 0.002),
    (0.749, 0.002),
    (0.915, 0.003),
    (1.081, 0.003),
    (1.247, 0.002),
    (1.413, 0.002),
    (1.579, 0.002),
    (1.745, 0.002),
    (1.911, 0.002),
    (2.077, 0.002),
    (2.243, 0.002),
    (2.408, 0.002),
    (2.574, 0.013),
    (2.666, 0.000),
    (2.726, 0.042),
    (2.774, 0.117),
    (2.845, 0.192),
    (2.919, 0.312),
    (2.949, 0.382),
    (3.049, 0.447),
    (3.216, 0.519),
    (3.383, 0.544),
    (3.549, 0.577),
    (3.715, 0.577),
    (3.805, 0.537),
    (3.880, 0.534),
    (4.047, 0.562),
    (4.213, 0.567),
    (4.379, 0.576),
    (4.464, 0.555),
    (4.543, 0.509),
    (4.609, 0.481),
    (4.709, 0.482),
    (4.875, 0.485),
    (5.041, 0.481),
    (5.206, 0.464),
    (5.372, 0.465),
    (5.538, 0.461),
    (5.704, 0.476),
    (5.848, 0.521),
    (5.911, 0.574),
    (5.921, 0.660),
    (5.973, 0.723),
    (5.989, 0.827),
    (6.050, 0.704),
    (6.162, 0.709),
    (6.231, 0.716),
    (6.326, 0.693),
    (6.393, 0.697),
    (6.491, 0.639),
    (6.563, 0.635),
    (6.656, 0.556),
    (6.732, 0.530),
    (6.823, 0.519),
    (6.941, 0.475),
];

/// The window of t sqrt(g/H) over which a Lobovsky plateau is averaged.
pub const PLATEAU_WINDOW: (f64, f64) = (3.5, 5.0);
/// The p / (rho g H) whose first crossing is a sensor's onset (the impact's arrival):
/// the data cross it at t sqrt(g/H) = 2.41 (P1), 2.52 (P3), 2.76 (P4).
pub const ONSET_LEVEL: f64 = 0.1;

/// The measured curve of a point probe's `reference`.
pub fn point_reference(r: crate::scene::PointReference) -> &'static [(f64, f64)] {
    use crate::scene::PointReference::*;
    match r {
        Lobovsky2014P1 => &LOBOVSKY_2014_P1,
        Lobovsky2014P3 => &LOBOVSKY_2014_P3,
        Lobovsky2014P4 => &LOBOVSKY_2014_P4,
    }
}

/// The first x at which a piecewise-linear series (x, y) reaches `level` from below,
/// interpolated within the crossing segment; None when it never does.
pub fn first_crossing(series: &[(f64, f64)], level: f64) -> Option<f64> {
    if series.first()?.1 >= level {
        return Some(series[0].0);
    }
    series.windows(2).find(|w| w[1].1 >= level).map(|w| {
        let ((x0, y0), (x1, y1)) = (w[0], w[1]);
        if y1 > y0 {
            x0 + (x1 - x0) * (level - y0) / (y1 - y0)
        } else {
            x1
        }
    })
}

/// The mean of the piecewise-linear table over [a, b] (trapezoids on 2000 samples);
/// None where the table does not cover the window.
pub fn mean_over(table: &[(f64, f64)], a: f64, b: f64) -> Option<f64> {
    const N: usize = 2000;
    let mut sum = 0.0;
    for i in 0..=N {
        let x = a + (b - a) * i as f64 / N as f64;
        let w = if i == 0 || i == N { 0.5 } else { 1.0 };
        sum += w * interpolate(table, x)?;
    }
    Some(sum / N as f64)
}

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
    fn lobovsky_features_match_the_data_file() {
        // Lobovsky et al. 2014: plateaus 0.61 / 0.59 / 0.54; onsets read at ONSET_LEVEL 2.41 / 2.52 / 2.76.
        for (curve, onset, plateau) in
            [(&LOBOVSKY_2014_P1[..], 2.41, 0.61), (&LOBOVSKY_2014_P3[..], 2.52, 0.59), (&LOBOVSKY_2014_P4[..], 2.76, 0.54)]
        {
            let o = first_crossing(curve, ONSET_LEVEL).unwrap();
            assert!((o - onset).abs() < 0.02, "onset {o} vs {onset}");
            let m = mean_over(curve, PLATEAU_WINDOW.0, PLATEAU_WINDOW.1).unwrap();
            assert!((m - plateau).abs() < 0.02, "plateau {m} vs {plateau}");
        }
    }

    #[test]
    fn the_forward_cursor_matches_and_integrates_each_interval_once() {
        let exact = DropExact { radius: 1.0, a0: 100.0, rest_density: 1000.0 };
        let mut cursor = DropCursor::new(exact);
        // 200 rows to 20 ms: from scratch each row would take 200 x 100 000 / 2 = 10^7
        // RK4 steps; forward, the 200 000 of 20 ms once (plus one per row of rounding up).
        for i in 1..=200 {
            let t = i as f64 * 1e-4;
            let (c, s) = (cursor.at(t), exact.at(t));
            assert!(
                (c.b - s.b).abs() < 1e-10 && (c.centre_pressure - s.centre_pressure).abs() < 1e-6 * s.centre_pressure.abs().max(1.0),
                "t = {t}: {c:?} vs {s:?}"
            );
        }
        assert!(cursor.rk4_steps <= 200_000 + 200, "{} RK4 steps for 200 rows to 20 ms", cursor.rk4_steps);
        // Asking for an earlier time starts again from 0 and is still exact.
        let back = cursor.at(0.0008);
        assert!((back.b - 1.0831).abs() < 2e-4, "b(0.8 ms) = {}", back.b);
    }

    #[test]
    fn martin_moyce_square_column_is_their_quarter_inch_marks() {
        // a = 2.25 in: the front passed marks a quarter inch apart (Z = 1 + k/9) and the
        // column fell past them (H = 1 - k/9); the tables round the ninths to 0.01.
        for &(_, z) in &MARTIN_MOYCE_N2_1 {
            let k = (z - 1.0) * 9.0;
            assert!((k - k.round()).abs() * (1.0 / 9.0) < 0.006, "Z = {z} is no quarter-inch mark");
        }
        for (k, &(_, h)) in MARTIN_MOYCE_N2_1_COLUMN.iter().enumerate() {
            assert!((h - (1.0 - k as f64 / 9.0)).abs() < 0.006, "H = {h} is not 1 - {k}/9");
        }
        // The tall column is 4.5 in: its marks are eighteenths of its height.
        for (k, &(_, h)) in MARTIN_MOYCE_N2_2_COLUMN.iter().enumerate() {
            assert!((h - (1.0 - (k + 1) as f64 / 18.0)).abs() < 0.006, "H = {h} is not 1 - {}/18", k + 1);
        }
        for table in [&MARTIN_MOYCE_N2_1[..], &MARTIN_MOYCE_N2_1_COLUMN[..], &MARTIN_MOYCE_N2_2[..], &MARTIN_MOYCE_N2_2_COLUMN[..]] {
            assert!(table.windows(2).all(|w| w[1].0 > w[0].0), "times increase");
        }
        let square = martin_moyce(1.0).expect("n^2 = 1 held");
        assert_eq!(square.front.len(), 20);
        assert!(square.column.is_some());
        let tall = martin_moyce(40.0 / 20.0).expect("n^2 = 2 held");
        assert_eq!((tall.front.len(), tall.column.map(|c| c.len())), (6, Some(17)));
        assert!(martin_moyce(0.5).is_none() && martin_moyce(1.01).is_none());
    }

    #[test]
    fn interpolation_is_linear_and_bounded() {
        let t = [(0.0, 0.0), (1.0, 2.0), (3.0, 4.0)];
        assert_eq!(interpolate(&t, 0.5), Some(1.0));
        assert_eq!(interpolate(&t, 2.0), Some(3.0));
        assert_eq!(interpolate(&t, 3.5), None);
    }
}
