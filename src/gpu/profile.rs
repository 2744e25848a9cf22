//! Per-pass GPU timings (`GpuSolver::profile`, `sphlab bench`): while a recording is
//! active on this thread, every labelled pass the solver records (`Recorder::pass`) is
//! a compute pass of its own, begun through [`compute_pass`], which writes a timestamp
//! at its start and end into the recording's query set
//! (`wgpu::Features::TIMESTAMP_QUERY`). With no recording active (the normal step
//! path) the labelled passes share compute passes and no timestamps are written.

use std::cell::{Cell, RefCell};
use std::collections::HashMap;
use std::hash::{Hash, Hasher};

/// What a recording encoded, counted (`GpuSolver::recorded_per_step`, `sphlab bench`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct RecordedCounts {
    /// Compute passes begun.
    pub compute_passes: u32,
    /// Dispatches recorded in them.
    pub dispatches: u32,
    /// The bytes of the buffers bound to each dispatch (its bind group's storage and
    /// uniform buffers, whole or the bound range), summed over the dispatches: what
    /// they may read and write, an upper bound on the memory traffic.
    pub bytes_bound: u64,
}

fn identity(group: &wgpu::BindGroup) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    group.hash(&mut h);
    h.finish()
}

/// Notes the bytes `group`, made of `entries`, binds (every bind group goes through
/// here, most through `GpuContext::bind_group`).
pub(crate) fn register(group: &wgpu::BindGroup, entries: &[wgpu::BindGroupEntry<'_>]) {
    let bytes = entries
        .iter()
        .map(|e| match &e.resource {
            wgpu::BindingResource::Buffer(b) => b.size.map_or(b.buffer.size() - b.offset, |s| s.get()),
            _ => 0,
        })
        .sum();
    BOUND_BYTES.with_borrow_mut(|r| r.insert(identity(group), bytes));
}

/// Binds group 0 of a compute pass, noting its bytes while [`count`] runs (every
/// solver pass binds through here, so [`RecordedCounts::bytes_bound`] sees each).
pub trait BindCounted {
    fn bind_counted(&mut self, group: &wgpu::BindGroup);
}

impl BindCounted for wgpu::ComputePass<'_> {
    fn bind_counted(&mut self, group: &wgpu::BindGroup) {
        if COUNTING.get().is_some() {
            let bytes = BOUND_BYTES.with_borrow(|r| r.get(&identity(group)).copied().unwrap_or(0));
            BOUND.set(bytes);
        }
        self.set_bind_group(0, group, &[]);
    }
}

/// The passes of one recording: the query set, its size, and the label of each pass
/// in the order begun (pass k wrote queries 2k and 2k + 1).
#[derive(Debug)]
pub(crate) struct Recording {
    query_set: wgpu::QuerySet,
    capacity: u32,
    labels: Vec<String>,
}

thread_local! {
    static ACTIVE: RefCell<Option<Recording>> = const { RefCell::new(None) };
    static COUNTING: Cell<Option<RecordedCounts>> = const { Cell::new(None) };
    /// The bytes of the group bound last (while counting).
    static BOUND: Cell<u64> = const { Cell::new(0) };
    /// The bytes each bind group made on this thread binds ([`register`]), by the
    /// group's identity (a group freed and its identity reused is registered again when
    /// made). Per thread: identities of different instances (tests side by side, each
    /// with its own device) may coincide, and a solver is made and recorded on one
    /// thread.
    static BOUND_BYTES: RefCell<HashMap<u64, u64>> = RefCell::new(HashMap::new());
}

/// Runs `record` counting the compute passes and dispatches it begins on this thread
/// (every pass goes through [`compute_pass`], every dispatch through [`dispatch`]).
pub(crate) fn count<R>(record: impl FnOnce() -> R) -> (R, RecordedCounts) {
    COUNTING.set(Some(RecordedCounts::default()));
    let r = record();
    (r, COUNTING.take().unwrap_or_default())
}

/// Records a dispatch of `x` x `y` x `z` workgroups (counted while [`count`] runs).
pub fn dispatch(pass: &mut wgpu::ComputePass<'_>, x: u32, y: u32, z: u32) {
    if let Some(mut c) = COUNTING.get() {
        c.dispatches += 1;
        c.bytes_bound += BOUND.get();
        COUNTING.set(Some(c));
    }
    pass.dispatch_workgroups(x, y, z);
}

/// Starts timing the passes begun on this thread into `query_set` (of `capacity`
/// timestamp queries; passes beyond capacity / 2 go untimed).
pub(crate) fn start(query_set: &wgpu::QuerySet, capacity: u32) {
    ACTIVE.with_borrow_mut(|a| *a = Some(Recording { query_set: query_set.clone(), capacity, labels: Vec::new() }));
}

/// Stops timing; the labels of the passes timed, in order.
pub(crate) fn stop() -> Vec<String> {
    ACTIVE.with_borrow_mut(|a| a.take().map_or_else(Vec::new, |r| r.labels))
}

/// Whether a recording is active on this thread: the solver's labelled passes are then
/// compute passes of their own (`Recorder::pass`).
pub(crate) fn timing() -> bool {
    ACTIVE.with_borrow(Option::is_some)
}

/// Begins the compute pass `label` on `encoder`, timed when a recording is active.
pub fn compute_pass<'e>(encoder: &'e mut wgpu::CommandEncoder, label: &str) -> wgpu::ComputePass<'e> {
    if let Some(mut c) = COUNTING.get() {
        c.compute_passes += 1;
        COUNTING.set(Some(c));
    }
    ACTIVE.with_borrow_mut(|active| {
        let timed = active.as_mut().and_then(|r| {
            let first = 2 * r.labels.len() as u32;
            (first + 2 <= r.capacity).then(|| {
                r.labels.push(label.to_string());
                (&r.query_set, first)
            })
        });
        let timestamp_writes = timed.map(|(query_set, first)| wgpu::ComputePassTimestampWrites {
            query_set,
            beginning_of_pass_write_index: Some(first),
            end_of_pass_write_index: Some(first + 1),
        });
        encoder.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some(label), timestamp_writes })
    })
}

/// Seconds of each pass from the resolved timestamps `ticks` (two per pass, in the
/// order of `labels`) at `period_ns` nanoseconds per tick, added into `totals` by label
/// (first-seen order kept; passes sharing a label are summed).
pub(crate) fn accumulate(totals: &mut Vec<(String, f64)>, labels: &[String], ticks: &[u64], period_ns: f64) {
    for (k, label) in labels.iter().enumerate() {
        let (begin, end) = (ticks[2 * k], ticks[2 * k + 1]);
        let secs = end.saturating_sub(begin) as f64 * period_ns * 1e-9;
        match totals.iter_mut().find(|(l, _)| l == label) {
            Some((_, t)) => *t += secs,
            None => totals.push((label.clone(), secs)),
        }
    }
}
