/*
 * Defines the symbol the link-check staticlib's panic handler calls, so that a program
 * whose plain link failed (a panic path survived) links anyway and its panic sites can be
 * listed from the disassembly (crates/omr-ffi/tests/it/panic_sites.rs). Never in a real
 * program: there the undefined reference is the point.
 */
void omr_link_check_no_panic_path(void);
void omr_link_check_no_panic_path(void) {
    for (;;) {
    }
}
