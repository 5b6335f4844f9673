//! Raw pointers from C, checked for null and alignment before use.

/// `p` as a shared reference, if it is non-null and aligned.
///
/// # Safety
/// A non-null aligned `p` points to a valid `U` that nothing mutates during `'a`.
pub(crate) unsafe fn as_ref<'a, U>(p: *const U) -> Option<&'a U> {
    // SAFETY: null and misaligned pointers are excluded; the caller vouches for the rest.
    if p.is_aligned() { unsafe { p.as_ref() } } else { None }
}

/// `p` as an exclusive reference, if it is non-null and aligned.
///
/// # Safety
/// A non-null aligned `p` points to a valid `U` that nothing else accesses during `'a`.
pub(crate) unsafe fn as_mut<'a, U>(p: *mut U) -> Option<&'a mut U> {
    // SAFETY: as `as_ref`.
    if p.is_aligned() { unsafe { p.as_mut() } } else { None }
}
