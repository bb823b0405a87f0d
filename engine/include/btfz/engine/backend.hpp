// Where the engine's heavy work runs: a Vulkan device or the native CPU backend (native.hpp).
// Commands open one Backend and take their kernels and training backend from it, so the choice of
// device is made in one place.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "btfz/engine/context.hpp"
#include "btfz/engine/kernels.hpp"
#include "btfz/engine/train.hpp"

namespace btfz::engine {

// "native" or "cpu" (any case): the selector of the native backend.
bool is_native_selector(const std::string& s);

class Backend {
public:
    // selector "" = $BTFZ_DEVICE when set, else automatic: the first Vulkan GPU (discrete, then
    // integrated, then virtual); where Vulkan offers only CPU rasterisers (lavapipe, SwiftShader) or
    // no device at all, the native backend. "native" / "cpu": the native backend. Anything else: a
    // Vulkan device index or name substring, as Context takes (so lavapipe is still one --device
    // away). threads: native worker threads (0 = native_threads()). Both backends' kernels and
    // training backends take both dictionary kinds (spec 6.3, 6.9), so the choice is the same for
    // separable and joint angular work.
    explicit Backend(const std::string& selector = "", uint32_t threads = 0);
    ~Backend();
    Backend(const Backend&) = delete;
    Backend& operator=(const Backend&) = delete;

    bool is_native() const { return ctx_ == nullptr; }
    // The Vulkan context, or nullptr on the native backend.
    Context* vulkan() const { return ctx_.get(); }
    // "native (OpenBLAS ...)" or the Vulkan device's name and type.
    std::string name() const;
    // Why this backend was chosen (for logs): "automatic: ...", "selected by --device/BTFZ_DEVICE".
    const std::string& reason() const { return reason_; }

    std::unique_ptr<Kernels> make_kernels() const;
    std::unique_ptr<TrainBackend> make_train_backend() const;

private:
    std::unique_ptr<Context> ctx_;
    uint32_t threads_ = 0;
    std::string reason_;
};

}  // namespace btfz::engine
