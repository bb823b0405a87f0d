// Border-aware values (issue 14, "Border-aware encoding"): the coefficients a file keeps are
// projections of the data onto orthonormal atoms, the least-squares values for an error that counts
// every texel alike. A patch's border texels are where its error meets its neighbour's error as a
// step (a seam); refitting the kept values with the border texels' errors weighted (1 + B) puts less
// error on the border and more inside, where the eye forgives it. The kept set and the format do not
// change: a reader decodes the refitted values as any others (spec 6.8).
//
// The least squares, per patch and kept angular column. An atom is u1(x) u2(y) a(l, v): the spatial
// part Phi = U2 (x) U1 (a complete orthonormal basis of the patch's m1 m2 texels) times an angular
// column a (a column of the joint J, or u3 (x) u4 for the separable kind). Angular columns are
// orthonormal and the weights are spatial, so columns do not couple: for the kept spatial atoms E of
// column a, with M = Phi^T W Phi (W: 1 inside, 1 + B on the border) and s the patch's full core on
// column a (its data projected onto a, expressed in Phi, which is complete),
//     M[E, E] x = M[E, :] s,
// the minimiser of sum_t W(t) |P_a(t) - sum_{e in E} x_e Phi_e(t)|^2, P_a = Phi s. B = 0 gives x = s[E].
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include "btfz/engine/compress.hpp"
#include "btfz/engine/kernels.hpp"
#include "btfz/model.hpp"

namespace btfz::engine {

// The sides of a patch that face another patch (only those are seams; the image's edge is not).
enum BorderSide : unsigned { kSideLeft = 1, kSideRight = 2, kSideTop = 4, kSideBottom = 8 };
// Patch p (row-major, px_count patches a row) of a px_count x py_count grid.
unsigned patch_sides(uint64_t p, uint64_t px_count, uint64_t py_count);

class BorderRefit {
public:
    // U1 (m1 x m1) and U2 (m2 x m2) column-major, U[row + m * atom] (Ensemble::mode's layout),
    // orthonormal columns; border B >= 0 and finite (std::invalid_argument otherwise).
    BorderRefit(const float* U1, uint32_t m1, const float* U2, uint32_t m2, double border);
    // values[i] = the weighted least-squares value of the kept coefficient at core location loc[i]
    // (spatial index loc % (m1 m2), angular column loc / (m1 m2); locations distinct), S the
    // patch's full core (Kernels::project's layout for its dictionary). Where a column's system is
    // not positive definite (dictionaries far from orthonormal) its values stay s[loc].
    void refit(unsigned sides, const uint32_t* loc, size_t n, const float* S, double* values) const;

private:
    const std::vector<double>& gram(unsigned sides) const;
    uint32_t m1_, m2_;
    double border_;
    std::vector<double> phi_;  // phi_[t * q + e] = Phi_e(t), t = x + m1 y, e = i1 + m1 i2
    mutable std::vector<std::vector<double>> gram_;  // M per sides (16), built when first needed
};

// Every kept value of m refitted (BorderRefit, each channel with its member dictionary's U1, U2):
// one pass over the patches through `read` (the channels' working-space data, slots[c] the reader's
// slot of channel c) and the kernels' projection; values stored as fp16, then quantised as a reader
// of a LAYQ file with drop_bits decodes them (spec 6.10; 0 = exact f16), each patch in the spec's
// canonical order (non-increasing |value|, ties by ascending location), zeros dropped. border = 0
// returns m unchanged.
Material refit_border(const std::function<std::unique_ptr<Kernels>()>& make_kernels, const Material& m,
                      const std::vector<uint32_t>& slots, const PatchReader& read, uint32_t batch, double border,
                      unsigned drop_bits);

// The same for several weights in one pass over the patches (the data are read and projected once):
// one material per entry of `borders`, in its order, each as refit_border(..., borders[i], ...) gives.
std::vector<Material> refit_border(const std::function<std::unique_ptr<Kernels>()>& make_kernels,
                                   const Material& m, const std::vector<uint32_t>& slots, const PatchReader& read,
                                   uint32_t batch, const std::vector<double>& borders, unsigned drop_bits);

}  // namespace btfz::engine
