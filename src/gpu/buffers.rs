//! Typed GPU buffers: [`GpuVec`] (a storage array) and [`Uniform`] (one struct).

use super::{GpuContext, GpuError};
use bytemuck::Pod;
use std::marker::PhantomData;
use std::sync::mpsc;

/// wgpu copies and maps in multiples of 4 bytes.
const COPY_ALIGN: u64 = wgpu::COPY_BUFFER_ALIGNMENT;

/// Bytes to allocate for `len` elements of `T`: at least one element (an empty array
/// still binds: a binding must hold one element of the shader's array), rounded up
/// to the copy alignment.
fn padded_size<T>(len: usize) -> u64 {
    let bytes = (len.max(1) * std::mem::size_of::<T>()) as u64;
    bytes.div_ceil(COPY_ALIGN).max(1) * COPY_ALIGN
}

/// A storage buffer holding `len` values of `T`, labelled for GPU captures and errors.
/// Usable as a storage binding, a copy source and destination, and a vertex buffer
/// (the render pass may draw the solver's arrays as instance data).
#[derive(Debug)]
pub struct GpuVec<T: Pod> {
    buffer: wgpu::Buffer,
    len: usize,
    label: String,
    _elem: PhantomData<T>,
}

impl<T: Pod> GpuVec<T> {
    pub const USAGE: wgpu::BufferUsages = wgpu::BufferUsages::STORAGE
        .union(wgpu::BufferUsages::COPY_SRC)
        .union(wgpu::BufferUsages::COPY_DST)
        .union(wgpu::BufferUsages::VERTEX);

    /// `len` zeroed values (wgpu zero-initialises every buffer).
    pub fn zeroed(ctx: &GpuContext, label: &str, len: usize) -> Result<Self, GpuError> {
        let size = padded_size::<T>(len);
        for (limit, what) in [
            (ctx.limits.max_buffer_size, "max_buffer_size"),
            (ctx.limits.max_storage_buffer_binding_size, "max_storage_buffer_binding_size"),
        ] {
            if size > limit {
                return Err(GpuError::TooLarge { label: label.to_string(), bytes: size, limit, what });
            }
        }
        let buffer =
            ctx.device.create_buffer(&wgpu::BufferDescriptor { label: Some(label), size, usage: Self::USAGE, mapped_at_creation: false });
        Ok(Self { buffer, len, label: label.to_string(), _elem: PhantomData })
    }

    /// A buffer holding a copy of `data`.
    pub fn from_slice(ctx: &GpuContext, label: &str, data: &[T]) -> Result<Self, GpuError> {
        let v = Self::zeroed(ctx, label, data.len())?;
        v.write(ctx, data);
        Ok(v)
    }

    /// Overwrites the contents with `data` (queued: it lands before the next submission).
    ///
    /// # Panics
    /// If `data.len() != self.len()`.
    pub fn write(&self, ctx: &GpuContext, data: &[T]) {
        assert_eq!(data.len(), self.len, "writing {} values into GPU buffer `{}` of {}", data.len(), self.label, self.len);
        let bytes: &[u8] = bytemuck::cast_slice(data);
        if bytes.is_empty() {
            return;
        }
        if bytes.len() as u64 % COPY_ALIGN == 0 {
            ctx.queue.write_buffer(&self.buffer, 0, bytes);
        } else {
            let mut padded = bytes.to_vec();
            padded.resize(padded_size::<T>(self.len) as usize, 0);
            ctx.queue.write_buffer(&self.buffer, 0, &padded);
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn label(&self) -> &str {
        &self.label
    }

    pub fn buffer(&self) -> &wgpu::Buffer {
        &self.buffer
    }

    /// The allocated size in bytes (>= len * size_of::<T>()).
    pub fn size_bytes(&self) -> u64 {
        self.buffer.size()
    }

    pub fn binding(&self) -> wgpu::BindingResource<'_> {
        self.buffer.as_entire_binding()
    }

    /// Overwrites the elements from `at` on with `values` (queued, as [`GpuVec::write`]):
    /// an emitter's rows after the last particle.
    pub fn write_at(&self, ctx: &GpuContext, at: usize, values: &[T]) {
        assert!(at + values.len() <= self.len, "writing {} elements at {at} of `{}` ({} long)", values.len(), self.label, self.len);
        ctx.queue.write_buffer(&self.buffer, (at * std::mem::size_of::<T>()) as u64, bytemuck::cast_slice(values));
    }

    /// Copies the contents back to the host: through a staging buffer, submitted on
    /// its own and waited for (for tests and output times, not for every step).
    pub fn read_to_vec(&self, ctx: &GpuContext) -> Result<Vec<T>, GpuError> {
        self.read_first(ctx, self.len)
    }

    /// [`GpuVec::read_to_vec`] of the first `len` elements only (a buffer with room to
    /// spare: the GPU solver's past its particle count).
    pub fn read_first(&self, ctx: &GpuContext, len: usize) -> Result<Vec<T>, GpuError> {
        assert!(len <= self.len, "reading {len} elements of `{}` ({} long)", self.label, self.len);
        if len == 0 {
            return Ok(Vec::new());
        }
        let size = padded_size::<T>(len);
        let staging = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(&format!("{}.readback", self.label)),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut encoder = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("sph.readback") });
        encoder.copy_buffer_to_buffer(&self.buffer, 0, &staging, 0, size);
        let submission = ctx.queue.submit([encoder.finish()]);
        let (tx, rx) = mpsc::channel();
        staging.map_async(wgpu::MapMode::Read, .., move |result| {
            // The receiver outlives the poll below; a send can only fail after it returned.
            let _ = tx.send(result);
        });
        ctx.wait(Some(submission))?;
        let readback_error = |message: String| GpuError::Readback { label: self.label.clone(), message };
        match rx.recv_timeout(super::POLL_TIMEOUT) {
            Ok(Ok(())) => {}
            Ok(Err(e)) => return Err(readback_error(e.to_string())),
            Err(e) => return Err(readback_error(format!("the map callback never ran ({e})"))),
        }
        let out = {
            let view = staging.get_mapped_range(..).map_err(|e| readback_error(e.to_string()))?;
            // pod_collect_to_vec copies, so the mapped bytes need not be aligned for T.
            bytemuck::pod_collect_to_vec(&view[..len * std::mem::size_of::<T>()])
        };
        staging.unmap();
        Ok(out)
    }
}

/// A per-particle array a pass binds, seen through its label and length (any
/// [`GpuVec`]), for [`assert_per_particle`].
pub trait PerParticle {
    fn label(&self) -> &str;
    /// The values it holds.
    fn values(&self) -> usize;
}

impl<T: Pod> PerParticle for GpuVec<T> {
    fn label(&self) -> &str {
        &self.label
    }
    fn values(&self) -> usize {
        self.len
    }
}

/// Panics, naming `pass` and the array, unless each of `arrays` holds `n` values: every
/// pass's per-particle bindings are one value per particle.
pub fn assert_per_particle(pass: &str, n: usize, arrays: &[&dyn PerParticle]) {
    for a in arrays {
        assert_eq!(a.values(), n, "{pass}: `{}` holds {} values for {n} particles", a.label(), a.values());
    }
}

/// A uniform buffer holding one `T` (e.g. [`super::GpuSimParams`]).
#[derive(Debug)]
pub struct Uniform<T: Pod> {
    buffer: wgpu::Buffer,
    _value: PhantomData<T>,
}

impl<T: Pod> Uniform<T> {
    pub fn new(ctx: &GpuContext, label: &str, value: &T) -> Self {
        let buffer = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: padded_size::<T>(1),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let u = Self { buffer, _value: PhantomData };
        u.write(ctx, value);
        u
    }

    /// Replaces the value (queued: it lands before the next submission).
    pub fn write(&self, ctx: &GpuContext, value: &T) {
        let mut bytes = bytemuck::bytes_of(value).to_vec();
        bytes.resize(padded_size::<T>(1) as usize, 0);
        ctx.queue.write_buffer(&self.buffer, 0, &bytes);
    }

    pub fn buffer(&self) -> &wgpu::Buffer {
        &self.buffer
    }

    pub fn binding(&self) -> wgpu::BindingResource<'_> {
        self.buffer.as_entire_binding()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_are_padded_to_the_copy_alignment_and_never_zero() {
        assert_eq!(padded_size::<u32>(0), 4);
        assert_eq!(padded_size::<[f32; 2]>(0), 8);
        assert_eq!(padded_size::<u32>(3), 12);
        assert_eq!(padded_size::<u16>(3), 8);
        assert_eq!(padded_size::<[f32; 2]>(5), 40);
    }

    struct Array(&'static str, usize);

    impl PerParticle for Array {
        fn label(&self) -> &str {
            self.0
        }
        fn values(&self) -> usize {
            self.1
        }
    }

    #[test]
    fn arrays_of_the_particle_count_pass() {
        assert_per_particle("force pass", 4, &[&Array("acc", 4), &Array("xsph", 4)]);
    }

    #[test]
    #[should_panic(expected = "force pass: `xsph` holds 3 values for 4 particles")]
    fn a_short_array_is_named_with_its_pass() {
        assert_per_particle("force pass", 4, &[&Array("acc", 4), &Array("xsph", 3)]);
    }
}
