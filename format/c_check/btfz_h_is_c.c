/* Compiled as C99 so btfz.h stays a C header (no C++ leaking in). */
#include "btfz/btfz.h"

int btfz_h_is_c(void) {
    btfz_file* f = 0;
    btfz_info info;
    const int r = btfz_open_memory(0, 0, 0, &f);
    (void)info;
    return r == BTFZ_OK ? 0 : r;
}
