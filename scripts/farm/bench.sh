#!/usr/bin/env bash
# Farm figures on the Loop-subdivided cat (2 levels: 230,560 triangles) over a 1,000-frame PC2:
#   1. partial size per arc;
#   2. map throughput for one 50-frame chunk;
#   3. reduce time for 40 partials (25 frames each);
#   4. total time for 1,000 frames as 1 chunk (map + reduce) vs 20 chunks run two at a time.
# Medians of scripts/timecmd.py runs; every command is printed with its figure.
#
#   bash scripts/farm/bench.sh [OUTDIR]      (default bench-out/farm; CAT_POSES, RUNS override)
#
# Needs the Sumner cat poses (CAT_POSES, default /work/shared/data/sumner/cat-poses), numpy
# in .venv (scripts/test.sh installs it) and a rigidseg that reads PC2.
set -euo pipefail
cd "$(dirname "$0")/../.."
out=${1:-bench-out/farm}
poses=${CAT_POSES:-/work/shared/data/sumner/cat-poses}
runs=${RUNS:-5}
py=${RIGIDSEG_PYTHON:-$PWD/.venv/bin/python}
cargo build --release --quiet
exe=$PWD/target/release/rigidseg
mkdir -p "$out"
sub=$out/sub
if [ ! -f "$sub/cat-reference.obj" ]; then
    "$py" scripts/loop_subdivide.py --levels 2 -o "$sub" "$poses/cat-reference.obj" "$poses"/cat-0*.obj
fi
mesh=$sub/cat-reference.obj
cache=$out/cat-1000.pc2
[ -f "$cache" ] || "$py" scripts/farm/pc2_blend.py "$sub" "$cache" 1000

timed() { # timed LABEL COMMAND...: median wall time over $runs runs (after one warm-up)
    local label=$1
    shift
    local median
    median=$(python3 scripts/timecmd.py -n "$runs" --json -- "$@" | python3 -c 'import json,sys; print(json.load(sys.stdin)["median_s"])')
    printf '%s: median %.3f s over %s runs\n    $ %s\n' "$label" "$median" "$runs" "$*"
    echo "$median"  >"$out/last.txt"
}

# 1. Partial size per arc.
"$exe" map "$cache" --mesh "$mesh" --frames 1-50 -o "$out/one.rsp" -q
arcs=$("$exe" map "$cache" --mesh "$mesh" --frames 1-1 -o "$out/tiny.rsp" | sed -n 's/.*: \([0-9]*\) arcs;.*/\1/p')
size=$(stat -c %s "$out/one.rsp")
echo "partial: $size bytes for $arcs arcs = $(python3 -c "print(f'{$size / $arcs:.3f}')") bytes per arc (50 frames; a frame adds 8 bytes)"

# 2. Map throughput per chunk (50 frames, both cores).
timed "map, one 50-frame chunk" "$exe" map "$cache" --mesh "$mesh" --frames 1-50 -o "$out/one.rsp" -q
t=$(cat "$out/last.txt")
python3 -c "print(f'    {50 / $t:.1f} frames/s, {50 * $arcs / $t / 1e6:.1f} M arc updates/s (process total, incl. reading the mesh)')"

# 3. Reduce time for 40 partials of 25 frames.
rm -rf "$out/p40" && mkdir -p "$out/p40"
for i in $(seq 0 39); do
    a=$((1 + 25 * i))
    echo "$a-$((a + 24))"
done | xargs -P 2 -I{} "$exe" map "$cache" --mesh "$mesh" --frames {} --threads 1 -o "$out/p40/chunk-{}.rsp" -q
timed "reduce, 40 partials" "$exe" reduce "$out/p40" --mesh "$mesh" --frames 1-1000 -o "$out/reduce40" -q

# 4. 1,000 frames: 1 chunk vs 20 chunks of 50 run two at a time, each with its reduce.
cat >"$out/one-chunk.sh" <<SH
set -e
rm -rf "$out/j1" && mkdir -p "$out/j1"
"$exe" map "$cache" --mesh "$mesh" --frames 1-1000 -o "$out/j1/chunk-1.rsp" -q
"$exe" reduce "$out/j1" --mesh "$mesh" --frames 1-1000 -o "$out/j1/result" -q
SH
cat >"$out/twenty-chunks.sh" <<SH
set -e
rm -rf "$out/j20" && mkdir -p "$out/j20"
for i in \$(seq 0 19); do a=\$((1 + 50 * i)); echo "\$a-\$((a + 49))"; done |
    xargs -P 2 -I{} "$exe" map "$cache" --mesh "$mesh" --frames {} --threads 1 -o "$out/j20/chunk-{}.rsp" -q
"$exe" reduce "$out/j20" --mesh "$mesh" --frames 1-1000 -o "$out/j20/result" -q
SH
timed "1,000 frames as 1 chunk (map on 2 threads + reduce)" bash "$out/one-chunk.sh"
timed "1,000 frames as 20 chunks, 2 at a time (1 thread each) + reduce" bash "$out/twenty-chunks.sh"
timed "1,000 frames, one segment run (for reference)" "$exe" segment "$cache" --mesh "$mesh" -o "$out/segment" -q
for f in face_labels.npy vertex_labels.npy; do
    cmp "$out/segment/$f" "$out/j1/result/$f" && cmp "$out/segment/$f" "$out/j20/result/$f"
done
echo "labels: 1 chunk, 20 chunks and segment agree bitwise"
