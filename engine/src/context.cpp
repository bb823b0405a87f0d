// Vulkan compute context: instance, device choice, buffers, pipelines and command recording.
#include "btfz/engine/context.hpp"
#include "btfz/engine/backend.hpp"

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <mutex>

#include "btfz_spirv.h"

namespace btfz::engine {

namespace {

std::string vk_result_name(VkResult r) {
    switch (r) {
        case VK_ERROR_OUT_OF_HOST_MEMORY: return "VK_ERROR_OUT_OF_HOST_MEMORY";
        case VK_ERROR_OUT_OF_DEVICE_MEMORY: return "VK_ERROR_OUT_OF_DEVICE_MEMORY";
        case VK_ERROR_INITIALIZATION_FAILED: return "VK_ERROR_INITIALIZATION_FAILED";
        case VK_ERROR_DEVICE_LOST: return "VK_ERROR_DEVICE_LOST";
        case VK_ERROR_LAYER_NOT_PRESENT: return "VK_ERROR_LAYER_NOT_PRESENT";
        case VK_ERROR_EXTENSION_NOT_PRESENT: return "VK_ERROR_EXTENSION_NOT_PRESENT";
        case VK_ERROR_FEATURE_NOT_PRESENT: return "VK_ERROR_FEATURE_NOT_PRESENT";
        case VK_ERROR_INCOMPATIBLE_DRIVER: return "VK_ERROR_INCOMPATIBLE_DRIVER";
        case VK_ERROR_TOO_MANY_OBJECTS: return "VK_ERROR_TOO_MANY_OBJECTS";
        case VK_ERROR_OUT_OF_POOL_MEMORY: return "VK_ERROR_OUT_OF_POOL_MEMORY";
        default: return "VkResult " + std::to_string(int(r));
    }
}

void check(VkResult r, const char* what) {
    if (r != VK_SUCCESS) throw VulkanError(std::string(what) + " failed: " + vk_result_name(r));
}

std::atomic<uint32_t> g_validation_errors{0};

VKAPI_ATTR VkBool32 VKAPI_CALL debug_callback(VkDebugUtilsMessageSeverityFlagBitsEXT severity,
                                              VkDebugUtilsMessageTypeFlagsEXT,
                                              const VkDebugUtilsMessengerCallbackDataEXT* data, void*) {
    if (severity & VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT) {
        ++g_validation_errors;
        std::fprintf(stderr, "btfz: Vulkan validation error: %s\n", data->pMessage);
    }
    return VK_FALSE;
}

const char* type_name(VkPhysicalDeviceType t) {
    switch (t) {
        case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return "discrete";
        case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return "integrated";
        case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return "virtual";
        case VK_PHYSICAL_DEVICE_TYPE_CPU: return "cpu";
        default: return "other";
    }
}

int type_rank(VkPhysicalDeviceType t) {
    switch (t) {
        case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return 0;
        case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return 1;
        case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return 2;
        case VK_PHYSICAL_DEVICE_TYPE_CPU: return 3;
        default: return 4;
    }
}

bool layer_available(const char* name) {
    uint32_t n = 0;
    if (vkEnumerateInstanceLayerProperties(&n, nullptr) != VK_SUCCESS) return false;
    std::vector<VkLayerProperties> layers(n);
    vkEnumerateInstanceLayerProperties(&n, layers.data());
    for (auto& l : layers)
        if (!std::strcmp(l.layerName, name)) return true;
    return false;
}

bool extension_available(const char* name) {
    uint32_t n = 0;
    if (vkEnumerateInstanceExtensionProperties(nullptr, &n, nullptr) != VK_SUCCESS) return false;
    std::vector<VkExtensionProperties> ext(n);
    vkEnumerateInstanceExtensionProperties(nullptr, &n, ext.data());
    for (auto& e : ext)
        if (!std::strcmp(e.extensionName, name)) return true;
    return false;
}

VkInstance make_instance(bool validation, bool debug_utils) {
    VkApplicationInfo app{VK_STRUCTURE_TYPE_APPLICATION_INFO};
    app.pApplicationName = "btfz";
    app.pEngineName = "btfz";
    app.apiVersion = VK_API_VERSION_1_2;
    std::vector<const char*> layers, exts;
    if (validation) layers.push_back("VK_LAYER_KHRONOS_validation");
    if (debug_utils) exts.push_back(VK_EXT_DEBUG_UTILS_EXTENSION_NAME);
    VkInstanceCreateInfo ci{VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO};
    ci.pApplicationInfo = &app;
    ci.enabledLayerCount = uint32_t(layers.size());
    ci.ppEnabledLayerNames = layers.data();
    ci.enabledExtensionCount = uint32_t(exts.size());
    ci.ppEnabledExtensionNames = exts.data();
    VkInstance inst = VK_NULL_HANDLE;
    check(vkCreateInstance(&ci, nullptr, &inst), "vkCreateInstance (is a Vulkan driver installed? "
                                                 "Debian: apt install mesa-vulkan-drivers)");
    return inst;
}

DeviceInfo describe(VkPhysicalDevice pd, uint32_t index) {
    DeviceInfo d;
    d.index = index;
    VkPhysicalDeviceSubgroupProperties sub{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_SUBGROUP_PROPERTIES};
    VkPhysicalDeviceDriverProperties drv{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_DRIVER_PROPERTIES};
    sub.pNext = &drv;
    VkPhysicalDeviceProperties2 p2{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2};
    p2.pNext = &sub;
    vkGetPhysicalDeviceProperties2(pd, &p2);
    const auto& p = p2.properties;
    d.name = p.deviceName;
    d.type = type_name(p.deviceType);
    d.api_version = p.apiVersion;
    d.driver = std::string(drv.driverName) + " " + drv.driverInfo;
    d.max_storage_buffer_range = p.limits.maxStorageBufferRange;
    d.max_workgroup_invocations = p.limits.maxComputeWorkGroupInvocations;
    d.max_workgroup_count_x = p.limits.maxComputeWorkGroupCount[0];
    d.max_shared_memory = p.limits.maxComputeSharedMemorySize;
    d.subgroup_size = sub.subgroupSize;
    VkPhysicalDeviceMemoryProperties mem;
    vkGetPhysicalDeviceMemoryProperties(pd, &mem);
    for (uint32_t i = 0; i < mem.memoryHeapCount; ++i)
        if (mem.memoryHeaps[i].flags & VK_MEMORY_HEAP_DEVICE_LOCAL_BIT)
            d.heap_bytes = std::max<uint64_t>(d.heap_bytes, mem.memoryHeaps[i].size);
    // Without maintenance4 there is no stated bound; a quarter of the heap keeps allocations sane.
    d.max_buffer_size = d.heap_bytes / 4;
    VkPhysicalDeviceVulkan11Features f11{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_1_FEATURES};
    VkPhysicalDeviceFeatures2 f2{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2};
    f2.pNext = &f11;
    vkGetPhysicalDeviceFeatures2(pd, &f2);
    d.storage_16bit = f11.storageBuffer16BitAccess == VK_TRUE;
    return d;
}

std::string lower(std::string s) {
    for (char& c : s) c = char(std::tolower((unsigned char)c));
    return s;
}

}  // namespace

struct Context::Impl {
    std::mutex mutex;
    std::map<std::string, Pipeline> pipelines;
};

std::vector<DeviceInfo> list_devices(std::string* why_empty) {
    std::vector<DeviceInfo> out;
    VkInstance inst = VK_NULL_HANDLE;
    try {
        inst = make_instance(false, false);
    } catch (const std::exception& e) {
        if (why_empty) *why_empty = e.what();
        return out;
    }
    uint32_t n = 0;
    vkEnumeratePhysicalDevices(inst, &n, nullptr);
    std::vector<VkPhysicalDevice> pds(n);
    vkEnumeratePhysicalDevices(inst, &n, pds.data());
    for (uint32_t i = 0; i < n; ++i) out.push_back(describe(pds[i], i));
    vkDestroyInstance(inst, nullptr);
    if (out.empty() && why_empty) *why_empty = "the Vulkan loader found no physical device";
    return out;
}

Context::Context(const std::string& selector_in) : impl_(new Impl) {
    const char* env_val = std::getenv("BTFZ_VALIDATION");
    const bool want_validation = env_val && std::strcmp(env_val, "0") != 0;
    validation_ = want_validation && layer_available("VK_LAYER_KHRONOS_validation");
    const bool debug_utils = validation_ && extension_available(VK_EXT_DEBUG_UTILS_EXTENSION_NAME);
    instance_ = make_instance(validation_, debug_utils);
    if (debug_utils) {
        auto create = (PFN_vkCreateDebugUtilsMessengerEXT)vkGetInstanceProcAddr(
            instance_, "vkCreateDebugUtilsMessengerEXT");
        VkDebugUtilsMessengerCreateInfoEXT mi{VK_STRUCTURE_TYPE_DEBUG_UTILS_MESSENGER_CREATE_INFO_EXT};
        mi.messageSeverity = VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT |
                             VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT;
        mi.messageType = VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT |
                         VK_DEBUG_UTILS_MESSAGE_TYPE_GENERAL_BIT_EXT;
        mi.pfnUserCallback = debug_callback;
        if (create) create(instance_, &mi, nullptr, &messenger_);
    }

    uint32_t n = 0;
    vkEnumeratePhysicalDevices(instance_, &n, nullptr);
    std::vector<VkPhysicalDevice> pds(n);
    vkEnumeratePhysicalDevices(instance_, &n, pds.data());
    if (n == 0) throw VulkanError("no Vulkan device found (Debian: apt install mesa-vulkan-drivers)");
    std::vector<DeviceInfo> infos;
    for (uint32_t i = 0; i < n; ++i) infos.push_back(describe(pds[i], i));

    std::string selector = selector_in;
    if (selector.empty()) {
        // BTFZ_DEVICE=native names the native CPU backend (backend.hpp), not a Vulkan device.
        const char* env = std::getenv("BTFZ_DEVICE");
        if (env && !is_native_selector(env)) selector = env;
    }
    int chosen = -1;
    if (selector.empty()) {
        int best_rank = 99;
        for (uint32_t i = 0; i < n; ++i) {
            VkPhysicalDeviceProperties p;
            vkGetPhysicalDeviceProperties(pds[i], &p);
            if (p.apiVersion < VK_API_VERSION_1_2) continue;
            if (type_rank(p.deviceType) < best_rank) {
                best_rank = type_rank(p.deviceType);
                chosen = int(i);
            }
        }
        if (chosen < 0) throw VulkanError("no Vulkan 1.2 device found");
    } else {
        const bool numeric = std::all_of(selector.begin(), selector.end(), ::isdigit);
        if (numeric) {
            const unsigned long idx = std::strtoul(selector.c_str(), nullptr, 10);
            if (idx >= n)
                throw VulkanError("device " + selector + " does not exist (" + std::to_string(n) +
                                  " devices; see btfz devices)");
            chosen = int(idx);
        } else {
            for (uint32_t i = 0; i < n && chosen < 0; ++i)
                if (lower(infos[i].name).find(lower(selector)) != std::string::npos) chosen = int(i);
            if (chosen < 0)
                throw VulkanError("no device name contains '" + selector + "' (see btfz devices)");
        }
    }
    physical_ = pds[chosen];
    info_ = infos[chosen];
    if (info_.api_version < VK_API_VERSION_1_2)
        throw VulkanError("device '" + info_.name + "' supports only Vulkan " +
                          std::to_string(VK_API_VERSION_MAJOR(info_.api_version)) + "." +
                          std::to_string(VK_API_VERSION_MINOR(info_.api_version)) + "; btfz needs 1.2");

    // What the kernels need beyond Vulkan 1.2 core minimums is nothing; check the two limits they
    // sit right at, so a non-conformant driver gets a clear message instead of wrong results.
    if (info_.max_shared_memory < 16384)
        throw VulkanError("device '" + info_.name + "': maxComputeSharedMemorySize " +
                          std::to_string(info_.max_shared_memory) + " < 16384 (the selection histogram needs 16 KiB)");
    if (info_.max_workgroup_invocations < 64)
        throw VulkanError("device '" + info_.name + "': maxComputeWorkGroupInvocations " +
                          std::to_string(info_.max_workgroup_invocations) + " < 64");

    uint32_t qn = 0;
    vkGetPhysicalDeviceQueueFamilyProperties(physical_, &qn, nullptr);
    std::vector<VkQueueFamilyProperties> qf(qn);
    vkGetPhysicalDeviceQueueFamilyProperties(physical_, &qn, qf.data());
    bool found = false;
    for (uint32_t i = 0; i < qn && !found; ++i)
        if (qf[i].queueFlags & VK_QUEUE_COMPUTE_BIT) {
            queue_family_ = i;
            found = true;
        }
    if (!found) throw VulkanError("device '" + info_.name + "' has no compute queue");

    const float prio = 1.f;
    VkDeviceQueueCreateInfo qi{VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO};
    qi.queueFamilyIndex = queue_family_;
    qi.queueCount = 1;
    qi.pQueuePriorities = &prio;
    // 16-bit storage is optional: shaders read fp16 through unpackHalf2x16 on 32-bit words, so the
    // same SPIR-V runs on devices without it. It is enabled where present for engines that use it.
    VkPhysicalDeviceVulkan11Features f11{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_1_FEATURES};
    f11.storageBuffer16BitAccess = info_.storage_16bit ? VK_TRUE : VK_FALSE;
    VkPhysicalDeviceFeatures2 f2{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2};
    f2.pNext = &f11;
    VkDeviceCreateInfo di{VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO};
    di.pNext = &f2;
    di.queueCreateInfoCount = 1;
    di.pQueueCreateInfos = &qi;
    check(vkCreateDevice(physical_, &di, nullptr, &device_), "vkCreateDevice");
    vkGetDeviceQueue(device_, queue_family_, 0, &queue_);

    VkCommandPoolCreateInfo pi{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
    pi.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
    pi.queueFamilyIndex = queue_family_;
    check(vkCreateCommandPool(device_, &pi, nullptr, &cmd_pool_), "vkCreateCommandPool");
    VkFenceCreateInfo fi{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
    check(vkCreateFence(device_, &fi, nullptr, &fence_), "vkCreateFence");

    // Host-visible memory that is also device-local (lavapipe, UMA, resizable BAR) lets buffers be
    // mapped directly; otherwise storage buffers live in device memory behind staging copies.
    VkPhysicalDeviceMemoryProperties mem;
    vkGetPhysicalDeviceMemoryProperties(physical_, &mem);
    for (uint32_t i = 0; i < mem.memoryTypeCount; ++i) {
        const auto f = mem.memoryTypes[i].propertyFlags;
        const auto want = VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT | VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT |
                          VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
        if ((f & want) == want &&
            mem.memoryHeaps[mem.memoryTypes[i].heapIndex].size >= info_.heap_bytes / 2)
            host_visible_device_ = true;
    }
}

Context::~Context() {
    if (device_) {
        vkDeviceWaitIdle(device_);
        for (auto& kv : impl_->pipelines) {
            vkDestroyPipeline(device_, kv.second.pipeline, nullptr);
            vkDestroyPipelineLayout(device_, kv.second.layout, nullptr);
            vkDestroyDescriptorSetLayout(device_, kv.second.set_layout, nullptr);
        }
        vkDestroyFence(device_, fence_, nullptr);
        vkDestroyCommandPool(device_, cmd_pool_, nullptr);
        vkDestroyDevice(device_, nullptr);
    }
    if (messenger_) {
        auto destroy = (PFN_vkDestroyDebugUtilsMessengerEXT)vkGetInstanceProcAddr(
            instance_, "vkDestroyDebugUtilsMessengerEXT");
        if (destroy) destroy(instance_, messenger_, nullptr);
    }
    if (instance_) vkDestroyInstance(instance_, nullptr);
}

uint32_t Context::validation_errors() const { return g_validation_errors.load(); }

uint32_t Context::memory_type(uint32_t bits, bool host_visible) const {
    VkPhysicalDeviceMemoryProperties mem;
    vkGetPhysicalDeviceMemoryProperties(physical_, &mem);
    const VkMemoryPropertyFlags want =
        host_visible ? (VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT)
                     : VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT;
    // Prefer types that are both, so lavapipe/UMA devices map storage directly.
    for (int pass = 0; pass < 2; ++pass)
        for (uint32_t i = 0; i < mem.memoryTypeCount; ++i) {
            if (!(bits & (1u << i))) continue;
            const auto f = mem.memoryTypes[i].propertyFlags;
            if ((f & want) != want) continue;
            if (pass == 0 && !((f & VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT) &&
                               (f & VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT)))
                continue;
            return i;
        }
    throw VulkanError("no suitable Vulkan memory type");
}

VkCommandBuffer Context::begin_commands() {
    VkCommandBufferAllocateInfo ai{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
    ai.commandPool = cmd_pool_;
    ai.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
    ai.commandBufferCount = 1;
    VkCommandBuffer cmd;
    check(vkAllocateCommandBuffers(device_, &ai, &cmd), "vkAllocateCommandBuffers");
    VkCommandBufferBeginInfo bi{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
    bi.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
    check(vkBeginCommandBuffer(cmd, &bi), "vkBeginCommandBuffer");
    return cmd;
}

void Context::submit_commands(VkCommandBuffer cmd) {
    check(vkEndCommandBuffer(cmd), "vkEndCommandBuffer");
    VkSubmitInfo si{VK_STRUCTURE_TYPE_SUBMIT_INFO};
    si.commandBufferCount = 1;
    si.pCommandBuffers = &cmd;
    check(vkResetFences(device_, 1, &fence_), "vkResetFences");
    check(vkQueueSubmit(queue_, 1, &si, fence_), "vkQueueSubmit");
    check(vkWaitForFences(device_, 1, &fence_, VK_TRUE, UINT64_MAX), "vkWaitForFences");
    vkFreeCommandBuffers(device_, cmd_pool_, 1, &cmd);
}

void Context::copy_buffer(VkBuffer src, VkBuffer dst, uint64_t src_off, uint64_t dst_off, uint64_t bytes) {
    VkCommandBuffer cmd = begin_commands();
    VkBufferCopy c{src_off, dst_off, bytes};
    vkCmdCopyBuffer(cmd, src, dst, 1, &c);
    submit_commands(cmd);
}

const Pipeline& Context::pipeline(const std::string& name, uint32_t bindings, uint32_t push_bytes) {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    auto it = impl_->pipelines.find(name);
    if (it != impl_->pipelines.end()) return it->second;
    size_t words = 0;
    const uint32_t* code = btfz_spirv_find(name.c_str(), &words);
    if (!code) throw VulkanError("no embedded shader named '" + name + "'");

    Pipeline p;
    p.bindings = bindings;
    p.push_bytes = push_bytes;
    std::vector<VkDescriptorSetLayoutBinding> b(bindings);
    for (uint32_t i = 0; i < bindings; ++i) {
        b[i].binding = i;
        b[i].descriptorType = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
        b[i].descriptorCount = 1;
        b[i].stageFlags = VK_SHADER_STAGE_COMPUTE_BIT;
    }
    VkDescriptorSetLayoutCreateInfo li{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO};
    li.bindingCount = bindings;
    li.pBindings = b.data();
    check(vkCreateDescriptorSetLayout(device_, &li, nullptr, &p.set_layout), "vkCreateDescriptorSetLayout");
    VkPushConstantRange pr{VK_SHADER_STAGE_COMPUTE_BIT, 0, push_bytes};
    VkPipelineLayoutCreateInfo pli{VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO};
    pli.setLayoutCount = 1;
    pli.pSetLayouts = &p.set_layout;
    pli.pushConstantRangeCount = push_bytes ? 1 : 0;
    pli.pPushConstantRanges = &pr;
    check(vkCreatePipelineLayout(device_, &pli, nullptr, &p.layout), "vkCreatePipelineLayout");
    VkShaderModuleCreateInfo si{VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO};
    si.codeSize = words * 4;
    si.pCode = code;
    VkShaderModule mod;
    check(vkCreateShaderModule(device_, &si, nullptr, &mod), ("vkCreateShaderModule " + name).c_str());
    VkComputePipelineCreateInfo ci{VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO};
    ci.stage.sType = VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO;
    ci.stage.stage = VK_SHADER_STAGE_COMPUTE_BIT;
    ci.stage.module = mod;
    ci.stage.pName = "main";
    ci.layout = p.layout;
    const VkResult r = vkCreateComputePipelines(device_, VK_NULL_HANDLE, 1, &ci, nullptr, &p.pipeline);
    vkDestroyShaderModule(device_, mod, nullptr);
    check(r, ("vkCreateComputePipelines " + name).c_str());
    return impl_->pipelines.emplace(name, p).first->second;
}

// ---------------------------------------------------------------------------------------------
Buffer::Buffer(Context& ctx, uint64_t bytes) : ctx_(&ctx), size_(bytes) {
    if (bytes == 0) bytes = 4;
    if (bytes > ctx.info().max_buffer_size && ctx.info().max_buffer_size)
        throw VulkanError("buffer of " + std::to_string(bytes) + " bytes exceeds the device's limit of " +
                          std::to_string(ctx.info().max_buffer_size) + " (batch smaller)");
    VkBufferCreateInfo bi{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
    bi.size = (bytes + 15) & ~uint64_t(15);
    bi.usage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_SRC_BIT |
               VK_BUFFER_USAGE_TRANSFER_DST_BIT;
    bi.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
    check(vkCreateBuffer(ctx.device(), &bi, nullptr, &buffer_), "vkCreateBuffer");
    VkMemoryRequirements req;
    vkGetBufferMemoryRequirements(ctx.device(), buffer_, &req);
    VkMemoryAllocateInfo ai{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
    ai.allocationSize = req.size;
    const bool host = ctx.host_visible_device_memory();
    ai.memoryTypeIndex = ctx.memory_type(req.memoryTypeBits, host);
    const VkResult r = vkAllocateMemory(ctx.device(), &ai, nullptr, &memory_);
    if (r != VK_SUCCESS) {
        vkDestroyBuffer(ctx.device(), buffer_, nullptr);
        buffer_ = VK_NULL_HANDLE;
        check(r, ("vkAllocateMemory of " + std::to_string(req.size) + " bytes").c_str());
    }
    check(vkBindBufferMemory(ctx.device(), buffer_, memory_, 0), "vkBindBufferMemory");
    if (host) check(vkMapMemory(ctx.device(), memory_, 0, VK_WHOLE_SIZE, 0, &mapped_), "vkMapMemory");
}

Buffer::~Buffer() { release(); }

void Buffer::release() {
    if (!ctx_) return;
    if (mapped_) vkUnmapMemory(ctx_->device(), memory_);
    if (buffer_) vkDestroyBuffer(ctx_->device(), buffer_, nullptr);
    if (memory_) vkFreeMemory(ctx_->device(), memory_, nullptr);
    ctx_ = nullptr;
    buffer_ = VK_NULL_HANDLE;
    memory_ = VK_NULL_HANDLE;
    mapped_ = nullptr;
}

Buffer::Buffer(Buffer&& o) noexcept { *this = std::move(o); }

Buffer& Buffer::operator=(Buffer&& o) noexcept {
    if (this != &o) {
        release();
        ctx_ = o.ctx_;
        buffer_ = o.buffer_;
        memory_ = o.memory_;
        mapped_ = o.mapped_;
        size_ = o.size_;
        o.ctx_ = nullptr;
        o.buffer_ = VK_NULL_HANDLE;
        o.memory_ = VK_NULL_HANDLE;
        o.mapped_ = nullptr;
    }
    return *this;
}

// A host-visible buffer for copies to and from device-local memory.
Buffer Buffer::staging(Context& ctx, uint64_t bytes, bool to_device) {
    Buffer b;
    VkBufferCreateInfo bi{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
    bi.size = bytes;
    bi.usage = to_device ? VK_BUFFER_USAGE_TRANSFER_SRC_BIT : VK_BUFFER_USAGE_TRANSFER_DST_BIT;
    b.ctx_ = &ctx;
    b.size_ = bytes;
    check(vkCreateBuffer(ctx.device(), &bi, nullptr, &b.buffer_), "vkCreateBuffer (staging)");
    VkMemoryRequirements req;
    vkGetBufferMemoryRequirements(ctx.device(), b.buffer_, &req);
    VkMemoryAllocateInfo ai{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
    ai.allocationSize = req.size;
    ai.memoryTypeIndex = ctx.memory_type(req.memoryTypeBits, true);
    check(vkAllocateMemory(ctx.device(), &ai, nullptr, &b.memory_), "vkAllocateMemory (staging)");
    check(vkBindBufferMemory(ctx.device(), b.buffer_, b.memory_, 0), "vkBindBufferMemory (staging)");
    check(vkMapMemory(ctx.device(), b.memory_, 0, VK_WHOLE_SIZE, 0, &b.mapped_), "vkMapMemory (staging)");
    return b;
}

void Buffer::upload(const void* data, uint64_t bytes, uint64_t offset) {
    if (offset + bytes > size_) throw VulkanError("Buffer::upload past the end of the buffer");
    if (bytes == 0) return;
    if (mapped_) {
        std::memcpy(static_cast<char*>(mapped_) + offset, data, bytes);
        return;
    }
    Buffer st = staging(*ctx_, bytes, true);
    std::memcpy(st.mapped_, data, bytes);
    ctx_->copy_buffer(st.buffer_, buffer_, 0, offset, bytes);
}

void Buffer::download(void* data, uint64_t bytes, uint64_t offset) const {
    if (offset + bytes > size_) throw VulkanError("Buffer::download past the end of the buffer");
    if (bytes == 0) return;
    if (mapped_) {
        std::memcpy(data, static_cast<const char*>(mapped_) + offset, bytes);
        return;
    }
    Buffer st = staging(*ctx_, bytes, false);
    ctx_->copy_buffer(buffer_, st.buffer_, offset, 0, bytes);
    std::memcpy(data, st.mapped_, bytes);
}

void Buffer::fill_zero() {
    Context::Recorder rec(*ctx_);
    rec.fill_zero(*this);
    rec.submit_and_wait();
}

// ---------------------------------------------------------------------------------------------
Context::Recorder::Recorder(Context& ctx) : ctx_(ctx) {
    cmd_ = ctx.begin_commands();
    new_pool();
}

Context::Recorder::~Recorder() {
    if (!submitted_) {
        vkEndCommandBuffer(cmd_);
        vkFreeCommandBuffers(ctx_.device(), ctx_.cmd_pool_, 1, &cmd_);
    }
    for (auto p : pools_) vkDestroyDescriptorPool(ctx_.device(), p, nullptr);
}

void Context::Recorder::new_pool() {
    constexpr uint32_t kSets = 256;
    VkDescriptorPoolSize ps{VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, kSets * 8};
    VkDescriptorPoolCreateInfo pi{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
    pi.maxSets = kSets;
    pi.poolSizeCount = 1;
    pi.pPoolSizes = &ps;
    check(vkCreateDescriptorPool(ctx_.device(), &pi, nullptr, &pool_), "vkCreateDescriptorPool");
    pools_.push_back(pool_);
    sets_in_pool_ = 0;
}

void Context::Recorder::dispatch(const Pipeline& p, const std::vector<Binding>& bindings, const void* push,
                                 uint32_t gx, uint32_t gy, uint32_t gz) {
    if (bindings.size() != p.bindings) throw VulkanError("dispatch: wrong number of bindings");
    if (p.bindings > 8) throw VulkanError("dispatch: more than 8 bindings");
    if (gx == 0 || gy == 0 || gz == 0) return;
    const uint32_t limit = ctx_.info().max_workgroup_count_x;
    if (gx > limit || gy > 65535 || gz > 65535)
        throw VulkanError("dispatch of " + std::to_string(gx) + "x" + std::to_string(gy) + "x" +
                          std::to_string(gz) + " workgroups exceeds the device limit");
    if (sets_in_pool_ == 256) new_pool();
    VkDescriptorSetAllocateInfo ai{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
    ai.descriptorPool = pool_;
    ai.descriptorSetCount = 1;
    ai.pSetLayouts = &p.set_layout;
    VkDescriptorSet set;
    check(vkAllocateDescriptorSets(ctx_.device(), &ai, &set), "vkAllocateDescriptorSets");
    ++sets_in_pool_;
    VkDescriptorBufferInfo infos[8];
    VkWriteDescriptorSet writes[8];
    for (uint32_t i = 0; i < p.bindings; ++i) {
        const Binding& b = bindings[i];
        if (!b.buffer) throw VulkanError("dispatch: null buffer at binding " + std::to_string(i));
        uint64_t range = b.range == VK_WHOLE_SIZE ? b.buffer->size() - b.offset : b.range;
        if (range == 0) range = 4;
        if (range > ctx_.info().max_storage_buffer_range)
            throw VulkanError("binding " + std::to_string(i) + " of " + std::to_string(range) +
                              " bytes exceeds maxStorageBufferRange " +
                              std::to_string(ctx_.info().max_storage_buffer_range));
        infos[i] = {b.buffer->handle(), b.offset, std::min<uint64_t>(range, ((b.buffer->size() + 15) & ~15ull) - b.offset)};
        writes[i] = {VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET};
        writes[i].dstSet = set;
        writes[i].dstBinding = i;
        writes[i].descriptorCount = 1;
        writes[i].descriptorType = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
        writes[i].pBufferInfo = &infos[i];
    }
    vkUpdateDescriptorSets(ctx_.device(), p.bindings, writes, 0, nullptr);
    vkCmdBindPipeline(cmd_, VK_PIPELINE_BIND_POINT_COMPUTE, p.pipeline);
    vkCmdBindDescriptorSets(cmd_, VK_PIPELINE_BIND_POINT_COMPUTE, p.layout, 0, 1, &set, 0, nullptr);
    if (p.push_bytes) vkCmdPushConstants(cmd_, p.layout, VK_SHADER_STAGE_COMPUTE_BIT, 0, p.push_bytes, push);
    vkCmdDispatch(cmd_, gx, gy, gz);
}

void Context::Recorder::barrier() {
    VkMemoryBarrier mb{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
    mb.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
    mb.dstAccessMask = VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT;
    vkCmdPipelineBarrier(cmd_, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT,
                         VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, 0, 1, &mb, 0, nullptr, 0, nullptr);
}

void Context::Recorder::fill_zero(const Buffer& b, uint64_t offset, uint64_t bytes) {
    const uint64_t n = bytes == VK_WHOLE_SIZE ? ((b.size() - offset) & ~3ull) : bytes;
    if (n == 0) return;
    vkCmdFillBuffer(cmd_, b.handle(), offset, n, 0);
    barrier();
}

void Context::Recorder::submit_and_wait() {
    if (submitted_) return;
    VkMemoryBarrier mb{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
    mb.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT;
    mb.dstAccessMask = VK_ACCESS_HOST_READ_BIT | VK_ACCESS_TRANSFER_READ_BIT;
    vkCmdPipelineBarrier(cmd_, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
                         VK_PIPELINE_STAGE_HOST_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 1, &mb, 0, nullptr, 0,
                         nullptr);
    submitted_ = true;
    ctx_.submit_commands(cmd_);
}

}  // namespace btfz::engine
