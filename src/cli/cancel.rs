//! Ctrl-C during `murk render`: the first stops the render at the next
//! tile (`render::render_cancellable`), so no output is written and the
//! process exits 130 with one line; a second ends the process at once.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::OnceLock;

static CANCEL: AtomicBool = AtomicBool::new(false);
static INSTALLED: OnceLock<()> = OnceLock::new();

/// The render's cancel flag, with the SIGINT handler installed on first use.
pub fn flag() -> &'static AtomicBool {
    INSTALLED.get_or_init(|| {
        // Without a handler (a sandbox refusing it) Ctrl-C keeps its
        // default, ending the process; the temp-file writes still leave no
        // half-written output.
        let _ = ctrlc::set_handler(|| {
            if CANCEL.swap(true, Ordering::SeqCst) {
                std::process::exit(130);
            }
        });
    });
    &CANCEL
}
