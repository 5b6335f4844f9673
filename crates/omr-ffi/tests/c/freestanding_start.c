/*
 * Freestanding driver of closed_loop.c (x86_64 Linux): no C library, no start files. It
 * provides the only C library functions the staticlib and the program may use, memcpy,
 * memmove and memset, and does its I/O through the write and exit_group system calls.
 * After the closed loop (stdout), it measures the stack high-water of each C function of
 * each instantiation on a painted stack and writes it to stderr ("stack f32k25 init N").
 * Built with -ffreestanding -nostdlib -static: a link that needs anything else fails.
 */
#include <stddef.h>
#include <stdint.h>

#include "closed_loop.h"
#include "omr.h"

void *memcpy(void *dst, const void *src, size_t n);
void *memmove(void *dst, const void *src, size_t n);
void *memset(void *dst, int c, size_t n);
void omr_freestanding_main(void);

/* Byte loops through volatile pointers, so that the compiler cannot turn them back into
 * calls to themselves. */
void *memcpy(void *dst, const void *src, size_t n) {
    volatile unsigned char *d = (volatile unsigned char *)dst;
    const volatile unsigned char *s = (const volatile unsigned char *)src;
    size_t i;
    for (i = 0; i < n; i++) d[i] = s[i];
    return dst;
}

void *memmove(void *dst, const void *src, size_t n) {
    volatile unsigned char *d = (volatile unsigned char *)dst;
    const volatile unsigned char *s = (const volatile unsigned char *)src;
    size_t i;
    if ((uintptr_t)d - (uintptr_t)s >= n) {
        for (i = 0; i < n; i++) d[i] = s[i];
    } else {
        for (i = n; i > 0; i--) d[i - 1] = s[i - 1];
    }
    return dst;
}

void *memset(void *dst, int c, size_t n) {
    volatile unsigned char *d = (volatile unsigned char *)dst;
    size_t i;
    for (i = 0; i < n; i++) d[i] = (unsigned char)c;
    return dst;
}

static long sys_write(int fd, const void *buf, size_t len) {
    long ret;
    __asm__ volatile("syscall"
                     : "=a"(ret)
                     : "a"(1L), "D"((long)fd), "S"(buf), "d"(len)
                     : "rcx", "r11", "memory");
    return ret;
}

static void sys_exit(int code) {
    for (;;) __asm__ volatile("syscall" : : "a"(231L), "D"((long)code) : "rcx", "r11", "memory");
}

/* The kernel enters with rsp 16-byte aligned and no return address. */
__asm__(".globl _start\n"
        ".type _start, @function\n"
        "_start:\n"
        "  xor %ebp, %ebp\n"
        "  and $-16, %rsp\n"
        "  call omr_freestanding_main\n"
        "  ud2\n");

/* ---- Stack high-water of each C function, by painting: written to stderr ---- */

#define PAINT 0xa5u
/* Bytes painted below the measuring frame, and the margin left for that frame's own call. */
#define DEPTH (256u << 10)
#define MARGIN 256u

static void put_dec(char *buf, size_t *n, size_t x) {
    char d[24];
    int k = 0;
    do {
        d[k++] = (char)('0' + x % 10u);
        x /= 10u;
    } while (x != 0);
    while (k > 0) buf[(*n)++] = d[--k];
}

static void report(const char *what, size_t bytes) {
    char line[96];
    size_t n = 0;
    const char *p = "stack ";
    while (*p) line[n++] = *p++;
    while (*what) line[n++] = *what++;
    line[n++] = ' ';
    put_dec(line, &n, bytes);
    line[n++] = '\n';
    sys_write(2, line, n);
}

/* The deepest byte below this frame that `fn` overwrote: its stack high-water (with the
 * call's return address and this frame's outgoing area, a few words). DEPTH if the paint
 * ran out (the figure is then only a lower bound). */
static size_t __attribute__((noinline)) stack_used(void (*fn)(void)) {
    volatile unsigned char *top = (volatile unsigned char *)__builtin_frame_address(0) - MARGIN;
    size_t i;
    for (i = 0; i < DEPTH; i++) top[-(ptrdiff_t)i - 1] = PAINT;
    fn();
    for (i = DEPTH; i > 0; i--) {
        if (top[-(ptrdiff_t)i] != PAINT) break;
    }
    return i + MARGIN;
}

#define MEASURE(INST, T, SC)                                                                      \
    static omr_##INST INST##_ctrl;                                                                \
    static omr_config_##SC INST##_cfg;                                                            \
    static omr_input_##SC INST##_in;                                                              \
    static omr_output_##SC INST##_out;                                                            \
    static omr_allocation4_##SC INST##_alloc;                                                     \
    static omr_wheels4_##SC INST##_wheels;                                                        \
    static uint8_t INST##_state[16u << 10];                                                       \
    static size_t INST##_n;                                                                       \
    static void INST##_init(void) { (void)omr_##INST##_init(&INST##_ctrl, &INST##_cfg, 0); }      \
    static void INST##_step(void) { (void)omr_##INST##_step(&INST##_ctrl, &INST##_in, (T)0.001, &INST##_out); } \
    static void INST##_step_wheels(void) {                                                        \
        (void)omr_##INST##_step_wheels(&INST##_ctrl, &INST##_in, (T)0.001, &INST##_wheels, &INST##_out, \
                                       &INST##_alloc);                                            \
    }                                                                                             \
    static void INST##_save(void) {                                                               \
        (void)omr_##INST##_save(&INST##_ctrl, INST##_state, sizeof INST##_state, &INST##_n);      \
    }                                                                                             \
    static void INST##_load(void) { (void)omr_##INST##_load(&INST##_ctrl, INST##_state, INST##_n); } \
    static void INST##_measure(void) {                                                            \
        int k;                                                                                    \
        size_t worst = 0;                                                                         \
        INST##_cfg = omr_config_##SC##_paper();                                                   \
        INST##_cfg.pd_enabled = 1;                                                                \
        INST##_cfg.divergence_enabled = 1;                                                        \
        INST##_cfg.dormancy_enabled = 1;                                                          \
        (void)omr_wheels4_##SC##_mecanum((T)0.228, (T)0.158, (T)0.0475, (T)30.0, &INST##_wheels, 0); \
        report(#INST " init", stack_used(INST##_init));                                           \
        /* Large errors, so that the robust term saturates and dormancy places neurons. */        \
        INST##_in.q_d[0] = (T)0.5;                                                                \
        INST##_in.dq_d[1] = (T)0.3;                                                               \
        for (k = 0; k < 100; k++) {                                                               \
            size_t a = stack_used(INST##_step), b = stack_used(INST##_step_wheels);               \
            if (a > worst) worst = a;                                                             \
            if (b > worst) worst = b;                                                             \
        }                                                                                         \
        report(#INST " step/step_wheels (worst of 200)", worst);                                  \
        report(#INST " save", stack_used(INST##_save));                                           \
        report(#INST " load", stack_used(INST##_load));                                           \
    }

MEASURE(f32k25, float, f32)
MEASURE(f32k100, float, f32)
MEASURE(f64k25, double, f64)

void omr_freestanding_main(void) {
    size_t len = 0;
    int code = 0;
    const char *text = closed_loop_output(&len, &code);
    while (len > 0) {
        long n = sys_write(1, text, len);
        if (n <= 0) sys_exit(125);
        text += n;
        len -= (size_t)n;
    }
    f32k25_measure();
    f32k100_measure();
    f64k25_measure();
    sys_exit(code == 0 ? 0 : 1);
}
