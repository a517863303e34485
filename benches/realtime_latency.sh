#!/usr/bin/env bash
# Real-time pacing of the embedded default scene (right rat array, 20 kHz physics, 1 kHz
# publish): runs `whisker-emu run` for DURATION seconds (default 60) and prints its summary
# line — publication lateness p50/p99/max and overruns — plus wall time and peak memory; then
# the start-up time to the first published frame (a 1 ms run: config, mode tables, threads).
# Usage: bash benches/realtime_latency.sh [DURATION]
set -euo pipefail
cd "$(dirname "$0")/.."
duration="${1:-60}"
cargo build --release --locked -q
bin=target/release/whisker-emu
echo "== realtime, default scene, ${duration} s"
/usr/bin/time -f "wall %e s, peak RSS %M KB" "$bin" run --duration "$duration" 2>&1 | grep -E "^(done|stopped)|wall"
echo "== start-up to first frame (5 runs of a 1 ms scenario)"
for _ in 1 2 3 4 5; do
    /usr/bin/time -f "%e s" "$bin" run --duration 0.001 2>&1 | tail -1
done
