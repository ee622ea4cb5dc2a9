//! One error type for the whole crate: every variant names the file and,
//! where there is one, the field, so the CLI can print a single line.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// A file was read but its contents are wrong; `field` says where.
    #[error("{}: {field}: {message}", path.display())]
    Invalid {
        path: PathBuf,
        field: String,
        message: String,
    },
    /// A setting is wrong, independent of any file (a CLI flag, say).
    #[error("{field}: {message}")]
    Setting { field: String, message: String },
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }

    pub fn invalid(
        path: impl Into<PathBuf>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        Error::Invalid {
            path: path.into(),
            field: field.into(),
            message: message.into(),
        }
    }

    pub fn setting(field: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Setting {
            field: field.into(),
            message: message.into(),
        }
    }

    /// Name the scene key that asked for a file's field (`key: field`; a
    /// bare "grid" becomes the key).
    pub fn for_key(self, key: &str) -> Self {
        match self {
            Error::Invalid {
                path,
                field,
                message,
            } => Error::Invalid {
                path,
                field: if field == "grid" {
                    key.to_string()
                } else {
                    format!("{key}: {field}")
                },
                message,
            },
            other => other,
        }
    }

    /// Attach a file to a setting error (validation of a scene read from `path`).
    pub fn in_file(self, path: impl Into<PathBuf>) -> Self {
        match self {
            Error::Setting { field, message } => Error::Invalid {
                path: path.into(),
                field,
                message,
            },
            other => other,
        }
    }
}
