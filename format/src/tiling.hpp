// Spatial tiles of patches (spec section "Tiles"): tile t = tx + tiles_x * ty, patches inside a
// tile row by row. Shared by the writer and the reader so both walk patches in the same order.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

namespace btfz {

struct Tiling {
    uint32_t patches_x = 0, patches_y = 0, tile_x = 1, tile_y = 1;
    uint32_t tiles_x() const { return uint32_t((uint64_t(patches_x) + tile_x - 1) / tile_x); }
    uint32_t tiles_y() const { return uint32_t((uint64_t(patches_y) + tile_y - 1) / tile_y); }
    uint64_t count() const { return uint64_t(tiles_x()) * tiles_y(); }
    // Patches in tile t, without listing them (sizes are checked before anything is allocated).
    uint64_t patch_count(uint32_t t) const {
        const uint64_t tx = t % tiles_x(), ty = t / tiles_x();
        const uint64_t w = std::min<uint64_t>(tile_x, patches_x - tx * tile_x), h = std::min<uint64_t>(tile_y, patches_y - ty * tile_y);
        return w * h;
    }
    std::vector<uint32_t> patches(uint32_t t) const {
        std::vector<uint32_t> p;
        const uint64_t tx = t % tiles_x(), ty = t / tiles_x();
        const uint64_t x0 = tx * tile_x, y0 = ty * tile_y;
        const uint64_t x1 = x0 + tile_x < patches_x ? x0 + tile_x : patches_x;
        const uint64_t y1 = y0 + tile_y < patches_y ? y0 + tile_y : patches_y;
        for (uint64_t y = y0; y < y1; ++y)
            for (uint64_t x = x0; x < x1; ++x) p.push_back(uint32_t(x + uint64_t(patches_x) * y));
        return p;
    }
};

}  // namespace btfz
