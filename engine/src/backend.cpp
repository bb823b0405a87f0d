// Backend choice (backend.hpp): a Vulkan GPU first, the native CPU backend where Vulkan offers only
// a CPU rasteriser (measured on a 2-core machine: lavapipe's best GEMM 9.4 GFLOP/s against OpenBLAS
// sgemm 285 GFLOP/s on the same cores), explicit selectors always honoured.
#include "btfz/engine/backend.hpp"

#include <algorithm>
#include <cctype>
#include <cstdlib>

#include "btfz/engine/native.hpp"

namespace btfz::engine {

bool is_native_selector(const std::string& s) {
    std::string l(s);
    std::transform(l.begin(), l.end(), l.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    return l == "native" || l == "cpu";
}

Backend::Backend(const std::string& selector_in, uint32_t threads) : threads_(threads) {
    std::string selector = selector_in;
    std::string how = "selected by the device parameter";
    if (selector.empty()) {
        if (const char* env = std::getenv("BTFZ_DEVICE")) {
            selector = env;
            how = "selected by BTFZ_DEVICE";
        }
    }
    if (!selector.empty()) {
        if (is_native_selector(selector)) {
            reason_ = how;
            return;
        }
        ctx_ = std::make_unique<Context>(selector);
        reason_ = how;
        return;
    }
    const auto list = list_devices();
    for (const char* type : {"discrete", "integrated", "virtual"}) {
        for (const auto& d : list)
            if (d.type == type && d.api_version >= VK_API_VERSION_1_2) {
                ctx_ = std::make_unique<Context>(std::to_string(d.index));
                reason_ = std::string("automatic: the first Vulkan GPU (") + type + ")";
                return;
            }
    }
    reason_ = list.empty() ? "automatic: no Vulkan device"
                           : "automatic: the only Vulkan devices are CPU rasterisers (" + list[0].name +
                                 "); device " + std::to_string(list[0].index) + " picks it";
}

Backend::~Backend() = default;

std::string Backend::name() const {
    if (ctx_) return ctx_->info().name + " (" + ctx_->info().type + ", Vulkan)";
    return native_description(threads_);
}

std::unique_ptr<Kernels> Backend::make_kernels() const {
    return ctx_ ? make_vulkan_kernels(*ctx_) : make_native_kernels(threads_);
}

std::unique_ptr<TrainBackend> Backend::make_train_backend() const {
    return ctx_ ? make_vulkan_train_backend(*ctx_) : make_native_train_backend(threads_);
}

}  // namespace btfz::engine
