//! An Open Job Description job template (specification `jobtemplate-2023-09`, the format of
//! AWS Deadline Cloud): a `Map` step whose tasks are the chunks and a `Reduce` step that depends
//! on it. `openjd run job.template.yaml --step Reduce --run-dependencies` runs it locally.

use super::{JobFile, JobSpec};

pub const TEMPLATE: &str = "job.template.yaml";

pub fn files(spec: &JobSpec) -> Vec<JobFile> {
    let chunks = spec.chunks();
    let starts: Vec<i64> = chunks.iter().map(|c| c.0).collect();
    let ends: Vec<i64> = chunks.iter().map(|c| c.1).collect();
    let exe = spec.rigidseg.display().to_string();
    let map = spec.map_args(
        "{{Task.Param.ChunkStart}}",
        "{{Task.Param.ChunkEnd}}",
        false,
    );
    let text = format!(
        "# Open Job Description template written by `rigidseg farm openjd`.\n\
         # Run it here: openjd run {TEMPLATE} --step Reduce --run-dependencies\n\
         specificationVersion: jobtemplate-2023-09\n\
         name: {name}\n\
         steps:\n\
         - name: Map\n  \
           parameterSpace:\n    \
             taskParameterDefinitions:\n    \
             - name: ChunkStart\n      \
               type: INT\n      \
               range: {starts}\n    \
             - name: ChunkEnd\n      \
               type: INT\n      \
               range: {ends}\n    \
             combination: \"(ChunkStart, ChunkEnd)\"\n  \
           script:\n    \
             actions:\n      \
               onRun:\n        \
                 command: {exe}\n        \
                 args: {map}\n\
         - name: Reduce\n  \
           dependencies:\n  \
           - dependsOn: Map\n  \
           script:\n    \
             actions:\n      \
               onRun:\n        \
                 command: {exe}\n        \
                 args: {reduce}\n",
        name = quote(&spec.name),
        starts = quote(&range_expression(&starts)),
        ends = quote(&range_expression(&ends)),
        exe = quote(&exe),
        map = list(&map),
        reduce = list(&spec.reduce_args()),
    );
    vec![JobFile {
        name: TEMPLATE,
        text,
        executable: false,
    }]
}

/// A YAML double-quoted scalar (JSON string syntax is valid YAML).
fn quote(s: &str) -> String {
    serde_json::to_string(s).unwrap_or_default()
}

fn list(items: &[String]) -> String {
    format!(
        "[{}]",
        items
            .iter()
            .map(|s| quote(s))
            .collect::<Vec<_>>()
            .join(", ")
    )
}

/// An OpenJD integer range expression for ascending values: evenly spaced runs as `a-b:step`,
/// the rest listed, e.g. `30-90:30,100`.
pub fn range_expression(values: &[i64]) -> String {
    let mut parts = Vec::new();
    let mut i = 0;
    while i < values.len() {
        let mut j = i + 1;
        if j < values.len() {
            let step = values[j] - values[i];
            while j + 1 < values.len() && values[j + 1] - values[j] == step {
                j += 1;
            }
            if j - i >= 2 {
                parts.push(format!("{}-{}:{step}", values[i], values[j]));
                i = j + 1;
                continue;
            }
        }
        parts.push(values[i].to_string());
        i += 1;
    }
    parts.join(",")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_expressions() {
        assert_eq!(range_expression(&[1, 31, 61, 91]), "1-91:30");
        assert_eq!(range_expression(&[30, 60, 90, 100]), "30-90:30,100");
        assert_eq!(range_expression(&[7]), "7");
        assert_eq!(range_expression(&[5, 10]), "5,10");
        assert_eq!(range_expression(&[-9, -4, 1]), "-9-1:5");
    }
}
