// consumer_engine.cpp: btfz::engine from an installed btfz: list the Vulkan devices and decode one
// texel of a material on the first, compared with the CPU evaluator.
//   consumer_engine FILE.btfz       exit 0 when they agree (77 when there is no Vulkan device)
#include <cmath>
#include <cstdio>

#include "btfz/engine/context.hpp"
#include "btfz/engine/decoder.hpp"
#include "btfz/evaluate.hpp"
#include "btfz/format.hpp"

int main(int argc, char** argv) {
    if (argc != 2) return 1;
    try {
        std::string why;
        if (btfz::engine::list_devices(&why).empty()) {
            std::printf("no Vulkan device: %s\n", why.c_str());
            return 77;
        }
        const btfz::Material m = btfz::read_material(argv[1]);
        btfz::engine::Context ctx;
        btfz::engine::GpuDecoder dec(ctx, m);
        btfz::engine::TexelQuery q;
        q.x = m.width / 2;
        q.y = m.height / 2;
        const std::vector<float> gpu = dec.rgb_sampled({q});
        float cpu[3];
        btfz::Evaluator(m).rgb(q.x, q.y, 0, 0, cpu);
        double d = 0;
        for (int c = 0; c < 3; ++c) d = std::fmax(d, std::fabs(gpu[c] - cpu[c]) / (1e-3 + std::fabs(cpu[c])));
        std::printf("engine: texel (%u, %u) device vs CPU relative difference %.3g\n", q.x, q.y, d);
        return d < 1e-3 ? 0 : 3;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "consumer_engine: %s\n", e.what());
        return 2;
    }
}
