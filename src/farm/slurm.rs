//! Slurm batch scripts: `map.sbatch`, an array job with one task per chunk, and
//! `reduce.sbatch`; `submit.sh` submits both, the reduce with `--dependency=afterok:<map>`, so
//! it runs only if every array task succeeded.

use super::{sh_join, sh_quote, JobFile, JobSpec};

pub fn files(spec: &JobSpec) -> Vec<JobFile> {
    let chunks = spec.chunks().len();
    let logs = spec.logs_dir().display().to_string();
    let threads = spec
        .threads
        .map(|t| format!("#SBATCH --cpus-per-task={t}\n"))
        .unwrap_or_default();
    let mut map_cmd = vec![spec.rigidseg.display().to_string()];
    map_cmd.extend(spec.map_args("$start", "$end", false));
    // The chunk's frames are computed from the array index, so the words holding them are
    // double-quoted for the shell to expand; everything else is quoted literally.
    let map_line = map_cmd
        .iter()
        .map(|w| {
            if w.contains("$start") {
                format!("\"{w}\"")
            } else {
                sh_quote(w)
            }
        })
        .collect::<Vec<_>>()
        .join(" ");
    let map = format!(
        "#!/bin/bash\n\
         # Map step of a rigidseg farm job: array task i accumulates chunk i into a partial.\n\
         #SBATCH --job-name={name}-map\n\
         #SBATCH --array=0-{last}\n\
         #SBATCH --ntasks=1\n\
         {threads}\
         #SBATCH --output={logs}/map-%a.log\n\
         set -euo pipefail\n\
         first={a}\n\
         last={b}\n\
         chunk={n}\n\
         start=$(( first + SLURM_ARRAY_TASK_ID * chunk ))\n\
         end=$(( start + chunk - 1 ))\n\
         if (( end > last )); then end=$last; fi\n\
         exec {map_line}\n",
        name = spec.name,
        last = chunks - 1,
        a = spec.frames.0,
        b = spec.frames.1,
        n = spec.chunk,
    );
    let mut reduce_cmd = vec![spec.rigidseg.display().to_string()];
    reduce_cmd.extend(spec.reduce_args());
    let reduce = format!(
        "#!/bin/bash\n\
         # Reduce step of a rigidseg farm job: checks and merges every partial, then segments.\n\
         #SBATCH --job-name={name}-reduce\n\
         #SBATCH --ntasks=1\n\
         #SBATCH --output={logs}/reduce.log\n\
         set -euo pipefail\n\
         exec {cmd}\n",
        name = spec.name,
        cmd = sh_join(&reduce_cmd),
    );
    let dir = sh_quote(&spec.jobdir.display().to_string());
    let submit = format!(
        "#!/bin/bash\n\
         # Submits the map array job, then the reduce job to run after every map task succeeded.\n\
         # Prints the two job ids.\n\
         set -euo pipefail\n\
         map=$(sbatch --parsable {dir}/map.sbatch)\n\
         map=${{map%%;*}}\n\
         reduce=$(sbatch --parsable --dependency=afterok:\"$map\" {dir}/reduce.sbatch)\n\
         reduce=${{reduce%%;*}}\n\
         echo \"map=$map reduce=$reduce\"\n"
    );
    vec![
        JobFile {
            name: "map.sbatch",
            text: map,
            executable: true,
        },
        JobFile {
            name: "reduce.sbatch",
            text: reduce,
            executable: true,
        },
        JobFile {
            name: "submit.sh",
            text: submit,
            executable: true,
        },
    ]
}
