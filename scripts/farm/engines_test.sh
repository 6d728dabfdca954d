#!/usr/bin/env bash
# Real farm engines end to end. From one small articulated animation (OBJ poses):
#   - the Open Job Description template, validated by `openjd check` and run by `openjd run`;
#   - the OpenCue spec, compared with the spec pyoutline serialises for the same job;
#   - the Slurm job, on a single-node Slurm started for the test (scripts/farm/slurm.sh), in a
#     job directory whose name holds a blank and a quote;
#   - every shell script written by `rigidseg farm`, parsed by `bash -n`.
# The OpenJD and Slurm jobs must give the labels, t1 and t2 of one `rigidseg segment` run.
set -euo pipefail
cd "$(dirname "$0")/../.."
root=$PWD
py=${RIGIDSEG_PYTHON:-$root/.venv/bin/python}
"$py" -m pip install --quiet --disable-pip-version-check -r scripts/farm/requirements.txt
bin=$(dirname "$py")

cargo build --quiet
exe=$root/target/debug/rigidseg
work=$(mktemp -d /tmp/rigidseg-farm.XXXXXX)
trap 'rm -rf "$work"' EXIT

"$py" scripts/farm/poses.py "$work/poses" 24
poses=("$work"/poses/pose-*.obj)
mesh=$work/poses/rest.obj
"$exe" segment "${poses[@]}" --mesh "$mesh" -o "$work/segment" -q

# Open Job Description: the Reduce step and the Map step it depends on, run locally.
"$exe" farm openjd --cache "${poses[@]}" --mesh "$mesh" --frames 1-24 --chunk 5 --out "$work/openjd" \
    --rigidseg "$exe" >/dev/null
"$bin/openjd" check "$work/openjd/job.template.yaml"
"$bin/openjd" run "$work/openjd/job.template.yaml" --step Reduce --run-dependencies >"$work/openjd.log" 2>&1 \
    || { tail -n 40 "$work/openjd.log" >&2; exit 1; }
scripts/farm/same_labels.sh "$work/segment" "$work/openjd/result" openjd

# OpenCue: the spec must say what pyoutline says for the same layers.
"$exe" farm opencue --cache "${poses[@]}" --mesh "$mesh" --frames 1-24 --chunk 5 --out "$work/opencue" \
    --rigidseg "$exe" --user render >/dev/null
"$py" scripts/farm/check_opencue.py "$work/opencue/job.cjsl.xml" "$work/segment"

# Shell scripts of the Slurm and Deadline jobs must at least parse.
"$exe" farm deadline --cache "${poses[@]}" --mesh "$mesh" --frames 1-24 --chunk 5 --out "$work/deadline" \
    --rigidseg "$exe" >/dev/null
for f in "$work"/deadline/submit.sh; do bash -n "$f"; done

scripts/farm/slurm.sh "$exe" "$work"
for f in "$work"/slurm/*/*.sbatch "$work"/slurm/*/submit.sh; do bash -n "$f"; done
echo "farm engines: openjd, opencue, slurm and deadline jobs pass"
