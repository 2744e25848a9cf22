//! The one stepping interface (`sphlab::stepper`): either solver behind it steps a
//! scene the same way, a switch between them carries the state over, and `auto`
//! takes the faster by measurement.

use sphlab::gpu::gpu_for_tests;
use sphlab::scene;
use sphlab::sim::Solver;
use sphlab::stepper::{choose, Backend, SavedState, SolverKind, StepError, Stepper, CHOICE_BUDGET};
use std::time::Instant;

fn dam_break() -> Solver {
    Solver::new(&scene::load("dam-break", &["dx=1.0".to_string()]).expect("scene")).expect("solver")
}

#[test]
fn the_cpu_stepper_lands_on_the_target_time_and_restores_a_saved_state() {
    let mut s = Stepper::cpu(dam_break());
    let done = s.advance(Some(0.05), u64::MAX, None).expect("steps");
    assert_eq!(s.time_secs(), 0.05, "the last dt is clamped onto the target");
    assert!(done.steps > 1 && done.dt_min <= done.dt_max && done.dt_max > 0.0, "{done:?}");
    let saved = s.save().expect("save");
    s.advance(None, 10, None).expect("steps");
    assert_ne!(s.time_secs(), 0.05);
    s.restore(&saved).expect("restore");
    assert_eq!((s.time_secs(), s.steps()), (saved.time_secs, saved.steps));
    assert_eq!(SavedState::of(s.host()).pos, saved.pos);
    // The run goes on from it as it went on the first time.
    let mut again = Stepper::cpu(dam_break());
    again.restore(&saved).expect("restore");
    s.advance(None, 5, None).expect("steps");
    again.advance(None, 5, None).expect("steps");
    assert_eq!(SavedState::of(s.host()).pos, SavedState::of(again.host()).pos);
}

#[test]
fn a_failed_step_is_the_solvers_error_not_the_gpus() {
    let mut scene = scene::load("dam-break", &["dx=1.0".to_string()]).expect("scene");
    scene.time.mode = scene::TimeStepMode::Fixed;
    scene.time.dt = Some(0.5);
    let mut s = Stepper::cpu(Solver::new(&scene).expect("solver"));
    let err = s.advance(None, 1000, None).expect_err("dt = 0.5 s blows the dam break up");
    assert!(matches!(err, StepError::Sim(_)), "{err}");
    // Passed on as a run's error, a failed CPU step is itself, never labelled a GPU one.
    let run_error = sphlab::run::RunError::from(err.clone());
    assert_eq!(run_error.to_string(), err.to_string());
    assert!(!run_error.to_string().contains("GPU"), "{run_error}");
    assert_eq!(err.gpu_failure(), None);
    assert_eq!(StepError::NoAdapter.gpu_failure().as_deref(), Some(sphlab::stepper::NO_ADAPTER));
}

#[test]
fn an_explicit_cpu_choice_measures_nothing_and_says_so() {
    let (s, choice) = choose(dam_break(), Backend::Cpu, None).expect("choose");
    assert_eq!((s.kind(), choice.kind), (SolverKind::Cpu, SolverKind::Cpu));
    assert_eq!(choice.rates.cpu, None);
    let (s, choice) = choose(dam_break(), Backend::Auto, None).expect("choose");
    assert_eq!(s.kind(), SolverKind::Cpu);
    assert!(choice.reason.contains("no GPU"), "{}", choice.reason);
    assert!(matches!(choose(dam_break(), Backend::Gpu, None), Err(StepError::NoAdapter)));
}

#[test]
fn auto_times_both_within_its_budget_and_takes_the_faster() {
    let Some(ctx) = gpu_for_tests() else { return };
    let started = Instant::now();
    let (s, choice) = choose(dam_break(), Backend::Auto, Some(&ctx)).expect("choose");
    let took = started.elapsed();
    let (cpu, gpu) = (choice.rates.cpu.expect("cpu rate"), choice.rates.gpu.expect("gpu rate"));
    println!("{took:?}: {} (cpu {cpu:.3e}, gpu {gpu:.3e})", choice.reason);
    assert_eq!(s.kind(), choice.kind);
    assert_eq!(choice.kind, if gpu > cpu { SolverKind::Gpu } else { SolverKind::Cpu });
    assert_eq!((s.time_secs(), s.steps()), (0.0, 0), "the timing ran on copies: the run starts at t = 0");
    // The budget bounds the timed steps; the GPU's set-up (pipelines, twice when it
    // wins) comes on top, so allow it generously but not unboundedly.
    assert!(took < CHOICE_BUDGET * 10, "{took:?}");
}

#[test]
fn a_switch_either_way_carries_the_state_and_the_clock_over() {
    let Some(ctx) = gpu_for_tests() else { return };
    let mut s = Stepper::cpu(dam_break());
    s.advance(None, 20, None).expect("steps");
    for to in [SolverKind::Gpu, SolverKind::Cpu, SolverKind::Gpu, SolverKind::Cpu] {
        let before = s.save().expect("save");
        s.switch_to(to, Some(&ctx)).expect("switch");
        assert_eq!(s.kind(), to);
        assert_eq!((s.time_secs(), s.steps()), (before.time_secs, before.steps));
        let after = s.save().expect("save");
        let sorted = |v: &[glam::Vec2]| {
            let mut v: Vec<[f32; 2]> = v.iter().map(|p| p.to_array()).collect();
            v.sort_by(|a, b| a.partial_cmp(b).expect("finite"));
            v
        };
        assert_eq!(sorted(&before.pos), sorted(&after.pos), "to {to:?}");
        assert_eq!(before.wall_densities.is_some(), after.wall_densities.is_some());
        let t = s.time_secs();
        let done = s.advance(Some(t + 0.02), u64::MAX, None).expect("steps on");
        assert!(done.steps > 0 && (s.time_secs() - (t + 0.02)).abs() < 1e-9, "{to:?}: {}", s.time_secs());
    }
}

#[test]
fn a_gpu_rebuild_for_a_structural_change_keeps_the_clock() {
    let Some(ctx) = gpu_for_tests() else { return };
    let mut s = Stepper::gpu(&ctx, dam_break()).expect("gpu");
    s.advance(None, 10, None).expect("steps");
    let (t, steps) = (s.time_secs(), s.steps());
    let mut params = s.params().clone();
    params.xsph_eps = 0.0;
    s.set_params(params).expect("XSPH off rebuilds the GPU solver");
    assert_eq!(s.kind(), SolverKind::Gpu);
    assert_eq!((s.time_secs(), s.steps()), (t, steps));
    assert_eq!(s.params().xsph_eps, 0.0);
    s.advance(None, 3, None).expect("steps on");
    assert_eq!(s.steps(), steps + 3);
}
