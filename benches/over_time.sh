#!/usr/bin/env bash
# The engine's criterion figures repeated through a stretch of time, on this shared machine
# whose speed changes from one stretch of minutes to the next: every GAP seconds one round of
# `cargo bench --bench engine` measurements (each its middle estimate), printed with the time;
# at the end each benchmark's median, range and, for the wall on two threads, how many rounds
# met the 10× target (≤ 100 µs per simulated ms). The one-thread wall figure of the same round
# shows the host's speed at that moment (the physics are the same).
#
#   bash benches/over_time.sh ROUNDS GAP_S [FILTER...]
#       FILTER: criterion benchmark names (default: wall/2_threads air/2_threads wall/1_threads).
#       Do not build or run anything else meanwhile: it would be measured with it.
set -euo pipefail
cd "$(dirname "$0")/.."
rounds="${1:?rounds}"
gap="${2:?seconds between rounds}"
shift 2
filters=("$@")
((${#filters[@]})) || filters=(wall/2_threads air/2_threads wall/1_threads)
exe="$(cargo bench --bench engine --no-run --locked 2>&1 | sed -n 's/.*Executable .*(\(.*\))$/\1/p' | tail -1)"
[[ -x "$exe" ]] || {
    echo "no bench executable found (cargo bench --bench engine --no-run)" >&2
    exit 1
}
log="$(mktemp)"
trap 'rm -f "$log"' EXIT
for i in $(seq 1 "$rounds"); do
    for f in "${filters[@]}"; do
        m="$({ "$exe" --bench --quiet --discard-baseline "$f" 2>/dev/null || true; } |
            grep -m1 'time:' | sed 's/.*\[\([^]]*\)\].*/\1/' |
            awk '{ k = ($4 == "ns") ? 0.001 : ($4 == "ms") ? 1000 : 1; print $3 * k }')"
        [[ -n "$m" ]] || {
            echo "$f: no figure (is it a benchmark of benches/engine.rs?)" >&2
            exit 1
        }
        echo "$(date +%H:%M:%S) $f $m µs" | tee -a "$log"
    done
    ((i == rounds)) || sleep "$gap"
done
python3 - "$log" <<'PY'
import collections, statistics, sys
runs = collections.defaultdict(list)
for line in open(sys.argv[1]):
    _, name, value, _ = line.split()
    runs[name].append(float(value))
for name, v in runs.items():
    print(f"{name}: {len(v)} rounds, median {statistics.median(v):.1f} µs, {min(v):.1f}–{max(v):.1f}")
if "wall/2_threads" in runs:
    v = runs["wall/2_threads"]
    print(f"wall/2_threads ≤ 100 µs (10× real time): {sum(x <= 100 for x in v)} of {len(v)}")
PY
