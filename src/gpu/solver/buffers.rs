//! The buffers a [`GpuSolver`] owns (the fluid's state and sorted copies, the batch's
//! backup, the scratch the passes share, the leapfrog's and the dynamic walls' arrays),
//! what each costs per particle, and the check that a scene fits the device.

use super::*;

/// The fluid's state (in the order of the previous step's sort), its sorted copies,
/// the summation density, the stored and next steps and the batch's clock.
#[derive(Debug)]
pub(super) struct State {
    pub(super) pos: GpuVec<[f32; 2]>,
    pub(super) vel: GpuVec<[f32; 2]>,
    pub(super) rho: GpuVec<f32>,
    pub(super) mass: GpuVec<f32>,
    pub(super) pos_s: GpuVec<[f32; 2]>,
    pub(super) vel_s: GpuVec<[f32; 2]>,
    pub(super) rho_s: GpuVec<f32>,
    pub(super) mass_s: GpuVec<f32>,
    pub(super) rho_out: GpuVec<f32>,
    pub(super) step_prev: GpuVec<GpuStep>,
    pub(super) step_next: GpuVec<GpuStep>,
    pub(super) clock: GpuVec<GpuClock>,
}

impl State {
    /// `f`'s state in buffers of `n` >= its length (the room past it is for inflow).
    pub(super) fn new(ctx: &GpuContext, f: &crate::sim::Fluid, n: usize, dt_floor: f32) -> Result<Self, GpuError> {
        fn padded<T: Copy + Default>(v: &[T], n: usize) -> Vec<T> {
            let mut out = v.to_vec();
            out.resize(n, T::default());
            out
        }
        Ok(Self {
            pos: GpuVec::from_slice(ctx, "sph.pos", &padded(&v2(&f.pos), n))?,
            vel: GpuVec::from_slice(ctx, "sph.vel", &padded(&v2(&f.vel), n))?,
            rho: GpuVec::from_slice(ctx, "sph.rho", &padded(&f.rho, n))?,
            mass: GpuVec::from_slice(ctx, "sph.mass", &padded(&f.mass, n))?,
            pos_s: GpuVec::zeroed(ctx, "sph.pos_sorted", n)?,
            vel_s: GpuVec::zeroed(ctx, "sph.vel_sorted", n)?,
            rho_s: GpuVec::zeroed(ctx, "sph.rho_sorted", n)?,
            mass_s: GpuVec::zeroed(ctx, "sph.mass_sorted", n)?,
            rho_out: GpuVec::zeroed(ctx, "sph.rho_out", n)?,
            step_prev: GpuVec::zeroed(ctx, "sph.step_prev", 1)?,
            step_next: GpuVec::zeroed(ctx, "sph.step_next", 1)?,
            clock: GpuVec::from_slice(ctx, "sph.clock", &[GpuClock::start(f32::MAX, dt_floor)])?,
        })
    }

    /// The state's buffers gathered by each binning into their sorted copies (the
    /// leapfrog's; the symplectic Euler step's sort moves them itself, "sph.sort_gather").
    pub(super) fn add_gathers(&self, ctx: &GpuContext, bin: &GpuBin, params: &Uniform<GpuSimParams>, buffers: &mut BinBuffers) {
        buffers.add_gather(ctx, bin, params, &self.pos, &self.pos_s);
        buffers.add_gather(ctx, bin, params, &self.vel, &self.vel_s);
        buffers.add_gather(ctx, bin, params, &self.rho, &self.rho_s);
        buffers.add_gather(ctx, bin, params, &self.mass, &self.mass_s);
    }
}

/// Pairs (state, its copy, bytes) of every buffer a step reads from the step before:
/// pos, vel, rho, mass, the stored step; the walls (their densities); for the leapfrog
/// the stored derivatives acc, drho, xsph and the walls' drho.
#[derive(Debug)]
pub(super) struct Backup {
    pub(super) pairs: Vec<(wgpu::Buffer, wgpu::Buffer, u64)>,
}

impl Backup {
    /// Adds a copy of `v` to the backup.
    pub(super) fn add<T: Pod>(&mut self, ctx: &GpuContext, v: &GpuVec<T>) -> Result<(), GpuError> {
        let copy = GpuVec::<T>::zeroed(ctx, &format!("sph.backup.{}", v.label().trim_start_matches("sph.")), v.len())?;
        self.pairs.push((v.buffer().clone(), copy.buffer().clone(), v.size_bytes()));
        Ok(())
    }
}

/// The dynamic boundary particles: positions sorted by cell on the host (again between
/// steps where an obstacle moves, `upload_walls`), their state and their passes.
#[derive(Debug)]
pub(super) struct DynamicWalls {
    pub(super) passes: GpuDynamicWalls,
    pub(super) group: DynamicWallGroup,
    pub(super) n: usize,
    pub(super) walls: GpuVec<GpuWallParticle>,
    pub(super) drho: GpuVec<f32>,
    pub(super) _drho_prev: GpuVec<f32>,
    /// Bound to the density and force passes.
    pub(super) props: GpuVec<[f32; 4]>,
    pub(super) cell_start: GpuVec<u32>,
    /// mDBC: each wall particle's ghost node (None: plain DBC, eq 25 for the walls).
    pub(super) mdbc: Option<GpuVec<[f32; 2]>>,
}

impl DynamicWalls {
    pub(super) fn is_mdbc(&self) -> bool {
        self.mdbc.is_some()
    }
}

#[derive(Debug)]
pub(super) struct Scratch {
    pub(super) pos_vel: GpuVec<[f32; 4]>,
    pub(super) drho: GpuVec<f32>,
    pub(super) props: GpuVec<[f32; 4]>,
    pub(super) acc: GpuVec<[f32; 2]>,
    pub(super) mu_max: GpuVec<f32>,
    pub(super) xsph: GpuVec<[f32; 2]>,
    /// The walls' part of acc, m/s^2: what the wall-face gauges read (`probe::point`).
    pub(super) wall_push: GpuVec<[f32; 2]>,
    /// The symplectic Euler step's last drift correction in this binning's order, where
    /// the continuity reads it (`sim::transport_continuity`; the leapfrog's
    /// gathered `xsph_sorted` serves it there).
    pub(super) drift_seen: Option<GpuVec<[f32; 2]>>,
    pub(super) lj_walls: Option<(GpuVec<[f32; 2]>, GpuVec<u32>)>,
}

pub(super) fn v2(v: &[Vec2]) -> Vec<[f32; 2]> {
    v.iter().map(|a| a.to_array()).collect()
}

/// GPU memory per fluid particle with the symplectic Euler step, bytes: the state
/// (24), its sorted copies (24), pos_vel (16), drho and the summation density (8), the
/// EOS terms (16), acc, mu_max, XSPH and the walls' push (28), the batch backup (24) and
/// the sort's five index arrays (20).
pub const BYTES_PER_PARTICLE: u64 = 160;
/// What the leapfrog adds per fluid particle, bytes: the sorted copies of the stored
/// acc, drho and xsph (20), the predicted density (4) and their backup (20).
pub const LEAPFROG_BYTES_PER_PARTICLE: u64 = 44;
/// What the continuity at v + dv adds per fluid particle with the symplectic
/// Euler step (`sim::transport_continuity`), bytes: the last drift correction's sorted
/// copy (8) and the drift's backup (8); the leapfrog's stored xsph already has both.
pub const TRANSPORT_BYTES_PER_PARTICLE: u64 = 16;
/// GPU memory per dynamic wall particle, bytes: pos/rho/mass/vel (32), drho and its
/// predictor copy (8), the EOS terms (16), and their backup (32, and 4 more for the
/// leapfrog's stored drho).
pub const BYTES_PER_WALL_PARTICLE: u64 = 92;
/// The widest per-particle array (pos_vel, props: `vec4<f32>`), bytes per particle.
pub const WIDEST_ARRAY_BYTES: u64 = 16;

/// The most fluid particles `limits` allow: the widest per-particle array must fit one
/// storage binding and one buffer. Returns the count and the limit that sets it.
pub fn max_particles(limits: &wgpu::Limits) -> (u64, &'static str, u64) {
    let binding = limits.max_storage_buffer_binding_size;
    let buffer = limits.max_buffer_size;
    if binding <= buffer {
        (binding / WIDEST_ARRAY_BYTES, "max_storage_buffer_binding_size", binding)
    } else {
        (buffer / WIDEST_ARRAY_BYTES, "max_buffer_size", buffer)
    }
}

/// The particle count and the cell grid against the device, before anything is
/// allocated: [`GpuError::TooManyParticles`] or [`GpuError::TooLarge`].
pub(super) fn check_capacity(ctx: &GpuContext, n: usize, grid: &CellGrid) -> Result<(), GpuError> {
    let storage = ctx.limits.max_storage_buffers_per_shader_stage;
    if storage < crate::gpu::STORAGE_BUFFERS_NEEDED {
        return Err(GpuError::Unsupported {
            what: format!(
                "a device with {storage} storage buffers per shader stage (max_storage_buffers_per_shader_stage): the solver's \
                 passes bind up to {}",
                crate::gpu::STORAGE_BUFFERS_NEEDED
            ),
        });
    }
    let (max, limit, limit_bytes) = max_particles(&ctx.limits);
    if n as u64 > max {
        return Err(GpuError::TooManyParticles { particles: n as u64, max_particles: max, limit, limit_bytes });
    }
    let cells = grid.nx as u64 * grid.ny as u64 + 1;
    if cells * 4 > limit_bytes.min(ctx.limits.max_storage_buffer_binding_size) {
        return Err(GpuError::TooLarge {
            label: "sph.bin.cell_start".into(),
            bytes: cells * 4,
            limit: ctx.limits.max_storage_buffer_binding_size,
            what: "the cell grid: a smaller domain or a larger h",
        });
    }
    Ok(())
}

impl Scratch {
    /// The per-particle buffers the passes write and read within a step, and the LJ
    /// wall particles (sorted by cell on the fluid's grid) when the scene has them.
    pub(super) fn new(
        ctx: &GpuContext,
        n: usize,
        lj_walls: Option<&crate::sim::boundary::WallSet>,
        drift_seen: bool,
    ) -> Result<Self, GpuError> {
        let lj_walls = match lj_walls {
            Some(w) => Some((
                GpuVec::from_slice(ctx, "sph.wall_pos", &v2(&w.pos))?,
                GpuVec::from_slice(ctx, "sph.wall_cell_start", &w.grid.cell_start)?,
            )),
            None => None,
        };
        Ok(Self {
            pos_vel: GpuVec::zeroed(ctx, "sph.pos_vel", n)?,
            drho: GpuVec::zeroed(ctx, "sph.drho", n)?,
            props: GpuVec::zeroed(ctx, "sph.props", n)?,
            acc: GpuVec::zeroed(ctx, "sph.acc", n)?,
            mu_max: GpuVec::zeroed(ctx, "sph.mu_max", n)?,
            xsph: GpuVec::zeroed(ctx, "sph.xsph", n)?,
            wall_push: GpuVec::zeroed(ctx, "sph.wall_push", n)?,
            drift_seen: if drift_seen { Some(GpuVec::zeroed(ctx, "sph.drift_seen", n)?) } else { None },
            lj_walls,
        })
    }
}

/// The leapfrog's stored derivatives' sorted copies (gathered with the state for the
/// predictor, and kept for a step not taken) and the predicted density (continuity).
#[derive(Debug)]
pub(super) struct LeapfrogBuffers {
    pub(super) acc_s: GpuVec<[f32; 2]>,
    pub(super) drho_s: GpuVec<f32>,
    pub(super) xsph_s: Option<GpuVec<[f32; 2]>>,
    pub(super) rho_pred: Option<GpuVec<f32>>,
}

impl LeapfrogBuffers {
    pub(super) fn new(ctx: &GpuContext, n: usize, xsph_on: bool, summation: bool) -> Result<Self, GpuError> {
        Ok(Self {
            acc_s: GpuVec::zeroed(ctx, "sph.acc_sorted", n)?,
            drho_s: GpuVec::zeroed(ctx, "sph.drho_sorted", n)?,
            xsph_s: if xsph_on { Some(GpuVec::zeroed(ctx, "sph.xsph_sorted", n)?) } else { None },
            rho_pred: if summation { None } else { Some(GpuVec::zeroed(ctx, "sph.rho_predicted", n)?) },
        })
    }

    pub(super) fn add_gathers(
        &self,
        ctx: &GpuContext,
        bin: &GpuBin,
        params: &Uniform<GpuSimParams>,
        scratch: &Scratch,
        buffers: &mut BinBuffers,
    ) {
        buffers.add_gather(ctx, bin, params, &scratch.acc, &self.acc_s);
        buffers.add_gather(ctx, bin, params, &scratch.drho, &self.drho_s);
        if let Some(xs) = &self.xsph_s {
            buffers.add_gather(ctx, bin, params, &scratch.xsph, xs);
        }
    }
}

impl DynamicWalls {
    /// Uploads `w` in the CPU's order (sorted by cell of its grid, the same as the
    /// fluid's), with its cell starts, and binds the walls' passes; `rho_seen` is the
    /// fluid density mDBC reads.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn new(
        ctx: &GpuContext,
        w: &crate::sim::dynamic_boundary::DynamicWalls,
        params: &Uniform<GpuSimParams>,
        state: &State,
        scratch: &Scratch,
        cell_start: &GpuVec<u32>,
        rho_seen: &GpuVec<f32>,
        drift: Option<&GpuVec<[f32; 2]>>,
    ) -> Result<Self, GpuError> {
        let particles = GpuWallParticle::all(w);
        assert_eq!(w.grid.cell_start.len(), cell_start.len(), "the dynamic walls are binned on the fluid's grid");
        let walls = GpuVec::from_slice(ctx, "sph.walls", &particles)?;
        let wall_cell_start = GpuVec::from_slice(ctx, "sph.walls.cell_start", &w.grid.cell_start)?;
        let drho = GpuVec::from_slice(ctx, "sph.walls.drho", &w.drho)?;
        let drho_prev = GpuVec::<f32>::zeroed(ctx, "sph.walls.drho_prev", w.len())?;
        let props = GpuVec::<[f32; 4]>::zeroed(ctx, "sph.walls.props", w.len())?;
        let mdbc = match w.is_mdbc() {
            true => Some(GpuVec::from_slice(ctx, "sph.walls.ghosts", &v2(&w.ghost))?),
            false => None,
        };
        let passes = GpuDynamicWalls::new(ctx)?;
        let group = passes.bind(
            ctx,
            params,
            DynamicWallBindings {
                walls: &walls,
                wall_cell_start: &wall_cell_start,
                drho: &drho,
                drho_prev: &drho_prev,
                props: &props,
                pos_vel: &scratch.pos_vel,
                mass: &state.mass_s,
                cell_start,
                step: &state.step_prev,
                mdbc: mdbc.as_ref().map(|g| (rho_seen, g)),
                drift,
            },
        );
        Ok(Self { passes, group, n: w.len(), walls, drho, _drho_prev: drho_prev, props, cell_start: wall_cell_start, mdbc })
    }
}

impl Backup {
    /// Copies of everything a step reads from the step before (see [`Backup`]).
    pub(super) fn new(
        ctx: &GpuContext,
        state: &State,
        scratch: &Scratch,
        walls: Option<&DynamicWalls>,
        leapfrog: Option<&Leapfrog>,
    ) -> Result<Self, GpuError> {
        let mut backup = Backup { pairs: Vec::new() };
        if scratch.drift_seen.is_some() {
            // The next step's walls read the last drift correction (in the state's
            // order): a restored state needs its own.
            backup.add(ctx, &scratch.xsph)?;
        }
        backup.add(ctx, &state.pos)?;
        backup.add(ctx, &state.vel)?;
        backup.add(ctx, &state.rho)?;
        backup.add(ctx, &state.mass)?;
        backup.add(ctx, &state.step_prev)?;
        if let Some(w) = walls {
            backup.add(ctx, &w.walls)?;
        }
        if let Some(lf) = leapfrog {
            backup.add(ctx, &scratch.acc)?;
            backup.add(ctx, &scratch.drho)?;
            if lf.buffers.xsph_s.is_some() {
                backup.add(ctx, &scratch.xsph)?;
            }
            if let Some(w) = walls {
                backup.add(ctx, &w.drho)?;
            }
        }
        Ok(backup)
    }
}
