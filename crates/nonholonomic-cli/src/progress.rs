//! A spinner on standard error for work that takes a while: shown only on a
//! terminal, and only after a second, so quick commands print nothing extra.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Shows "⠋ planning … 3s" until dropped (then clears its line).
pub struct Spinner {
    bar: ProgressBar,
    done: Arc<AtomicBool>,
    waiter: Option<JoinHandle<()>>,
}

impl Spinner {
    /// Start (hidden for the first second) with `message`.
    pub fn start(message: &str) -> Self {
        let bar = ProgressBar::with_draw_target(None, ProgressDrawTarget::hidden());
        bar.set_style(
            ProgressStyle::with_template("{spinner} {msg} … {elapsed} (Ctrl-C stops)")
                .unwrap_or_else(|_| ProgressStyle::default_spinner()),
        );
        bar.set_message(message.to_string());
        let done = Arc::new(AtomicBool::new(false));
        let (b, d) = (bar.clone(), done.clone());
        let waiter = std::thread::spawn(move || {
            std::thread::park_timeout(Duration::from_secs(1));
            if !d.load(Ordering::SeqCst) {
                b.set_draw_target(ProgressDrawTarget::stderr());
                b.enable_steady_tick(Duration::from_millis(120));
            }
        });
        Self {
            bar,
            done,
            waiter: Some(waiter),
        }
    }
}

impl Drop for Spinner {
    fn drop(&mut self) {
        self.done.store(true, Ordering::SeqCst);
        if let Some(w) = self.waiter.take() {
            w.thread().unpark();
            let _ = w.join();
        }
        self.bar.finish_and_clear();
    }
}
