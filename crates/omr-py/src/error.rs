//! `omr.OmrError`, the base class of omr's errors other than `ValueError`, `TypeError`,
//! `omr.BusyError` (`src/busy.rs`) and `KeyboardInterrupt`.

pyo3::create_exception!(
    omr,
    OmrError,
    pyo3::exceptions::PyException,
    "Base class of omr's errors other than ValueError and TypeError (a simulation that diverged, a fit that failed)."
);
