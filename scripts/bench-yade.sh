#!/usr/bin/env bash
# vspec's cured material against Yade's CPM model, interleaved, one thread each
# (BENCHMARKS.md, "The cured material against Yade CPM").
#
#     scripts/bench-yade.sh [PAIRS]           # default 3 pairs
#
# Environment: OUT (the JSON lines, default bench-yade.jsonl in the repository), WORK (a copy
# of the shared bench folder and vspec's store, default /tmp/vspec-bench-yade), SHARED (default
# ../shared/bench beside the repository), VSPEC (default target/release/vspec, built if absent),
# FORMWORK and FILL (vspec's specimen, default cylinder:100 filled for cylinder:100x220: a B16
# cylinder, cut 2 mm, about 20,500 spheres), SEED (its draw, default 1), CASE (tension),
# YADE_STEPS (Yade's steps, default 14000: past its peak at this size).
#
# Both codes run uniaxial tension on one thread. vspec: `vspec bench cured` on its stored
# specimen (made by the first run, whose pack and cure are not part of any figure), C30/37, the
# calibration's tension case to 90 % past the peak. Yade: the shared yade_cpm_uniax.py (CPM,
# randomDensePack in a 50 x 100 mm cylinder) with its sphere radius chosen for vspec's sphere
# count (1,299 spheres at 2.5 mm), STEPS steps. Each pair runs both back to back, alternating
# which goes first. Every run appends one JSON line to OUT: {session, date_utc, machine, commit,
# pair, code, spheres, bonds, steps, loop_s, particle_steps_per_s, bond_steps_per_s,
# peak_stress_mpa, strain_at_peak}; then one summary line: each code's medians and the ratios of
# the medians of particle-steps/s and of bond-steps/s (vspec / Yade: above 1, vspec is faster).
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
PAIRS=${1:-${PAIRS:-3}}
SHARED=${SHARED:-$repo/../shared/bench}
WORK=${WORK:-/tmp/vspec-bench-yade}
OUT=${OUT:-$repo/bench-yade.jsonl}
VSPEC=${VSPEC:-$repo/target/release/vspec}
FORMWORK=${FORMWORK:-cylinder:100}
FILL=${FILL:-cylinder:100x220}
CASE=${CASE:-tension}
YADE_STEPS=${YADE_STEPS:-14000}
SEED=${SEED:-1}

command -v yade >/dev/null || { echo "bench-yade: Yade is not installed (apt-get install yade)" >&2; exit 2; }
[ -d "$SHARED" ] || { echo "bench-yade: no shared bench folder at $SHARED (set SHARED)" >&2; exit 2; }
if [ ! -x "$VSPEC" ]; then (cd "$repo" && cargo build --release --quiet); fi

session=$(date -u +%Y%m%dT%H%M%SZ)
machine=$(awk -F': ' '/model name/ { print $2; exit }' /proc/cpuinfo)
machine="$machine, $(nproc) vCPUs, $(awk '/MemTotal/ { printf "%.0f GiB", $2 / 1048576 }' /proc/meminfo)"
commit=$(cd "$repo" && git rev-parse --short HEAD 2>/dev/null || echo unknown)
mkdir -p "$WORK"
if [ ! -d "$WORK/bench" ]; then
    cp -r "$SHARED" "$WORK/bench"
    chmod -R u+w "$WORK/bench"
fi

vspec_run() {
    "$VSPEC" --store "$WORK/store" bench cured --formwork "$FORMWORK" --fill "$FILL" --case "$CASE" \
        --seed "$SEED" --threads 1 --json 2>>"$WORK/vspec.log"
}

# The specimen first (stored; its pack and cure are timed in its own line, not compared).
echo "bench-yade: making (or finding) vspec's specimen $FORMWORK for $FILL …" >&2
first=$(vspec_run)
spheres=$(python3 -c 'import json, sys; print(json.loads(sys.argv[1])["spheres"])' "$first")
radius=$(python3 -c 'import sys; print("%.6e" % (2.5e-3 * (1299 / int(sys.argv[1])) ** (1 / 3)))' "$spheres")
echo "bench-yade: vspec's specimen has $spheres spheres; Yade's radius $radius m" >&2

row() {
    python3 - "$@" <<'EOF'
import json, sys
code, line, session, date, machine, commit, pair = sys.argv[1:8]
r = json.loads(line)
if code == "vspec":
    out = {"spheres": r["spheres"], "bonds": r["bonds"], "steps": r["load_steps"], "loop_s": r["load_s"],
           "particle_steps_per_s": r["particle_steps_per_s"], "bond_steps_per_s": r["bond_steps_per_s"],
           "peak_stress_mpa": r["peak_stress_mpa"], "strain_at_peak": r["strain_at_peak"], "case": r["case"],
           "specimen": r["cure"]["id"], "ended_by": r["ended_by"]}
else:
    out = {"spheres": r["N"], "bonds": r["initial_links"], "steps": r["steps"], "loop_s": r["loop_s"],
           "particle_steps_per_s": r["particle_steps_per_s"],
           "bond_steps_per_s": r["initial_links"] * r["steps"] / r["loop_s"],
           "peak_stress_mpa": r["peak_stress_MPa"], "strain_at_peak": r["strain_at_peak"], "case": "tension",
           "prep_s": r["prep_s"], "final_strain": r["final_strain"], "final_stress_mpa": r["final_stress_MPa"]}
head = {"session": session, "date_utc": date, "machine": machine, "commit": commit, "pair": int(pair), "code": code}
head.update(out)
print(json.dumps(head))
EOF
}

for pair in $(seq 1 "$PAIRS"); do
    if [ $((pair % 2)) -eq 1 ]; then order="yade vspec"; else order="vspec yade"; fi
    for code in $order; do
        echo "bench-yade: pair $pair/$PAIRS: $code …" >&2
        if [ "$code" = yade ]; then
            line=$(cd "$WORK/bench" && RADIUS=$radius STEPS=$YADE_STEPS OUT="$WORK/cpm_curve.txt" \
                yade -j1 -n -x yade_cpm_uniax.py 2>>"$WORK/yade.log" | grep '^RESULT ' | tail -1 | cut -c8-)
        else
            line=$(vspec_run)
        fi
        row "$code" "$line" "$session" "$(date -u +%Y-%m-%dT%H:%M:%SZ)" "$machine" "$commit" "$pair" | tee -a "$OUT"
    done
done

python3 - "$OUT" "$session" <<'EOF' | tee -a "$OUT"
import json, statistics, sys
rows = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
rows = [r for r in rows if r.get("session") == sys.argv[2] and "code" in r]
med = {c: {k: statistics.median(r[k] for r in rows if r["code"] == c)
           for k in ("loop_s", "particle_steps_per_s", "bond_steps_per_s", "peak_stress_mpa", "strain_at_peak",
                     "spheres", "bonds", "steps")} for c in ("vspec", "yade")}
print(json.dumps({"session": sys.argv[2], "summary": "cured", "pairs": sum(r["code"] == "vspec" for r in rows),
                  "medians": med,
                  "ratio_particle_steps": round(med["vspec"]["particle_steps_per_s"] / med["yade"]["particle_steps_per_s"], 2),
                  "ratio_bond_steps": round(med["vspec"]["bond_steps_per_s"] / med["yade"]["bond_steps_per_s"], 2)}))
EOF
