#!/usr/bin/env bash
# Streaming benchmarks for animation caches (issue 3). Medians of RUNS runs each.
#
#   bash scripts/bench_stream.sh [SUMNER_DIR]     (default ../shared/data/sumner)
#
# 1. Memory: the cat blended into 10, 1,000 and 10,000 frames as PC2; peak RSS of
#    `rigidseg segment` must stay flat while frames grow 1000x.
# 2. Throughput: the cat Loop-subdivided twice (230,560 triangles) x 1,000 frames as PC2:
#    arc updates per second, and the ratio to just reading the file from the page cache.
# 3. The accumulator alone on one thread, per CPU second (immune to time stolen by a shared VM).
#
# Generated caches go to bench-out/ (git-ignored; about 2.3 GB). Env: RUNS (default 5).
set -euo pipefail
cd "$(dirname "$0")/.."
data=${1:-../shared/data/sumner}
runs=${RUNS:-5}
out=bench-out
mkdir -p "$out"

cargo build --release --quiet --bin rigidseg --example bench_tools
bin=target/release
if [ ! -x .venv/bin/python ]; then python3 -m venv .venv; fi
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r scripts/requirements.txt
py=.venv/bin/python

median() { sort -g | awk '{a[NR] = $1} END {print (NR % 2) ? a[(NR + 1) / 2] : (a[NR / 2] + a[NR / 2 + 1]) / 2}'; }
# Share of CPU time the hypervisor stole between two /proc/stat snapshots.
stat_line() { head -1 /proc/stat; }
steal_share() {
    awk -v a="$1" -v b="$2" 'BEGIN { n = split(a, x, " "); split(b, y, " ");
        for (i = 2; i <= n; i++) t += y[i] - x[i]; print (t > 0) ? (y[9] - x[9]) / t : 0 }'
}

cat_poses=("$data/cat-poses/cat-reference.obj" "$data"/cat-poses/cat-0*.obj)
rest="$data/cat-poses/cat-reference.obj"

echo "== memory: peak RSS of rigidseg segment on the cat blended into N frames (PC2)"
printf "%8s %12s %14s\n" frames "cache MB" "peak RSS KB"
for n in 10 1000 10000; do
    cache="$out/cat-$n.pc2"
    [ -f "$cache" ] || "$bin/examples/bench_tools" blend --frames "$n" -o "$cache" "${cat_poses[@]}" >/dev/null
    rss=$(for _ in $(seq "$runs"); do
        /usr/bin/time -f "%M" "$bin/rigidseg" segment "$cache" --mesh "$rest" -o "$out/seg-$n" -q 2>&1 >/dev/null | tail -1
    done | median)
    printf "%8d %12.1f %14d\n" "$n" "$(stat -L -c %s "$cache" | awk '{print $1 / 1e6}')" "$rss"
done

echo "== throughput: Loop-subdivided cat x 1,000 frames (PC2)"
sub="$out/cat-sub2"
[ -f "$sub/cat-reference.obj" ] || "$py" scripts/loop_subdivide.py --levels 2 -o "$sub" "${cat_poses[@]}"
cache="$out/cat-sub2-1000.pc2"
[ -f "$cache" ] || "$bin/examples/bench_tools" blend --frames 1000 -o "$cache" "$sub"/cat-reference.obj "$sub"/cat-0*.obj
"$bin/examples/bench_tools" read "$cache" >/dev/null # warm the page cache
reads=() streams=() rates=() users=() steals=()
for _ in $(seq "$runs"); do
    reads+=("$("$bin/examples/bench_tools" read "$cache" | awk '{print $4}')")
    before=$(stat_line)
    line=$(/usr/bin/time -f "USER %U" "$bin/rigidseg" segment "$cache" --mesh "$sub/cat-reference.obj" -o "$out/seg-sub" -q --json 2>&1)
    after=$(stat_line)
    steals+=("$(steal_share "$before" "$after")")
    users+=("$(echo "$line" | awk '/^USER/ {print $2}')")
    json=$(echo "$line" | grep -v '^USER')
    streams+=("$(echo "$json" | "$py" -c 'import json,sys; print(json.load(sys.stdin)["seconds"]["frames"])')")
    rates+=("$(echo "$json" | "$py" -c 'import json,sys; print(json.load(sys.stdin)["source"]["arc_updates_per_second"])')")
done
read_s=$(printf "%s\n" "${reads[@]}" | median)
stream_s=$(printf "%s\n" "${streams[@]}" | median)
rate=$(printf "%s\n" "${rates[@]}" | median)
user_s=$(printf "%s\n" "${users[@]}" | median)
steal=$(printf "%s\n" "${steals[@]}" | median)
arcs=$(echo "$json" | "$py" -c 'import json,sys; print(json.load(sys.stdin)["arcs"])')
awk -v r="$rate" -v s="$stream_s" -v rd="$read_s" -v u="$user_s" -v st="$steal" -v a="$arcs" 'BEGIN {
    printf "  arcs %d, frames 1000: stream %.2f s wall, %.1f M arc updates/s (wall)\n", a, s, r / 1e6
    printf "  read() of the same file from page cache: %.3f s; stream / read = %.1fx\n", rd, s / rd
    printf "  whole run user CPU %.2f s; share of CPU stolen by the hypervisor meanwhile: %.0f%%\n", u, 100 * st
}'

echo "== accumulator alone, one thread, 200 in-memory frames of the subdivided cat"
for b in 1 4; do
    "$bin/examples/bench_tools" kernel "$sub/cat-reference.obj" "$cache" --frames 200 --batch "$b"
done
