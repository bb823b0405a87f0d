// consumer.cpp: the C++ API of an installed btfz: read a material, evaluate it with btfz::Evaluator
// and compare with the C API on every texel at sampled directions.
//   consumer_cpp FILE.btfz            exit 0 when they agree exactly
#include <cstdio>

#include "btfz/btfz.h"
#include "btfz/evaluate.hpp"
#include "btfz/format.hpp"

int main(int argc, char** argv) {
    if (argc != 2) return 1;
    try {
        const btfz::Material m = btfz::read_material(argv[1]);
        const btfz::Evaluator ev(m);
        btfz_file* f = nullptr;
        if (btfz_open_file(argv[1], nullptr, &f) != BTFZ_OK) return 2;
        unsigned differ = 0, n = 0;
        for (uint32_t y = 0; y < m.height; ++y)
            for (uint32_t x = 0; x < m.width; ++x) {
                float a[3], b[3];
                ev.rgb(x, y, 0, 0, a);
                btfz_eval_sampled(f, x, y, 0, 0, b);
                for (int c = 0; c < 3; ++c) differ += a[c] != b[c];
                ++n;
            }
        btfz_close(f);
        std::printf("btfz %s C++: %u texels, %u differing values\n", btfz_version(), n, differ);
        return differ == 0 && n > 0 ? 0 : 3;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "consumer_cpp: %s\n", e.what());
        return 2;
    }
}
