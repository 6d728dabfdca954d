//! Farm scale: frame-chunked `map` and `reduce`, and writers of ready jobs for farm engines.
//!
//! Every engine runs the same two commands: `rigidseg map` once per chunk, writing
//! `JOBDIR/partials/chunk-<first>.rsp`, then one `rigidseg reduce JOBDIR/partials --frames A-B`
//! into `JOBDIR/result` once every map task has succeeded.

pub mod coverage;
pub mod deadline;
pub mod mapreduce;
pub mod opencue;
pub mod openjd;
pub mod slurm;

use crate::error::{Error, Result};
use crate::io::output::write_atomic;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Engine {
    /// Open Job Description template (AWS Deadline Cloud; runs locally with `openjd run`).
    Openjd,
    /// Slurm batch scripts: an array job and a reduce job with an afterok dependency.
    Slurm,
    /// OpenCue job spec (cjsl XML): a map layer and a reduce layer depending on it.
    Opencue,
    /// Deadline 10 job-info and plugin-info files for the map and the reduce job.
    Deadline,
}

/// Map tasks per job at most: far above any farm's use, low enough that the job files stay small.
pub const MAX_CHUNKS: u64 = 100_000;

/// Everything a job needs; paths are absolute so tasks run from any directory.
#[derive(Debug, Clone)]
pub struct JobSpec {
    pub name: String,
    pub rigidseg: PathBuf,
    pub cache: Vec<PathBuf>,
    pub mesh: PathBuf,
    /// The Alembic mesh object map and reduce read (None: the archive's only animated mesh).
    pub object: Option<String>,
    /// Map and reduce read every moving mesh of the archive together (`--together`).
    pub together: bool,
    pub frames: (i64, i64),
    pub chunk: u64,
    pub jobdir: PathBuf,
    pub threads: Option<usize>,
    /// The reduce runs `--method paper` (default: the rigid method; partials serve both).
    pub paper: bool,
    /// Map and reduce run `--no-weld` (they must agree).
    pub no_weld: bool,
    /// The reduce writes the level with this many segments (`--segments N`).
    pub segments: Option<usize>,
    /// OpenCue show, shot and user.
    pub show: String,
    pub shot: String,
    pub user: String,
}

/// One file of a job, relative to the job directory.
#[derive(Debug, Clone, PartialEq)]
pub struct JobFile {
    pub name: &'static str,
    pub text: String,
    pub executable: bool,
}

impl JobSpec {
    /// The inclusive frame ranges of the chunks, in order; the last may be shorter.
    pub fn chunks(&self) -> Vec<(i64, i64)> {
        let (a, b) = self.frames;
        let step = self.chunk as i64;
        (0..)
            .map(|i| a + i * step)
            .take_while(|&s| s <= b)
            .map(|s| (s, (s + step - 1).min(b)))
            .collect()
    }

    pub fn partials_dir(&self) -> PathBuf {
        self.jobdir.join("partials")
    }

    pub fn result_dir(&self) -> PathBuf {
        self.jobdir.join("result")
    }

    pub fn logs_dir(&self) -> PathBuf {
        self.jobdir.join("logs")
    }

    /// Arguments of one map task, with `start` and `end` as the engine spells its chunk's frames.
    pub fn map_args(&self, start: &str, end: &str, within: bool) -> Vec<String> {
        let mut args = vec!["map".to_string()];
        args.extend(self.cache.iter().map(|p| p.display().to_string()));
        // `--flag=value`: a range may start with '-' (negative frames).
        args.extend([
            "--mesh".into(),
            self.mesh.display().to_string(),
            format!("--frames={start}-{end}"),
        ]);
        if within {
            args.push(format!("--within={}", self.frame_range()));
        }
        if let Some(o) = &self.object {
            args.push(format!("--object={o}"));
        }
        if self.together {
            args.push("--together".into());
        }
        if let Some(t) = self.threads {
            args.extend(["--threads".into(), t.to_string()]);
        }
        if self.no_weld {
            args.push("--no-weld".into());
        }
        let part = self.partials_dir().join(format!("chunk-{start}.rsp"));
        args.extend(["-o".into(), part.display().to_string(), "--quiet".into()]);
        args
    }

    pub fn reduce_args(&self) -> Vec<String> {
        let mut args = vec![
            "reduce".into(),
            self.partials_dir().display().to_string(),
            "--mesh".into(),
            self.mesh.display().to_string(),
        ];
        if let Some(o) = &self.object {
            args.push(format!("--object={o}"));
        }
        if self.together {
            args.push("--together".into());
        }
        args.extend([
            format!("--frames={}", self.frame_range()),
            "-o".into(),
            self.result_dir().display().to_string(),
        ]);
        if self.no_weld {
            args.push("--no-weld".into());
        }
        if self.paper {
            args.extend(["--method".into(), "paper".into()]);
        }
        if let Some(d) = self.segments {
            args.extend(["--segments".into(), d.to_string()]);
        }
        args
    }

    pub fn frame_range(&self) -> String {
        format!("{}-{}", self.frames.0, self.frames.1)
    }

    /// Checks what every engine needs: a non-empty range, a chunk of at least one frame.
    pub fn validate(&self) -> Result<()> {
        if self.frames.0 > self.frames.1 {
            return Err(Error::msg(format!(
                "--frames {}: the first frame is after the last",
                self.frame_range()
            )));
        }
        if self.chunk == 0 {
            return Err(Error::msg("--chunk 0: a chunk needs at least one frame"));
        }
        let frames = (self.frames.1 as i128 - self.frames.0 as i128 + 1) as u128;
        let chunks = frames.div_ceil(self.chunk as u128);
        if chunks > MAX_CHUNKS as u128 {
            return Err(Error::msg(format!(
                "--frames {} --chunk {}: {chunks} map tasks; a job may have at most {MAX_CHUNKS} (use a larger --chunk)",
                self.frame_range(),
                self.chunk
            )));
        }
        if let Some(t) = self.threads {
            crate::pipeline::check_threads(t)?;
        }
        if self.cache.is_empty() {
            return Err(Error::msg(
                "--cache: give the cache (or the pose OBJ files)",
            ));
        }
        Ok(())
    }
}

/// What an engine does with a value: it goes into a command's arguments, or it names the job
/// (or its show, shot, user).
#[derive(Clone, Copy, PartialEq, Eq)]
enum Role {
    Argument,
    Label,
}

impl JobSpec {
    /// The values the user gave, each with its flag and role; paths must be UTF-8 so the job
    /// names exactly the file given.
    fn user_values(&self, engine: Engine) -> Result<Vec<(&'static str, &str, Role)>> {
        let path = |flag: &str, p: &'_ Path| -> Result<String> {
            p.to_str().map(str::to_string).ok_or_else(|| {
                Error::msg(format!(
                    "{flag} {}: the path is not valid UTF-8, so a job file cannot name it",
                    p.display()
                ))
            })
        };
        // Checked up front so the borrows below can all be &str.
        path("--rigidseg", &self.rigidseg)?;
        path("--mesh", &self.mesh)?;
        path("--out", &self.jobdir)?;
        for c in &self.cache {
            path("--cache", c)?;
        }
        fn s(p: &Path) -> &str {
            p.to_str().unwrap_or_default()
        }
        let mut v = vec![
            ("--name", self.name.as_str(), Role::Label),
            ("--rigidseg", s(&self.rigidseg), Role::Argument),
        ];
        v.extend(self.cache.iter().map(|c| ("--cache", s(c), Role::Argument)));
        v.push(("--mesh", s(&self.mesh), Role::Argument));
        if let Some(o) = &self.object {
            v.push(("--object", o.as_str(), Role::Argument));
        }
        v.push(("--out", s(&self.jobdir), Role::Argument));
        if engine == Engine::Opencue {
            v.extend([
                ("--show", self.show.as_str(), Role::Label),
                ("--shot", self.shot.as_str(), Role::Label),
                ("--user", self.user.as_str(), Role::Label),
            ]);
        }
        Ok(v)
    }

    /// Refuses, naming the flag and the character, a value `engine`'s files cannot hold as
    /// given. Shell commands quote every value (`sh_quote`), so only what a format reads before
    /// or besides the shell is refused: control characters anywhere (they would end a line of a
    /// job file or an `#SBATCH` block); in Deadline arguments the quotes, backslash and `<>` its
    /// CommandLine plugin parses; in OpenCue commands a `#TOKEN#` Cuebot would replace; in
    /// Open Job Description a `{{`, which starts an expression.
    pub fn check_values(&self, engine: Engine) -> Result<()> {
        for (flag, value, role) in self.user_values(engine)? {
            let refuse = |what: String, why: &str| {
                Err(Error::msg(format!(
                    "{flag} {value:?}: {what} {why}; nothing was written"
                )))
            };
            if let Some(c) = value.chars().find(|c| c.is_control()) {
                return refuse(char_name(c), "cannot go into a farm job file");
            }
            match (engine, role) {
                (Engine::Deadline, Role::Argument) => {
                    if let Some(c) = value.chars().find(|c| "\"'\\<>".contains(*c)) {
                        return refuse(
                            char_name(c),
                            "cannot be passed through Deadline's CommandLine plugin arguments",
                        );
                    }
                }
                (Engine::Opencue, Role::Argument) => {
                    if let Some(t) = cue_token(value) {
                        return refuse(
                            format!("the token {t}"),
                            "would be replaced by OpenCue in the command",
                        );
                    }
                }
                (Engine::Openjd, _) if value.contains("{{") => {
                    return refuse(
                        "`{{`".into(),
                        "starts an expression in Open Job Description",
                    );
                }
                _ => {}
            }
        }
        Ok(())
    }
}

/// A character as an error message names it.
fn char_name(c: char) -> String {
    match c {
        '\n' => "a newline".into(),
        '\r' => "a carriage return".into(),
        '\t' => "a tab".into(),
        c if c.is_control() => format!("the control character U+{:04X}", c as u32),
        c => format!("the character `{c}`"),
    }
}

/// The first `#WORD#` (capitals, digits, `_`) in `s`: Cuebot replaces such tokens (`#JOB#`,
/// `#IFRAME#`, `#FRAME_START#`, ...) in a layer's command.
fn cue_token(s: &str) -> Option<&str> {
    let b = s.as_bytes();
    for (i, _) in s.match_indices('#') {
        let len = b[i + 1..]
            .iter()
            .take_while(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || **c == b'_')
            .count();
        if len > 0 && b.get(i + 1 + len) == Some(&b'#') {
            return Some(&s[i..i + len + 2]);
        }
    }
    None
}

/// The files of the job for `engine`.
pub fn job_files(engine: Engine, spec: &JobSpec) -> Result<Vec<JobFile>> {
    spec.validate()?;
    spec.check_values(engine)?;
    Ok(match engine {
        Engine::Openjd => openjd::files(spec),
        Engine::Slurm => slurm::files(spec),
        Engine::Opencue => opencue::files(spec),
        Engine::Deadline => deadline::files(spec),
    })
}

/// Writes the job into its directory (atomically) and makes the directories its tasks write to.
pub fn write_job(engine: Engine, spec: &JobSpec) -> Result<Vec<PathBuf>> {
    let files = job_files(engine, spec)?;
    // Every target first: one that is a device or a FIFO must not leave the others written.
    for f in &files {
        crate::io::output::check_output_file(&spec.jobdir.join(f.name))?;
    }
    for dir in [spec.partials_dir(), spec.logs_dir()] {
        std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, &e))?;
    }
    // File by file: running tasks write partials and logs inside the job directory, so it is
    // never swapped as a whole.
    for f in &files {
        write_atomic(&spec.jobdir.join(f.name), f.text.as_bytes())?;
    }
    let mut written = Vec::new();
    for f in &files {
        let path = spec.jobdir.join(f.name);
        if f.executable {
            make_executable(&path)?;
        }
        written.push(path);
    }
    Ok(written)
}

#[cfg(unix)]
fn make_executable(path: &Path) -> Result<()> {
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755))
        .map_err(|e| Error::io(path, &e))
}

#[cfg(not(unix))]
fn make_executable(_path: &Path) -> Result<()> {
    Ok(())
}

/// A word for a POSIX shell: as is when it is plainly safe, else single-quoted (a `'` inside
/// becomes `'\''`). The one quoting of every value that goes into a shell command.
pub fn sh_quote(word: &str) -> String {
    let safe = |c: char| c.is_ascii_alphanumeric() || "_./:=@%+-,".contains(c);
    if !word.is_empty() && word.chars().all(safe) {
        word.to_string()
    } else {
        format!("'{}'", word.replace('\'', r"'\''"))
    }
}

/// A shell word of literal text and variables: each `(marker, var)` in `vars` marks where
/// `"$var"` is expanded; the literal runs between are quoted by `sh_quote`. Markers should hold
/// a NUL, which no argument or path can, so a literal never reads as one.
pub fn sh_word_with_vars(word: &str, vars: &[(&str, &str)]) -> String {
    let mut out = String::new();
    let mut rest = word;
    loop {
        let next = vars
            .iter()
            .filter_map(|&(m, v)| rest.find(m).map(|i| (i, m, v)))
            .min_by_key(|&(i, _, _)| i);
        let Some((i, marker, var)) = next else {
            if !rest.is_empty() || out.is_empty() {
                out.push_str(&sh_quote(rest));
            }
            return out;
        };
        if i > 0 {
            out.push_str(&sh_quote(&rest[..i]));
        }
        out.push_str(&format!("\"${var}\""));
        rest = &rest[i + marker.len()..];
    }
}

pub fn sh_join(words: &[String]) -> String {
    words
        .iter()
        .map(|w| sh_quote(w))
        .collect::<Vec<_>>()
        .join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    pub fn spec() -> JobSpec {
        JobSpec {
            name: "rigidseg-cat".into(),
            rigidseg: "/opt/rigidseg/bin/rigidseg".into(),
            cache: vec!["/shots/cat/cat walk.pc2".into()],
            mesh: "/shots/cat/cat-reference.obj".into(),
            object: None,
            together: false,
            frames: (1, 100),
            chunk: 30,
            jobdir: "/farm/jobs/cat".into(),
            threads: None,
            paper: false,
            no_weld: false,
            segments: None,
            show: "testing".into(),
            shot: "default".into(),
            user: "render".into(),
        }
    }

    #[test]
    fn the_reduce_runs_the_method_asked_for() {
        assert!(!spec().reduce_args().contains(&"--method".to_string()));
        let paper = JobSpec {
            paper: true,
            ..spec()
        }
        .reduce_args();
        assert_eq!(paper[paper.len() - 2..], ["--method", "paper"]);
    }

    #[test]
    fn the_reduce_writes_the_level_asked_for() {
        assert!(!spec().reduce_args().contains(&"--segments".to_string()));
        let level = JobSpec {
            segments: Some(21),
            ..spec()
        }
        .reduce_args();
        assert_eq!(level[level.len() - 2..], ["--segments", "21"]);
    }

    #[test]
    fn no_weld_reaches_every_map_and_the_reduce() {
        let plain = spec();
        assert!(!plain
            .map_args("1", "30", false)
            .contains(&"--no-weld".to_string()));
        assert!(!plain.reduce_args().contains(&"--no-weld".to_string()));
        let raw = JobSpec {
            no_weld: true,
            ..spec()
        };
        assert!(raw
            .map_args("1", "30", false)
            .contains(&"--no-weld".to_string()));
        assert!(raw.reduce_args().contains(&"--no-weld".to_string()));
    }

    #[test]
    fn chunks_cover_the_range_once() {
        assert_eq!(
            spec().chunks(),
            vec![(1, 30), (31, 60), (61, 90), (91, 100)]
        );
        let s = JobSpec {
            frames: (-5, -5),
            chunk: 10,
            ..spec()
        };
        assert_eq!(s.chunks(), vec![(-5, -5)]);
        assert!(JobSpec { chunk: 0, ..spec() }.validate().is_err());
        assert!(JobSpec {
            frames: (5, 4),
            ..spec()
        }
        .validate()
        .is_err());
    }

    #[test]
    fn shell_quoting() {
        assert_eq!(sh_quote("/a/b-c.obj"), "/a/b-c.obj");
        assert_eq!(sh_quote("cat walk.pc2"), "'cat walk.pc2'");
        assert_eq!(sh_quote("it's"), r"'it'\''s'");
        assert_eq!(sh_quote(""), "''");
        assert_eq!(sh_quote("$(x) `y` \"z\""), "'$(x) `y` \"z\"'");
        let vars = [("\0s\0", "start"), ("\0e\0", "end")];
        assert_eq!(
            sh_word_with_vars("--frames=\0s\0-\0e\0", &vars),
            r#"--frames="$start"-"$end""#
        );
        assert_eq!(
            sh_word_with_vars("/j $start'/chunk-\0s\0.rsp", &vars),
            r#"'/j $start'\''/chunk-'"$start".rsp"#
        );
        assert_eq!(sh_word_with_vars("\0s\0", &vars), r#""$start""#);
        assert_eq!(sh_word_with_vars("", &vars), "''");
    }

    #[test]
    fn values_a_format_cannot_hold_are_refused_naming_the_flag() {
        let err = |engine, s: JobSpec| s.check_values(engine).unwrap_err().to_string();
        let named = JobSpec {
            name: "n\ntouch x".into(),
            ..spec()
        };
        for engine in [
            Engine::Slurm,
            Engine::Openjd,
            Engine::Opencue,
            Engine::Deadline,
        ] {
            let e = err(engine, named.clone());
            assert!(e.starts_with("--name \"n\\ntouch x\": a newline "), "{e}");
            assert!(!e.contains('\n'), "{e}");
        }
        let quoted = JobSpec {
            jobdir: "/farm/a\"b".into(),
            ..spec()
        };
        assert!(err(Engine::Deadline, quoted.clone())
            .contains("--out \"/farm/a\\\"b\": the character `\"`"));
        for engine in [Engine::Slurm, Engine::Openjd, Engine::Opencue] {
            assert!(quoted.check_values(engine).is_ok());
        }
        let token = JobSpec {
            cache: vec!["/shots/#JOB#/c.pc2".into()],
            ..spec()
        };
        assert!(err(Engine::Opencue, token).contains("the token #JOB#"));
        assert!(cue_token("/a#b/c#1").is_none());
        let braces = JobSpec {
            mesh: "/m/{{x}}.obj".into(),
            ..spec()
        };
        assert!(err(Engine::Openjd, braces).starts_with("--mesh "));
    }
}
