//! A file or directory that cannot be read, written or made: the one I/O error of the
//! experiment and report crates, so that every such message reads the same, and `main` finds
//! the `std::io::Error` in the chain (a full disk is a failed run, exit status 1).

use std::path::{Path, PathBuf};

/// `cannot ACTION PATH`, with the OS's reason as its source (shown after it, as `: reason`).
#[derive(Debug, thiserror::Error)]
#[error("cannot {action} {}", path.display())]
pub struct FileError {
    pub action: &'static str,
    pub path: PathBuf,
    #[source]
    pub source: std::io::Error,
}

impl FileError {
    /// The error of trying to `action` `path`, for `map_err`.
    pub fn of(action: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.to_path_buf();
        move |source| FileError { action, path, source }
    }

    /// As an I/O error of the same kind (a full disk stays a full disk), for functions that
    /// return `std::io::Result`; the OS's reason stays its source.
    pub fn into_io(self) -> std::io::Error {
        std::io::Error::new(self.source.kind(), self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_message_names_the_action_and_path_and_the_reason_is_its_source() {
        let error = FileError::of("write", Path::new("out/report.md"))(std::io::Error::other("disk full"));
        assert_eq!(error.to_string(), "cannot write out/report.md");
        let source = std::error::Error::source(&error).map(|s| s.to_string());
        assert_eq!(source.as_deref(), Some("disk full"));
    }
}
