//! Panics that the simulator catches and turns into an error value (rapier's, on a world
//! restored from a corrupted snapshot) are not printed: a caught panic is an error value,
//! not noise on stderr.
//!
//! The process's panic hook is swapped only while a guarded call runs: the first thread to
//! enter [`catch`] takes the hook that is installed (the default one, or the program's)
//! and installs a silent one in its place; the last thread to leave puts the taken hook
//! back, so outside guarded calls the program's hook is its own, untouched. The silent
//! hook is thread-safe: it stays quiet only for a panic of a thread that is inside
//! [`catch`] (a thread-local depth), and hands every other thread's panic to the taken
//! hook, so a panic elsewhere in the program prints as it always did, even while a guarded
//! call runs on another thread. Nothing allocates (the silent hook is a function, the
//! taken one is moved), so a guarded physics step stays allocation-free.
//!
//! Left as a limit: a hook that another thread installs *while* a guarded call runs is
//! replaced by the taken one when the last guarded call ends.

use std::cell::Cell;
use std::panic::{AssertUnwindSafe, PanicHookInfo, catch_unwind};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, RwLock};

type Hook = Box<dyn Fn(&PanicHookInfo<'_>) + Sync + Send + 'static>;

thread_local! {
    /// Depth of [`catch`] on this thread.
    static QUIET: Cell<u32> = const { Cell::new(0) };
}

/// Threads inside [`catch`] (the silent hook is installed while it is above 0). Changed
/// without a lock while it stays above 0 (the common case: another thread is inside);
/// the transitions from and to 0, which swap the hooks, happen under [`SWAP`].
static ACTIVE: AtomicUsize = AtomicUsize::new(0);
/// Held while a thread takes ACTIVE from 0 or to 0 and swaps the hooks.
static SWAP: Mutex<()> = Mutex::new(());
/// The hook taken while the silent one is installed. Kept apart from [`ACTIVE`]: the
/// silent hook reads it while std holds its hook lock, and the thread swapping the hooks
/// never holds this lock while it waits for std's.
static TAKEN: RwLock<Option<Hook>> = RwLock::new(None);

fn silent(info: &PanicHookInfo<'_>) {
    if QUIET.with(Cell::get) > 0 {
        return;
    }
    let taken = TAKEN.read().unwrap_or_else(|e| e.into_inner());
    match taken.as_ref() {
        Some(hook) => hook(info),
        // Between the take and the store of `enter` (a moment): the default message.
        None => eprintln!("{info}"),
    }
}

fn enter() {
    // Fast path: another thread is inside, the silent hook is installed; join it.
    let mut n = ACTIVE.load(Ordering::Acquire);
    while n > 0 {
        match ACTIVE.compare_exchange_weak(n, n + 1, Ordering::AcqRel, Ordering::Acquire) {
            Ok(_) => return,
            Err(now) => n = now,
        }
    }
    let _swap = SWAP.lock().unwrap_or_else(|e| e.into_inner());
    // Under the lock nobody else moves ACTIVE from or to 0.
    if ACTIVE.load(Ordering::Acquire) == 0 {
        let hook = std::panic::take_hook();
        *TAKEN.write().unwrap_or_else(|e| e.into_inner()) = Some(hook);
        std::panic::set_hook(Box::new(silent));
    }
    ACTIVE.fetch_add(1, Ordering::AcqRel);
}

fn leave() {
    // Fast path: another thread stays inside; leave the hooks as they are.
    let mut n = ACTIVE.load(Ordering::Acquire);
    while n > 1 {
        match ACTIVE.compare_exchange_weak(n, n - 1, Ordering::AcqRel, Ordering::Acquire) {
            Ok(_) => return,
            Err(now) => n = now,
        }
    }
    let _swap = SWAP.lock().unwrap_or_else(|e| e.into_inner());
    if ACTIVE.fetch_sub(1, Ordering::AcqRel) == 1 {
        // Drops the silent hook (and restores the default one, if nothing was taken).
        drop(std::panic::take_hook());
        let taken = TAKEN.write().unwrap_or_else(|e| e.into_inner()).take();
        if let Some(hook) = taken {
            std::panic::set_hook(hook);
        }
    }
}

/// `catch_unwind(f)`, with no message printed for a panic of `f`.
pub(crate) fn catch<R>(f: impl FnOnce() -> R) -> std::thread::Result<R> {
    // std refuses to change the hook from a thread that is unwinding already (a guarded
    // call from a destructor during a panic): catch without the swap there.
    let swap = !std::thread::panicking();
    if swap {
        enter();
    }
    QUIET.with(|q| q.set(q.get() + 1));
    let result = catch_unwind(AssertUnwindSafe(f));
    QUIET.with(|q| q.set(q.get().saturating_sub(1)));
    if swap {
        leave();
    }
    result
}
