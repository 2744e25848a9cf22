//! A CPU step allocates nothing once its buffers are sized: every
//! per-particle array, the backup a failed step restores and the passes' scratch are
//! kept in the `Solver` and reused. A counting global allocator (this test binary's
//! own) counts the allocations made on any thread while a solver steps, for each
//! integrator and wall model: none of `LARGE` bytes or more is allowed, and at most one
//! in ten steps of any size (the thread pool's: its job queue takes a block of slots
//! now and then).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use sphlab::scene;
use sphlab::sim::Solver;

/// Below every per-particle array of the scenes here (2000 particles or more: 8 KB
/// for an array of f32), above the thread pool's bookkeeping.
const LARGE: usize = 4096;

struct Counting;

static COUNTING: AtomicBool = AtomicBool::new(false);
static LARGE_ALLOCS: AtomicUsize = AtomicUsize::new(0);
static ALL_ALLOCS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: defers to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count(layout.size());
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count(layout.size());
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count(new_size);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

fn count(size: usize) {
    if COUNTING.load(Ordering::Relaxed) {
        ALL_ALLOCS.fetch_add(1, Ordering::Relaxed);
        if size >= LARGE {
            LARGE_ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// (scene, overrides): dynamic walls (the dam break's default), repulsive walls, no
/// walls, mDBC, summation density; each with both integrators.
const SCENES: &[(&str, &[&str])] = &[
    ("dam-break", &["dx=0.5"]),
    ("dam-break", &["dx=0.5", "boundary.model=lennard-jones", "density.diffusion=0.0"]),
    ("drop", &[]),
    ("hydrostatic", &["dx=0.05", "boundary.model=mdbc"]),
    ("hydrostatic", &["dx=0.05", "density.mode=summation", "density.diffusion=0.0"]),
];

#[test]
fn steps_allocate_nothing_once_sized() {
    let mut failures = Vec::new();
    for &(name, sets) in SCENES {
        for integrator in ["symplectic-euler", "leapfrog"] {
            let mut sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
            sets.push(format!("time.integrator={integrator}"));
            let scene = scene::load(name, &sets).unwrap_or_else(|e| panic!("{name} {sets:?}: {e}"));
            let mut solver = Solver::new(&scene).unwrap();
            assert!(solver.num_fluid() * 4 >= LARGE, "{name}: too few particles for the threshold");
            // The first steps size the buffers (the backup, the gather's scratch, the
            // drift's positions change places from step to step).
            for _ in 0..4 {
                solver.step(None).unwrap();
            }
            LARGE_ALLOCS.store(0, Ordering::Relaxed);
            ALL_ALLOCS.store(0, Ordering::Relaxed);
            COUNTING.store(true, Ordering::Relaxed);
            let steps = 30;
            for _ in 0..steps {
                solver.step(None).unwrap();
            }
            COUNTING.store(false, Ordering::Relaxed);
            let (large, all) = (LARGE_ALLOCS.load(Ordering::Relaxed), ALL_ALLOCS.load(Ordering::Relaxed));
            println!("{name} {sets:?}: {all} allocations in {steps} steps, {large} of {LARGE} bytes or more");
            if large > 0 || all > steps / 10 {
                failures.push(format!("{name} {sets:?}: {all} allocations in {steps} steps, {large} of {LARGE} bytes or more"));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
