/* Compiled as C99 so btfz.h and btfz_gpu_layout.h stay C headers (no C++ leaking in). */
#include "btfz/btfz.h"
#include "btfz/btfz_gpu_layout.h"

int btfz_h_is_c(void) {
    btfz_file* f = 0;
    btfz_info info;
    const int r = btfz_open_memory(0, 0, 0, &f);
    (void)info;
    if (BTFZ_GPU_MAGIC_VALUE != 0x7a667462u || BTFZ_GPU_HEADER_WORDS != 40u) return 1;
    return r == BTFZ_OK ? 0 : r;
}
