//! Progress display: a spinner on a terminal for work that takes more than a second, nothing
//! otherwise (pipes, CI, non-zero ranks).

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::time::Duration;

/// Whether this process may draw progress: stderr is a terminal and this is MPI rank 0.
pub fn enabled() -> bool {
    std::io::stderr().is_terminal() && crate::launch::env_rank() == 0
}

/// Run `f`, showing a spinner labelled `what` if it takes more than a second.
pub fn while_busy<T>(what: &str, f: impl FnOnce() -> T) -> T {
    if !enabled() {
        return f();
    }
    let bar = ProgressBar::hidden();
    let label = what.to_string();
    let handle = {
        let bar = bar.clone();
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_secs(1));
            if !bar.is_finished() {
                bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
                bar.set_style(
                    ProgressStyle::with_template("{spinner} {msg} {elapsed}")
                        .unwrap_or_else(|_| ProgressStyle::default_spinner()),
                );
                bar.set_message(label);
                bar.enable_steady_tick(Duration::from_millis(120));
            }
        })
    };
    let out = f();
    bar.finish_and_clear();
    drop(handle);
    out
}
