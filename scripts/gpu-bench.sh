#!/usr/bin/env bash
# One call on a machine with a real GPU: the GPU tests on that GPU,
# the GPU solver benchmarked at 10 k to 4 M particles with per-pass timings and the
# counted dispatches (the CPU solver beside it), and a headless frame. Everything it
# measures lands in ${OUT:-gpu-bench-out}/: device.txt, tests.txt, bench.json,
# bench.txt, lobovsky-gpu.json and lobovsky-cpu.json (the Lobovsky dam break's
# summary on each solver: does a real GPU's arithmetic move the wall-pressure
# errors?), render.png and log.txt (the whole output); eight files, the most a
# device call brings back.
#
# With .gpu-bundle/ (scripts/gpu-bundle.sh, made on a machine with Rust) it runs the
# programs built there and needs no toolchain: the device machines have none and no
# network. Without it, it makes the bundle first (scripts/gpu-bundle.sh, with cargo).
#
#   scripts/gpu-bundle.sh                                    # here
#   device run: command "scripts/gpu-bench.sh", carry [".gpu-bundle"], timeout_s 600
#
# Every phase is bounded so that the whole call ends inside BUDGET_S seconds (default
# 540, under the device's 600 s a command): a phase gets what is left, less what the
# later phases are promised. PARTICLES and BACKENDS override the bench's counts and
# backends (for a trial on a slow adapter).
#
# The GPU tests prefer a CPU adapter where one exists (so CI results do not depend on
# the machine); SPHLAB_TEST_ADAPTER=gpu makes them take the real one here.
set -uo pipefail
cd "$(dirname "$0")/.."
out="${OUT:-gpu-bench-out}"
mkdir -p "$out"
budget="${BUDGET_S:-540}"
particles="${PARTICLES:-10000,100000,1000000,4000000}"
backends="${BACKENDS:-gpu,cpu}"
exec > >(tee "$out/log.txt") 2>&1
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"
export SPHLAB_REQUIRE_GPU=1 SPHLAB_TEST_ADAPTER=gpu

# Seconds left for a phase that must leave $1 seconds to the phases after it (at least 5).
left() { local l=$((budget - SECONDS - ${1:-0})); echo $((l > 5 ? l : 5)); }

bundle=.gpu-bundle
if [ ! -d "$bundle/bin" ]; then
    echo "== no $bundle: making it (scripts/gpu-bundle.sh, needs cargo)"
    timeout "$(left 300)" scripts/gpu-bundle.sh || { echo "making the bundle failed"; exit 1; }
fi
echo "== unpack $bundle ($(head -1 "$bundle/manifest.txt" 2>/dev/null))"
built=$(sed -n 's/^commit \([0-9a-f]*\).*/\1/p' "$bundle/manifest.txt")
head_rev=$(git rev-parse HEAD 2>/dev/null || echo unknown)
if [ "$head_rev" != unknown ] && [ "$built" != "$head_rev" ]; then
    echo "warning: the bundle was built from $built, the tree is at $head_rev: run scripts/gpu-bundle.sh again"
fi
bin=$(mktemp -d)
for f in "$bundle"/bin/*.xz; do
    name=$(basename "$f" .xz)
    if command -v xz >/dev/null; then
        xz -dc "$f" > "$bin/$name"
    else
        python3 -c 'import lzma, shutil, sys; shutil.copyfileobj(lzma.open(sys.argv[1]), open(sys.argv[2], "wb"))' "$f" "$bin/$name"
    fi
    chmod +x "$bin/$name"
done
sphlab="$bin/sphlab"
tests=$(sed -n 's/^tests //p' "$bundle/manifest.txt")

# The Vulkan loader, where the image has none (the device's recipe: dpkg -x, ldconfig),
# and the NVIDIA driver's manifest where the loader does not find it on its own.
ldconfig=$(command -v ldconfig || echo /sbin/ldconfig)
if [ -x "$ldconfig" ] && ! "$ldconfig" -p | grep -q 'libvulkan\.so\.1'; then
    for f in "$bundle"/gl/*.deb; do [ -f "$f" ] && dpkg -x "$f" /; done
    "$ldconfig"
fi
nv_icd=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
if [ -z "${VK_DRIVER_FILES:-}" ] && [ -f "$nv_icd" ] && ! ls /usr/share/vulkan/icd.d/nvidia* /etc/vulkan/icd.d/nvidia* >/dev/null 2>&1; then
    export VK_DRIVER_FILES="$nv_icd"
fi
{
    nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv 2>/dev/null || echo "no nvidia-smi"
    echo "cpus $(nproc)"
    "$ldconfig" -p | grep 'libvulkan\.so\.1' || echo "no libvulkan.so.1"
    echo "VK_DRIVER_FILES=${VK_DRIVER_FILES:-}"
    [ -f "$bundle/manifest.txt" ] && cat "$bundle/manifest.txt"
} > "$out/device.txt"
cat "$out/device.txt"

status=0
echo "== GPU tests: $tests"
: > "$out/tests.txt"
for t in $tests; do
    # What is left, less the bench's and the render's share.
    timeout "$(left 200)" "$bin/$t" --show-output > "$out/test-$t.log" 2>&1
    code=$?
    grep -E "^test |test result|panicked|GPU test on" "$out/test-$t.log" >> "$out/tests.txt"
    grep -E "test result|GPU test on" "$out/test-$t.log" | sort -u
    if [ "$code" -ne 0 ]; then
        echo "tests/$t.rs failed (status $code; 124: out of time)"
        { echo "--- tests/$t.rs, the end of its output"; tail -60 "$out/test-$t.log"; } >> "$out/tests.txt"
        status=1
    fi
    rm "$out/test-$t.log"
done

echo "== bench ($backends at $particles)"
timeout "$(left 60)" "$sphlab" bench dam-break --backend "$backends" --particles "$particles" \
    --seconds 3 --json "$out/bench.json" 2>&1 | tee "$out/bench.txt" || status=1

echo "== accuracy: the Lobovsky dam break on each solver (summary.json: the probes' errors)"
for b in gpu cpu; do
    dir="$(mktemp -d)/lobovsky-$b"
    timeout "$(left 40)" "$sphlab" run dam-break-lobovsky --backend "$b" --out "$dir" --force > "$out/run-$b.txt" 2>&1
    code=$?
    echo "$b solver:"
    grep -E "P[134]_plateau_rel_err|stopped|error" "$out/run-$b.txt"
    if [ "$code" -eq 0 ] && [ -f "$dir/summary.json" ]; then cp "$dir/summary.json" "$out/lobovsky-$b.json"; else status=1; fi
    rm "$out/run-$b.txt"
done

echo "== render"
timeout "$(left 0)" "$sphlab" render dam-break --end 1.5 --out "$out/render.png" --size 1280x720 2>&1 || status=1
echo "== done in ${SECONDS} s, status $status"
exit $status
