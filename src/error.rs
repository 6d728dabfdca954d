//! One error type for the whole library: a single line naming the file (when there is one) and
//! the problem, so the CLI can print it as is.

use std::fmt;
use std::path::Path;

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Error {
    message: String,
    /// Standard output's reader went away: nothing to report ([`Error::stdout_closed`]).
    stdout_closed: bool,
    /// The mesh's topology changes over time, in these words ([`Error::topology_changes`]): a
    /// run over several meshes skips that one instead of stopping.
    topology_change: Option<String>,
}

pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// An error not tied to one file (bad flags, inconsistent inputs).
    pub fn msg(message: impl Into<String>) -> Error {
        Error {
            message: message.into(),
            stdout_closed: false,
            topology_change: None,
        }
    }

    /// Standard output was closed by its reader (a pipe into `head`): the run stops, and the
    /// CLI exits quietly with status 0, as `cat` and ripgrep do, having printed what was read.
    pub fn stdout_closed() -> Error {
        Error {
            message: "standard output closed".to_string(),
            stdout_closed: true,
            topology_change: None,
        }
    }

    pub fn is_stdout_closed(&self) -> bool {
        self.stdout_closed
    }

    /// This error, marked as the mesh's topology changing over time (`why`, a short phrase).
    pub fn topology_changes(mut self, why: impl Into<String>) -> Error {
        self.topology_change = Some(why.into());
        self
    }

    /// How the topology changes, when that is what this error says.
    pub fn topology_change(&self) -> Option<&str> {
        self.topology_change.as_deref()
    }

    /// An error about one file: rendered as `path: problem`.
    pub fn file(path: impl AsRef<Path>, problem: impl fmt::Display) -> Error {
        Error::msg(format!("{}: {}", path.as_ref().display(), problem))
    }

    /// An I/O failure on `path`, phrased for a user.
    pub fn io(path: impl AsRef<Path>, err: &std::io::Error) -> Error {
        Error::file(path, Error::reason(err))
    }

    /// An I/O failure in words, without a path ("permission denied", "no space left on the device").
    pub fn reason(err: &std::io::Error) -> String {
        match (err.kind(), err.raw_os_error()) {
            (std::io::ErrorKind::NotFound, _) => "no such file".to_string(),
            (std::io::ErrorKind::PermissionDenied, _) => "permission denied".to_string(),
            (_, Some(libc::ENOSPC)) => "no space left on the device".to_string(),
            (_, Some(libc::EDQUOT)) => "disk quota exceeded".to_string(),
            (_, Some(libc::EROFS)) => "read-only file system".to_string(),
            (_, Some(libc::ENOTDIR)) => {
                "not a directory (a part of the path is a file)".to_string()
            }
            (_, Some(libc::ENAMETOOLONG)) => "the file name is too long".to_string(),
            (_, Some(libc::ELOOP)) => "too many levels of symbolic links".to_string(),
            _ => err.to_string(),
        }
    }

    pub fn message(&self) -> &str {
        &self.message
    }
}

/// Text from a file as a message quotes it: plain, in double quotes, without Rust's Debug
/// escaping (`"\\"` for a backslash, `"\u{feff}0"`); control characters become `?` so the message
/// stays one line, and more than 40 characters are cut with "…".
pub fn quoted(bytes: &[u8]) -> String {
    let text = String::from_utf8_lossy(bytes);
    let mut out = String::from("\"");
    for (i, c) in text.chars().enumerate() {
        if i == 40 {
            out.push('…');
            break;
        }
        out.push(if c.is_control() || c == '\u{feff}' {
            '?'
        } else {
            c
        });
    }
    out.push('"');
    out
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // Keep it on one line whatever the cause said.
        f.write_str(&self.message.replace('\n', " "))
    }
}

impl std::error::Error for Error {}
