/*
 * Freestanding driver of closed_loop.c (x86_64 Linux): no C library, no start files. It
 * provides the only C library functions the staticlib and the program may use, memcpy,
 * memmove and memset, and does its I/O through the write and exit_group system calls.
 * Built with -ffreestanding -nostdlib -static: a link that needs anything else fails.
 */
#include <stddef.h>
#include <stdint.h>

#include "closed_loop.h"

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
    sys_exit(code == 0 ? 0 : 1);
}
