// Between the engine's patch batches (patch order p = px + patches_x py) and the streaming
// writer's tiles (spec 6.5): a row of tiles is a contiguous run of patches, so the streamer keeps
// the coded patches of the current tile row only and writes each tile when its row is complete.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "btfz/engine/compress.hpp"
#include "btfz/stream_writer.hpp"

namespace btfz::pipeline {

// `m` with one channel per plan entry: the records (name, tau, epsilon, error model, fp16 flag,
// ensemble) and no streams.
Material with_channel_records(Material m, const std::vector<engine::ChannelPlan>& plan);

class TileStreamer {
public:
    // `header`: the material without channels; its channels come from the plan's records.
    TileStreamer(const std::string& path, Material header, const std::vector<engine::ChannelPlan>& plan,
                 const WriteOptions& opt);
    // The next coded patches [first, first + n) of every channel (plan order), in patch order.
    void add(uint32_t first, uint32_t n, std::vector<SparseChannel>& coded);
    uint64_t finish();  // the file's size

private:
    void flush_row();
    Material header_;
    WriteOptions opt_;
    MaterialStreamWriter writer_;
    uint32_t patches_x_ = 0, row_patches_ = 0, row_first_ = 0, next_ = 0, total_ = 0;
    // Per channel, the current tile row: membership and count per patch, and per patch the offset of
    // its first coefficient in locations / values.
    struct Row {
        std::vector<uint8_t> membership;
        std::vector<uint16_t> counts;
        std::vector<uint64_t> start;
        std::vector<uint32_t> locations;
        std::vector<uint16_t> values;
    };
    std::vector<Row> rows_;
};

}  // namespace btfz::pipeline
