//! Saving and loading the adapted state (omr-core's persist format) and resetting it.

use omr_core::{Controller, PersistError, Real};

use crate::raw::{as_mut, as_ref};
use crate::status::omr_status;

pub(crate) fn persist_error(e: PersistError) -> omr_status {
    match e {
        PersistError::BufferTooSmall { .. } => omr_status::OMR_STATE_BUFFER_TOO_SMALL,
        PersistError::BadMagic => omr_status::OMR_STATE_BAD_MAGIC,
        PersistError::UnsupportedVersion { .. } => omr_status::OMR_STATE_UNSUPPORTED_VERSION,
        PersistError::ScalarMismatch { .. } | PersistError::SizeMismatch { .. } => omr_status::OMR_STATE_WRONG_SHAPE,
        PersistError::Truncated { .. } | PersistError::TrailingBytes { .. } => omr_status::OMR_STATE_BAD_LENGTH,
        PersistError::BadCrc { .. } => omr_status::OMR_STATE_BAD_CRC,
        PersistError::BadReserved { .. }
        | PersistError::NotFinite { .. }
        | PersistError::Negative { .. }
        | PersistError::BadWidth { .. }
        | PersistError::AboveWeightBound { .. }
        | PersistError::Inconsistent { .. }
        | PersistError::NotAPermutation { .. }
        | PersistError::OutOfRange { .. }
        | PersistError::BadFlag { .. }
        | PersistError::SleepingWithoutDormancy { .. } => omr_status::OMR_STATE_INVALID,
        _ => omr_status::OMR_OTHER,
    }
}

/// # Safety
/// `ctrl` null or initialised; `buf` null or valid for `len` byte writes, not overlapping
/// `ctrl`; `written` null or valid for one write.
pub(crate) unsafe fn save<T: Real, const K: usize>(
    ctrl: *const Controller<T, K>,
    buf: *mut u8,
    len: usize,
    written: *mut usize,
) -> omr_status {
    // SAFETY: forwarded contract.
    let Some(c) = (unsafe { as_ref(ctrl) }) else { return omr_status::OMR_BAD_POINTER };
    if buf.is_null() || len > isize::MAX as usize {
        return omr_status::OMR_BAD_POINTER;
    }
    // SAFETY: `buf` is non-null and valid for `len` bytes (the caller's contract), and
    // `len` fits `isize`.
    let bytes = unsafe { core::slice::from_raw_parts_mut(buf, len) };
    match c.save(bytes) {
        Ok(n) => {
            // SAFETY: forwarded contract.
            if let Some(w) = unsafe { as_mut(written) } {
                *w = n;
            }
            omr_status::OMR_OK
        }
        Err(e) => persist_error(e),
    }
}

/// # Safety
/// `ctrl` null or initialised; `buf` null or valid for `len` byte reads, not overlapping
/// `ctrl`.
pub(crate) unsafe fn load<T: Real, const K: usize>(
    ctrl: *mut Controller<T, K>,
    buf: *const u8,
    len: usize,
) -> omr_status {
    // SAFETY: forwarded contract.
    let Some(c) = (unsafe { as_mut(ctrl) }) else { return omr_status::OMR_BAD_POINTER };
    if buf.is_null() || len > isize::MAX as usize {
        return omr_status::OMR_BAD_POINTER;
    }
    // SAFETY: `buf` is non-null and valid for `len` bytes, and `len` fits `isize`.
    let bytes = unsafe { core::slice::from_raw_parts(buf, len) };
    match c.load(bytes) {
        Ok(()) => omr_status::OMR_OK,
        Err(e) => persist_error(e),
    }
}

/// # Safety
/// `ctrl` null or initialised.
pub(crate) unsafe fn reset<T: Real, const K: usize>(ctrl: *mut Controller<T, K>) -> omr_status {
    // SAFETY: forwarded contract.
    match unsafe { as_mut(ctrl) } {
        Some(c) => {
            c.reset();
            omr_status::OMR_OK
        }
        None => omr_status::OMR_BAD_POINTER,
    }
}
