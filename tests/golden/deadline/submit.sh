#!/bin/bash
# Submits the map job, then the reduce job depending on it. Needs deadlinecommand on PATH.
set -euo pipefail
dir=/farm/jobs/cat
out=$(deadlinecommand "$dir/map.job_info.job" "$dir/map.plugin_info.job")
echo "$out"
map=$(printf '%s\n' "$out" | sed -n 's/^JobID=//p' | tr -d '\r')
if [ -z "$map" ]; then echo "submit.sh: no JobID from deadlinecommand" >&2; exit 1; fi
reduce_info=$(mktemp)
trap 'rm -f "$reduce_info"' EXIT
{ cat "$dir/reduce.job_info.job"; echo "JobDependencies=$map"; } > "$reduce_info"
deadlinecommand "$reduce_info" "$dir/reduce.plugin_info.job"
