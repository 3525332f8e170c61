//! The host's error type: every message names the file, line, key or value at fault.
//!
//! `thiserror` is not a dependency of this project, so [`HostError`] writes its `Display` by hand.

use std::fmt;
use std::io;
use std::path::{Path, PathBuf};

use crate::config::ConfigError;

/// Everything that can go wrong on the host side of an experiment.
#[derive(Debug)]
#[non_exhaustive]
pub enum HostError {
    /// A configuration key is unknown, has the wrong type, or is out of range.
    Config(ConfigError),
    /// Reading, writing, creating or renaming a file failed.
    Io {
        /// What was being done ("read", "write", "create directory", ...).
        action: &'static str,
        /// The file or directory.
        path: PathBuf,
        /// The operating system's error.
        source: io::Error,
    },
    /// A file's content could not be understood.
    Parse {
        /// The file.
        path: PathBuf,
        /// The 1-based line, when known.
        line: Option<u64>,
        /// What is wrong.
        message: String,
    },
    /// Run directories that were given as one experiment do not belong together.
    Mismatch {
        /// What does not match, naming both directories and the keys or trials involved.
        message: String,
    },
    /// One or more trials failed; the others' files are kept.
    TrialsFailed {
        /// `(trial index, message)` for every failed trial.
        failures: Vec<(u64, String)>,
        /// The run directory, where the finished trials' files are.
        out: PathBuf,
    },
    /// The command line asks for something impossible (e.g. `--resume` with no `--out`).
    Usage(String),
    /// Drawing a figure failed.
    Plot {
        /// The figure file.
        path: PathBuf,
        /// The plotting backend's message.
        message: String,
    },
}

impl HostError {
    /// An [`HostError::Io`] for `action` on `path`.
    pub fn io(action: &'static str, path: &Path, source: io::Error) -> Self {
        HostError::Io {
            action,
            path: path.to_path_buf(),
            source,
        }
    }

    /// A [`HostError::Parse`] for `path`.
    pub fn parse(path: &Path, line: Option<u64>, message: impl Into<String>) -> Self {
        HostError::Parse {
            path: path.to_path_buf(),
            line,
            message: message.into(),
        }
    }
}

impl fmt::Display for HostError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            HostError::Config(e) => write!(f, "{e}"),
            HostError::Io {
                action,
                path,
                source,
            } => {
                write!(f, "cannot {action} {}: {source}", path.display())?;
                f.write_str(io_hint(action, source.kind()))
            }
            HostError::Parse {
                path,
                line: Some(line),
                message,
            } => write!(f, "{}: line {line}: {message}", path.display()),
            HostError::Parse {
                path,
                line: None,
                message,
            } => write!(f, "{}: {message}", path.display()),
            HostError::Mismatch { message } => write!(f, "{message}"),
            HostError::TrialsFailed { failures, out } => {
                write!(
                    f,
                    "{} trial(s) failed (finished trials are kept in {}):",
                    failures.len(),
                    out.display()
                )?;
                for (trial, message) in failures {
                    // Most trial messages already start with "trial K: ".
                    let own = format!("trial {trial}: ");
                    let message = message.strip_prefix(&own).unwrap_or(message);
                    write!(f, "\n  trial {trial}: {message}")?;
                }
                Ok(())
            }
            HostError::Usage(message) => write!(f, "{message}"),
            HostError::Plot { path, message } => {
                write!(f, "cannot draw {}: {message}", path.display())
            }
        }
    }
}

/// What to do about an I/O error, from what was being done and the error's kind ("" when
/// there is nothing useful to say).
fn io_hint(action: &str, kind: io::ErrorKind) -> &'static str {
    let reading = action.starts_with("read") || action.starts_with("list");
    match kind {
        io::ErrorKind::NotFound if reading => "; check the path",
        io::ErrorKind::NotFound => {
            "; its directory does not exist: create it first or choose another path"
        }
        io::ErrorKind::PermissionDenied if reading => "; check the file's permissions",
        io::ErrorKind::PermissionDenied => {
            "; choose a path you can write to, or change its permissions"
        }
        io::ErrorKind::IsADirectory => "; give a file name, not a directory",
        io::ErrorKind::StorageFull => "; free some space or choose another path",
        _ => "",
    }
}

impl std::error::Error for HostError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            HostError::Config(e) => Some(e),
            HostError::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

impl From<ConfigError> for HostError {
    fn from(e: ConfigError) -> Self {
        HostError::Config(e)
    }
}
