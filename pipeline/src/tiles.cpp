// TileStreamer (tiles.hpp).
#include "tiles.hpp"

#include <stdexcept>

namespace btfz::pipeline {

Material with_channel_records(Material m, const std::vector<engine::ChannelPlan>& plan) {
    m.channels.clear();
    for (const auto& cp : plan) {
        SparseChannel s;
        s.name = cp.name;
        s.tau = cp.params.tau;
        s.epsilon = cp.params.epsilon;
        s.error_model = cp.params.error_model;
        s.encoded_with_fp16 = cp.ensemble_is_fp16;
        s.ensemble = cp.ensemble;
        m.channels.push_back(std::move(s));
    }
    return m;
}

TileStreamer::TileStreamer(const std::string& path, Material header, const std::vector<engine::ChannelPlan>& plan,
                           const WriteOptions& opt)
    : header_(with_channel_records(std::move(header), plan)), opt_(opt), writer_(path, header_, opt) {
    patches_x_ = header_.patches_x();
    row_patches_ = patches_x_ * opt.tile_patches_y;
    total_ = header_.patch_count();
    rows_.resize(plan.size());
}

void TileStreamer::add(uint32_t first, uint32_t n, std::vector<SparseChannel>& coded) {
    if (first != next_ || coded.size() != rows_.size())
        throw std::logic_error("tile streamer: patches out of order");
    // Per channel, the offset of patch i's first coefficient within the batch's streams.
    std::vector<uint64_t> offset(rows_.size(), 0);
    for (uint32_t i = 0; i < n;) {
        const uint32_t row_end = std::min(total_, row_first_ + row_patches_);
        const uint32_t take = std::min(n - i, row_end - (first + i));
        for (size_t c = 0; c < rows_.size(); ++c) {
            const SparseChannel& s = coded[c];
            Row& r = rows_[c];
            uint64_t& off = offset[c];
            for (uint32_t k = i; k < i + take; ++k) {
                r.membership.push_back(s.membership[k]);
                r.counts.push_back(s.counts[k]);
                r.start.push_back(r.locations.size());
                r.locations.insert(r.locations.end(), s.locations.begin() + off, s.locations.begin() + off + s.counts[k]);
                r.values.insert(r.values.end(), s.values.begin() + off, s.values.begin() + off + s.counts[k]);
                off += s.counts[k];
            }
        }
        i += take;
        next_ = first + i;
        if (next_ == row_end) flush_row();
    }
}

void TileStreamer::flush_row() {
    // Every tile of this row, in tile order; the patches of a tile in row order (spec 6.5).
    const uint32_t tiles_x = (patches_x_ + opt_.tile_patches_x - 1) / opt_.tile_patches_x;
    std::vector<TileData> ch(rows_.size());
    for (uint32_t tx = 0; tx < tiles_x; ++tx) {
        const uint32_t tile = writer_.next_tile();
        const std::vector<uint32_t> patches = writer_.tile_patches(tile);
        for (size_t c = 0; c < rows_.size(); ++c) {
            const Row& r = rows_[c];
            TileData& t = ch[c];
            t = TileData{};
            for (uint32_t p : patches) {
                if (p < row_first_ || p - row_first_ >= r.counts.size())
                    throw std::logic_error("tile streamer: tile " + std::to_string(tile) + " is not in the current row");
                const uint32_t k = p - row_first_;
                t.membership.push_back(r.membership[k]);
                t.counts.push_back(r.counts[k]);
                t.locations.insert(t.locations.end(), r.locations.begin() + r.start[k],
                                   r.locations.begin() + r.start[k] + r.counts[k]);
                t.values.insert(t.values.end(), r.values.begin() + r.start[k], r.values.begin() + r.start[k] + r.counts[k]);
            }
        }
        writer_.add_tile(tile, ch);
    }
    for (auto& r : rows_) r = Row{};
    row_first_ = next_;
}

uint64_t TileStreamer::finish() {
    if (next_ != total_) throw std::logic_error("tile streamer: " + std::to_string(total_ - next_) + " patches missing");
    writer_.finish();
    return writer_.bytes_written();
}

}  // namespace btfz::pipeline
