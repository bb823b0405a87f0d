// btfz render: decode a .btfz image on the device (sampled or arbitrary directions, Eq. 1) to EXR,
// optionally beside its source with an error map and SNR.
#include <cmath>
#include <cstdio>
#include <memory>

#include "btfz/engine/context.hpp"
#include "btfz/engine/backend.hpp"
#include "btfz/engine/decoder.hpp"
#include "btfz/evaluate.hpp"
#include "btfz/format.hpp"
#include "btfz/io/exr.hpp"
#include "btfz/io/source.hpp"
#include "cli.hpp"
#include "commands.hpp"

namespace btfz::cmd {

namespace {
const char* kHelp =
    "btfz render FILE.btfz --out IMAGE.exr (--light L --view V | --light-dir T,P --view-dir T,P)\n"
    "             [--compare SRC [--error-map ERR.exr]] [--cpu] [--device SEL] [--json]\n"
    "  --light/--view        sampled direction indices into the file's tables\n"
    "  --light-dir/--view-dir  any directions, theta,phi in degrees (Eq. 1 angular interpolation)\n"
    "  --compare SRC         also read the source at the same sampled pair: prints SNR and RMSE,\n"
    "                        writes |decoded - source| to --error-map when given\n"
    "  --cpu                 decode with the CPU evaluator instead of the GPU\n";

Direction parse_dir(const std::string& flag, const std::string& v) {
    double t, p;
    char extra;
    if (std::sscanf(v.c_str(), "%lf,%lf%c", &t, &p, &extra) != 2 || !(t >= 0 && t <= 90))
        throw cli::UsageError("--" + flag + " '" + v + "': expected THETA,PHI in degrees, 0 <= theta <= 90");
    return Direction{float(t * M_PI / 180), float(p * M_PI / 180)};
}
}  // namespace

int render(const Argv& argv) {
    cli::Args a(argv, {"help", "cpu", "json"});
    if (a.has("help")) {
        std::printf("%s", kHelp);
        return 0;
    }
    a.allow_only({"help", "out", "light", "view", "light-dir", "view-dir", "compare", "error-map", "cpu", "device",
                  "json"});
    if (a.positional().size() != 1) throw cli::UsageError("expected one .btfz file");
    const std::string out = a.need("out");
    const bool sampled = a.has("light") || a.has("view");
    if (sampled == (a.has("light-dir") || a.has("view-dir")))
        throw cli::UsageError("give either --light and --view, or --light-dir and --view-dir");
    Material m;
    try {
        m = read_material(a.positional()[0]);
    } catch (const IoError& e) {
        std::fprintf(stderr, "btfz render: %s\n", e.what());
        return cli::kIo;
    }
    const Evaluator ev(m);
    if (!ev.has_rgb()) {
        std::fprintf(stderr, "btfz render: %s has channels", a.positional()[0].c_str());
        for (const auto& c : m.channels) std::fprintf(stderr, " %c", c.name);
        std::fprintf(stderr, " only; RGB needs all three (use btfz export --channel)\n");
        return cli::kInvalid;
    }
    engine::TexelQuery base;
    if (sampled) {
        const long long l = a.get_int("light", -1), v = a.get_int("view", -1);
        if (l < 0 || l >= (long long)m.lights.size())
            throw cli::UsageError("--light " + a.get("light") + " outside 0.." + std::to_string(m.lights.size() - 1));
        if (v < 0 || v >= (long long)m.views.size())
            throw cli::UsageError("--view " + a.get("view") + " outside 0.." + std::to_string(m.views.size() - 1));
        base.light = uint32_t(l);
        base.view = uint32_t(v);
    } else {
        base.light_dir = parse_dir("light-dir", a.need("light-dir"));
        base.view_dir = parse_dir("view-dir", a.need("view-dir"));
    }
    if (a.has("compare") && !sampled) throw cli::UsageError("--compare needs sampled --light and --view");

    const uint64_t texels = uint64_t(m.width) * m.height;
    std::vector<float> rgb(texels * 3);
    // The CPU evaluator with --cpu or where the backend is the native one (no Vulkan GPU).
    std::unique_ptr<engine::Backend> dev;
    if (!a.has("cpu")) dev = std::make_unique<engine::Backend>(a.get("device"));
    if (!dev || dev->is_native()) {
        for (uint32_t y = 0; y < m.height; ++y)
            for (uint32_t x = 0; x < m.width; ++x) {
                float c[3];
                if (sampled) ev.rgb(x, y, base.light, base.view, c);
                else ev.rgb_at(x, y, base.light_dir, base.view_dir, c);
                for (int i = 0; i < 3; ++i) rgb[3 * (uint64_t(y) * m.width + x) + i] = c[i];
            }
    } else {
        engine::GpuDecoder dec(*dev->vulkan(), m);
        std::vector<engine::TexelQuery> q;
        const uint32_t rows = std::max<uint32_t>(1, 65536 / std::max<uint32_t>(1, m.width));
        for (uint32_t y0 = 0; y0 < m.height; y0 += rows) {
            q.clear();
            for (uint32_t y = y0; y < std::min(m.height, y0 + rows); ++y)
                for (uint32_t x = 0; x < m.width; ++x) {
                    engine::TexelQuery t = base;
                    t.x = x;
                    t.y = y;
                    q.push_back(t);
                }
            const auto r = sampled ? dec.rgb_sampled(q) : dec.rgb(q);
            std::copy(r.begin(), r.end(), rgb.begin() + 3 * uint64_t(y0) * m.width);
        }
    }
    io::ExrImage img;
    img.width = m.width;
    img.height = m.height;
    img.channels = {"R", "G", "B"};
    img.data.resize(texels * 3);
    for (uint64_t t = 0; t < texels; ++t)
        for (int c = 0; c < 3; ++c) img.data[c * texels + t] = rgb[3 * t + c];
    io::write_exr(out, img);
    std::printf("%s: %u x %u, %s\n", out.c_str(), m.width, m.height,
                sampled ? ("light " + std::to_string(base.light) + ", view " + std::to_string(base.view)).c_str()
                        : "interpolated directions (Eq. 1)");

    if (a.has("compare")) {
        auto src = io::open_source(a.get("compare"));
        if (src->width() != m.width || src->height() != m.height || src->lights().size() != m.lights.size() ||
            src->views().size() != m.views.size())
            throw std::invalid_argument(a.get("compare") + ": size or direction count differs from the .btfz");
        std::vector<float> ref(texels * 3);
        src->read_image(base.light, base.view, ref.data());
        double sig = 0, err = 0;
        io::ExrImage e = img;
        for (uint64_t t = 0; t < texels; ++t)
            for (int c = 0; c < 3; ++c) {
                const double r = ref[c * texels + t], d = rgb[3 * t + c];
                sig += r * r;
                err += (d - r) * (d - r);
                e.data[c * texels + t] = float(std::fabs(d - r));
            }
        const double snr = 10 * std::log10(sig / std::max(err, 1e-300));
        const double rmse = std::sqrt(err / double(texels * 3));
        if (a.has("error-map")) io::write_exr(a.get("error-map"), e);
        if (a.has("json"))
            std::printf("{\"snr_db\": %.4f, \"rmse\": %.6g}\n", snr, rmse);
        else
            std::printf("compared with %s: SNR %.2f dB, RMSE %.4g (linear RGB)\n", src->describe().c_str(), snr, rmse);
    }
    return 0;
}

}  // namespace btfz::cmd
