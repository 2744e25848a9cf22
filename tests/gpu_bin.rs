//! The GPU counting sort against the CPU's `CellGrid::sort`, pass by pass, on a real
//! adapter (a CPU one, lavapipe, where present; skipped with a printed reason where no
//! adapter exists, failing instead under `SPHLAB_REQUIRE_GPU=1`). The GPU sort is
//! stable (sph.sort_cells), so every output must equal the CPU's exactly: binning is
//! integer work once the cell index is computed, and that uses the CPU's f32 operations.

#![cfg(feature = "gpu")]

use glam::Vec2;
use sphlab::gpu::bin::{BinBuffers, GpuBin, PackedGather};
use sphlab::gpu::prefix_sum::{PrefixSum, ScanPlan, SCAN_BLOCK};
use sphlab::gpu::Recorder;
use sphlab::gpu::{gpu_for_tests, wgpu, GpuContext, GpuSimParams, GpuVec, Uniform};
use sphlab::scene;
use sphlab::sim::bin::CellGrid;
use sphlab::sim::eos::EosKind;
use sphlab::sim::kernel::KernelKind;
use sphlab::sim::{SimParams, Solver};

/// A small deterministic generator (xorshift64*), so failures reproduce.
struct Rng(u64);

impl Rng {
    fn next_u32(&mut self) -> u32 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 32) as u32
    }
    /// Uniform in [lo, hi).
    fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * (self.next_u32() as f32 / 4_294_967_296.0)
    }
}

/// What the GPU binning produced.
struct GpuSort {
    cell_unsorted: Vec<u32>,
    cell_start: Vec<u32>,
    perm_atomic: Vec<u32>,
    perm: Vec<u32>,
    cell_of: Vec<u32>,
    pos_sorted: Vec<[f32; 2]>,
    vel_sorted: Vec<[f32; 2]>,
    rho_sorted: Vec<f32>,
    /// With the state bound for the sort (`sph.sort_gather`): pos_vel, rho and mass as
    /// it moved them.
    packed: Option<Packed>,
    /// With the drift correction bound too (GATHER_DRIFT): the drift it moved.
    drift: Option<Vec<[f32; 2]>>,
}

/// pos_vel, rho and mass in sorted order, as `sph.sort_gather` wrote them.
type Packed = (Vec<[f32; 4]>, Vec<f32>, Vec<f32>);

/// How the state reaches sorted order: a gather per array after `sph.sort_cells`; or
/// `sph.sort_gather` moving it, with or without the drift correction.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Sort {
    Gathers,
    Packed,
    PackedDrift,
}

/// A drift correction with bits of its own for particle i.
fn drift_of(i: usize) -> [f32; 2] {
    [0.25 - i as f32 * 1e-4, i as f32 * 3e-5]
}

fn sort_on_gpu(ctx: &GpuContext, params: &SimParams, grid: &CellGrid, pos: &[Vec2], vel: &[Vec2], rho: &[f32], sort: Sort) -> GpuSort {
    let packed = sort != Sort::Gathers;
    let n = pos.len() as u32;
    let bin = GpuBin::new(ctx).expect("binning pipelines");
    let gpu_params = Uniform::new(ctx, "sph.params", &GpuSimParams::from_params(params, grid, n));
    let to_arrays = |v: &[Vec2]| v.iter().map(|p| p.to_array()).collect::<Vec<_>>();
    let pos_in = GpuVec::from_slice(ctx, "pos", &to_arrays(pos)).unwrap();
    let vel_in = GpuVec::from_slice(ctx, "vel", &to_arrays(vel)).unwrap();
    let rho_in = GpuVec::from_slice(ctx, "rho", rho).unwrap();
    let pos_out = GpuVec::<[f32; 2]>::zeroed(ctx, "pos.sorted", pos.len()).unwrap();
    let vel_out = GpuVec::<[f32; 2]>::zeroed(ctx, "vel.sorted", pos.len()).unwrap();
    let rho_out = GpuVec::<f32>::zeroed(ctx, "rho.sorted", pos.len()).unwrap();
    let mut buffers = BinBuffers::new(ctx, &bin, &gpu_params, &pos_in, grid.nx * grid.ny).unwrap();
    buffers.add_gather(ctx, &bin, &gpu_params, &pos_in, &pos_out);
    buffers.add_gather(ctx, &bin, &gpu_params, &vel_in, &vel_out);
    buffers.add_gather(ctx, &bin, &gpu_params, &rho_in, &rho_out);
    // The masses: another array with bits of its own.
    let mass: Vec<f32> = rho.iter().map(|r| 0.5 * r + 3.0).collect();
    let mass_in = GpuVec::from_slice(ctx, "mass", &mass).unwrap();
    let pos_vel = GpuVec::<[f32; 4]>::zeroed(ctx, "pos_vel", pos.len()).unwrap();
    let rho_packed = GpuVec::<f32>::zeroed(ctx, "rho.packed", pos.len()).unwrap();
    let mass_packed = GpuVec::<f32>::zeroed(ctx, "mass.packed", pos.len()).unwrap();
    let drift_in = GpuVec::from_slice(ctx, "drift", &(0..pos.len()).map(drift_of).collect::<Vec<_>>()).unwrap();
    let drift_packed = GpuVec::<[f32; 2]>::zeroed(ctx, "drift.packed", pos.len()).unwrap();
    if packed {
        let g = PackedGather {
            pos: &pos_in,
            vel: &vel_in,
            rho: &rho_in,
            mass: &mass_in,
            pos_vel: &pos_vel,
            rho_sorted: &rho_packed,
            mass_sorted: &mass_packed,
            drift: (sort == Sort::PackedDrift).then_some((&drift_in, &drift_packed)),
        };
        buffers.gather_packed(ctx, &bin, &gpu_params, g);
    }
    // Twice, as a solver bins every step: the second run must not see the first's counts.
    for _ in 0..2 {
        let mut rec = Recorder::new(ctx, "test");
        bin.record(&mut rec, &buffers);
        let submission = ctx.queue.submit([rec.finish()]);
        ctx.wait(Some(submission)).unwrap();
    }
    GpuSort {
        cell_unsorted: buffers.cell_unsorted.read_to_vec(ctx).unwrap(),
        cell_start: buffers.cell_start.read_to_vec(ctx).unwrap(),
        perm_atomic: buffers.perm_atomic.read_to_vec(ctx).unwrap(),
        perm: buffers.perm.read_to_vec(ctx).unwrap(),
        cell_of: buffers.cell_of.read_to_vec(ctx).unwrap(),
        pos_sorted: pos_out.read_to_vec(ctx).unwrap(),
        vel_sorted: vel_out.read_to_vec(ctx).unwrap(),
        rho_sorted: rho_out.read_to_vec(ctx).unwrap(),
        packed: packed
            .then(|| (pos_vel.read_to_vec(ctx).unwrap(), rho_packed.read_to_vec(ctx).unwrap(), mass_packed.read_to_vec(ctx).unwrap())),
        drift: (sort == Sort::PackedDrift).then(|| drift_packed.read_to_vec(ctx).unwrap()),
    }
}

/// Bins on both sides and compares pass by pass; the panic names the first pass that differs.
fn assert_gpu_sort_matches_cpu(ctx: &GpuContext, what: &str, params: &SimParams, grid: &CellGrid, pos: &[Vec2]) {
    let n = pos.len();
    let vel: Vec<Vec2> = (0..n).map(|i| Vec2::new(i as f32, -(i as f32) * 0.5)).collect();
    let rho: Vec<f32> = (0..n).map(|i| 1000.0 + i as f32 * 1e-3).collect();
    let mut cpu = grid.clone();
    cpu.sort(pos);
    for sort in [Sort::Gathers, Sort::Packed, Sort::PackedDrift] {
        let gpu = sort_on_gpu(ctx, params, grid, pos, &vel, &rho, sort);
        assert_eq!(gpu.drift.is_some(), sort == Sort::PackedDrift);
        assert_passes_match(what, &cpu, grid, &gpu, pos, &vel, &rho);
    }
    println!(
        "{what}: {n} particles, {} cells: GPU sort identical to the CPU's (sph.sort_cells, sph.sort_gather with and without the drift)",
        cpu.num_cells()
    );
}

fn assert_passes_match(what: &str, cpu: &CellGrid, grid: &CellGrid, gpu: &GpuSort, pos: &[Vec2], vel: &[Vec2], rho: &[f32]) {
    let n = pos.len();
    let sort = if gpu.packed.is_some() { "sph.sort_gather" } else { "sph.sort_cells" };

    // sph.bin_count: the cell of every particle.
    for (i, p) in pos.iter().enumerate() {
        let want = grid.cell_index(*p);
        assert_eq!(
            gpu.cell_unsorted[i], want,
            "{what}: pass sph.bin_count differs first: particle {i} at {p:?}: GPU cell {} vs CPU {want}",
            gpu.cell_unsorted[i]
        );
    }
    // sph.prefix_sum (of the counts): cell_start.
    assert_eq!(gpu.cell_start.len(), cpu.cell_start.len());
    if let Some(c) = (0..cpu.cell_start.len()).find(|&c| gpu.cell_start[c] != cpu.cell_start[c]) {
        panic!("{what}: pass sph.prefix_sum differs first: cell_start[{c}] GPU {} vs CPU {}", gpu.cell_start[c], cpu.cell_start[c]);
    }
    // sph.scatter: each cell holds the same set of particles (in the atomics' order).
    for c in 0..cpu.num_cells() {
        let range = cpu.cell_start[c] as usize..cpu.cell_start[c + 1] as usize;
        let (mut g, mut w) = (gpu.perm_atomic[range.clone()].to_vec(), cpu.perm[range].to_vec());
        g.sort_unstable();
        w.sort_unstable();
        assert_eq!(g, w, "{what}: pass sph.scatter differs first: the particles of cell {c}");
    }
    assert_eq!(gpu.cell_of, cpu.cell_of, "{what}: pass sph.scatter differs first: cell_of");
    // sph.sort_cells: the order within each cell is the CPU's (stable) order.
    if let Some(k) = (0..n).find(|&k| gpu.perm[k] != cpu.perm[k]) {
        panic!("{what}: pass {sort} differs first: perm[{k}] GPU {} vs CPU {}", gpu.perm[k], cpu.perm[k]);
    }
    // sph.gather: the arrays in sorted order, bit for bit.
    for k in 0..n {
        let old = cpu.perm[k] as usize;
        let same2 = |a: [f32; 2], b: Vec2| a[0].to_bits() == b.x.to_bits() && a[1].to_bits() == b.y.to_bits();
        assert!(same2(gpu.pos_sorted[k], pos[old]), "{what}: pass sph.gather differs first: pos of slot {k}");
        assert!(same2(gpu.vel_sorted[k], vel[old]), "{what}: pass sph.gather differs first: vel of slot {k}");
        assert_eq!(gpu.rho_sorted[k].to_bits(), rho[old].to_bits(), "{what}: pass sph.gather differs first: rho of slot {k}");
        // sph.sort_gather: the state it moved, bit for bit.
        if let Some((pos_vel, rho_packed, mass_packed)) = &gpu.packed {
            let pv = pos_vel[k];
            assert!(
                same2([pv[0], pv[1]], pos[old]) && same2([pv[2], pv[3]], vel[old]),
                "{what}: pass sph.sort_gather differs first: pos_vel of slot {k}"
            );
            assert_eq!(rho_packed[k].to_bits(), rho[old].to_bits(), "{what}: pass sph.sort_gather differs first: rho of slot {k}");
            assert_eq!(
                mass_packed[k].to_bits(),
                (0.5 * rho[old] + 3.0).to_bits(),
                "{what}: pass sph.sort_gather differs first: mass of slot {k}"
            );
        }
        if let Some(drift) = &gpu.drift {
            let want = drift_of(old);
            assert!(
                drift[k][0].to_bits() == want[0].to_bits() && drift[k][1].to_bits() == want[1].to_bits(),
                "{what}: pass sph.sort_gather (GATHER_DRIFT) differs first: drift of slot {k}"
            );
        }
    }
}

fn dam_break() -> Solver {
    let scene = scene::load("dam-break", &[]).expect("dam-break scene");
    Solver::new(&scene).expect("solver")
}

#[test]
fn gpu_sort_of_the_dam_break_matches_the_cpu() {
    let Some(ctx) = gpu_for_tests() else { return };
    let solver = dam_break();
    let pos = solver.fluid.pos.clone();
    assert!(pos.len() > 1000, "dam break has {} particles", pos.len());
    assert_gpu_sort_matches_cpu(&ctx, "dam-break", &solver.params, solver.grid(), &pos);
    // Also in a shuffled order (the scene generates particles row by row, nearly sorted).
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut shuffled = pos;
    for i in (1..shuffled.len()).rev() {
        shuffled.swap(i, rng.next_u32() as usize % (i + 1));
    }
    assert_gpu_sort_matches_cpu(&ctx, "dam-break shuffled", &solver.params, solver.grid(), &shuffled);
}

#[test]
fn gpu_sort_of_scattered_particles_matches_the_cpu_including_escaped_ones() {
    let Some(ctx) = gpu_for_tests() else { return };
    let solver = dam_break();
    let params = &solver.params;
    let (min, max) = (Vec2::new(-1.0, -2.0), Vec2::new(7.0, 3.0));
    let grid = CellGrid::with_reach(min, max, params.support(), 2);
    let mut rng = Rng(42);
    let ext = max - min;
    let mut pos: Vec<Vec2> = (0..50_000)
        .map(|i| {
            if i % 10 == 0 {
                // Outside the grid, up to two extents away: clamped to edge cells.
                Vec2::new(rng.range(min.x - 2.0 * ext.x, max.x + 2.0 * ext.x), rng.range(min.y - 2.0 * ext.y, max.y + 2.0 * ext.y))
            } else {
                Vec2::new(rng.range(min.x, max.x), rng.range(min.y, max.y))
            }
        })
        .collect();
    // Exactly on cell boundaries and the grid's corners, and far away.
    let (o, s) = (grid.origin, grid.cell_size);
    pos.extend([
        o,
        o + Vec2::splat(s),
        o + Vec2::new(grid.nx as f32 * s, grid.ny as f32 * s),
        Vec2::new(1e30, -1e30),
        Vec2::new(-1e30, 1e30),
    ]);
    pos.extend([Vec2::new(f32::INFINITY, 0.0), Vec2::new(0.0, f32::NEG_INFINITY), Vec2::new(f32::NAN, 1.0), Vec2::new(1.0, f32::NAN)]);
    assert_gpu_sort_matches_cpu(&ctx, "scattered", params, &grid, &pos);
    // A clump: many particles in a few cells (the per-cell sort's worst case here).
    let clump: Vec<Vec2> = (0..3000).map(|_| Vec2::new(rng.range(0.0, 2.0 * s), rng.range(0.0, s))).collect();
    assert_gpu_sort_matches_cpu(&ctx, "clump", params, &grid, &clump);
    // A fine grid (1.6 M cells): the scan of the counts takes three levels.
    let fine = CellGrid::with_reach(min, max, 0.01, 2);
    assert!(fine.num_cells() > (SCAN_BLOCK * SCAN_BLOCK) as usize, "{} cells", fine.num_cells());
    assert_gpu_sort_matches_cpu(&ctx, "fine grid", params, &fine, &pos);
    // A single particle, and none.
    assert_gpu_sort_matches_cpu(&ctx, "one particle", params, &grid, &[Vec2::new(0.5, 0.5)]);
    assert_gpu_sort_matches_cpu(&ctx, "no particles", params, &grid, &[]);
}

fn cpu_exclusive_scan(v: &[u32]) -> (Vec<u32>, u32) {
    let mut acc = 0u32;
    let out = v
        .iter()
        .map(|&x| {
            let e = acc;
            acc += x;
            e
        })
        .collect();
    (out, acc)
}

#[test]
fn prefix_sum_matches_a_cpu_scan() {
    let Some(ctx) = gpu_for_tests() else { return };
    let scan = PrefixSum::new(&ctx).expect("scan pipelines");
    let mut rng = Rng(7);
    let b = SCAN_BLOCK as usize;
    for len in [1usize, 1000, b - 1, b, b + 1, b * b + 1, (1 << 20) + 3] {
        let data: Vec<u32> = (0..len).map(|_| rng.next_u32() % 17).collect();
        let buf = GpuVec::from_slice(&ctx, "scan.data", &data).unwrap();
        let plan = ScanPlan::new(&ctx, &scan, &buf, len as u32).unwrap();
        let mut rec = Recorder::new(&ctx, "test");
        scan.record(&mut rec, &plan);
        let submission = ctx.queue.submit([rec.finish()]);
        ctx.wait(Some(submission)).unwrap();
        let got = buf.read_to_vec(&ctx).unwrap();
        let (want, total) = cpu_exclusive_scan(&data);
        if let Some(i) = (0..len).find(|&i| got[i] != want[i]) {
            panic!("scan of {len}: element {i} (block {}) GPU {} vs CPU {}", i / b, got[i], want[i]);
        }
        assert_eq!(plan.total().read_to_vec(&ctx).unwrap(), vec![total], "scan of {len}: total");
        println!("scan of {len} elements matches the CPU");
    }
}

#[test]
fn params_carry_the_cpu_grid_and_constants() {
    let solver = dam_break();
    let g = solver.grid();
    let p = GpuSimParams::from_params(&solver.params, g, 123);
    assert_eq!(p.n_particles, 123);
    assert_eq!(p.grid_dims, [g.nx, g.ny]);
    assert_eq!(p.num_cells as usize, g.num_cells());
    assert_eq!(p.grid_origin, g.origin.to_array());
    assert_eq!(p.support, solver.params.support());
    assert_eq!(p.eos_b, solver.params.eos.stiffness_b());
}

/// Evaluates common.wgsl's kernels and EOS at given (r, rho) on the GPU: out[i] =
/// (W(r), (dW/dr)/r, P(rho), c(rho)).
const PROBE_COMMON_WGSL: &str = r#"
@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> input: array<vec2<f32>>;
@group(0) @binding(2) var<storage, read_write> out: array<vec4<f32>>;

@compute @workgroup_size(WG_SIZE)
fn probe(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i >= arrayLength(&input) {
        return;
    }
    let r = input[i].x;
    let rho = input[i].y;
    out[i] = vec4<f32>(kernel_w(r, params), kernel_grad_factor(r, params), eos_pressure(rho, params), eos_sound_speed(rho, params));
}
"#;

/// The WGSL kernels and EOS of common.wgsl against src/sim/kernel.rs and eos.rs. They
/// share constants and expressions; what may differ is the GPU's exp/pow (WGSL allows
/// a few ulp) and fused multiply-adds, so the tolerance is 1e-5 of each function's
/// scale (the kernel's peak, B for the pressure, c0 for the sound speed).
#[test]
fn common_kernels_and_eos_match_the_cpu() {
    let Some(ctx) = gpu_for_tests() else { return };
    let solver = dam_break();
    let module = ctx.device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("probe_common"),
        source: wgpu::ShaderSource::Wgsl(sphlab::gpu::compose(PROBE_COMMON_WGSL).into()),
    });
    let pipeline = ctx.compute_pipeline("probe_common", &module, "probe").expect("probe pipeline");
    for kernel in KernelKind::ALL {
        for eos_kind in [EosKind::Tait, EosKind::Linear] {
            let mut params = solver.params.clone();
            params.kernel = kernel;
            params.eos.kind = eos_kind;
            let h = params.h;
            let support = params.support();
            let m = 2000;
            let input: Vec<[f32; 2]> = (0..m)
                .map(|i| [i as f32 / (m - 1) as f32 * 1.1 * support, params.rest_density * (0.9 + 0.2 * i as f32 / (m - 1) as f32)])
                .collect();
            let gpu_params = Uniform::new(&ctx, "sph.params", &GpuSimParams::from_params(&params, solver.grid(), 0));
            let input_buf = GpuVec::from_slice(&ctx, "probe.input", &input).unwrap();
            let out_buf = GpuVec::<[f32; 4]>::zeroed(&ctx, "probe.out", m).unwrap();
            let group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("probe_common"),
                layout: &pipeline.get_bind_group_layout(0),
                entries: &[
                    wgpu::BindGroupEntry { binding: 0, resource: gpu_params.binding() },
                    wgpu::BindGroupEntry { binding: 1, resource: input_buf.binding() },
                    wgpu::BindGroupEntry { binding: 2, resource: out_buf.binding() },
                ],
            });
            let mut encoder = ctx.device.create_command_encoder(&Default::default());
            {
                let mut pass = encoder.begin_compute_pass(&Default::default());
                pass.set_pipeline(&pipeline);
                pass.set_bind_group(0, &group, &[]);
                pass.dispatch_workgroups((m as u32).div_ceil(sphlab::gpu::WORKGROUP_SIZE), 1, 1);
            }
            ctx.wait(Some(ctx.queue.submit([encoder.finish()]))).unwrap();
            let got = out_buf.read_to_vec(&ctx).unwrap();
            let cpu: Vec<[f32; 4]> = sphlab::with_kernel!(kernel, h, |k| {
                use sphlab::sim::kernel::Kernel;
                input.iter().map(|&[r, rho]| [k.w(r), k.grad_factor(r), params.eos.pressure(rho), params.eos.sound_speed(rho)]).collect()
            });
            let scale = |j: usize| cpu.iter().map(|v| v[j].abs()).fold(0.0f32, f32::max);
            let scales = [scale(0), scale(1), params.eos.stiffness_b(), params.eos.c0];
            let names = ["W", "grad_factor", "pressure", "sound speed"];
            for (i, (g, c)) in got.iter().zip(&cpu).enumerate() {
                for j in 0..4 {
                    assert!(
                        (g[j] - c[j]).abs() <= 1e-5 * scales[j],
                        "{kernel:?}/{eos_kind:?}: {} at r = {}, rho = {}: GPU {} vs CPU {}",
                        names[j],
                        input[i][0],
                        input[i][1],
                        g[j],
                        c[j]
                    );
                }
            }
            // Zero outside the support on both sides, exactly.
            for (i, &[r, _]) in input.iter().enumerate() {
                if r >= support {
                    assert_eq!((got[i][0], got[i][1]), (0.0, 0.0), "{kernel:?}: nonzero at r = {r} >= support {support}");
                }
            }
        }
    }
}
