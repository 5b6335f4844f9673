/*
 * One instantiation's whole C surface, for measuring its .text (scripts/text-size.sh):
 * linked freestanding with --gc-sections, so only what these calls reach is kept.
 * Build with -DOMR_SCALAR=f32|f64 -DOMR_INST=f32k25|f32k100|f64k25 -DOMR_T=float|double;
 * -DOMR_NONE builds the same program without a single omr call (the baseline).
 */
#include <stddef.h>
#include <stdint.h>

#include "omr.h"

void *memcpy(void *d, const void *s, size_t n);
void *memmove(void *d, const void *s, size_t n);
void *memset(void *d, int c, size_t n);
void _start(void);

void *memcpy(void *d, const void *s, size_t n) {
    volatile unsigned char *a = (volatile unsigned char *)d;
    const volatile unsigned char *b = (const volatile unsigned char *)s;
    size_t i;
    for (i = 0; i < n; i++) a[i] = b[i];
    return d;
}
void *memmove(void *d, const void *s, size_t n) {
    volatile unsigned char *a = (volatile unsigned char *)d;
    const volatile unsigned char *b = (const volatile unsigned char *)s;
    size_t i;
    if ((uintptr_t)a - (uintptr_t)b >= n) {
        for (i = 0; i < n; i++) a[i] = b[i];
    } else {
        for (i = n; i > 0; i--) a[i - 1] = b[i - 1];
    }
    return d;
}
void *memset(void *d, int c, size_t n) {
    volatile unsigned char *a = (volatile unsigned char *)d;
    size_t i;
    for (i = 0; i < n; i++) a[i] = (unsigned char)c;
    return d;
}

volatile double sink;

#ifdef OMR_NONE
void _start(void) {
    for (;;) {
    }
}
#else
#define CAT3(a, b, c) a##b##c
#define XCAT3(a, b, c) CAT3(a, b, c)
#define FN(x) XCAT3(omr_, OMR_INST, _##x)
#define TY(x) XCAT3(x, _, OMR_SCALAR)

static XCAT3(omr_, OMR_INST, ) ctrl;
static uint8_t state[16 << 10];

void _start(void) {
    TY(omr_config) cfg = XCAT3(omr_config_, OMR_SCALAR, _paper)();
    static TY(omr_input) in;
    TY(omr_output) out;
    TY(omr_allocation4) al;
    XCAT3(omr_wheels4_, OMR_SCALAR, ) w, w2;
    OMR_T angles[4] = {0.0, 1.6, 3.2, 4.7};
    size_t n = 0;
    FN(init)(&ctrl, &cfg, 0);
    XCAT3(omr_wheels4_, OMR_SCALAR, _mecanum)(0.2, 0.15, 0.05, 30.0, &w, 0);
    XCAT3(omr_wheels4_, OMR_SCALAR, _omni)(angles, 0.2, 0.05, 30.0, &w2, 0);
    FN(step)(&ctrl, &in, (OMR_T)0.001, &out);
    FN(step_wheels)(&ctrl, &in, (OMR_T)0.001, &w, &out, &al);
    FN(save)(&ctrl, state, sizeof state, &n);
    FN(load)(&ctrl, state, n);
    FN(reset)(&ctrl);
    sink = (double)out.tau[0] + (double)al.torques[0] + (double)omr_version()[0];
    for (;;) {
    }
}
#endif
