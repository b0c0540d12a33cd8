//! Interrupt safety: the first Ctrl-C (SIGINT, or SIGTERM) asks the run driver to stop after
//! the current step, write a final checkpoint and a `summary.json` with status
//! `interrupted`; a second one exits at once (status 130).
//!
//! The handler (the `ctrlc` crate: a dedicated thread woken by the signal, so no work is done
//! in signal context) only sets an [`AtomicBool`]; the driver reads it once per step with a
//! relaxed load, which costs nothing measurable against a step.

use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};

static REQUESTED: AtomicBool = AtomicBool::new(false);
static COUNT: AtomicU32 = AtomicU32::new(0);

/// Install the handler (once per process; later calls do nothing). Returns false if another
/// handler was installed already by someone else.
pub fn install() -> bool {
    static INSTALLED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *INSTALLED.get_or_init(|| {
        ctrlc::set_handler(|| {
            if COUNT.fetch_add(1, Ordering::SeqCst) == 0 {
                REQUESTED.store(true, Ordering::SeqCst);
                eprintln!(
                    "\ninterrupt: finishing the current step, then writing a checkpoint and summary.json \
                     (interrupt again to exit at once)"
                );
            } else {
                eprintln!("\ninterrupt: exiting at once");
                std::process::exit(130);
            }
        })
        .is_ok()
    })
}

/// Has an interrupt been requested?
#[inline]
pub fn requested() -> bool {
    REQUESTED.load(Ordering::Relaxed)
}

/// Ask the driver to stop after the current step, as a first Ctrl-C does (for embedding and
/// tests).
pub fn request() {
    REQUESTED.store(true, Ordering::SeqCst);
}
