// The probes' sums on the GPU (Rust twin: src/gpu/probe.rs; CPU twin: `Probes::sums`
// and `Probes::centre_sums` in src/probe.rs): one thread per fluid particle, a
// workgroup tree reduction to one `ProbePartial` per workgroup, which the host adds
// up in f64 and finishes with `Probes::finish`, so a probe row reads back 64 bytes per
// 128 particles instead of the whole state.
// - `sums`: mass, kinetic energy sum m v^2 / 2 (J/m), max |v|^2, max |rho/rho0 - 1|,
//   the escaped count, mass moments about `reference` (the drop's semi-axes), the
//   front (max x), the first column's height (max y for x < column_x), and the
//   hydrostatic band's pressure, depth and count;
// - `centre`: for the drop, sum P / (1 - s) and the count over particles with
//   s = ((x - cx)/a)^2 + ((y - cy)/b)^2 < 0.04, once the host knows the ellipse;
// - `points`: for each point probe k (in `point_probes`; `PointProbes::sums` in
//   src/probe/point.rs), one partial per workgroup and probe
//   (`point_partials[group * n_points + k]`) over the fluid particles: for a gauge on
//   a wall face, the sum of G1, m_a (a_wall,a . n) W1(t_a), in slot 6 and its count in
//   slot 9; else the moments of the linear moving-least-squares fit, with
//   w = V_b W(|x_b - x0|) and d = (x_b - x0) / h, sums of w, w d, w d d^T, w f, w f d
//   and the count.
// 128 threads: sixteen f32 arrays of 256 would fill the 16 KiB of workgroup memory
// WebGPU guarantees.

const PROBE_WG: u32 = 128u;

// Kept in sync with `GpuProbeParams` in src/gpu/probe.rs.
struct ProbeParams {
    n: u32,
    has_band: u32,
    n_points: u32,          // point probes in `point_probes`
    _pad1: u32,
    reference: vec2<f32>,   // m
    region_min: vec2<f32>,  // m
    region_max: vec2<f32>,  // m
    column_x: f32,          // m
    surface: f32,           // m
    band_min: f32,          // m below the surface
    band_max: f32,          // m
    centre: vec2<f32>,      // m: the drop's centroid
    axes: vec2<f32>,        // m: its semi-axes (a, b)
    _pad2: u32,
    _pad3: u32,
}

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> pos: array<vec2<f32>>;   // m
@group(0) @binding(2) var<storage, read> vel: array<vec2<f32>>;   // m/s
@group(0) @binding(3) var<storage, read> rho: array<f32>;         // kg/m^2
@group(0) @binding(4) var<storage, read> mass: array<f32>;        // kg/m
// 16 values per workgroup, in `ProbeSums` order (see src/gpu/probe.rs).
@group(0) @binding(5) var<storage, read_write> partials: array<array<f32, 16>>;
@group(0) @binding(6) var<uniform> probe: ProbeParams;

// `points` only: the point probes and their partials.
@group(0) @binding(7) var<storage, read_write> point_partials: array<array<f32, 16>>;
@group(0) @binding(8) var<storage, read> point_probes: array<PointProbe>;
// The walls' push on each fluid particle (m/s^2, `wall_push` of forces.wgsl): what a
// gauge on a wall face sums.
@group(0) @binding(9) var<storage, read> wall_push: array<vec2<f32>>;

// Kept in sync with `GpuPointProbe` in src/gpu/probe.rs.
struct PointProbe {
    at: vec2<f32>,      // m
    normal: vec2<f32>,  // a gauge's face normal into the water (unit)
    quantity: u32,      // POINT_* below
    gauge: u32,         // 1: a pressure gauge on a wall face (G1); 0: the fluid fit
    _pad0: u32,
    _pad1: u32,
}

const POINT_PRESSURE: u32 = 0u;
const POINT_DENSITY: u32 = 1u;
const POINT_SPEED: u32 = 2u;
const POINT_VELOCITY_X: u32 = 3u;
const POINT_VELOCITY_Y: u32 = 4u;

var<workgroup> sh: array<array<f32, 16>, PROBE_WG>;

// Slots: sums, except the maxima 2, 3, 9, 10.
fn is_max_slot(k: u32) -> bool {
    return k == 2u || k == 3u || k == 9u || k == 10u;
}

fn reduce_and_store(wid: vec3<u32>, nwg: vec3<u32>, lid: u32) {
    for (var stride = PROBE_WG / 2u; stride > 0u; stride >>= 1u) {
        workgroupBarrier();
        if lid < stride {
            for (var k = 0u; k < 16u; k++) {
                let a = sh[lid][k];
                let b = sh[lid + stride][k];
                sh[lid][k] = select(a + b, max(a, b), is_max_slot(k));
            }
        }
    }
    let group = wid.y * nwg.x + wid.x;
    if lid == 0u && group < arrayLength(&partials) {
        partials[group] = sh[0];
    }
}

const LOWEST: f32 = -3.4e38;

// A partial of no particle: zero sums, the maxima 9 and 10 (front, column) at LOWEST
// so an empty selection never wins (the host skips them).
fn empty_partial() -> array<f32, 16> {
    var v: array<f32, 16>;
    for (var k = 0u; k < 16u; k++) {
        v[k] = 0.0;
    }
    v[9] = LOWEST;
    v[10] = LOWEST;
    return v;
}

@compute @workgroup_size(PROBE_WG)
fn sums(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = (wid.y * nwg.x + wid.x) * PROBE_WG + lid;
    var v = empty_partial();
    if i < probe.n {
        let p = pos[i];
        let u = vel[i];
        let m = mass[i];
        let r = rho[i];
        let v2 = dot(u, u);
        v[0] = m;
        v[1] = 0.5 * m * v2;
        v[2] = v2;
        v[3] = abs(r / params.rest_density - 1.0);
        let inside = p.x >= probe.region_min.x && p.y >= probe.region_min.y && p.x <= probe.region_max.x && p.y <= probe.region_max.y;
        v[4] = select(1.0, 0.0, inside);
        let d = p - probe.reference;
        v[5] = m * d.x;
        v[6] = m * d.y;
        v[7] = m * d.x * d.x;
        v[8] = m * d.y * d.y;
        v[9] = p.x;
        if p.x < probe.column_x {
            v[10] = p.y;
        }
        if probe.has_band != 0u {
            let depth = probe.surface - p.y;
            if depth >= probe.band_min && depth <= probe.band_max {
                v[11] = eos_pressure(r, params);
                v[12] = depth;
                v[13] = 1.0;
            }
        }
    }
    sh[lid] = v;
    reduce_and_store(wid, nwg, lid);
}

@compute @workgroup_size(PROBE_WG)
fn centre(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = (wid.y * nwg.x + wid.x) * PROBE_WG + lid;
    var v = empty_partial();
    if i < probe.n {
        let q = (pos[i] - probe.centre) / probe.axes;
        let s = dot(q, q);
        if s < 0.04 {
            v[14] = eos_pressure(rho[i], params) / (1.0 - s);
            v[15] = 1.0;
        }
    }
    sh[lid] = v;
    reduce_and_store(wid, nwg, lid);
}

// The value a point probe interpolates from particle i (`particle_value` in
// src/probe/point.rs).
fn point_value(quantity: u32, i: u32) -> f32 {
    switch quantity {
        case POINT_DENSITY: { return rho[i]; }
        case POINT_SPEED: { return length(vel[i]); }
        case POINT_VELOCITY_X: { return vel[i].x; }
        case POINT_VELOCITY_Y: { return vel[i].y; }
        default: { return eos_pressure(rho[i], params); }
    }
}

// The gauge window's smoothing length over the kernel's h (`GAUGE_H_OVER_H` in
// src/probe/point.rs; tests/shader_validation.rs pins them equal).
const GAUGE_H_OVER_H: f32 = 1.5;

// The one-dimensional Wendland C2 kernel of support 2 h (`gauge_w1` in
// src/probe/point.rs), 1/m.
fn gauge_w1(t: f32, h: f32) -> f32 {
    let q = abs(t) / h;
    if q >= 2.0 {
        return 0.0;
    }
    let s = 1.0 - 0.5 * q;
    return 5.0 / (8.0 * h) * s * s * s * (1.5 * q + 1.0);
}

@compute @workgroup_size(PROBE_WG)
fn points(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let group = wid.y * nwg.x + wid.x;
    let i = group * PROBE_WG + lid;
    let support2 = params.support * params.support;
    for (var k = 0u; k < probe.n_points; k++) {
        var v: array<f32, 16>;
        for (var s = 0u; s < 16u; s++) {
            v[s] = 0.0;
        }
        let pt = point_probes[k];
        if i < probe.n {
            let d = pos[i] - pt.at;
            if pt.gauge != 0u {
                // `PointProbes::in_gauge_band`: two supports into the water, the
                // window along the face.
                let gauge_h = GAUGE_H_OVER_H * params.h;
                let dn = dot(d, pt.normal);
                let tn = d.x * pt.normal.y - d.y * pt.normal.x;
                if dn > -params.support && dn < 2.0 * params.support && abs(tn) < 2.0 * gauge_h {
                    v[6] += mass[i] * dot(wall_push[i], pt.normal) * gauge_w1(tn, gauge_h);
                    v[9] += 1.0;
                }
            } else {
                let r2 = dot(d, d);
                if r2 < support2 {
                    let w = mass[i] / rho[i] * kernel_w(sqrt(r2), params);
                    mls_add(&v, d / params.h, w, point_value(pt.quantity, i));
                    v[9] += 1.0;
                }
            }
        }
        workgroupBarrier();
        sh[lid] = v;
        for (var stride = PROBE_WG / 2u; stride > 0u; stride >>= 1u) {
            workgroupBarrier();
            if lid < stride {
                for (var s = 0u; s < 11u; s++) {
                    sh[lid][s] += sh[lid + stride][s];
                }
            }
        }
        workgroupBarrier();
        let slot = group * probe.n_points + k;
        if lid == 0u && slot < arrayLength(&point_partials) {
            point_partials[slot] = sh[0];
        }
    }
}
