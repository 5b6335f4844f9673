//! Ctrl-C during long native work (`fit`, `simulate`, `simulate_many`), which runs without
//! the GIL: Python's signal handler only sets a flag then, and the `KeyboardInterrupt` it
//! would raise waits for the call to return. The work loops ask [`Interrupt::poll`]
//! between chunks; at most every [`PERIOD`] it takes the GIL back briefly and runs the
//! pending handlers (`PyErr_CheckSignals`, pyo3's `Python::check_signals`), and an
//! exception they raise (`KeyboardInterrupt` for SIGINT) stops the work and is raised by
//! the call. Signals are only handled on Python's main thread, so a call made from another
//! thread runs on (`simulate_many`'s worker threads never poll: its calling thread does).

use std::time::{Duration, Instant};

use pyo3::prelude::*;

/// Work between two signal checks (also bounds how late a Ctrl-C is seen).
pub(crate) const PERIOD: Duration = Duration::from_millis(10);

/// The clock of the last check.
#[derive(Debug)]
pub(crate) struct Interrupt {
    last: Instant,
}

impl Interrupt {
    pub(crate) fn new() -> Self {
        Self { last: Instant::now() }
    }

    /// `Err` (the handler's exception) if a signal handler raised since the last check.
    /// Cheap when called often: the GIL is taken once per [`PERIOD`].
    #[inline]
    pub(crate) fn poll(&mut self) -> PyResult<()> {
        if self.last.elapsed() < PERIOD {
            return Ok(());
        }
        self.last = Instant::now();
        Python::attach(|py| py.check_signals())
    }
}

/// An [`Interrupt`] as a `keep_going` callback (omr-core's `fit_with`): false once a
/// handler raised, the exception kept in `err` for the caller to raise.
pub(crate) fn keep_going<'a>(check: &'a mut Interrupt, err: &'a mut Option<PyErr>) -> impl FnMut() -> bool + 'a {
    move || match check.poll() {
        Ok(()) => true,
        Err(e) => {
            *err = Some(e);
            false
        }
    }
}

/// An omr-sim [`Observer`](omr_sim::Observer) that shows every step to `inner` (the MCAP
/// logger of `simulate(log=...)`) and polls an [`Interrupt`] after it: a pending
/// `KeyboardInterrupt` ends the run (omr-sim sees an output error, so the partial log is
/// removed) and is kept in `err` for the caller to raise instead.
pub(crate) struct Stoppable<'a, O> {
    inner: O,
    check: Interrupt,
    err: &'a mut Option<PyErr>,
}

impl<'a, O> Stoppable<'a, O> {
    pub(crate) fn new(inner: O, err: &'a mut Option<PyErr>) -> Self {
        Self { inner, check: Interrupt::new(), err }
    }
}

impl<O: omr_sim::Observer> omr_sim::Observer for Stoppable<'_, O> {
    fn start(&mut self, sim: &omr_sim::Simulation<'_>) -> Result<(), omr_sim::RunError> {
        self.inner.start(sim)
    }

    fn step(&mut self, sim: &omr_sim::Simulation<'_>) -> Result<(), omr_sim::RunError> {
        self.inner.step(sim)?;
        self.check.poll().map_err(|e| {
            *self.err = Some(e);
            omr_sim::RunError::output("log", "interrupted")
        })
    }

    fn finish(&mut self, run: &omr_sim::Run) -> Result<(), omr_sim::RunError> {
        self.inner.finish(run)
    }
}
