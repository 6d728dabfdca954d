//! Deadline 10 submission files for the CommandLine plugin: job-info and plugin-info files for
//! the map job (frames A-B, one task per chunk; Deadline fills in `<STARTFRAME>`/`<ENDFRAME>`)
//! and the reduce job. `submit.sh` submits the map job with `deadlinecommand`, reads its JobID
//! and submits the reduce job with `JobDependencies` set to it.

use super::{sh_quote, JobFile, JobSpec};

pub fn files(spec: &JobSpec) -> Vec<JobFile> {
    let exe = spec.rigidseg.display().to_string();
    let map_info = format!(
        "Plugin=CommandLine\n\
         Name={name}-map\n\
         BatchName={name}\n\
         Frames={range}\n\
         ChunkSize={chunk}\n\
         OutputDirectory0={partials}\n",
        name = spec.name,
        range = spec.frame_range(),
        chunk = spec.chunk,
        partials = spec.partials_dir().display(),
    );
    let reduce_info = format!(
        "Plugin=CommandLine\n\
         Name={name}-reduce\n\
         BatchName={name}\n\
         Frames=0\n\
         ChunkSize=1\n\
         OutputDirectory0={result}\n",
        name = spec.name,
        result = spec.result_dir().display(),
    );
    let plugin = |args: &[String]| {
        format!(
            "Executable={exe}\nArguments={}\nShell=default\nShellExecute=False\n",
            arguments(args)
        )
    };
    let dir = sh_quote(&spec.jobdir.display().to_string());
    let submit = format!(
        "#!/bin/bash\n\
         # Submits the map job, then the reduce job depending on it. Needs deadlinecommand on PATH.\n\
         set -euo pipefail\n\
         dir={dir}\n\
         out=$(deadlinecommand \"$dir/map.job_info.job\" \"$dir/map.plugin_info.job\")\n\
         echo \"$out\"\n\
         map=$(printf '%s\\n' \"$out\" | sed -n 's/^JobID=//p' | tr -d '\\r')\n\
         if [ -z \"$map\" ]; then echo \"submit.sh: no JobID from deadlinecommand\" >&2; exit 1; fi\n\
         reduce_info=$(mktemp)\n\
         trap 'rm -f \"$reduce_info\"' EXIT\n\
         {{ cat \"$dir/reduce.job_info.job\"; echo \"JobDependencies=$map\"; }} > \"$reduce_info\"\n\
         deadlinecommand \"$reduce_info\" \"$dir/reduce.plugin_info.job\"\n"
    );
    vec![
        JobFile {
            name: "map.job_info.job",
            text: map_info,
            executable: false,
        },
        JobFile {
            name: "map.plugin_info.job",
            text: plugin(&spec.map_args("<STARTFRAME>", "<ENDFRAME>", false)),
            executable: false,
        },
        JobFile {
            name: "reduce.job_info.job",
            text: reduce_info,
            executable: false,
        },
        JobFile {
            name: "reduce.plugin_info.job",
            text: plugin(&spec.reduce_args()),
            executable: false,
        },
        JobFile {
            name: "submit.sh",
            text: submit,
            executable: true,
        },
    ]
}

/// CommandLine plugin arguments: a word with anything but plainly safe characters is wrapped in
/// `<QUOTE>`, Deadline's token for `"`. The characters a quoted word still cannot hold there
/// (`"`, `'`, `\`, `<`, `>`) are refused before (`JobSpec::check_values`); the `<STARTFRAME>`
/// and `<ENDFRAME>` tags are ours.
fn arguments(args: &[String]) -> String {
    let safe = |c: char| c.is_ascii_alphanumeric() || "_./:=@%+,-<>".contains(c);
    args.iter()
        .map(|a| {
            if !a.is_empty() && a.chars().all(safe) {
                a.clone()
            } else {
                format!("<QUOTE>{a}<QUOTE>")
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}
