//! Slurm batch scripts: `map.sbatch`, an array job with one task per chunk, and
//! `reduce.sbatch`; `submit.sh` submits both, the reduce with `--dependency=afterok:<map>`, so
//! it runs only if every array task succeeded.

use super::{sh_join, sh_quote, sh_word_with_vars, JobFile, JobSpec};

/// Where the chunk's first and last frame go in the map words; a NUL is in no argument or path.
const START: &str = "\0start\0";
const END: &str = "\0end\0";

pub fn files(spec: &JobSpec) -> Vec<JobFile> {
    let chunks = spec.chunks().len();
    let threads = spec
        .threads
        .map(|t| format!("#SBATCH --cpus-per-task={t}\n"))
        .unwrap_or_default();
    let mut map_cmd = vec![spec.rigidseg.display().to_string()];
    map_cmd.extend(spec.map_args(START, END, false));
    // Every value is quoted literally; only the chunk's frames, computed from the array index,
    // are expanded by the shell.
    let vars = [(START, "start"), (END, "end")];
    let map_line = map_cmd
        .iter()
        .map(|w| sh_word_with_vars(w, &vars))
        .collect::<Vec<_>>()
        .join(" ");
    // No path goes into an #SBATCH line: submit.sh runs the jobs in the job directory
    // (`--chdir`), and the logs are named relative to it.
    let map = format!(
        "#!/bin/bash\n\
         # Map step of a rigidseg farm job: array task i accumulates chunk i into a partial.\n\
         # Submit with submit.sh (or sbatch from the job directory: the logs are under logs/).\n\
         #SBATCH --job-name={name}\n\
         #SBATCH --array=0-{last}\n\
         #SBATCH --ntasks=1\n\
         {threads}\
         #SBATCH --output=logs/map-%a.log\n\
         set -euo pipefail\n\
         first={a}\n\
         last={b}\n\
         chunk={n}\n\
         start=$(( first + SLURM_ARRAY_TASK_ID * chunk ))\n\
         end=$(( start + chunk - 1 ))\n\
         if (( end > last )); then end=$last; fi\n\
         exec {map_line}\n",
        name = directive_value(&format!("{}-map", spec.name)),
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
         # Submit with submit.sh (or sbatch from the job directory: the log is under logs/).\n\
         #SBATCH --job-name={name}\n\
         #SBATCH --ntasks=1\n\
         #SBATCH --output=logs/reduce.log\n\
         set -euo pipefail\n\
         exec {cmd}\n",
        name = directive_value(&format!("{}-reduce", spec.name)),
        cmd = sh_join(&reduce_cmd),
    );
    let dir = sh_quote(&spec.jobdir.display().to_string());
    let submit = format!(
        "#!/bin/bash\n\
         # Submits the map array job, then the reduce job to run after every map task succeeded,\n\
         # both run in the job directory. Prints the two job ids.\n\
         set -euo pipefail\n\
         dir={dir}\n\
         map=$(sbatch --parsable --chdir=\"$dir\" \"$dir/map.sbatch\")\n\
         map=${{map%%;*}}\n\
         reduce=$(sbatch --parsable --chdir=\"$dir\" --dependency=afterok:\"$map\" \"$dir/reduce.sbatch\")\n\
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

/// A value of an `#SBATCH` line as sbatch reads it (`get_argument` in src/sbatch/opt.c: words
/// split at blanks, `"` or `'` group, a backslash takes the next character literally, an
/// unquoted `#` starts a comment): as is when plainly safe, else in double quotes with `\` and
/// `"` escaped. Control characters are refused before (`JobSpec::check_values`).
fn directive_value(v: &str) -> String {
    let safe = |c: char| c.is_ascii_alphanumeric() || "_./:=@%+,-".contains(c);
    if !v.is_empty() && v.chars().all(safe) {
        v.to_string()
    } else {
        format!("\"{}\"", v.replace('\\', "\\\\").replace('"', "\\\""))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn directive_values_survive_sbatch_parsing() {
        assert_eq!(directive_value("rigidseg-cat-map"), "rigidseg-cat-map");
        assert_eq!(directive_value("cat walk #2"), "\"cat walk #2\"");
        assert_eq!(directive_value(r#"a"b\c'd"#), r#""a\"b\\c'd""#);
    }

    #[test]
    fn no_path_goes_into_an_sbatch_line() {
        let spec = JobSpec {
            jobdir: "/farm/jobs/it's a \"job\"".into(),
            ..crate::farm::tests::spec()
        };
        for f in files(&spec) {
            for line in f.text.lines().filter(|l| l.starts_with("#SBATCH")) {
                assert!(!line.contains("/farm"), "{}: {line}", f.name);
            }
        }
    }
}
