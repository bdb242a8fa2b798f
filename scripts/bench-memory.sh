#!/usr/bin/env bash
# Memory per particle of a settled bed of a million spheres (BENCHMARKS.md, "Memory per
# particle"), without pouring a million spheres (about two hours here):
#
#     scripts/bench-memory.sh             # about 8 minutes here
#
# 1. `vspec bench pour --n 40000 --box-mm 100 --steps 45000` pours 40,000 spheres of 2-8 mm into
#    a 100 x 100 mm box and dumps the settled bed.
# 2. The bed is laid out TILES x TILES times side by side (default 5: 1,000,000 spheres in a
#    500 x 500 mm box): the same bed, contacts and all, only the seams between the tiles are new
#    (there each tile met its wall: the spheres on both sides are at least their radius from it,
#    less the small wall overlaps, so the seams add next to no contacts).
# 3. `vspec bench pour --init` runs STEPS steps (default 300) of the tiled bed at the same box
#    and reports `kib_per_particle` (the peak resident set minus the process's own baseline,
#    over n) with the rest of its JSON.
#
# Environment: WORK (default /tmp/vspec-bench-memory; the 40,000-sphere bed is kept there and
# reused), VSPEC (default target/release/vspec, built if absent), TILES, STEPS, THREADS
# (default 1). Prints the two runs' JSON, one line each.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
WORK=${WORK:-/tmp/vspec-bench-memory}
VSPEC=${VSPEC:-$repo/target/release/vspec}
TILES=${TILES:-5}
STEPS=${STEPS:-300}
THREADS=${THREADS:-1}

if [ ! -x "$VSPEC" ]; then (cd "$repo" && cargo build --release --quiet); fi
mkdir -p "$WORK"
bed=$WORK/bed40k.txt
if [ ! -f "$bed" ]; then
    echo "bench-memory: pouring the 40,000-sphere bed …" >&2
    "$VSPEC" bench pour --n 40000 --box-mm 100 --steps 45000 --threads "$THREADS" --dump "$bed.part" \
        --json >"$WORK/bed40k.json"
    mv "$bed.part" "$bed"
fi
cat "$WORK/bed40k.json"
tiled=$WORK/tiled_$TILES.txt
python3 - "$bed" "$tiled" "$TILES" <<'EOF'
import sys
src, dst, tiles = sys.argv[1], sys.argv[2], int(sys.argv[3])
rows = [l.split() for l in open(src) if l.strip() and not l.startswith("#")]
side = 0.1  # the bed's box, m
with open(dst, "w") as out:
    out.write("# id diameter x y z [m]: a settled bed tiled %d x %d times\n" % (tiles, tiles))
    k = 0
    for a in range(tiles):
        for b in range(tiles):
            for r in rows:
                k += 1
                x, y = float(r[2]) + a * side, float(r[3]) + b * side
                out.write("%d %s %.17g %.17g %s\n" % (k, r[1], x, y, r[4]))
EOF
box=$(python3 -c "print(100 * $TILES)")
echo "bench-memory: $((TILES * TILES)) tiles in a $box mm box, $STEPS steps …" >&2
"$VSPEC" bench pour --init "$tiled" --box-mm "$box" --steps "$STEPS" --threads "$THREADS" --json
rm -f "$tiled"
