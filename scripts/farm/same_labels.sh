#!/usr/bin/env bash
# same_labels.sh SEGMENT_DIR RESULT_DIR NAME: the result's labels, t1 and t2 equal the segment run's.
set -euo pipefail
for f in face_labels.npy vertex_labels.npy; do
    if ! cmp -s "$1/$f" "$2/$f"; then
        echo "$3: $2/$f differs from $1/$f" >&2
        exit 1
    fi
done
python3 - "$1/report.json" "$2/report.json" "$3" <<'PY'
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:3])
for k in ("t1", "t2", "d1", "d2", "poses"):
    if a[k] != b[k]:
        sys.exit(f"{sys.argv[3]}: {k} is {b[k]}, but segment gave {a[k]}")
print(f"{sys.argv[3]}: labels, t1 = {b['t1']:.6g}, t2 = {b['t2']:.6g} identical to one segment run ({b['segments']} segments)")
PY
