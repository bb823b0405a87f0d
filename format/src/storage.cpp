// The storage formula of the SparseBTF supplement, section 3 (spec section 6.7).
#include "btfz/format.hpp"

#include <stdexcept>
#include <string>

namespace btfz {

StorageTerms storage_formula_channel(uint32_t patches, const Shape& s, uint32_t K, uint32_t tau, uint32_t joint_rank) {
    StorageTerms t;
    t.membership = uint64_t(patches);
    t.counts = 2ull * patches;
    t.locations = 3ull * patches * tau;
    t.values = 2ull * patches * tau;
    const uint64_t angular = joint_rank ? uint64_t(s.nL) * s.nV * joint_rank : uint64_t(s.nL) * s.nL + uint64_t(s.nV) * s.nV;
    t.dictionary = 2ull * K * (uint64_t(s.m1) * s.m1 + uint64_t(s.m2) * s.m2 + angular);
    return t;
}

uint64_t storage_formula_bytes(uint32_t patches, const Shape& s, uint32_t K, const std::vector<uint32_t>& tau_per_channel,
                               uint32_t joint_rank) {
    uint64_t total = 0;
    for (uint32_t tau : tau_per_channel) total += storage_formula_channel(patches, s, K, tau, joint_rank).total();
    return total;
}

uint64_t storage_formula_bytes(uint32_t patches, const Shape& s, uint32_t K, const std::vector<uint32_t>& tau_per_channel,
                               const std::vector<uint32_t>& joint_rank_per_channel) {
    if (joint_rank_per_channel.size() != tau_per_channel.size())
        throw std::invalid_argument("storage formula: one joint rank per channel (" + std::to_string(tau_per_channel.size()) +
                                    "), " + std::to_string(joint_rank_per_channel.size()) + " given");
    uint64_t total = 0;
    for (size_t c = 0; c < tau_per_channel.size(); ++c)
        total += storage_formula_channel(patches, s, K, tau_per_channel[c], joint_rank_per_channel[c]).total();
    return total;
}

}  // namespace btfz
