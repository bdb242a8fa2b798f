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
# cylinder, cut 2 mm, about 20,500 spheres), SEED (its draw, default 1), CASE (default
# WORK/tension.toml, which the script writes: the calibration's tension to 90 % past the peak),
# YADE_STEPS (Yade's steps, default 12000: its stress still rises at 8000 at this size).
#
# Both codes run uniaxial tension on one thread. vspec: `vspec bench cured` on its stored specimen
# (made by the first run, whose pack and cure are not part of any figure), C30/37, the
# calibration's tension case (lubricated grips, 150 transits per bond strain), ended at 90 % past
# the peak. Yade: the shared yade_cpm_uniax.py (CPM, randomDensePack in a 50 x 100 mm cylinder,
# kept in a memo database so that every run has the same spheres) with its sphere radius chosen
# for vspec's sphere count, YADE_STEPS steps. Each pair runs both back to back, alternating which
# goes first. Every run appends one JSON line to OUT: {session, date_utc, machine, commit, pair,
# code, spheres, bonds, steps, loop_s, particle_steps_per_s, bond_steps_per_s, peak_stress_mpa,
# strain_at_peak}; then one summary line: each code's medians and the ratios of the medians of
# particle-steps/s and of bond-steps/s (vspec / Yade: above 1, vspec is faster).
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
PAIRS=${1:-${PAIRS:-3}}
SHARED=${SHARED:-$repo/../shared/bench}
WORK=${WORK:-/tmp/vspec-bench-yade}
OUT=${OUT:-$repo/bench-yade.jsonl}
VSPEC=${VSPEC:-$repo/target/release/vspec}
FORMWORK=${FORMWORK:-cylinder:100}
FILL=${FILL:-cylinder:100x220}
CASE=${CASE:-$WORK/tension.toml}
YADE_STEPS=${YADE_STEPS:-12000}
SEED=${SEED:-1}

command -v yade >/dev/null || { echo "bench-yade: Yade is not installed (apt-get install yade)" >&2; exit 2; }
[ -d "$SHARED" ] || { echo "bench-yade: no shared bench folder at $SHARED (set SHARED)" >&2; exit 2; }
if [ ! -x "$VSPEC" ]; then (cd "$repo" && cargo build --release --quiet); fi

session=$(date -u +%Y%m%dT%H%M%SZ)
machine=$(awk -F': ' '/model name/ { print $2; exit }' /proc/cpuinfo)
machine="$machine, $(nproc) vCPUs, $(awk '/MemTotal/ { printf "%.0f GiB", $2 / 1048576 }' /proc/meminfo)"
commit=$(cd "$repo" && git rev-parse --short HEAD 2>/dev/null || echo unknown)
mkdir -p "$WORK"
# The calibration's tension, ended at 90 % of the peak past it (its default, 50 %, only
# lengthens the softening that Yade's fixed number of steps does not reach).
[ -f "$WORK/tension.toml" ] || printf 'kind = "tension"\ntransits_per_bond_strain = 150\nstop_fraction = 0.9\n' >"$WORK/tension.toml"
if [ ! -d "$WORK/bench" ]; then
    cp -r "$SHARED" "$WORK/bench"
    chmod -R u+w "$WORK/bench"
    # Yade keeps its packing in a memo database, as vspec keeps its specimen: every run loads
    # the same spheres, and randomDensePack's periodic compression (which now and then does not
    # converge for many minutes) runs once.
    sed -i "s|spheresInCell=1000, returnSpherePack=True)|spheresInCell=1000, memoizeDb=os.environ['MEMO_DB'], returnSpherePack=True)|" \
        "$WORK/bench/yade_cpm_uniax.py"
    grep -q "memoizeDb=os.environ" "$WORK/bench/yade_cpm_uniax.py"
fi

vspec_run() {
    "$VSPEC" --store "$WORK/store" bench cured --formwork "$FORMWORK" --fill "$FILL" --case "$CASE" \
        --seed "$SEED" --threads 1 --json "$@" 2>>"$WORK/vspec.log"
}

# The specimen first (stored; its pack and cure are not compared).
echo "bench-yade: making (or finding) vspec's specimen $FORMWORK for $FILL …" >&2
first=$(vspec_run --specimen-only)
spheres=$(python3 -c 'import json, sys; print(json.loads(sys.argv[1])["spheres"])' "$first")
# Yade's sphere count goes as 1/R³: 20,441 spheres at R = 1.05 mm in its cylinder.
radius=$(python3 -c 'import sys; print("%.6e" % (1.05e-3 * (20441 / int(sys.argv[1])) ** (1 / 3)))' "$spheres")
echo "bench-yade: vspec's specimen has $spheres spheres; Yade's radius $radius m" >&2

# One memo database per radius: the check below then runs the packing for a radius not seen yet
# (a database of another radius's packing would skip it, and the first timed run would pack).
memo="$WORK/yade-packings-R$radius.sqlite"

yade_run() {
    (cd "$WORK/bench" && MEMO_DB="$memo" RADIUS=$radius STEPS=$1 OUT="$WORK/cpm_curve.txt" \
        timeout "$2" yade -j1 -n -x yade_cpm_uniax.py 2>>"$WORK/yade.log" | grep '^RESULT ' | tail -1 | cut -c8-)
}

# Yade's packing first (memoized); a compression that hangs is tried again, at most 3 times.
if [ ! -s "$memo" ]; then
    for try in 1 2 3; do
        [ -n "$(yade_run 1000 900 || true)" ] && break
        echo "bench-yade: Yade's packing did not finish in 15 minutes (try $try)" >&2
        [ "$try" = 3 ] && exit 1
    done
fi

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
            line=$(yade_run "$YADE_STEPS" 7200)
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
