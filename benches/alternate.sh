#!/usr/bin/env bash
# Two builds of the same benchmark, run alternately (A B, then B A, ...), so that both see the
# same minutes of this shared machine; prints each pair and the medians.
#
#   bash benches/alternate.sh criterion A B PAIRS FILTER
#       A, B: criterion bench executables of two commits (`cargo bench --bench engine --no-run`
#       prints the path; copy it away before building the other commit); FILTER e.g.
#       'wall/2_threads'. Each run is one criterion measurement; its middle estimate is used.
#   bash benches/alternate.sh array_scene A B PAIRS SCENE SECONDS THREADS
#       A, B: `array_scene` example executables (target/release/examples/array_scene).
#   bash benches/alternate.sh realtime A B PAIRS SECONDS [RUN ARGS...]
#       A, B: `whisker-emu` executables; each run is `whisker-emu run --duration SECONDS RUN
#       ARGS` (the embedded default scene unless a CONFIG is given); its p99 lateness [µs].
# Every figure is lower-is-better.
set -euo pipefail
mode="${1:?criterion | array_scene | realtime}"
a="${2:?binary A}"
b="${3:?binary B}"
pairs="${4:?pairs}"
shift 4
one() {
    case "$mode" in
    criterion)
        { "$1" --bench --quiet --discard-baseline "${@:2}" 2>/dev/null || true; } |
            grep -m1 'time:' | sed 's/.*\[\([^]]*\)\].*/\1/' | awk '{ print $3 }'
        ;;
    array_scene)
        { "$1" "${@:2}" 2>/dev/null || true; } | grep -m1 'µs per ms' |
            sed 's/.*: \([0-9.]*\) µs per ms.*/\1/'
        ;;
    realtime)
        { "$1" run --duration "$2" "${@:3}" 2>&1 || true; } | grep -m1 -E '^(done|stopped):' |
            sed -n 's/.*lateness p50 [0-9]* µs, p99 \([0-9]*\) µs.*/\1/p'
        ;;
    *)
        echo "unknown mode '$mode' (criterion | array_scene | realtime)" >&2
        exit 2
        ;;
    esac
}
ra=()
rb=()
for i in $(seq 1 "$pairs"); do
    if ((i % 2)); then
        x="$(one "$a" "$@")" || true
        y="$(one "$b" "$@")" || true
    else
        y="$(one "$b" "$@")" || true
        x="$(one "$a" "$@")" || true
    fi
    if [[ -z "$x" || -z "$y" ]]; then
        echo "pair $i: a run printed no figure (A='$x', B='$y'): check the binaries and arguments" >&2
        exit 1
    fi
    echo "$i $(date +%H:%M:%S) A=$x B=$y"
    ra+=("$x")
    rb+=("$y")
done
python3 - "${ra[*]}" "${rb[*]}" <<'PY'
import statistics, sys
a = [float(x) for x in sys.argv[1].split()]
b = [float(x) for x in sys.argv[2].split()]
lower = sum(y < x for x, y in zip(a, b))
print(f"A median {statistics.median(a):.1f} ({min(a):.1f}-{max(a):.1f}), "
      f"B median {statistics.median(b):.1f} ({min(b):.1f}-{max(b):.1f}), "
      f"B lower in {lower} of {len(a)}")
PY
