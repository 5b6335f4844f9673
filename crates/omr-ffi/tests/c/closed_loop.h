/* The closed loop of closed_loop.c, for the two drivers. */
#ifndef OMR_CLOSED_LOOP_H
#define OMR_CLOSED_LOOP_H
#include <stddef.h>

/* Runs every instantiation's loop; returns the text it wrote (length in *len) and sets
 * *code to 0 when every check the C side makes held (bits 0..7 f32k25, 8..15 f64k25,
 * 16..23 f32k100, bit 24 the text buffer overflowed). */
const char *closed_loop_output(size_t *len, int *code);

#endif
