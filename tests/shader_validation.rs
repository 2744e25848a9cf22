//! Every shader parses and validates with naga, as the runtime composes it (common
//! part and the shared includes prepended), without a GPU; the entry points and
//! workgroup sizes the Rust side creates pipelines for exist; and the structs shared with Rust have the same layout
//! on both sides, so host and GPU read the same bytes.
#![cfg(feature = "gpu")]

use naga::proc::Layouter;
use naga::valid::{Capabilities, ValidationFlags, Validator};
use sphlab::gpu::params::{self as gp, GpuSimParams};
use sphlab::gpu::prefix_sum::{ScanParams, SCAN_BLOCK};
use sphlab::gpu::{ShaderFile, COMMON_WGSL, NEIGHBOUR_SCAN_WGSL, SHADERS, WORKGROUP_SIZE};
use std::mem::{offset_of, size_of};
use std::path::Path;

fn parse_and_validate_with_info(name: &str, source: &str) -> (naga::Module, naga::valid::ModuleInfo) {
    let module = naga::front::wgsl::parse_str(source).unwrap_or_else(|e| panic!("{name} does not parse:\n{}", e.emit_to_string(source)));
    let info = Validator::new(ValidationFlags::all(), Capabilities::default())
        .validate(&module)
        .unwrap_or_else(|e| panic!("{name} does not validate:\n{}", e.emit_to_string(source)));
    (module, info)
}

fn parse_and_validate(name: &str, source: &str) -> naga::Module {
    parse_and_validate_with_info(name, source).0
}

/// The storage buffers per shader stage the solver refuses a device without
/// (`gpu::STORAGE_BUFFERS_NEEDED`): every pass stays within it.
const MAX_STORAGE_BUFFERS: usize = sphlab::gpu::STORAGE_BUFFERS_NEEDED as usize;

#[test]
fn every_entry_point_uses_at_most_the_storage_buffers_the_solver_needs() {
    for shader in SHADERS {
        let (module, info) = parse_and_validate_with_info(shader.file, &shader.composed());
        for (i, ep) in module.entry_points.iter().enumerate() {
            let ep_info = info.get_entry_point(i);
            let used = module
                .global_variables
                .iter()
                .filter(|(h, var)| matches!(var.space, naga::AddressSpace::Storage { .. }) && !ep_info[*h].is_empty())
                .count();
            assert!(
                used <= MAX_STORAGE_BUFFERS,
                "{}::{} binds {used} storage buffers, above the {MAX_STORAGE_BUFFERS} the solver asks of a device",
                shader.file,
                ep.name
            );
        }
    }
}

#[test]
fn every_shader_parses_and_validates_as_composed() {
    parse_and_validate("common.wgsl", COMMON_WGSL);
    for shader in SHADERS {
        parse_and_validate(shader.file, &shader.composed());
    }
}

#[test]
fn every_wgsl_file_is_a_pass_the_runtime_knows() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .expect("shaders/")
        .map(|e| e.expect("dir entry").file_name().to_string_lossy().into_owned())
        .filter(|f| f.ends_with(".wgsl"))
        .collect();
    files.sort();
    for file in &files {
        let text = std::fs::read_to_string(dir.join(file)).expect("read shader");
        if file == "common.wgsl" {
            assert_eq!(text, COMMON_WGSL);
            continue;
        }
        if file == "neighbour_scan.wgsl" {
            assert_eq!(text, NEIGHBOUR_SCAN_WGSL);
            assert!(SHADERS.iter().any(|s| s.includes.contains(&NEIGHBOUR_SCAN_WGSL)), "no pass includes {file}");
            continue;
        }
        let shader = SHADERS.iter().find(|s| s.file == file).unwrap_or_else(|| panic!("shaders/{file} is not in gpu::SHADERS"));
        assert_eq!(shader.source, text, "{file}: the compiled-in source differs from the file");
    }
    for shader in SHADERS {
        assert!(files.iter().any(|f| f == shader.file), "gpu::SHADERS names {} but shaders/ has no such file", shader.file);
    }
}

#[test]
fn entry_points_and_workgroup_sizes_match_the_rust_side() {
    for shader @ ShaderFile { file, entry_points, .. } in SHADERS {
        let module = parse_and_validate(file, &shader.composed());
        for (name, size) in *entry_points {
            let ep = module.entry_points.iter().find(|ep| ep.name == *name).unwrap_or_else(|| {
                let have: Vec<_> = module.entry_points.iter().map(|ep| ep.name.as_str()).collect();
                panic!("{file}: no entry point `{name}` (has {have:?})")
            });
            assert_eq!(ep.stage, naga::ShaderStage::Compute, "{file}::{name} is not a compute shader");
            assert_eq!(ep.workgroup_size, *size, "{file}::{name}: workgroup size");
        }
        assert_eq!(module.entry_points.len(), entry_points.len(), "{file}: entry points the Rust side does not know");
    }
}

/// The variants of an entry point are WGSL `override` constants the Rust side sets per
/// pipeline (one specialised shader, not copies of it): every constant a pass's Rust twin
/// names exists in its WGSL as a `bool` or `u32` override with a default (the plain
/// variant), and every override of the WGSL is one the Rust side knows.
#[test]
fn override_constants_match_the_rust_side() {
    use sphlab::gpu::{bin, density_rate, dynamic_walls, forces, integrate, time_step};
    for (shader, constant) in [
        (&dynamic_walls::DYNAMIC_WALLS_WGSL, dynamic_walls::WALL_DENSITY),
        (&dynamic_walls::DYNAMIC_WALLS_WGSL, dynamic_walls::WALL_DRIFT),
        (&density_rate::DENSITY_RATE_WGSL, density_rate::WITH_TRANSPORT),
        (&bin::SCATTER_WGSL, bin::GATHER_DRIFT),
        (&integrate::INTEGRATE_WGSL, integrate::RESTORE_DRIFT),
        (&integrate::INTEGRATE_WGSL, integrate::WITH_XSPH),
        (&density_rate::DENSITY_RATE_WGSL, density_rate::WITH_DYNAMIC_WALLS),
        (&forces::FORCES_WGSL, forces::WITH_LJ_WALLS),
        (&forces::FORCES_WGSL, forces::WITH_XSPH),
        (&forces::FORCES_WGSL, forces::WITH_SHIFTING),
        (&density_rate::DENSITY_RATE_WGSL, density_rate::WITH_ADVANCE),
        (&dynamic_walls::DYNAMIC_WALLS_WGSL, dynamic_walls::WALL_RATE_ADVANCE),
        (&time_step::TIME_STEP_WGSL, time_step::WITH_END_STEP),
    ] {
        assert!(shader.overrides.contains(&constant), "{}: `{constant}` is not in its ShaderFile::overrides", shader.file);
    }
    // The values the Rust side gives WALL_DENSITY are the WGSL's.
    let walls = parse_and_validate("dynamic_walls.wgsl", &dynamic_walls::DYNAMIC_WALLS_WGSL.composed());
    for (name, value) in
        [("WALL_DENSITY_PLAIN", dynamic_walls::WALL_DENSITY_PLAIN), ("WALL_DENSITY_PREDICT", dynamic_walls::WALL_DENSITY_PREDICT)]
    {
        assert_eq!(wgsl_u32_const(&walls, name) as f64, value, "dynamic_walls.wgsl: {name}");
    }
    for shader in SHADERS {
        let module = parse_and_validate(shader.file, &shader.composed());
        let mut have: Vec<&str> = module.overrides.iter().filter_map(|(_, o)| o.name.as_deref()).collect();
        have.sort_unstable();
        let mut want = shader.overrides.to_vec();
        want.sort_unstable();
        assert_eq!(have, want, "{}: the WGSL overrides and the Rust side's", shader.file);
        for (_, o) in module.overrides.iter() {
            let name = o.name.as_deref().unwrap_or("?");
            let ty = &module.types[o.ty].inner;
            assert!(
                [naga::TypeInner::Scalar(naga::Scalar::BOOL), naga::TypeInner::Scalar(naga::Scalar::U32)].contains(ty),
                "{}: override `{name}` is {ty:?}, not a bool or u32",
                shader.file
            );
            assert!(o.init.is_some(), "{}: override `{name}` has no default (the plain variant)", shader.file);
        }
    }
}

/// The value of a `const NAME: u32` of common.wgsl.
fn wgsl_u32_const(module: &naga::Module, name: &str) -> u32 {
    let (_, c) =
        module.constants.iter().find(|(_, c)| c.name.as_deref() == Some(name)).unwrap_or_else(|| panic!("common.wgsl has no const {name}"));
    match module.global_expressions[c.init] {
        naga::Expression::Literal(naga::Literal::U32(v)) => v,
        ref e => panic!("const {name} is not a u32 literal: {e:?}"),
    }
}

#[test]
fn constants_match_the_rust_side() {
    let common = parse_and_validate("common.wgsl", COMMON_WGSL);
    for (name, rust) in [
        ("WG_SIZE", WORKGROUP_SIZE),
        ("KERNEL_GAUSSIAN", gp::KERNEL_GAUSSIAN),
        ("KERNEL_CUBIC_SPLINE", gp::KERNEL_CUBIC_SPLINE),
        ("KERNEL_WENDLAND_C2", gp::KERNEL_WENDLAND_C2),
        ("EOS_TAIT", gp::EOS_TAIT),
        ("EOS_LINEAR", gp::EOS_LINEAR),
        ("DENSITY_CONTINUITY", gp::DENSITY_CONTINUITY),
        ("DENSITY_SUMMATION", gp::DENSITY_SUMMATION),
        ("FLAG_GRAVITY", gp::FLAG_GRAVITY),
        ("FLAG_LJ_WALLS", gp::FLAG_LJ_WALLS),
        ("FLAG_DYNAMIC_WALLS", gp::FLAG_DYNAMIC_WALLS),
        ("FLAG_MDBC", gp::FLAG_MDBC),
        ("FLAG_SHIFT_NEAR_WALLS", gp::FLAG_SHIFT_NEAR_WALLS),
        ("FLAG_RIEMANN_SEPARATING", gp::FLAG_RIEMANN_SEPARATING),
        ("FLAG_FREE_SURFACE_SUMMATION", gp::FLAG_FREE_SURFACE_SUMMATION),
    ] {
        assert_eq!(wgsl_u32_const(&common, name), rust, "common.wgsl {name} vs Rust");
    }
    let scan = parse_and_validate("prefix_sum.wgsl", &sphlab::gpu::prefix_sum::PREFIX_SUM_WGSL.composed());
    assert_eq!(wgsl_u32_const(&scan, "SCAN_BLOCK"), SCAN_BLOCK);
    assert_eq!(wgsl_u32_const(&scan, "SCAN_BLOCK"), wgsl_u32_const(&scan, "WG_SIZE") * wgsl_u32_const(&scan, "SCAN_PER_THREAD"));
    // The Gaussian's truncation constant is the f32 the CPU computes.
    let (_, e9) = common.constants.iter().find(|(_, c)| c.name.as_deref() == Some("EXP_MINUS_9")).expect("EXP_MINUS_9");
    match common.global_expressions[e9.init] {
        naga::Expression::Literal(naga::Literal::F32(v)) => assert_eq!(v.to_bits(), (-9.0f32).exp().to_bits(), "EXP_MINUS_9 = {v}"),
        ref e => panic!("EXP_MINUS_9 is not an f32 literal: {e:?}"),
    }
}

/// (field, offset, size) of a Rust struct, in declaration order.
macro_rules! rust_layout {
    ($t:ty { $($field:ident),* $(,)? }) => {{
        let zero: $t = bytemuck::Zeroable::zeroed();
        let _ = &zero;
        vec![$((stringify!($field), offset_of!($t, $field), std::mem::size_of_val(&zero.$field))),*]
    }};
}

/// Naga's layout of WGSL struct `name` against the Rust one: same size, and the same
/// members in the same order at the same offsets with the same sizes.
fn assert_same_layout(module: &naga::Module, name: &str, rust_size: usize, rust: &[(&str, usize, usize)]) {
    let mut layouter = Layouter::default();
    layouter.update(module.to_ctx()).expect("layout");
    let (handle, ty) =
        module.types.iter().find(|(_, t)| t.name.as_deref() == Some(name)).unwrap_or_else(|| panic!("no WGSL struct {name}"));
    let naga::TypeInner::Struct { members, span } = &ty.inner else { panic!("{name} is not a struct") };
    assert_eq!(layouter[handle].size, *span);
    assert_eq!(*span as usize, rust_size, "{name}: WGSL size {span} vs Rust size_of {rust_size}");
    let wgsl: Vec<(String, usize, usize)> =
        members.iter().map(|m| (m.name.clone().unwrap_or_default(), m.offset as usize, layouter[m.ty].size as usize)).collect();
    for (i, w) in wgsl.iter().enumerate() {
        let Some(r) = rust.get(i) else { panic!("{name}: WGSL member {w:?} has no Rust field") };
        assert_eq!((w.0.as_str(), w.1, w.2), *r, "{name}: member {i} (WGSL name, offset, size) vs Rust");
    }
    assert_eq!(wgsl.len(), rust.len(), "{name}: the Rust struct has fields the WGSL one lacks: {:?}", &rust[wgsl.len().min(rust.len())..]);
}

#[test]
fn sim_params_layout_matches_naga() {
    let module = parse_and_validate("common.wgsl", COMMON_WGSL);
    let rust = rust_layout!(GpuSimParams {
        n_particles,
        num_cells,
        grid_dims,
        grid_origin,
        cell_size,
        inv_cell,
        grid_reach,
        kernel_kind,
        h,
        support,
        inv_h,
        inv_h2,
        w_coeff,
        grad_coeff,
        eta2,
        eos_kind,
        rest_density,
        c0,
        gamma,
        eos_b,
        density_mode,
        density_diffusion,
        alpha,
        beta,
        xsph_eps,
        dt,
        gravity,
        region_min,
        region_max,
        lj_strength,
        lj_r0,
        lj_p1,
        lj_p2,
        flags,
        courant,
        max_density_error,
        wall_viscosity_factor,
        ddt_hydro,
        pointer_centre,
        pointer_radius,
        pointer_strength,
        shift_coefficient,
        shift_free_surface,
        tensile_negative,
        tensile_positive,
        tensile_inv_w_dx,
        riemann_on,
        riemann_limiter,
        pressure_floor,
        guard_floor_density,
        summation_scale,
        _pad1,
        _pad2,
    });
    assert_same_layout(&module, "SimParams", size_of::<GpuSimParams>(), &rust);
    // A uniform struct's size is a multiple of 16 (WGSL alignment of uniform structs).
    assert_eq!(size_of::<GpuSimParams>() % 16, 0);
}

#[test]
fn scan_params_layout_matches_naga() {
    let module = parse_and_validate("common.wgsl", COMMON_WGSL);
    let rust = rust_layout!(ScanParams { len, _pad0, _pad1, _pad2 });
    assert_same_layout(&module, "ScanParams", size_of::<ScanParams>(), &rust);
}

#[test]
fn step_layout_matches_naga() {
    use sphlab::gpu::time_step::GpuStep;
    let module = parse_and_validate("common.wgsl", COMMON_WGSL);
    let rust = rust_layout!(GpuStep {
        dt,
        cfl_dt,
        max_acc2,
        max_mu,
        non_finite,
        limit,
        max_density_error,
        over_bound,
        over_bound_error,
        escaped,
        first_escaped,
        _pad0
    });
    assert_same_layout(&module, "Step", size_of::<GpuStep>(), &rust);
    assert_eq!(wgsl_u32_const(&module, "NO_INDEX"), sphlab::gpu::time_step::NO_INDEX);
}

#[test]
fn clock_layout_matches_naga() {
    use sphlab::gpu::solver::{GpuClock, CLOCK_DENSITY, CLOCK_DT_COLLAPSED, CLOCK_ESCAPED, CLOCK_NON_FINITE, CLOCK_OK};
    let module = parse_and_validate("common.wgsl", COMMON_WGSL);
    let rust = rust_layout!(GpuClock {
        remaining,
        elapsed,
        compensation,
        steps,
        dt_min,
        dt_max,
        dt_floor,
        failure,
        failed_step,
        failed_particle,
        index,
        failed_dt,
        failed_value,
        failed_count,
    });
    assert_same_layout(&module, "Clock", size_of::<GpuClock>(), &rust);
    assert_eq!(wgsl_u32_const(&module, "CLOCK_OK"), CLOCK_OK);
    assert_eq!(wgsl_u32_const(&module, "CLOCK_NON_FINITE"), CLOCK_NON_FINITE);
    assert_eq!(wgsl_u32_const(&module, "CLOCK_DT_COLLAPSED"), CLOCK_DT_COLLAPSED);
    assert_eq!(wgsl_u32_const(&module, "CLOCK_DENSITY"), CLOCK_DENSITY);
    assert_eq!(wgsl_u32_const(&module, "CLOCK_ESCAPED"), CLOCK_ESCAPED);
}

#[test]
fn wall_particle_layout_matches_naga() {
    use sphlab::gpu::dynamic_walls::GpuWallParticle;
    let module = parse_and_validate("common.wgsl", COMMON_WGSL);
    let rust = rust_layout!(GpuWallParticle { pos, rho, mass, vel, pad });
    assert_same_layout(&module, "WallParticle", size_of::<GpuWallParticle>(), &rust);
    // 32 bytes: the array stride of `array<WallParticle>` equals the Rust element size.
    assert_eq!(size_of::<GpuWallParticle>(), 32);
}

/// Storage buffers `entry` of `shader` uses.
fn storage_buffers_used(shader: &ShaderFile, entry: &str) -> usize {
    let (module, info) = parse_and_validate_with_info(shader.file, &shader.composed());
    let i = module.entry_points.iter().position(|ep| ep.name == entry).unwrap_or_else(|| panic!("{}: no entry point {entry}", shader.file));
    let ep_info = info.get_entry_point(i);
    module
        .global_variables
        .iter()
        .filter(|(h, var)| matches!(var.space, naga::AddressSpace::Storage { .. }) && !ep_info[*h].is_empty())
        .count()
}

#[test]
fn the_passes_reading_the_dynamic_walls_fit_the_limit() {
    // The passes that read the walls beside the fluid are the widest: the walls'
    // position, density and mass packed into one `WallParticle` array keeps the
    // density pass (which also advances the density, packs the EOS terms and reads the
    // last drift correction for the continuity) at 11 (positions and masses
    // apart would be 13); the force pass (which also writes the step check's partials
    // and the drift correction, and the walls' push the wall-face gauges read) reads
    // the walls' positions from it and their EOS terms (mass among them) from one vec4
    // array, at 12, the solver's most with the bin's gather with the drift
    // (`bin::GATHER_DRIFT`). The walls' rate binds the walls' cell
    // starts beside the fluid's, unread: the one `scan_row` reads either.
    use sphlab::gpu::{bin::SCATTER_WGSL, density_rate::DENSITY_RATE_WGSL, dynamic_walls::DYNAMIC_WALLS_WGSL, forces::FORCES_WGSL};
    for (shader, entry, expected) in [
        (&DENSITY_RATE_WGSL, "density_rate", 11),
        (&FORCES_WGSL, "forces_dynamic", 12),
        (&DYNAMIC_WALLS_WGSL, "wall_summation", 8),
        (&DYNAMIC_WALLS_WGSL, "wall_density_rate", 9),
        (&SCATTER_WGSL, "sort_cells_gather", 12),
    ] {
        let used = storage_buffers_used(shader, entry);
        println!("{}::{entry}: {used} storage buffers", shader.file);
        assert_eq!(used, expected, "{}::{entry}", shader.file);
        assert!(used <= MAX_STORAGE_BUFFERS);
    }
}

#[test]
fn probe_params_layout_matches_naga() {
    use sphlab::gpu::probe::{GpuProbeParams, PROBE_WGSL};
    let module = parse_and_validate("probe.wgsl", &PROBE_WGSL.composed());
    let rust = rust_layout!(GpuProbeParams {
        n,
        has_band,
        n_points,
        _pad1,
        reference,
        region_min,
        region_max,
        column_x,
        surface,
        band_min,
        band_max,
        centre,
        axes,
        _pad2,
        _pad3,
    });
    assert_same_layout(&module, "ProbeParams", size_of::<GpuProbeParams>(), &rust);
}

#[test]
fn point_probe_layout_matches_naga() {
    use sphlab::gpu::probe::{GpuPointProbe, PROBE_WGSL};
    let module = parse_and_validate("probe.wgsl", &PROBE_WGSL.composed());
    let rust = rust_layout!(GpuPointProbe { at, normal, quantity, gauge, _pad0, _pad1 });
    assert_same_layout(&module, "PointProbe", size_of::<GpuPointProbe>(), &rust);
}

#[test]
fn the_mls_conditioning_threshold_is_the_cpus() {
    // common.wgsl's MLS_SINGULAR_FIT (point probes, mDBC) mirrors sim::mls::SINGULAR_FIT.
    let line = COMMON_WGSL.lines().find(|l| l.starts_with("const MLS_SINGULAR_FIT: f32 =")).expect("MLS_SINGULAR_FIT in common.wgsl");
    let value: f64 = line.split('=').nth(1).unwrap().split(';').next().unwrap().trim().parse().unwrap();
    assert_eq!(value, sphlab::sim::mls::SINGULAR_FIT, "{line}");
}

#[test]
fn the_gauge_window_is_the_cpus() {
    // probe.wgsl's GAUGE_H_OVER_H (the wall-face gauges' window) mirrors probe::point's.
    use sphlab::gpu::probe::PROBE_WGSL;
    let line = PROBE_WGSL.source.lines().find(|l| l.starts_with("const GAUGE_H_OVER_H: f32 =")).expect("GAUGE_H_OVER_H in probe.wgsl");
    let value: f32 = line.split('=').nth(1).unwrap().split(';').next().unwrap().trim().parse().unwrap();
    assert_eq!(value, sphlab::probe::point::GAUGE_H_OVER_H, "{line}");
}

#[test]
fn flow_layouts_match_naga() {
    use sphlab::gpu::flow::{GpuFlowParams, GpuRegion, FLOW_WGSL};
    let module = parse_and_validate("flow.wgsl", &FLOW_WGSL.composed());
    let rust = rust_layout!(GpuFlowParams { n, n_regions, n_keep, _pad0 });
    assert_same_layout(&module, "FlowParams", size_of::<GpuFlowParams>(), &rust);
    let rust = rust_layout!(GpuRegion { a, b, kind, _pad0, _pad1, _pad2 });
    assert_same_layout(&module, "Region", size_of::<GpuRegion>(), &rust);
}
