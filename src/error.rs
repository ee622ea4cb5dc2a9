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
    /// The caller stopped the render (Ctrl-C, a progress callback's answer).
    #[error("render cancelled")]
    Cancelled,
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

/// Text for a one-line message: control characters (newlines from a
/// multi-line parser message, bytes of a corrupt name) become visible escapes,
/// so a file's contents can never break the `murk: error:` line.
pub fn one_line(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for (i, line) in s.trim_end().lines().enumerate() {
        if i > 0 {
            out.push_str("; ");
        }
        for c in line.chars() {
            if c.is_control() {
                out.extend(c.escape_default());
            } else {
                out.push(c);
            }
        }
    }
    out
}

std::thread_local!(static QUIET: std::cell::Cell<u32> = const { std::cell::Cell::new(0) });

/// The panic hook, installed once: silent while this thread is inside
/// `catch_panic`, the default one elsewhere.
fn install_quiet_hook() {
    static HOOK: std::sync::Once = std::sync::Once::new();
    HOOK.call_once(|| {
        let prev = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            let quiet =
                QUIET.with(|q| q.get()) > 0 || QUIET_ALL.load(std::sync::atomic::Ordering::Relaxed);
            if !quiet {
                prev(info)
            }
        }));
    });
}

/// Run `f` and turn a panic (a dependency's, or a bug) into `Err(message)`,
/// with the panic text silenced on this thread: the last guard at importer
/// boundaries and around the CLI, never the first check.
pub fn catch_panic<T>(f: impl FnOnce() -> T) -> std::result::Result<T, String> {
    install_quiet_hook();
    QUIET.with(|q| q.set(q.get() + 1));
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    QUIET.with(|q| q.set(q.get() - 1));
    r.map_err(|p| {
        p.downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| p.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".into())
    })
}

/// Silence the panic text on every thread (the CLI: its worker threads'
/// panics reach `main`'s guard and print as one error line).
pub fn silence_panics() {
    install_quiet_hook();
    QUIET_ALL.store(true, std::sync::atomic::Ordering::Relaxed);
}

static QUIET_ALL: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
