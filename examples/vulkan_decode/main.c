/* vulkan_decode: the smallest engine-side GPU use of btfz, in C99 with plain Vulkan.
 *
 *   vulkan_decode FILE.btfz DECODE.spv
 *
 * Opens a material with the C API, uploads btfz_get_gpu_words() into a storage buffer, evaluates
 * every texel in a compute shader through btfz_decode.glsl (decode.comp: at one sampled light and
 * view pair, and at one pair of arbitrary directions with Eq. 1), reads the results back and
 * compares them with the C API's CPU evaluator. Host-visible memory throughout: an engine would
 * stage into device-local memory. With BTFZ_VALIDATION=1 the Khronos validation layer is enabled
 * (when installed) and any error it reports fails the run.
 * Exit codes: 0 the GPU matches the CPU, 1 usage, 2 cannot read the files, 3 no Vulkan device or a
 * Vulkan failure, 4 the GPU differs from the CPU. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <vulkan/vulkan.h>

#include "btfz/btfz.h"

#define FAIL_VK(call)                                                                     \
    do {                                                                                  \
        VkResult r_ = (call);                                                             \
        if (r_ != VK_SUCCESS) {                                                           \
            fprintf(stderr, "vulkan_decode: %s failed (VkResult %d)\n", #call, (int)r_); \
            return 3;                                                                     \
        }                                                                                 \
    } while (0)

typedef struct Query {
    uint32_t x, y, l, v;
    float light[4], view[4];
} Query;

typedef struct Gpu {
    VkInstance instance;
    VkPhysicalDevice phys;
    VkDevice device;
    VkQueue queue;
    uint32_t family;
    VkDebugUtilsMessengerEXT messenger;
} Gpu;

static int g_validation_errors = 0;

static VKAPI_ATTR VkBool32 VKAPI_CALL on_message(VkDebugUtilsMessageSeverityFlagBitsEXT severity,
                                                 VkDebugUtilsMessageTypeFlagsEXT type,
                                                 const VkDebugUtilsMessengerCallbackDataEXT* data, void* user) {
    (void)type;
    (void)user;
    if (severity & VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT) {
        ++g_validation_errors;
        fprintf(stderr, "validation: %s\n", data->pMessage);
    }
    return VK_FALSE;
}

static int has_layer(const char* name) {
    uint32_t n = 0;
    vkEnumerateInstanceLayerProperties(&n, NULL);
    VkLayerProperties* p = (VkLayerProperties*)calloc(n ? n : 1, sizeof *p);
    int found = 0;
    if (p && vkEnumerateInstanceLayerProperties(&n, p) == VK_SUCCESS)
        for (uint32_t i = 0; i < n; ++i) found |= strcmp(p[i].layerName, name) == 0;
    free(p);
    return found;
}

static int open_gpu(Gpu* g) {
    const char* layer = "VK_LAYER_KHRONOS_validation";
    const char* ext = VK_EXT_DEBUG_UTILS_EXTENSION_NAME;
    const char* env = getenv("BTFZ_VALIDATION");
    const int validate = env && strcmp(env, "1") == 0 && has_layer(layer);
    VkApplicationInfo app = {VK_STRUCTURE_TYPE_APPLICATION_INFO};
    app.pApplicationName = "btfz vulkan_decode";
    app.apiVersion = VK_API_VERSION_1_2;
    VkInstanceCreateInfo ici = {VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO};
    ici.pApplicationInfo = &app;
    if (validate) {
        ici.enabledLayerCount = 1;
        ici.ppEnabledLayerNames = &layer;
        ici.enabledExtensionCount = 1;
        ici.ppEnabledExtensionNames = &ext;
    }
    FAIL_VK(vkCreateInstance(&ici, NULL, &g->instance));
    if (validate) {
        VkDebugUtilsMessengerCreateInfoEXT mci = {VK_STRUCTURE_TYPE_DEBUG_UTILS_MESSENGER_CREATE_INFO_EXT};
        mci.messageSeverity = VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT;
        mci.messageType = VK_DEBUG_UTILS_MESSAGE_TYPE_GENERAL_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT;
        mci.pfnUserCallback = on_message;
        PFN_vkCreateDebugUtilsMessengerEXT create =
            (PFN_vkCreateDebugUtilsMessengerEXT)vkGetInstanceProcAddr(g->instance, "vkCreateDebugUtilsMessengerEXT");
        if (create) FAIL_VK(create(g->instance, &mci, NULL, &g->messenger));
        printf("validation layer on\n");
    }
    uint32_t n = 0;
    vkEnumeratePhysicalDevices(g->instance, &n, NULL);
    if (n == 0) {
        fprintf(stderr, "vulkan_decode: no Vulkan device\n");
        return 3;
    }
    VkPhysicalDevice devs[16];
    if (n > 16) n = 16;
    FAIL_VK(vkEnumeratePhysicalDevices(g->instance, &n, devs));
    for (uint32_t d = 0; d < n && !g->phys; ++d) {
        uint32_t nf = 0;
        vkGetPhysicalDeviceQueueFamilyProperties(devs[d], &nf, NULL);
        VkQueueFamilyProperties fam[16];
        if (nf > 16) nf = 16;
        vkGetPhysicalDeviceQueueFamilyProperties(devs[d], &nf, fam);
        for (uint32_t f = 0; f < nf; ++f)
            if (fam[f].queueFlags & VK_QUEUE_COMPUTE_BIT) {
                g->phys = devs[d];
                g->family = f;
                break;
            }
    }
    if (!g->phys) {
        fprintf(stderr, "vulkan_decode: no device with a compute queue\n");
        return 3;
    }
    VkPhysicalDeviceProperties props;
    vkGetPhysicalDeviceProperties(g->phys, &props);
    printf("device: %s\n", props.deviceName);
    const float priority = 1.0f;
    VkDeviceQueueCreateInfo qci = {VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO};
    qci.queueFamilyIndex = g->family;
    qci.queueCount = 1;
    qci.pQueuePriorities = &priority;
    VkDeviceCreateInfo dci = {VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO};
    dci.queueCreateInfoCount = 1;
    dci.pQueueCreateInfos = &qci;
    FAIL_VK(vkCreateDevice(g->phys, &dci, NULL, &g->device));
    vkGetDeviceQueue(g->device, g->family, 0, &g->queue);
    return 0;
}

/* A host-visible, coherent storage buffer of `bytes`, filled from `data` when not NULL. */
static int make_buffer(Gpu* g, VkDeviceSize bytes, const void* data, VkBuffer* buf, VkDeviceMemory* mem, void** map) {
    VkBufferCreateInfo bci = {VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
    bci.size = bytes;
    bci.usage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT;
    FAIL_VK(vkCreateBuffer(g->device, &bci, NULL, buf));
    VkMemoryRequirements req;
    vkGetBufferMemoryRequirements(g->device, *buf, &req);
    VkPhysicalDeviceMemoryProperties mp;
    vkGetPhysicalDeviceMemoryProperties(g->phys, &mp);
    const VkMemoryPropertyFlags want = VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
    uint32_t type = UINT32_MAX;
    for (uint32_t i = 0; i < mp.memoryTypeCount && type == UINT32_MAX; ++i)
        if ((req.memoryTypeBits & (1u << i)) && (mp.memoryTypes[i].propertyFlags & want) == want) type = i;
    if (type == UINT32_MAX) {
        fprintf(stderr, "vulkan_decode: no host-visible coherent memory\n");
        return 3;
    }
    VkMemoryAllocateInfo mai = {VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
    mai.allocationSize = req.size;
    mai.memoryTypeIndex = type;
    FAIL_VK(vkAllocateMemory(g->device, &mai, NULL, mem));
    FAIL_VK(vkBindBufferMemory(g->device, *buf, *mem, 0));
    FAIL_VK(vkMapMemory(g->device, *mem, 0, bytes, 0, map));
    if (data) memcpy(*map, data, (size_t)bytes);
    return 0;
}

static void unit_vector(float theta, float phi, float v[4]) {
    v[0] = sinf(theta) * cosf(phi);
    v[1] = sinf(theta) * sinf(phi);
    v[2] = cosf(theta);
    v[3] = 0.0f;
}

static unsigned char* read_all(const char* path, size_t* size) {
    FILE* f = fopen(path, "rb");
    if (!f) return NULL;
    unsigned char* p = NULL;
    if (fseek(f, 0, SEEK_END) == 0) {
        const long n = ftell(f);
        if (n > 0 && fseek(f, 0, SEEK_SET) == 0 && (p = (unsigned char*)malloc((size_t)n)) != NULL &&
            fread(p, 1, (size_t)n, f) != (size_t)n) {
            free(p);
            p = NULL;
        }
        *size = n > 0 ? (size_t)n : 0;
    }
    fclose(f);
    return p;
}

int main(int argc, char** argv) {
    if (argc != 3) {
        fprintf(stderr, "usage: vulkan_decode FILE.btfz DECODE.spv\n");
        return 1;
    }
    btfz_file* f = NULL;
    int r = btfz_open_file(argv[1], NULL, &f);
    if (r != BTFZ_OK) {
        fprintf(stderr, "vulkan_decode: %s: %s (%s)\n", argv[1], btfz_error_message(), btfz_result_name(r));
        return 2;
    }
    btfz_info info;
    btfz_get_info(f, &info);
    const uint32_t* words = NULL;
    uint64_t nwords = 0;
    if ((r = btfz_get_gpu_words(f, &words, &nwords)) != BTFZ_OK) {
        fprintf(stderr, "vulkan_decode: GPU words: %s\n", btfz_error_message());
        return 2;
    }
    size_t spv_bytes = 0;
    unsigned char* spv = read_all(argv[2], &spv_bytes);
    if (!spv || spv_bytes % 4 != 0) {
        fprintf(stderr, "vulkan_decode: cannot read SPIR-V %s\n", argv[2]);
        return 2;
    }

    /* Queries: every texel at sampled pair (l, v) = (last light, 0), then every texel at one pair
     * of directions between samples (Eq. 1). */
    const uint32_t texels = info.width * info.height, count = 2 * texels;
    Query* q = (Query*)calloc(count, sizeof *q);
    if (!q) return 2;
    const float lt = 0.6f, lp = 0.9f, vt = 0.3f, vp = -2.0f;
    for (uint32_t i = 0; i < count; ++i) {
        const uint32_t t = i % texels;
        q[i].x = t % info.width;
        q[i].y = t / info.width;
        q[i].l = info.light_count - 1;
        q[i].v = 0;
        unit_vector(lt, lp, q[i].light);
        unit_vector(vt, vp, q[i].view);
        q[i].light[3] = i < texels ? 0.0f : 1.0f; /* decode.comp: 0 sampled, 1 Eq. 1 */
    }

    Gpu g;
    memset(&g, 0, sizeof g);
    if ((r = open_gpu(&g)) != 0) return r;
    VkBuffer buf[3];
    VkDeviceMemory mem[3];
    void* map[3];
    if ((r = make_buffer(&g, nwords * 4, words, &buf[0], &mem[0], &map[0])) != 0 ||
        (r = make_buffer(&g, (VkDeviceSize)count * sizeof *q, q, &buf[1], &mem[1], &map[1])) != 0 ||
        (r = make_buffer(&g, (VkDeviceSize)count * 16, NULL, &buf[2], &mem[2], &map[2])) != 0)
        return r;

    VkDescriptorSetLayoutBinding b[3];
    memset(b, 0, sizeof b);
    for (uint32_t i = 0; i < 3; ++i) {
        b[i].binding = i;
        b[i].descriptorType = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
        b[i].descriptorCount = 1;
        b[i].stageFlags = VK_SHADER_STAGE_COMPUTE_BIT;
    }
    VkDescriptorSetLayoutCreateInfo dl = {VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO};
    dl.bindingCount = 3;
    dl.pBindings = b;
    VkDescriptorSetLayout set_layout;
    FAIL_VK(vkCreateDescriptorSetLayout(g.device, &dl, NULL, &set_layout));
    VkPushConstantRange pcr = {VK_SHADER_STAGE_COMPUTE_BIT, 0, 4};
    VkPipelineLayoutCreateInfo plci = {VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO};
    plci.setLayoutCount = 1;
    plci.pSetLayouts = &set_layout;
    plci.pushConstantRangeCount = 1;
    plci.pPushConstantRanges = &pcr;
    VkPipelineLayout layout;
    FAIL_VK(vkCreatePipelineLayout(g.device, &plci, NULL, &layout));
    VkShaderModuleCreateInfo smci = {VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO};
    smci.codeSize = spv_bytes;
    smci.pCode = (const uint32_t*)spv;
    VkShaderModule module;
    FAIL_VK(vkCreateShaderModule(g.device, &smci, NULL, &module));
    VkComputePipelineCreateInfo cpci = {VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO};
    cpci.stage.sType = VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO;
    cpci.stage.stage = VK_SHADER_STAGE_COMPUTE_BIT;
    cpci.stage.module = module;
    cpci.stage.pName = "main";
    cpci.layout = layout;
    VkPipeline pipeline;
    FAIL_VK(vkCreateComputePipelines(g.device, VK_NULL_HANDLE, 1, &cpci, NULL, &pipeline));

    VkDescriptorPoolSize ps = {VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 3};
    VkDescriptorPoolCreateInfo dpci = {VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
    dpci.maxSets = 1;
    dpci.poolSizeCount = 1;
    dpci.pPoolSizes = &ps;
    VkDescriptorPool pool;
    FAIL_VK(vkCreateDescriptorPool(g.device, &dpci, NULL, &pool));
    VkDescriptorSetAllocateInfo dsai = {VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
    dsai.descriptorPool = pool;
    dsai.descriptorSetCount = 1;
    dsai.pSetLayouts = &set_layout;
    VkDescriptorSet set;
    FAIL_VK(vkAllocateDescriptorSets(g.device, &dsai, &set));
    VkDescriptorBufferInfo dbi[3];
    VkWriteDescriptorSet w[3];
    memset(w, 0, sizeof w);
    for (uint32_t i = 0; i < 3; ++i) {
        dbi[i].buffer = buf[i];
        dbi[i].offset = 0;
        dbi[i].range = VK_WHOLE_SIZE;
        w[i].sType = VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET;
        w[i].dstSet = set;
        w[i].dstBinding = i;
        w[i].descriptorCount = 1;
        w[i].descriptorType = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
        w[i].pBufferInfo = &dbi[i];
    }
    vkUpdateDescriptorSets(g.device, 3, w, 0, NULL);

    VkCommandPoolCreateInfo cpi = {VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
    cpi.queueFamilyIndex = g.family;
    VkCommandPool cmd_pool;
    FAIL_VK(vkCreateCommandPool(g.device, &cpi, NULL, &cmd_pool));
    VkCommandBufferAllocateInfo cbai = {VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
    cbai.commandPool = cmd_pool;
    cbai.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
    cbai.commandBufferCount = 1;
    VkCommandBuffer cmd;
    FAIL_VK(vkAllocateCommandBuffers(g.device, &cbai, &cmd));
    VkFenceCreateInfo fci = {VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
    VkFence fence;
    FAIL_VK(vkCreateFence(g.device, &fci, NULL, &fence));

    VkCommandBufferBeginInfo cbbi = {VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
    cbbi.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
    FAIL_VK(vkBeginCommandBuffer(cmd, &cbbi));
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline);
    vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, layout, 0, 1, &set, 0, NULL);
    vkCmdPushConstants(cmd, layout, VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof count, &count);
    vkCmdDispatch(cmd, (count + 63) / 64, 1, 1);
    /* Make the shader's writes visible to the host's reads after the fence. */
    VkMemoryBarrier mb = {VK_STRUCTURE_TYPE_MEMORY_BARRIER};
    mb.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT;
    mb.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
    vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &mb, 0, NULL, 0, NULL);
    FAIL_VK(vkEndCommandBuffer(cmd));
    VkSubmitInfo si = {VK_STRUCTURE_TYPE_SUBMIT_INFO};
    si.commandBufferCount = 1;
    si.pCommandBuffers = &cmd;
    FAIL_VK(vkQueueSubmit(g.queue, 1, &si, fence));
    FAIL_VK(vkWaitForFences(g.device, 1, &fence, VK_TRUE, UINT64_MAX));

    /* Relative difference per component, against 1e-3 + |cpu| so that values near 0 compare
     * absolutely; NaN counts as the worst. */
    double worst[2] = {0, 0};
    const float* out = (const float*)map[2];
    for (uint32_t i = 0; i < count; ++i) {
        const int mode = i < texels ? 0 : 1;
        float cpu[3];
        r = mode == 0 ? btfz_eval_sampled(f, q[i].x, q[i].y, q[i].l, q[i].v, cpu)
                      : btfz_eval_direction(f, q[i].x, q[i].y, lt, lp, vt, vp, cpu);
        if (r != BTFZ_OK) {
            fprintf(stderr, "vulkan_decode: CPU evaluation: %s\n", btfz_error_message());
            return 2;
        }
        for (int c = 0; c < 3; ++c) {
            const double d = fabs((double)out[4 * i + c] - cpu[c]) / (1e-3 + fabs((double)cpu[c]));
            if (d != d) worst[mode] = INFINITY;
            else if (d > worst[mode]) worst[mode] = d;
        }
    }
    printf("%u texels x 2 queries on the GPU (dictionaries", texels);
    for (uint32_t c = 0; c < info.channel_count; ++c) {
        uint32_t rank = 0;
        btfz_get_joint_rank(f, c, &rank);
        if (rank) printf("%s joint angular rank %u", c ? "," : "", rank);
        else printf("%s separable", c ? "," : "");
    }
    printf("): largest relative difference to the CPU evaluator %.3g (sampled), %.3g (Eq. 1)\n", worst[0], worst[1]);

    vkDestroyFence(g.device, fence, NULL);
    vkDestroyCommandPool(g.device, cmd_pool, NULL);
    vkDestroyDescriptorPool(g.device, pool, NULL);
    vkDestroyPipeline(g.device, pipeline, NULL);
    vkDestroyShaderModule(g.device, module, NULL);
    vkDestroyPipelineLayout(g.device, layout, NULL);
    vkDestroyDescriptorSetLayout(g.device, set_layout, NULL);
    for (int i = 0; i < 3; ++i) {
        vkUnmapMemory(g.device, mem[i]);
        vkDestroyBuffer(g.device, buf[i], NULL);
        vkFreeMemory(g.device, mem[i], NULL);
    }
    vkDestroyDevice(g.device, NULL);
    if (g.messenger) {
        PFN_vkDestroyDebugUtilsMessengerEXT destroy =
            (PFN_vkDestroyDebugUtilsMessengerEXT)vkGetInstanceProcAddr(g.instance, "vkDestroyDebugUtilsMessengerEXT");
        if (destroy) destroy(g.instance, g.messenger, NULL);
    }
    vkDestroyInstance(g.instance, NULL);
    free(q);
    free(spv);
    btfz_close(f);
    if (g_validation_errors) {
        fprintf(stderr, "vulkan_decode: %d validation errors\n", g_validation_errors);
        return 3;
    }
    return worst[0] < 1e-4 && worst[1] < 1e-4 ? 0 : 4;
}
