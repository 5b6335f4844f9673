//! The bare runtime every firmware-shaped binary of this crate shares: the entry point,
//! the two Linux syscalls they use, panic-free printing (no `core::fmt`: its float formatting keeps
//! panic paths that would fail the link proof), the memory routines the compiler emits
//! calls to, a painted stack to measure stack high-water marks, and the panic handler
//! that turns any surviving panic path into a link error.
//!
//! Only x86_64 Linux is supported (the syscalls and the entry point are written for it).
//! Each binary defines `extern "C" fn firmware_main() -> !` at its crate root.

#![allow(dead_code)]

// The process entry point. The kernel enters with `rsp` 16-byte aligned and no return
// address; a Rust function expects `rsp + 8` aligned, so call into Rust from assembly.
#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
core::arch::global_asm!(
    ".globl _start",
    ".type _start, @function",
    "_start:",
    "xor ebp, ebp",
    "and rsp, -16",
    "call {main}",
    "ud2",
    main = sym crate::firmware_main,
);

/// Writes to file descriptor 1 with the `write` syscall, without `core::fmt`.
pub struct Out;

impl Out {
    /// Writes `s` (best effort: a failed write drops the rest).
    pub fn str(&mut self, s: &str) -> &mut Self {
        let mut bytes = s.as_bytes();
        while !bytes.is_empty() {
            let n = write(1, bytes);
            match usize::try_from(n).ok().and_then(|n| bytes.get(n..)) {
                Some(rest) if n > 0 => bytes = rest,
                _ => break,
            }
        }
        self
    }

    /// Writes `x` in decimal.
    pub fn u64(&mut self, mut x: u64) -> &mut Self {
        let mut buf = [0u8; 20];
        let mut start = buf.len();
        for slot in buf.iter_mut().rev() {
            *slot = b'0' + (x % 10) as u8;
            start -= 1;
            x /= 10;
            if x == 0 {
                break;
            }
        }
        let digits = buf.get(start..).unwrap_or(&[]);
        self.str(core::str::from_utf8(digits).unwrap_or("?"))
    }

    /// Writes `x` in decimal, with its sign.
    pub fn i64(&mut self, x: i64) -> &mut Self {
        if x < 0 {
            self.str("-");
        }
        self.u64(x.unsigned_abs())
    }

    /// Writes `x` with `decimals` digits after the point (up to 9), rounded; `nan`,
    /// `inf` or `big` when it does not fit.
    pub fn fixed(&mut self, x: f64, decimals: u32) -> &mut Self {
        let decimals = decimals.min(9);
        if x.is_nan() {
            return self.str("nan");
        }
        if x < 0.0 {
            self.str("-");
        }
        let a = if x < 0.0 { -x } else { x };
        if a.is_infinite() {
            return self.str("inf");
        }
        let scale = 10u64.pow(decimals);
        let scaled = a * scale as f64 + 0.5;
        if scaled >= 1.8e19 {
            return self.str("big");
        }
        let n = scaled as u64;
        self.u64(n / scale);
        if decimals > 0 {
            self.str(".");
            let frac = n % scale;
            let mut div = scale / 10;
            while div > 0 {
                self.u64(frac / div % 10);
                div /= 10;
            }
        }
        self
    }

    /// Writes `x` as `0x` and two hex digits.
    pub fn hex8(&mut self, x: u8) -> &mut Self {
        const HEX: &[u8; 16] = b"0123456789abcdef";
        let d = [b'0', b'x', HEX[usize::from(x >> 4)], HEX[usize::from(x & 15)]];
        self.str(core::str::from_utf8(&d).unwrap_or("?"))
    }
}

#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
pub fn write(fd: i32, buf: &[u8]) -> isize {
    let ret: isize;
    // SAFETY: `write(fd, buf, len)` reads `len` bytes from `buf`, which is a valid slice.
    unsafe {
        core::arch::asm!(
            "syscall",
            inlateout("rax") 1isize => ret,
            in("rdi") fd as isize,
            in("rsi") buf.as_ptr(),
            in("rdx") buf.len(),
            lateout("rcx") _,
            lateout("r11") _,
            options(nostack),
        );
    }
    ret
}

#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
pub fn exit(code: i32) -> ! {
    // SAFETY: `exit_group` (231) ends the process and does not return.
    unsafe {
        core::arch::asm!("syscall", in("rax") 231isize, in("rdi") code as isize, options(noreturn, nostack));
    }
}

/// Exit code when the panic handler runs (only in a `diagnose-panics` build: otherwise a
/// binary that could reach it does not link).
pub const PANICKED: i32 = 1 << 7;

#[cfg(not(feature = "diagnose-panics"))]
unsafe extern "C" {
    /// Defined nowhere: as long as a panic path survives the optimizer, the panic handler
    /// is reachable, refers to this symbol, and the link fails with "undefined reference
    /// to `omr_panic_path_survives_in_link`". `tests/tests/firmware.rs` then rebuilds with
    /// the `diagnose-panics` feature and names the functions that still call into
    /// `core::panicking`.
    fn omr_panic_path_survives_in_link() -> !;
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    #[cfg(not(feature = "diagnose-panics"))]
    // SAFETY: never called: a binary in which it could be is refused by the linker.
    unsafe {
        omr_panic_path_survives_in_link()
    }
    #[cfg(feature = "diagnose-panics")]
    omr_panic_stub()
}

/// The panic handler's target in a `diagnose-panics` build: the root of the call graph
/// that `tests/tests/firmware.rs` walks back to name the panic sites.
#[cfg(feature = "diagnose-panics")]
#[unsafe(no_mangle)]
#[inline(never)]
pub extern "C" fn omr_panic_stub() -> ! {
    Out.str("omr-firmware-check: panicked\n");
    exit(PANICKED)
}

/// The host's prebuilt `core` is compiled with unwinding and refers to this symbol even
/// under `panic = "abort"`; nothing ever calls it.
#[unsafe(no_mangle)]
pub extern "C" fn rust_eh_personality() {}

/// A separate stack for measuring how deep a call goes: painted with a pattern, entered by
/// switching `rsp` to its top, scanned afterwards for the lowest word that changed. 1 MiB:
/// `Controller::<f64, 400>::new` moves a 130 KB controller through a few frames.
pub mod stack {
    const WORDS: usize = 1 << 17;
    const PATTERN: u64 = 0xa5c3_5a3c_c35a_3ca5;

    #[repr(C, align(16))]
    struct Stack([u64; WORDS]);

    static mut STACK: Stack = Stack([0; WORDS]);

    fn base() -> *mut u64 {
        // SAFETY: only a raw pointer is made; every access below is through it, on the
        // only thread.
        unsafe { core::ptr::addr_of_mut!(STACK.0).cast::<u64>() }
    }

    /// Fills the whole stack with the pattern: the high-water mark starts at 0.
    pub fn paint() {
        let p = base();
        for i in 0..WORDS {
            // SAFETY: `i < WORDS`, inside the static.
            unsafe { p.add(i).write_volatile(PATTERN) };
        }
    }

    /// Bytes of the stack written since the last [`paint`]: from its top down to the
    /// lowest word that no longer holds the pattern.
    pub fn high_water() -> usize {
        let p = base();
        let mut i = 0;
        // SAFETY: `i < WORDS`, inside the static.
        while i < WORDS && unsafe { p.add(i).read_volatile() } == PATTERN {
            i += 1;
        }
        (WORDS - i) * 8
    }

    /// Runs `f` on the painted stack (its top, 16-byte aligned), then returns to the
    /// caller's stack.
    #[cfg(all(target_arch = "x86_64", target_os = "linux"))]
    pub fn run<F: FnMut()>(f: &mut F) {
        extern "C" fn trampoline<F: FnMut()>(f: *mut F) {
            // SAFETY: `run` passes a pointer to a live `F` it holds exclusively.
            unsafe { (*f)() }
        }
        // SAFETY: the top of the static, 16-byte aligned (the struct's alignment, and
        // `WORDS * 8` is a multiple of 16); `f` is live for the whole call. The callee
        // sees a normal C call: `rsp + 8` aligned at entry, `rdi` its argument. `r12`
        // (callee-saved, so preserved by the callee) carries our `rsp` across it.
        unsafe {
            let top = base().add(WORDS);
            core::arch::asm!(
                "mov r12, rsp",
                "mov rsp, {top}",
                "call {tramp}",
                "mov rsp, r12",
                top = in(reg) top,
                tramp = sym trampoline::<F>,
                in("rdi") f as *mut F,
                out("r12") _,
                clobber_abi("C"),
            );
        }
    }
}

// Firmware links no C library (rustc passes `-nodefaultlibs`), so the memory routines that
// the compiler emits calls to come from here, as they would from a board support package.
// Written with string instructions: a plain Rust loop could be turned back into a call
// to the very function it implements.

/// `memcpy`: copies `n` bytes from `src` to `dst` (non-overlapping).
///
/// # Safety
/// The C contract: both ranges valid for `n` bytes and not overlapping.
#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn memcpy(dst: *mut u8, src: *const u8, n: usize) -> *mut u8 {
    // SAFETY: the caller guarantees the C contract; the direction flag is clear per the ABI.
    unsafe {
        core::arch::asm!(
            "rep movsb",
            inout("rcx") n => _,
            inout("rdi") dst => _,
            inout("rsi") src => _,
            options(nostack, preserves_flags),
        );
    }
    dst
}

/// `memmove`: copies `n` bytes from `src` to `dst`; the ranges may overlap.
///
/// # Safety
/// The C contract: both ranges valid for `n` bytes.
#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn memmove(dst: *mut u8, src: *const u8, n: usize) -> *mut u8 {
    if (dst as usize).wrapping_sub(src as usize) >= n {
        // Forward copy is safe: dst is below src or past the end of src.
        // SAFETY: forwarded contract.
        return unsafe { memcpy(dst, src, n) };
    }
    // Backward copy, from the last byte down.
    // SAFETY: the caller guarantees the C contract; the direction flag is restored.
    unsafe {
        core::arch::asm!(
            "std",
            "rep movsb",
            "cld",
            inout("rcx") n => _,
            inout("rdi") dst.wrapping_add(n).wrapping_sub(1) => _,
            inout("rsi") src.wrapping_add(n).wrapping_sub(1) => _,
            options(nostack),
        );
    }
    dst
}

/// `memset`: fills `n` bytes at `dst` with the low byte of `c`.
///
/// # Safety
/// The C contract: the range valid for `n` bytes.
#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn memset(dst: *mut u8, c: i32, n: usize) -> *mut u8 {
    // SAFETY: the caller guarantees the C contract; the direction flag is clear per the ABI.
    unsafe {
        core::arch::asm!(
            "rep stosb",
            inout("rcx") n => _,
            inout("rdi") dst => _,
            in("al") c as u8,
            options(nostack, preserves_flags),
        );
    }
    dst
}

/// `memcmp`: compares `n` bytes.
///
/// # Safety
/// The C contract: both ranges valid for `n` bytes.
#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn memcmp(a: *const u8, b: *const u8, n: usize) -> i32 {
    let mut i = 0;
    while i < n {
        // SAFETY: i < n and both ranges are valid for n bytes.
        let (x, y) = unsafe { (core::ptr::read_volatile(a.add(i)), core::ptr::read_volatile(b.add(i))) };
        if x != y {
            return i32::from(x) - i32::from(y);
        }
        i += 1;
    }
    0
}

/// `bcmp`: like `memcmp`, only equality matters.
///
/// # Safety
/// The C contract: both ranges valid for `n` bytes.
#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn bcmp(a: *const u8, b: *const u8, n: usize) -> i32 {
    // SAFETY: forwarded contract.
    unsafe { memcmp(a, b, n) }
}
