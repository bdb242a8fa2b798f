#!/usr/bin/env bash
# Cost per particle-step against N on the size-ratio-8 workload, one thread (BENCHMARKS.md,
# "Cost per particle-step against N").
#
#     scripts/bench-scaling.sh [ROUNDS]        # default 7 rounds; about 5 minutes here
#
# Environment: SIZES (default "10000 100000 1000000"), STEPS (default 300), OUT (the JSON lines,
# default bench-scaling.jsonl in the repository), VSPEC (default target/release/vspec, built if
# absent).
#
# Each round runs `vspec bench pour --n N --d-max-mm 16 --box-mm 100*sqrt(N/20000) --steps STEPS
# --threads 1` once for every N (the generated size-ratio-8 distribution in a box whose area
# grows with N, so that every N has the same column height), from the loose state: STEPS steps
# of free fall. ns per particle-step = loop time / (N * STEPS). Every run appends one JSON line
# to OUT: {session, date_utc, machine, commit, round, n, steps, loop_s, ns_per_particle_step,
# kib_per_particle, peak_rss_mib, state_sha256}. Then one summary line: the median ns per
# particle-step of each N, the ratio of the largest N's median to the smallest's, and the largest
# N's peak memory. The 10,000-particle runs take 0.1 s and scatter by half from run to run here:
# only the median of several rounds says something.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
ROUNDS=${1:-${ROUNDS:-7}}
SIZES=${SIZES:-"10000 100000 1000000"}
STEPS=${STEPS:-300}
OUT=${OUT:-$repo/bench-scaling.jsonl}
VSPEC=${VSPEC:-$repo/target/release/vspec}

if [ ! -x "$VSPEC" ]; then (cd "$repo" && cargo build --release --quiet); fi

session=$(date -u +%Y%m%dT%H%M%SZ)
machine=$(awk -F': ' '/model name/ { print $2; exit }' /proc/cpuinfo)
machine="$machine, $(nproc) vCPUs, $(awk '/MemTotal/ { printf "%.0f GiB", $2 / 1048576 }' /proc/meminfo)"
commit=$(git -C "$repo" rev-parse --short HEAD 2>/dev/null || echo unknown)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

for round in $(seq 1 "$ROUNDS"); do
  for n in $SIZES; do
    box=$(python3 -c "print(100 * ($n / 20000) ** 0.5)")
    "$VSPEC" bench pour --n "$n" --d-max-mm 16 --box-mm "$box" --steps "$STEPS" --threads 1 --json \
      >"$tmp/run.json" 2>"$tmp/run.err" || { cat "$tmp/run.err" >&2; exit 1; }
    python3 - "$tmp/run.json" "$session" "$machine" "$commit" "$round" >>"$OUT" <<'EOF'
import json, sys, datetime
d = json.load(open(sys.argv[1]))
print(json.dumps({
    "session": sys.argv[2], "date_utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
    "machine": sys.argv[3], "commit": sys.argv[4], "round": int(sys.argv[5]),
    "n": d["n"], "steps": d["steps"], "loop_s": d["loop_s"],
    "ns_per_particle_step": d["loop_s"] / (d["n"] * d["steps"]) * 1e9,
    "kib_per_particle": d["kib_per_particle"], "peak_rss_mib": d["peak_rss_mib"],
    "state_sha256": d["state_sha256"],
}))
EOF
    tail -n 1 "$OUT"
  done
done

python3 - "$OUT" "$session" <<'EOF' | tee -a "$OUT"
import json, statistics, sys
runs = [r for r in map(json.loads, open(sys.argv[1])) if r.get("session") == sys.argv[2] and "n" in r]
sizes = sorted({r["n"] for r in runs})
med = {n: statistics.median(r["ns_per_particle_step"] for r in runs if r["n"] == n) for n in sizes}
big = [r for r in runs if r["n"] == sizes[-1]]
print(json.dumps({
    "session": sys.argv[2], "summary": "cost per particle-step against N",
    "median_ns_per_particle_step": {str(n): round(med[n], 2) for n in sizes},
    "ratio_largest_to_smallest": round(med[sizes[-1]] / med[sizes[0]], 3),
    "largest_n": sizes[-1],
    "largest_peak_rss_mib": max(r["peak_rss_mib"] for r in big),
    "largest_kib_per_particle": max(r["kib_per_particle"] for r in big),
    "rounds": len(big),
}))
EOF
