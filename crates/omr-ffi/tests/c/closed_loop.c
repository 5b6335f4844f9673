/*
 * omr-ffi's closed-loop test program: the loop of tests/firmware (plant, mecanum wheels, a
 * NaN step, dt = 0, save / load / corrupt load, reset) through the C ABI, for f32 K = 25
 * (the paper's config), f64 K = 25 (PD assist, divergence monitor and dormancy on) and
 * f32 K = 100 (dormancy on). It writes every value as text (closed_loop_output) for
 * crates/omr-ffi/tests/it/c_program.rs, which requires it bit for bit equal to the same
 * loop run through omr-core.
 *
 * Freestanding: no C library header beyond stddef.h and stdint.h, and no library call but
 * memcpy (the drivers hosted_main.c and freestanding_start.c do the I/O).
 */
#include <stddef.h>
#include <stdint.h>

#include "omr.h"
#include "closed_loop.h"

void *memcpy(void *dst, const void *src, size_t n);

#define STEPS 1000ul

static char text[8u << 20];
static size_t text_len;
static int text_overflow;

static void put_char(char c) {
    if (text_len < sizeof text) {
        text[text_len++] = c;
    } else {
        text_overflow = 1;
    }
}

static void put_str(const char *s) {
    while (*s != '\0') put_char(*s++);
}

static const char HEX[] = "0123456789abcdef";

/* " " and 16 hex digits. */
static void put_hex(uint64_t x) {
    int i;
    put_char(' ');
    for (i = 60; i >= 0; i -= 4) put_char(HEX[(x >> i) & 15u]);
}

static void put_real(double x) {
    uint64_t bits;
    memcpy(&bits, &x, sizeof bits);
    put_hex(bits);
}

static void put_byte(uint8_t b) {
    put_char(HEX[b >> 4]);
    put_char(HEX[b & 15u]);
}

static void put_end(void) {
    put_char('\n');
}

static int same_bytes(const void *a, const void *b, size_t n) {
    const unsigned char *x = (const unsigned char *)a;
    const unsigned char *y = (const unsigned char *)b;
    size_t i;
    for (i = 0; i < n; i++) {
        if (x[i] != y[i]) return 0;
    }
    return 1;
}

/* A quiet NaN without math.h: the bits of the double NaN the Rust mirror uses. */
static double nan_bits(void) {
    const uint64_t bits = 0x7ff8000000000000ull;
    double x;
    memcpy(&x, &bits, sizeof x);
    return x;
}

#define CAT2(a, b) a##_##b
#define CAT(a, b) CAT2(a, b)

/* ---- f32, K = 25, the paper's config ---- */
#define T float
#define NAME(x) CAT(x, f32k25)
#define FN(x) CAT(omr_f32k25, x)
#define CTRL omr_f32k25
#define CONFIG omr_config_f32
#define CONFIG_PAPER omr_config_f32_paper
#define CONFIG_TWEAK(cfg) ((void)(cfg))
#define INPUT omr_input_f32
#define OUTPUT omr_output_f32
#define ALLOC omr_allocation4_f32
#define WHEELS omr_wheels4_f32
#define MECANUM omr_wheels4_f32_mecanum
#define STATE_BYTES OMR_F32K25_STATE_BYTES
#define LABEL "instantiation f32k25 paper"
#define nan_value() ((T)nan_bits())
#include "closed_loop_body.h"
#undef T
#undef NAME
#undef FN
#undef CTRL
#undef CONFIG
#undef CONFIG_PAPER
#undef CONFIG_TWEAK
#undef INPUT
#undef OUTPUT
#undef ALLOC
#undef WHEELS
#undef MECANUM
#undef STATE_BYTES
#undef LABEL

/* ---- f64, K = 25, every option on ---- */
#define T double
#define NAME(x) CAT(x, f64k25)
#define FN(x) CAT(omr_f64k25, x)
#define CTRL omr_f64k25
#define CONFIG omr_config_f64
#define CONFIG_PAPER omr_config_f64_paper
#define CONFIG_TWEAK(cfg) ((cfg).pd_enabled = 1, (cfg).divergence_enabled = 1, (cfg).dormancy_enabled = 1)
#define INPUT omr_input_f64
#define OUTPUT omr_output_f64
#define ALLOC omr_allocation4_f64
#define WHEELS omr_wheels4_f64
#define MECANUM omr_wheels4_f64_mecanum
#define STATE_BYTES OMR_F64K25_STATE_BYTES
#define LABEL "instantiation f64k25 pd+divergence+dormancy"
#include "closed_loop_body.h"
#undef T
#undef NAME
#undef FN
#undef CTRL
#undef CONFIG
#undef CONFIG_PAPER
#undef CONFIG_TWEAK
#undef INPUT
#undef OUTPUT
#undef ALLOC
#undef WHEELS
#undef MECANUM
#undef STATE_BYTES
#undef LABEL

/* ---- f32, K = 100, dormancy on ---- */
#define T float
#define NAME(x) CAT(x, f32k100)
#define FN(x) CAT(omr_f32k100, x)
#define CTRL omr_f32k100
#define CONFIG omr_config_f32
#define CONFIG_PAPER omr_config_f32_paper
#define CONFIG_TWEAK(cfg) ((cfg).dormancy_enabled = 1)
#define INPUT omr_input_f32
#define OUTPUT omr_output_f32
#define ALLOC omr_allocation4_f32
#define WHEELS omr_wheels4_f32
#define MECANUM omr_wheels4_f32_mecanum
#define STATE_BYTES OMR_F32K100_STATE_BYTES
#define LABEL "instantiation f32k100 dormancy"
#include "closed_loop_body.h"

const char *closed_loop_output(size_t *len, int *code) {
    int c = 0;
    text_len = 0;
    text_overflow = 0;
    c |= run_f32k25();
    c |= run_f64k25() << 8;
    c |= run_f32k100() << 16;
    if (text_overflow) c |= 1 << 24;
    *len = text_len;
    *code = c;
    return text;
}
