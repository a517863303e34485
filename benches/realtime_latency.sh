#!/usr/bin/env bash
# Real-time pacing of the embedded default scene (right rat array, 20 kHz physics, 1 kHz
# publish): runs `whisker-emu run` for DURATION seconds (default 60) and prints its summary
# line — publication lateness p50/p99/max and overruns — plus wall time and peak memory, first
# with the default wait for deadlines (sleep, then spin), then spinning all the way
# (simulation.realtime_wait = "spin"); then the same two for the array whisking in air (the
# default scene without its obstacles: a batch computes in ~15 µs of its 1000, so its lateness
# is the machine's, not the physics'); with each, the CPU time the hypervisor stole from this
# machine during the run (/proc/stat); then the start-up time to the first published frame (a
# 1 ms run: config, mode tables, threads).
# Usage: bash benches/realtime_latency.sh [DURATION]
set -euo pipefail
cd "$(dirname "$0")/.."
duration="${1:-60}"
cargo build --release --locked -q
bin=target/release/whisker-emu
air="$(mktemp --suffix=.toml)"
trap 'rm -f "$air"' EXIT
awk '/^\[\[obstacles\]\]/ { skip = 1; next } /^\[/ { skip = 0 } !skip' config/default.toml >"$air"

# Jiffies stolen by the hypervisor so far (the 8th field of the cpu line), if readable.
steal() { awk '/^cpu / { print $9 }' /proc/stat 2>/dev/null || echo 0; }

run() {
    local label="$1"
    shift
    echo "== realtime, ${label}, ${duration} s"
    local s0 s1 hz
    s0="$(steal)"
    /usr/bin/time -f "wall %e s, peak RSS %M KB" "$bin" run "$@" --duration "$duration" 2>&1 |
        grep -E "^(done|stopped)|wall"
    s1="$(steal)"
    hz="$(getconf CLK_TCK)"
    awk -v a="$s0" -v b="$s1" -v hz="$hz" -v d="$duration" \
        'BEGIN { printf "stolen by the hypervisor: %.2f s of CPU in %s s\n", (b - a) / hz, d }'
}

spin=(--set 'simulation.realtime_wait="spin"')
run "default scene"
run "default scene, spinning" "${spin[@]}"
run "the same array in air (the machine's noise floor)" "$air"
run "the same array in air, spinning" "$air" "${spin[@]}"
echo "== start-up to first frame (5 runs of a 1 ms scenario)"
for _ in 1 2 3 4 5; do
    /usr/bin/time -f "%e s" "$bin" run --duration 0.001 2>&1 | tail -1
done
