#!/usr/bin/env bash
# vspec against LIGGGHTS on the shared pour workloads, interleaved, one thread each
# (BENCHMARKS.md, "Against LIGGGHTS").
#
#     scripts/bench-peers.sh [PAIRS]          # default 3 pairs per workload
#
# Environment: WORKLOADS ("pour ratio8" by default), OUT (the JSON lines, default
# bench-peers.jsonl in the repository), WORK (copies of the shared bench folder, default
# /tmp/vspec-bench-peers), SHARED (default ../shared/bench beside the repository), VSPEC (default
# target/release/vspec, built if absent).
#
# Workloads (both from the shared folder's gen_particles.py, the same initial state for both codes):
#   pour    N = 10,000, 2-8 mm (size ratio 4), 20,000 steps: a settled bed
#   ratio8  N = 20,000, 2-16 mm (size ratio 8), 40,000 steps
#
# Each pair runs both codes back to back, alternating which goes first (LIGGGHTS first in odd
# pairs), so that the machine's drift falls on both. Every run appends one JSON line to OUT:
# {session, date_utc, machine, commit, workload, pair, code, n, steps, loop_s,
# particle_steps_per_s, z95_mm, phi_core, z_contacts_pp, max_rel_overlap, ...}; both codes' final
# states are analysed by the same postproc.py, from dumps at 17 significant digits (the copied
# LIGGGHTS deck gets a dump_modify format line: LAMMPS's default %g keeps 6 digits, too few for
# overlaps of tens of nanometres). Each run's split_s gives its loop's time so far every 5,000
# steps ({step: s}; LIGGGHTS's thermo CPU column, vspec's JSON split_s). Then one summary line per
# workload: each code's median loop time and the ratio of the medians (LIGGGHTS / vspec: above
# 1, vspec is faster), and stages_s: for each stage of 5,000 steps, each code's median time
# and their ratio (free fall first, the settled bed last).
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
PAIRS=${1:-${PAIRS:-3}}
WORKLOADS=${WORKLOADS:-"pour ratio8"}
SHARED=${SHARED:-$repo/../shared/bench}
WORK=${WORK:-/tmp/vspec-bench-peers}
OUT=${OUT:-$repo/bench-peers.jsonl}
VSPEC=${VSPEC:-$repo/target/release/vspec}

command -v liggghts >/dev/null || { echo "bench-peers: LIGGGHTS is not installed (apt-get install liggghts)" >&2; exit 2; }
[ -d "$SHARED" ] || { echo "bench-peers: no shared bench folder at $SHARED (set SHARED)" >&2; exit 2; }
if [ ! -x "$VSPEC" ]; then (cd "$repo" && cargo build --release --quiet); fi
python3 -c "import numpy, scipy" 2>/dev/null || python3 -m pip install --quiet --disable-pip-version-check numpy scipy

session=$(date -u +%Y%m%dT%H%M%SZ)
machine=$(awk -F': ' '/model name/ { print $2; exit }' /proc/cpuinfo)
machine="$machine, $(nproc) vCPUs, $(awk '/MemTotal/ { printf "%.0f GiB", $2 / 1048576 }' /proc/meminfo)"
commit=$(cd "$repo" && git rev-parse --short HEAD 2>/dev/null || echo unknown)

# The workload's (n, steps, largest diameter in m).
settings() {
    case "$1" in
        pour) echo "10000 20000 8.0e-3" ;;
        ratio8) echo "20000 40000 16.0e-3" ;;
        *) echo "bench-peers: unknown workload $1 (pour, ratio8)" >&2; exit 2 ;;
    esac
}

# A copy of the shared folder for the workload, with its initial state.
prepare() {
    local w=$1 n=$2 dmax=$3 dir=$WORK/$1
    if [ -f "$dir/data/init_$n.txt" ] && [ -f "$dir/data/init_$n.data" ]; then return; fi
    rm -rf "$dir"
    mkdir -p "$WORK"
    cp -r "$SHARED" "$dir"
    chmod -R u+w "$dir"
    sed -i "s/^DMIN, DMAX, Q = .*/DMIN, DMAX, Q = 2.0e-3, $dmax, 0.5/" "$dir/gen_particles.py"
    sed -i '/^dump  *d1 /a dump_modify d1 format "%d %.17g %.17g %.17g %.17g %.17g %.17g %.17g"' "$dir/in.liggghts_pour"
    grep -q "dump_modify d1 format" "$dir/in.liggghts_pour"
    (cd "$dir" && python3 gen_particles.py "$n" >&2)
}

# LIGGGHTS's row, with its loop's time so far at each of its thermo lines (every 5,000 steps)
# as split_s {step: s}.
run_liggghts() {
    local dir=$1 n=$2 steps=$3
    local row
    row=$(cd "$dir" && python3 bench.py liggghts "$n" 1 "$steps" | tail -1)
    python3 - "$row" "$dir/results/liggghts_N${n}_t1_s${steps}.log" <<'EOF'
import json, sys
row, split, col = json.loads(sys.argv[1]), {}, None
for line in open(sys.argv[2], errors="replace"):
    f = line.split()
    if f[:1] == ["Step"]:
        col = f.index("CPU") if "CPU" in f else None
    elif col is not None and len(f) > col and f[0].isdigit():
        if int(f[0]) > 0:
            split[f[0]] = float(f[col])
    else:
        col = None
row["split_s"] = split
print(json.dumps(row))
EOF
}

run_vspec() {
    local dir=$1 n=$2 steps=$3
    local final=$dir/results/vspec_N${n}_s${steps}.final
    mkdir -p "$dir/results"
    "$VSPEC" bench pour --init "$dir/data/init_$n.txt" --steps "$steps" --threads 1 --dump "$final" --json >"$dir/results/vspec.json"
    python3 - "$dir" "$final" <<'EOF'
import json, sys
sys.path.insert(0, sys.argv[1])
import postproc
v = json.load(open(sys.argv[1] + "/results/vspec.json"))
row = {"code": "vspec", "N": v["n"], "threads": v["threads"], "steps": v["steps"], "loop_s": round(v["loop_s"], 2),
       "particle_steps_per_s": round(v["particle_steps_per_s"]), "peak_rss_MiB": round(v["peak_rss_mib"], 1),
       "kib_per_particle": round(v["kib_per_particle"], 3), "state_sha256": v["state_sha256"],
       "split_s": {str(min(1000 * (k + 1), v["steps"])): round(t, 3) for k, t in enumerate(v["split_s"])
                   if (k + 1) % 5 == 0 or k + 1 == len(v["split_s"])}}
row.update(postproc.analyse(sys.argv[2], "yade", 0.1, 0.1, 2650.0))
print(json.dumps(row))
EOF
}

# Unknown workloads stop the script here (a failure inside $(…) below would not).
for w in $WORKLOADS; do settings "$w" >/dev/null; done

for w in $WORKLOADS; do
    read -r n steps dmax <<<"$(settings "$w")"
    prepare "$w" "$n" "$dmax"
    dir=$WORK/$w
    for pair in $(seq 1 "$PAIRS"); do
        if [ $((pair % 2)) -eq 1 ]; then order="liggghts vspec"; else order="vspec liggghts"; fi
        for code in $order; do
            echo "bench-peers: $w pair $pair/$PAIRS: $code ($n particles, $steps steps) …" >&2
            line=$(if [ "$code" = liggghts ]; then run_liggghts "$dir" "$n" "$steps"; else run_vspec "$dir" "$n" "$steps"; fi)
            python3 -c '
import json, sys
row = json.loads(sys.argv[1])
out = {"session": sys.argv[2], "date_utc": sys.argv[3], "machine": sys.argv[4], "commit": sys.argv[5],
       "workload": sys.argv[6], "pair": int(sys.argv[7])}
out.update(row)
print(json.dumps(out))' "$line" "$session" "$(date -u +%Y-%m-%dT%H:%M:%SZ)" "$machine" "$commit" "$w" "$pair" | tee -a "$OUT"
        done
    done
done

python3 - "$OUT" "$session" <<'EOF' | tee -a "$OUT"
import json, statistics, sys
rows = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
rows = [r for r in rows if r.get("session") == sys.argv[2] and "code" in r]
for w in dict.fromkeys(r["workload"] for r in rows):
    mine = [r for r in rows if r["workload"] == w]
    med = {c: statistics.median(r["loop_s"] for r in mine if r["code"] == c) for c in ("liggghts", "vspec")}
    same = {c: {k: statistics.median(r[k] for r in mine if r["code"] == c)
                for k in ("z_contacts_pp", "max_rel_overlap", "z95_mm", "phi_core")} for c in med}
    # Each stage of 5,000 steps: its median time for each code, and their ratio.
    def stages(r):
        marks = sorted(int(k) for k in r.get("split_s", {}))
        t = [0.0] + [r["split_s"][str(m)] for m in marks]
        return {f"{a}-{m}": t[k + 1] - t[k] for k, (a, m) in enumerate(zip([0] + marks, marks))}
    per = {c: [stages(r) for r in mine if r["code"] == c] for c in med}
    names = [k for k in (per["vspec"][0] if per["vspec"] else {}) if all(k in s for c in per for s in per[c])]
    stage = {k: {c: round(statistics.median(s[k] for s in per[c]), 3) for c in per} for k in names}
    for v in stage.values():
        v["ratio"] = round(v["liggghts"] / v["vspec"], 3) if v["vspec"] > 0 else None
    print(json.dumps({"session": sys.argv[2], "summary": w, "pairs": sum(r["code"] == "vspec" for r in mine),
                      "median_loop_s": med, "ratio_of_medians": round(med["liggghts"] / med["vspec"], 3),
                      "medians": same, "stages_s": stage}))
EOF
