//! Progress bars for long work (indicatif), drawn on stderr only when it is a terminal so that
//! logs and pipes stay clean. `POWERJAM_NO_PROGRESS=1` hides them everywhere.
//!
//! Library kernels report progress through the [`Progress`] trait, so their signatures do not
//! name the bar crate; an indicatif bar is one implementation.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A bar of `len` steps with a message; hidden when stderr is not a terminal.
pub fn bar(len: u64, msg: &str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    if std::env::var_os("POWERJAM_NO_PROGRESS").is_some() {
        pb.set_draw_target(ProgressDrawTarget::hidden());
    }
    pb.set_style(
        ProgressStyle::with_template(
            "{msg:>12} [{elapsed_precise}] {wide_bar} {pos}/{len} ({eta}) {prefix}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    pb.set_message(msg.to_string());
    pb
}

/// A spinner with a message, for work of unknown length.
pub fn spinner(msg: &str) -> ProgressBar {
    let pb = ProgressBar::new_spinner();
    if std::env::var_os("POWERJAM_NO_PROGRESS").is_some() {
        pb.set_draw_target(ProgressDrawTarget::hidden());
    }
    pb.set_message(msg.to_string());
    pb
}

/// Something that counts finished work (a progress bar, a counter). Kernels call
/// [`Progress::inc`] from any thread.
pub trait Progress: Sync {
    /// `n` more units are done.
    fn inc(&self, n: u64);
}

impl Progress for ProgressBar {
    fn inc(&self, n: u64) {
        ProgressBar::inc(self, n)
    }
}

impl Progress for std::sync::atomic::AtomicU64 {
    fn inc(&self, n: u64) {
        self.fetch_add(n, std::sync::atomic::Ordering::Relaxed);
    }
}
