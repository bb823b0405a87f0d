// Vulkan compute context: device choice, buffers, pipelines built from the embedded SPIR-V, and a
// command recorder. Everything the engine's kernels need, nothing graphics.
#pragma once

#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <vulkan/vulkan.h>

namespace btfz::engine {

// Thrown for any Vulkan failure or missing device feature; the message names the call or feature.
struct VulkanError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

struct DeviceInfo {
    uint32_t index = 0;
    std::string name;
    std::string type;  // "discrete", "integrated", "virtual", "cpu", "other"
    uint32_t api_version = 0;
    std::string driver;
    uint64_t heap_bytes = 0;             // largest device-local heap
    uint64_t max_storage_buffer_range = 0;
    uint64_t max_buffer_size = 0;        // VkPhysicalDeviceMaintenance4 or heap bound
    uint32_t max_workgroup_invocations = 0;
    uint32_t max_workgroup_count_x = 0;
    uint32_t max_shared_memory = 0;
    uint32_t subgroup_size = 0;
    bool storage_16bit = false;
    bool float_atomics = false;
};

// Lists the Vulkan 1.2 physical devices (empty when no loader/driver). Never throws.
std::vector<DeviceInfo> list_devices(std::string* why_empty = nullptr);

class Context;

// A storage buffer. Memory is host-visible where the device offers it (lavapipe, integrated GPUs,
// resizable BAR); otherwise device-local with staging copies on upload/download.
class Buffer {
public:
    Buffer() = default;
    Buffer(Context& ctx, uint64_t bytes);
    ~Buffer();
    Buffer(Buffer&&) noexcept;
    Buffer& operator=(Buffer&&) noexcept;
    Buffer(const Buffer&) = delete;
    Buffer& operator=(const Buffer&) = delete;

    uint64_t size() const { return size_; }
    VkBuffer handle() const { return buffer_; }
    void upload(const void* data, uint64_t bytes, uint64_t offset = 0);
    void download(void* data, uint64_t bytes, uint64_t offset = 0) const;
    void fill_zero();

private:
    static Buffer staging(Context& ctx, uint64_t bytes, bool to_device);
    void release();
    Context* ctx_ = nullptr;
    VkBuffer buffer_ = VK_NULL_HANDLE;
    VkDeviceMemory memory_ = VK_NULL_HANDLE;
    void* mapped_ = nullptr;
    uint64_t size_ = 0;
};

// A view of a buffer bound to one descriptor (range <= maxStorageBufferRange).
struct Binding {
    const Buffer* buffer = nullptr;
    uint64_t offset = 0;
    uint64_t range = VK_WHOLE_SIZE;
};

// A compute pipeline from an embedded shader; `bindings` storage buffers at set 0, bindings 0..n-1.
struct Pipeline {
    VkPipeline pipeline = VK_NULL_HANDLE;
    VkPipelineLayout layout = VK_NULL_HANDLE;
    VkDescriptorSetLayout set_layout = VK_NULL_HANDLE;
    uint32_t bindings = 0;
    uint32_t push_bytes = 0;
};

class Context {
public:
    // selector: "" = $BTFZ_DEVICE if set, else the first discrete, integrated, virtual, then CPU
    // device; otherwise a device index or a case-insensitive substring of its name.
    // Validation: the Khronos layer is enabled when $BTFZ_VALIDATION=1 (tests set it) and installed.
    explicit Context(const std::string& selector = "");
    ~Context();
    Context(const Context&) = delete;
    Context& operator=(const Context&) = delete;

    const DeviceInfo& info() const { return info_; }
    bool validation_enabled() const { return validation_; }
    // Number of validation errors reported so far (tests assert it stays 0).
    uint32_t validation_errors() const;

    // Pipeline for the embedded shader `name` (e.g. "mode_product"); cached.
    const Pipeline& pipeline(const std::string& name, uint32_t bindings, uint32_t push_bytes);

    // Records dispatches into one command buffer, then submits and waits.
    class Recorder {
    public:
        explicit Recorder(Context& ctx);
        ~Recorder();
        void dispatch(const Pipeline& p, const std::vector<Binding>& bindings, const void* push,
                      uint32_t gx, uint32_t gy = 1, uint32_t gz = 1);
        // Makes all earlier shader writes visible to later reads and writes.
        void barrier();
        void fill_zero(const Buffer& b, uint64_t offset = 0, uint64_t bytes = VK_WHOLE_SIZE);
        void submit_and_wait();

    private:
        Context& ctx_;
        VkCommandBuffer cmd_ = VK_NULL_HANDLE;
        VkDescriptorPool pool_ = VK_NULL_HANDLE;
        std::vector<VkDescriptorPool> pools_;
        uint32_t sets_in_pool_ = 0;
        bool submitted_ = false;
        void new_pool();
    };

    // Internal handles for Buffer/Recorder.
    VkDevice device() const { return device_; }
    VkPhysicalDevice physical() const { return physical_; }
    uint32_t memory_type(uint32_t type_bits, bool host_visible) const;
    bool host_visible_device_memory() const { return host_visible_device_; }
    void copy_buffer(VkBuffer src, VkBuffer dst, uint64_t src_off, uint64_t dst_off, uint64_t bytes);
    VkCommandBuffer begin_commands();
    void submit_commands(VkCommandBuffer cmd);

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
    DeviceInfo info_;
    VkInstance instance_ = VK_NULL_HANDLE;
    VkPhysicalDevice physical_ = VK_NULL_HANDLE;
    VkDevice device_ = VK_NULL_HANDLE;
    VkQueue queue_ = VK_NULL_HANDLE;
    uint32_t queue_family_ = 0;
    VkCommandPool cmd_pool_ = VK_NULL_HANDLE;
    VkFence fence_ = VK_NULL_HANDLE;
    VkDebugUtilsMessengerEXT messenger_ = VK_NULL_HANDLE;
    bool validation_ = false;
    bool host_visible_device_ = false;
};

}  // namespace btfz::engine
