/* Hosted driver of closed_loop.c: writes its text to stdout, exits with its code. */
#include <stdio.h>

#include "closed_loop.h"

int main(void) {
    size_t len = 0;
    int code = 0;
    const char *text = closed_loop_output(&len, &code);
    if (fwrite(text, 1, len, stdout) != len) return 125;
    if (fflush(stdout) != 0) return 125;
    return code == 0 ? 0 : 1;
}
