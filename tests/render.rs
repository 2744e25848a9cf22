//! The particle render pass: its shader validates with naga and matches its Rust twin
//! (entry points, the uniform struct's layout), and an offscreen render of a fixed
//! state matches the reference image in `tests/reference/` within a tolerance. On a
//! mismatch the test writes `particles.new.png` (what it drew) and `particles.diff.png`
//! beside the reference; `SPHLAB_UPDATE_REFERENCE=1` rewrites the reference instead.
//! The GPU part runs on lavapipe where present; without an adapter it prints why and
//! skips, unless `SPHLAB_REQUIRE_GPU=1`.
#![cfg(feature = "app")]

use glam::Vec2;
use naga::proc::Layouter;
use naga::valid::{Capabilities, ValidationFlags, Validator};
use sphlab::app::{render_scene_on, RenderOptions};
use sphlab::gpu::{gpu_for_tests, GpuContext};
use sphlab::render::particles::{ParticleStyle, FS_BACKGROUND, FS_DISC, PARTICLES_WGSL, VS_BACKGROUND, VS_FLUID, VS_WALL};
use sphlab::render::{turbo, ColorField, ColorRange, HostParticles, OffscreenTarget, ParticleRenderer, ParticleUniforms, View};
use sphlab::sim::eos::{Eos, EosKind};
use std::mem::offset_of;
use std::path::{Path, PathBuf};

fn parse_and_validate() -> naga::Module {
    let module = naga::front::wgsl::parse_str(PARTICLES_WGSL)
        .unwrap_or_else(|e| panic!("render/particles.wgsl does not parse:\n{}", e.emit_to_string(PARTICLES_WGSL)));
    Validator::new(ValidationFlags::all(), Capabilities::default())
        .validate(&module)
        .unwrap_or_else(|e| panic!("render/particles.wgsl does not validate:\n{}", e.emit_to_string(PARTICLES_WGSL)));
    module
}

#[test]
fn the_shader_validates_and_has_the_entry_points_the_pipelines_use() {
    let module = parse_and_validate();
    let expected = [
        (VS_FLUID, naga::ShaderStage::Vertex),
        (VS_WALL, naga::ShaderStage::Vertex),
        (FS_DISC, naga::ShaderStage::Fragment),
        (VS_BACKGROUND, naga::ShaderStage::Vertex),
        (FS_BACKGROUND, naga::ShaderStage::Fragment),
    ];
    for (name, stage) in expected {
        let ep = module.entry_points.iter().find(|e| e.name == name).unwrap_or_else(|| panic!("no entry point {name}"));
        assert_eq!(ep.stage, stage, "{name}");
    }
    assert_eq!(module.entry_points.len(), expected.len(), "entry points the Rust side does not know");
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders/render/particles.wgsl");
    assert_eq!(std::fs::read_to_string(file).expect("read shader"), PARTICLES_WGSL, "the compiled-in source differs from the file");
}

#[test]
fn particle_uniforms_layout_matches_naga() {
    let module = parse_and_validate();
    let mut layouter = Layouter::default();
    layouter.update(module.to_ctx()).expect("layout");
    let (handle, ty) = module.types.iter().find(|(_, t)| t.name.as_deref() == Some("ParticleUniforms")).expect("struct ParticleUniforms");
    let naga::TypeInner::Struct { members, span } = &ty.inner else { panic!("ParticleUniforms is not a struct") };
    assert_eq!(layouter[handle].size, *span);
    assert_eq!(*span as usize, std::mem::size_of::<ParticleUniforms>());
    let rust = [
        ("clip_per_metre", offset_of!(ParticleUniforms, clip_per_metre), 8),
        ("clip_offset", offset_of!(ParticleUniforms, clip_offset), 8),
        ("fluid_radius", offset_of!(ParticleUniforms, fluid_radius), 4),
        ("wall_radius", offset_of!(ParticleUniforms, wall_radius), 4),
        ("pixels_per_metre", offset_of!(ParticleUniforms, pixels_per_metre), 4),
        ("field", offset_of!(ParticleUniforms, field), 4),
        ("range_min", offset_of!(ParticleUniforms, range_min), 4),
        ("range_max", offset_of!(ParticleUniforms, range_max), 4),
        ("rest_density", offset_of!(ParticleUniforms, rest_density), 4),
        ("eos_kind", offset_of!(ParticleUniforms, eos_kind), 4),
        ("eos_b", offset_of!(ParticleUniforms, eos_b), 4),
        ("gamma", offset_of!(ParticleUniforms, gamma), 4),
        ("srgb_target", offset_of!(ParticleUniforms, srgb_target), 4),
        ("pressure_floor", offset_of!(ParticleUniforms, pressure_floor), 4),
        ("wall_color", offset_of!(ParticleUniforms, wall_color), 16),
        ("background", offset_of!(ParticleUniforms, background), 16),
    ];
    assert_eq!(members.len(), rust.len());
    for (m, r) in members.iter().zip(rust) {
        assert_eq!((m.name.as_deref().unwrap_or(""), m.offset as usize, layouter[m.ty].size as usize), r);
    }
}

/// Image size of the reference render, px.
const WIDTH: u32 = 192;
const HEIGHT: u32 = 120;
const DX: f32 = 0.1;

/// The fixed state: a 20 x 10 lattice of water (dx = 0.1 m) whose density rises
/// along x (so its Tait pressure spans the colour map), on a floor and a left wall of
/// wall particles at dx / 2.
fn fixed_state() -> (Vec<Vec2>, Vec<Vec2>, Vec<f32>, Vec<Vec2>, Eos) {
    let eos = Eos { kind: EosKind::Tait, rest_density: 1000.0, c0: 20.0, gamma: 7.0, floor: Eos::NO_FLOOR };
    let (mut pos, mut vel, mut rho) = (Vec::new(), Vec::new(), Vec::new());
    for j in 0..10 {
        for i in 0..20 {
            pos.push(Vec2::new((i as f32 + 0.5) * DX, (j as f32 + 0.5) * DX));
            vel.push(Vec2::new(0.1 * j as f32, 0.0));
            rho.push(1000.0 * (1.0 + 0.001 * i as f32));
        }
    }
    let mut walls: Vec<Vec2> = (0..46).map(|i| Vec2::new(-0.05 + i as f32 * 0.05, -0.05)).collect();
    walls.extend((1..24).map(|j| Vec2::new(-0.05, -0.05 + j as f32 * 0.05)));
    (pos, vel, rho, walls, eos)
}

/// The fixed state's pressure range: P(rho0) = 0 to P(1.019 rho0).
fn fixed_range(eos: &Eos) -> ColorRange {
    ColorRange { min: 0.0, max: eos.pressure(1019.0) }
}

fn fixed_view() -> View {
    View::fit(Vec2::new(-0.1, -0.1), Vec2::new(2.1, 1.1))
}

/// Draws the fixed state offscreen (RGBA8 sRGB) and reads it back; None without an adapter.
fn render_fixed_state() -> Option<Vec<u8>> {
    render_fixed_state_with_floor(Eos::NO_FLOOR)
}

/// [`render_fixed_state`] with the EOS's pressure floor at `floor` (Pa).
fn render_fixed_state_with_floor(floor: f32) -> Option<Vec<u8>> {
    let ctx = gpu_for_tests()?;
    let (device, queue) = (&ctx.device, &ctx.queue);
    let (pos, vel, rho, walls, eos) = fixed_state();
    let eos = Eos { floor, ..eos };
    let target = OffscreenTarget::new(device, WIDTH, HEIGHT, OffscreenTarget::DEFAULT_FORMAT).expect("offscreen target");
    let renderer = ParticleRenderer::new(device, target.format);
    let mut fluid = HostParticles::new(device);
    fluid.upload(device, queue, &pos, &vel, &rho);
    let mut wall = HostParticles::new(device);
    wall.upload(device, queue, &walls, &[], &[]);
    let style =
        ParticleStyle { field: ColorField::Pressure, range: fixed_range(&eos), eos, fluid_radius: 0.5 * DX, wall_radius: 0.25 * DX };
    let uniforms = ParticleUniforms::new(&style, &fixed_view(), [WIDTH as f32, HEIGHT as f32], target.format);
    renderer.render_to(device, queue, &target.view, &uniforms, Some(fluid.fluid()), Some(wall.walls()));
    Some(target.read_rgba(device, queue).expect("read back"))
}

fn reference_path(suffix: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/reference").join(format!("particles{suffix}.png"))
}

fn save(path: &Path, rgba: &[u8]) {
    sphlab::render::save_png(path, WIDTH, HEIGHT, rgba).expect("write png");
}

/// Pixels whose largest channel difference exceeds this count as different: the
/// discs' antialiased edges may round differently on another rasteriser.
const CHANNEL_TOLERANCE: u8 = 24;
/// The fraction of pixels that may differ.
const MAX_DIFFERING: f64 = 0.01;

#[test]
fn offscreen_render_matches_the_reference_image() {
    let Some(rgba) = render_fixed_state() else { return };
    let reference = reference_path("");
    if std::env::var("SPHLAB_UPDATE_REFERENCE").is_ok_and(|v| v == "1") {
        save(&reference, &rgba);
        println!("wrote {}", reference.display());
        return;
    }
    let expected = match image::open(&reference) {
        Ok(img) => img.to_rgba8(),
        Err(e) => {
            save(&reference_path(".new"), &rgba);
            panic!(
                "no reference image {} ({e}); wrote particles.new.png: check it, then rerun with SPHLAB_UPDATE_REFERENCE=1",
                reference.display()
            );
        }
    };
    assert_eq!((expected.width(), expected.height()), (WIDTH, HEIGHT), "reference image size");
    let mut diff = vec![0u8; rgba.len()];
    let mut differing = 0usize;
    for (i, (got, want)) in rgba.chunks_exact(4).zip(expected.as_raw().chunks_exact(4)).enumerate() {
        let d = got.iter().zip(want).map(|(a, b)| a.abs_diff(*b)).max().unwrap_or(0);
        if d > CHANNEL_TOLERANCE {
            differing += 1;
            diff[4 * i..4 * i + 4].copy_from_slice(&[255, 0, 255, 255]);
        } else {
            // The reference, dimmed, where it agrees.
            diff[4 * i..4 * i + 4].copy_from_slice(&[want[0] / 3, want[1] / 3, want[2] / 3, 255]);
        }
    }
    let fraction = differing as f64 / (WIDTH * HEIGHT) as f64;
    if fraction > MAX_DIFFERING {
        save(&reference_path(".new"), &rgba);
        save(&reference_path(".diff"), &diff);
        panic!(
            "{differing} pixels ({:.2} %) differ from {} by more than {CHANNEL_TOLERANCE}/255; wrote particles.new.png and particles.diff.png beside it",
            100.0 * fraction,
            reference.display()
        );
    }
    println!("{differing} pixels differ ({:.3} %), within {:.1} %", 100.0 * fraction, 100.0 * MAX_DIFFERING);
}

#[test]
fn particle_centres_have_the_colour_map_colour_of_their_pressure() {
    let Some(rgba) = render_fixed_state() else { return };
    let (pos, vel, rho, _, eos) = fixed_state();
    let view = fixed_view();
    let range = fixed_range(&eos);
    let size = [WIDTH as f32, HEIGHT as f32];
    for k in [0usize, 7, 19, 105, 199] {
        let s = view.world_to_screen(pos[k], size);
        let (x, y) = (s.x.floor() as usize, s.y.floor() as usize);
        let px = &rgba[4 * (y * WIDTH as usize + x)..][..3];
        let want = turbo(range.normalise(ColorField::Pressure.value(&eos, vel[k], rho[k]))).map(|c| (c * 255.0).round() as i32);
        let close = px.iter().zip(want).all(|(g, w)| (*g as i32 - w).abs() <= 3);
        assert!(close, "particle {k} at {x},{y}: drawn {px:?}, Turbo of its pressure {want:?}");
    }
    // Wall particles are grey (equal channels), never a colour-map colour.
    let s = view.world_to_screen(Vec2::new(-0.05, 0.5), size);
    let px = &rgba[4 * (s.y.floor() as usize * WIDTH as usize + s.x.floor() as usize)..][..3];
    assert!(px.iter().all(|c| (*c as i32 - px[0] as i32).abs() <= 12) && px[0] > 100, "wall pixel {px:?}");
}

/// With a pressure floor (F1, `eos.pressure_floor`) the picture is the pressure the
/// solver uses, max(P, P_min): here a floor at P(1.010 rho0) draws the particles below
/// that density in the floor's colour, and every centre in the Turbo colour of the
/// floored pressure (the colour range kept, so the change is visible).
#[test]
fn the_colours_show_the_floored_pressure() {
    let (pos, vel, rho, _, eos) = fixed_state();
    let floor = eos.pressure(1010.0);
    let Some(rgba) = render_fixed_state_with_floor(floor) else { return };
    let floored = Eos { floor, ..eos };
    let (view, range, size) = (fixed_view(), fixed_range(&eos), [WIDTH as f32, HEIGHT as f32]);
    let centre = |k: usize| -> [i32; 3] {
        let s = view.world_to_screen(pos[k], size);
        let px = &rgba[4 * (s.y.floor() as usize * WIDTH as usize + s.x.floor() as usize)..][..3];
        [px[0] as i32, px[1] as i32, px[2] as i32]
    };
    for k in [0usize, 3, 7, 10, 15, 19, 105, 199] {
        let want = turbo(range.normalise(ColorField::Pressure.value(&floored, vel[k], rho[k]))).map(|c| (c * 255.0).round() as i32);
        let got = centre(k);
        assert!(
            got.iter().zip(want).all(|(g, w)| (g - w).abs() <= 3),
            "particle {k} (rho {}): drawn {got:?}, Turbo of max(P, P_min) {want:?}",
            rho[k]
        );
    }
    // Particles 0 and 7 (rho0 and 1.007 rho0) sit at the floor with particle 10.
    let at_floor = centre(10);
    for k in [0usize, 7] {
        assert!(
            centre(k).iter().zip(at_floor).all(|(g, w)| (g - w).abs() <= 3),
            "particle {k}: {:?} vs the floor's {at_floor:?}",
            centre(k)
        );
    }
    // And without the floor particle 0 is drawn differently (the test can fail).
    let free = render_fixed_state().expect("adapter");
    let s = view.world_to_screen(pos[0], size);
    let i = 4 * (s.y.floor() as usize * WIDTH as usize + s.x.floor() as usize);
    assert!(free[i..i + 3].iter().zip(at_floor).any(|(g, w)| (*g as i32 - w).abs() > 3), "a floor that changes nothing");
}

/// A context on the tests' adapter (as [`gpu_for_tests`] picks it) whose device was
/// requested with `max_texture_dimension_2d` lowered to `max_side`, as an adapter with a
/// smaller limit would have it; None without an adapter.
fn context_with_texture_limit(max_side: u32) -> Option<GpuContext> {
    let usual = gpu_for_tests()?.describe();
    let desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
    let backends = desc.backends;
    let instance = wgpu::Instance::new(desc);
    let adapters = pollster::block_on(instance.enumerate_adapters(backends));
    let describe = |i: &wgpu::AdapterInfo| format!("{} ({:?}, {:?})", i.name, i.backend, i.device_type);
    let adapter = adapters.into_iter().find(|a| describe(&a.get_info()) == usual).expect("the tests' adapter");
    let mut limits = GpuContext::limits_for(&adapter);
    limits.max_texture_dimension_2d = max_side;
    let (device, queue) =
        pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor { required_limits: limits, ..Default::default() }))
            .expect("a device with a lower texture limit");
    Some(GpuContext::from_device(device, queue, adapter.get_info()))
}

/// `sphlab render --size` over the device's `max_texture_dimension_2d`
/// (an adapter below the 8192 px that `--size` allows) is refused naming `--size` and
/// the limit, before the scene runs; and a texture the device refuses anyway is an
/// error from an error scope, not wgpu's default handler's panic. (No render at the
/// limit: the solver's pipelines take minutes to build on lavapipe.)
#[test]
fn a_size_over_the_devices_texture_limit_is_refused_naming_it() {
    let Some(ctx) = context_with_texture_limit(1000) else { return };
    assert_eq!(ctx.device.limits().max_texture_dimension_2d, 1000);
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("drop.png");
    let options = |width, height| RenderOptions {
        scene: "drop".into(),
        set: vec!["dx=0.2".into()],
        end_secs: Some(0.0),
        out: out.clone(),
        width,
        height,
        field: ColorField::Pressure,
    };
    for (w, h) in [(1001, 10), (10, 4096)] {
        let err = render_scene_on(&ctx, &options(w, h)).expect_err("over the device's limit");
        let msg = format!("{err:#}");
        assert!(
            msg.contains(&format!("--size {w}x{h}")) && msg.contains("1..1000 px") && msg.contains("max_texture_dimension_2d is 1000"),
            "{msg}"
        );
        assert!(!out.exists(), "nothing is written");
    }
    // Past the check: the texture itself, one pixel over (at the limit it is made).
    let err = OffscreenTarget::new(&ctx.device, 1001, 8, OffscreenTarget::DEFAULT_FORMAT).expect_err("over the limit");
    let msg = err.to_string();
    assert!(
        msg.contains("1001x8 px") && msg.contains("refused") && msg.contains("1000") && !msg.contains('\n'),
        "one line, with the limit wgpu names: {msg}"
    );
    let fine = OffscreenTarget::new(&ctx.device, 1000, 8, OffscreenTarget::DEFAULT_FORMAT).expect("at the limit");
    assert_eq!((fine.width, fine.height), (1000, 8));
}
