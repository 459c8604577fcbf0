//! Ctrl-C: stop at once, remove the partial output files being written (so
//! that no file is left truncated or half-replaced), say so, exit 130.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Temporary files being written (see `output::write_atomically`).
static PARTIAL: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Install the Ctrl-C handler (once, at start-up; a failure to install it
/// leaves the default behaviour, which also stops the program).
pub fn install() {
    let _ = ctrlc::set_handler(|| {
        let partial = PARTIAL.lock().map(|p| p.clone()).unwrap_or_default();
        for p in &partial {
            let _ = std::fs::remove_file(p);
        }
        eprintln!("\ninterrupted: stopped; no output file was changed by the unfinished work");
        std::process::exit(130);
    });
}

/// A temporary file registered for removal on Ctrl-C while it lives.
pub struct Partial(PathBuf);

impl Partial {
    /// Register `path`.
    pub fn new(path: &Path) -> Self {
        if let Ok(mut p) = PARTIAL.lock() {
            p.push(path.to_path_buf());
        }
        Self(path.to_path_buf())
    }
}

impl Drop for Partial {
    fn drop(&mut self) {
        if let Ok(mut p) = PARTIAL.lock() {
            p.retain(|q| *q != self.0);
        }
    }
}
