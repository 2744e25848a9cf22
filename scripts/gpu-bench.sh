#!/usr/bin/env bash
# One call on a machine with a real GPU (issue 11 item 8): build, run the GPU tests on
# it, benchmark the GPU solver at 10 k to 4 M particles with per-pass timings and the
# counted dispatches, and draw a headless frame. Everything it measures lands in
# ${OUT:-gpu-bench-out}/ (bench.json, bench.txt, tests.txt, render.png, device.txt).
#
#   scripts/gpu-bench.sh            # or OUT=/some/dir scripts/gpu-bench.sh
#
# The GPU tests prefer a CPU adapter where one exists (so CI results do not depend on
# the machine); SPHLAB_TEST_ADAPTER=gpu makes them take the real one here.
set -uo pipefail
cd "$(dirname "$0")/.."
out="${OUT:-gpu-bench-out}"
mkdir -p "$out"
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"
export SPHLAB_REQUIRE_GPU=1 SPHLAB_TEST_ADAPTER=gpu

{ nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv 2>/dev/null || echo "no nvidia-smi"; nproc; } > "$out/device.txt"

echo "== build" >&2
cargo build --release --bins --tests 2>&1 | tail -3 >&2 || { echo "build failed" >&2; exit 1; }

echo "== GPU tests" >&2
status=0
for t in gpu_bin gpu_passes gpu_step gpu_solver gpu_run stepper; do
    timeout 600 cargo test --release --test "$t" 2>&1 | grep -E "^test |test result|panicked|GPU test on" >> "$out/tests.txt" || status=1
done
grep -E "test result" "$out/tests.txt" >&2

echo "== bench" >&2
timeout 900 ./target/release/sphlab bench dam-break --backend gpu,cpu --particles 10000,100000,1000000,4000000 \
    --seconds 3 --json "$out/bench.json" 2>&1 | tee "$out/bench.txt" >&2 || status=1

echo "== render" >&2
timeout 300 ./target/release/sphlab render dam-break --end 1.5 --out "$out/render.png" --size 1280x720 2>&1 | tee -a "$out/bench.txt" >&2 || status=1
exit $status
