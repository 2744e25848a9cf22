// The particle render pass (Rust twin: src/render/particles.rs). Draws every particle
// as an instanced quad that the fragment stage cuts to a disc, coloured by one field
// through the Turbo colour map; wall particles are drawn flat grey by `vs_wall`.
// Instance data comes straight from the solver's arrays, bound as vertex buffers (no
// copy to the CPU): position (m), velocity (m/s) and density (kg/m^2).

// Kept in sync with `ParticleUniforms` in src/render/particles.rs (checked by
// tests/render.rs with naga's layouter).
struct ParticleUniforms {
    // clip = world * clip_per_metre + clip_offset (a 2D orthographic view)
    clip_per_metre: vec2<f32>,
    clip_offset: vec2<f32>,
    // Disc radii, m
    fluid_radius: f32,
    wall_radius: f32,
    // Framebuffer pixels per metre, for the smallest visible disc and the edge's antialiasing
    pixels_per_metre: f32,
    // FIELD_PRESSURE, FIELD_DENSITY_ERROR or FIELD_SPEED
    field: u32,
    // The field values mapped to the ends of the colour map (Pa, 1 or m/s)
    range_min: f32,
    range_max: f32,
    // kg/m^2
    rest_density: f32,
    // EOS_TAIT: P = B ((rho/rho0)^gamma - 1) (eq 35, B = rho0 c0^2 / gamma, eq 48);
    // EOS_LINEAR: P = c0^2 (rho - rho0) (eq 36), with eos_b holding c0^2.
    eos_kind: u32,
    eos_b: f32,
    gamma: f32,
    // 1 when the target stores sRGB (the hardware encodes): the shader then outputs linear
    srgb_target: u32,
    // The pressure floor P_min, Pa (F1, docs/pressure.md; -3.4e38 without one): the
    // colour is the pressure the solver's momentum equation reads.
    pressure_floor: f32,
    // Wall colour, sRGB-encoded with alpha
    wall_color: vec4<f32>,
    // The scene area's background as the target stores it (linear for an sRGB
    // target), opaque: `fs_background` writes it as is, no per-pixel conversion.
    background: vec4<f32>,
};

const FIELD_PRESSURE: u32 = 0u;
const FIELD_DENSITY_ERROR: u32 = 1u;
const FIELD_SPEED: u32 = 2u;
const EOS_TAIT: u32 = 0u;
const EOS_LINEAR: u32 = 1u;
// A disc is never drawn smaller than this radius, px, so a zoomed-out scene stays visible.
const MIN_RADIUS_PX: f32 = 0.75;

@group(0) @binding(0) var<uniform> u: ParticleUniforms;

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    // Position inside the disc's square, -1..1 on each axis
    @location(0) local: vec2<f32>,
    // Disc radius, px (for the antialiased edge)
    @location(1) radius_px: f32,
    @location(2) color: vec4<f32>,
};

// Turbo (Mikhailov 2019, Google AI), as the polynomial fit of Ruofei Du (Apache-2.0):
// x in [0, 1] to sRGB-encoded RGB. Its Rust twin is `render::turbo`.
fn turbo(x_in: f32) -> vec3<f32> {
    let x = clamp(x_in, 0.0, 1.0);
    let v4 = vec4<f32>(1.0, x, x * x, x * x * x);
    let v2 = v4.zw * v4.z;
    let r = dot(v4, vec4<f32>(0.13572138, 4.61539260, -42.66032258, 132.13108234)) + dot(v2, vec2<f32>(-152.94239396, 59.28637943));
    let g = dot(v4, vec4<f32>(0.09140261, 2.19418839, 4.84296658, -14.18503333)) + dot(v2, vec2<f32>(4.27729857, 2.82956604));
    let b = dot(v4, vec4<f32>(0.10667330, 12.64194608, -60.58204836, 110.36276771)) + dot(v2, vec2<f32>(-89.90310912, 27.34824973));
    return clamp(vec3<f32>(r, g, b), vec3<f32>(0.0), vec3<f32>(1.0));
}

// The sRGB transfer function inverted (IEC 61966-2-1), per channel.
fn srgb_to_linear(c: vec3<f32>) -> vec3<f32> {
    let low = c / 12.92;
    let high = pow((c + vec3<f32>(0.055)) / 1.055, vec3<f32>(2.4));
    return select(high, low, c <= vec3<f32>(0.04045));
}

// The value of the colour-by field for one particle.
fn field_value(vel: vec2<f32>, rho: f32) -> f32 {
    switch u.field {
        case FIELD_DENSITY_ERROR: {
            return rho / u.rest_density - 1.0;
        }
        case FIELD_SPEED: {
            return length(vel);
        }
        default: {
            var p = u.eos_b * (pow(max(rho / u.rest_density, 0.0), u.gamma) - 1.0);
            if u.eos_kind == EOS_LINEAR {
                p = u.eos_b * (rho - u.rest_density);
            }
            return select(p, u.pressure_floor, p < u.pressure_floor);
        }
    }
}

// Corner `vertex` (0..5, two triangles) of the quad around `centre`, radius `radius` m.
fn quad_corner(vertex: u32, centre: vec2<f32>, radius_m: f32) -> VertexOut {
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, 1.0), vec2<f32>(-1.0, 1.0),
    );
    let local = corners[vertex];
    let radius_px = max(radius_m * u.pixels_per_metre, MIN_RADIUS_PX);
    // The drawn radius in m, after the minimum size (pixels_per_metre > 0 always).
    let r = radius_px / u.pixels_per_metre;
    var out: VertexOut;
    out.clip = vec4<f32>((centre + local * r) * u.clip_per_metre + u.clip_offset, 0.0, 1.0);
    out.local = local;
    out.radius_px = radius_px;
    return out;
}

@vertex
fn vs_fluid(@builtin(vertex_index) vertex: u32, @location(0) pos: vec2<f32>, @location(1) vel: vec2<f32>, @location(2) rho: f32) -> VertexOut {
    var out = quad_corner(vertex, pos, u.fluid_radius);
    let span = u.range_max - u.range_min;
    let t = select(0.5, (field_value(vel, rho) - u.range_min) / span, span > 0.0);
    // Non-finite values (a diverged state is never drawn, but be safe) show as magenta.
    let finite = t == t && abs(t) < 1e30;
    out.color = vec4<f32>(select(vec3<f32>(1.0, 0.0, 1.0), turbo(t), finite), 1.0);
    return out;
}

@vertex
fn vs_wall(@builtin(vertex_index) vertex: u32, @location(0) pos: vec2<f32>) -> VertexOut {
    var out = quad_corner(vertex, pos, u.wall_radius);
    out.color = u.wall_color;
    return out;
}

@fragment
fn fs_disc(in: VertexOut) -> @location(0) vec4<f32> {
    let r = length(in.local);
    // Coverage falls from 1 to 0 over the last pixel of the radius.
    let coverage = clamp((1.0 - r) * in.radius_px + 0.5, 0.0, 1.0);
    if coverage <= 0.0 {
        discard;
    }
    var rgb = in.color.rgb;
    if u.srgb_target == 1u {
        rgb = srgb_to_linear(rgb);
    }
    return vec4<f32>(rgb, in.color.a * coverage);
}

// The scene area's background: one triangle covering the viewport (clip -1..1 on both
// axes, the rest clipped), flat and opaque. The app's panels around it are the
// frame's clear colour, so egui draws no large fill of its own.
@vertex
fn vs_background(@builtin(vertex_index) vertex: u32) -> @builtin(position) vec4<f32> {
    let corner = vec2<f32>(f32((vertex << 1u) & 2u), f32(vertex & 2u));
    return vec4<f32>(corner * 2.0 - 1.0, 0.0, 1.0);
}

@fragment
fn fs_background() -> @location(0) vec4<f32> {
    return u.background;
}
