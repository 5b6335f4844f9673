//! Panics that the simulator catches and turns into an error value (rapier's, on a world
//! restored from a corrupted snapshot) are not printed: the process-wide panic hook is
//! wrapped, once, by one that stays silent while the panicking thread is inside
//! [`catch`], and calls the hook that was there before otherwise (the default one prints
//! the message and, with `RUST_BACKTRACE`, a backtrace). A program that installs a hook of
//! its own after the first catch replaces this one, and its hook then sees these panics.

use std::cell::Cell;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Once;

thread_local! {
    /// Depth of [`catch`] on this thread.
    static QUIET: Cell<u32> = const { Cell::new(0) };
}

static INSTALL: Once = Once::new();

/// `catch_unwind(f)`, with the panic hook silent for a panic of `f`.
pub(crate) fn catch<R>(f: impl FnOnce() -> R) -> std::thread::Result<R> {
    INSTALL.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if QUIET.with(Cell::get) == 0 {
                previous(info);
            }
        }));
    });
    QUIET.with(|q| q.set(q.get() + 1));
    let result = catch_unwind(AssertUnwindSafe(f));
    QUIET.with(|q| q.set(q.get().saturating_sub(1)));
    result
}
