// btfz.compress, btfz.train, btfz.compare and btfz.read_source: the command line's pipelines
// (btfz_pipeline, pipeline/include/btfz/pipeline/pipeline.hpp) with keyword parameters named as the
// pipeline's Params fields (the CLI's flags with '_' for '-').
#include "module.hpp"

#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include "btfz/btfz.h"
#ifdef BTFZ_PYTHON_PIPELINE
#include "btfz/pipeline/distributed.hpp"
#endif

#ifdef BTFZ_PYTHON_PIPELINE
#include <algorithm>
#include <atomic>
#include <cmath>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>

#include <unistd.h>

#include "array_source.hpp"
#include "btfz/format.hpp"
#include "btfz/io/source.hpp"
#include "btfz/pipeline/params.hpp"
#include "btfz/pipeline/pipeline.hpp"
#endif

namespace py = pybind11;
using namespace pybind11::literals;

namespace btfz::python {

#ifdef BTFZ_PYTHON_PIPELINE
namespace {

py::object json_loads(const std::string& text) { return py::module_::import("json").attr("loads")(text); }

std::string path_arg(py::handle h, const char* name) {
    py::object os = py::module_::import("os");
    if (py::isinstance<py::str>(h) || py::hasattr(h, "__fspath__")) return os.attr("fspath")(h).cast<std::string>();
    throw py::type_error(std::string(name) + " must be a path (str or os.PathLike), got " +
                         py::str(py::type::handle_of(h).attr("__name__")).cast<std::string>());
}

// Converters of keyword values, strict about types so that a typo fails where it is made.
bool as_bool(py::handle v, const std::string& name) {
    const std::string t = py::str(py::type::handle_of(v).attr("__name__"));
    if (t != "bool" && t != "bool_") throw py::type_error(name + " must be True or False, got " + t);
    return v.cast<bool>();
}
long long as_int(py::handle v, const std::string& name) {
    const std::string t = py::str(py::type::handle_of(v).attr("__name__"));
    if (t == "bool" || t == "bool_" || !py::hasattr(v, "__index__"))
        throw py::type_error(name + " must be an integer, got " + t);
    try {
        return py::module_::import("operator").attr("index")(v).cast<long long>();
    } catch (const py::cast_error&) {
        throw pipeline::ParamError(name, name + " is out of range");
    }
}
uint64_t as_count(py::handle v, const std::string& name, uint64_t lo = 0, uint64_t hi = UINT64_MAX) {
    const long long x = as_int(v, name);
    if (x < 0 || uint64_t(x) < lo || uint64_t(x) > hi)
        throw pipeline::ParamError(name, name + " " + std::to_string(x) + " must be " + std::to_string(lo) + ".." + std::to_string(hi));
    return uint64_t(x);
}
double as_number(py::handle v, const std::string& name) {
    const std::string t = py::str(py::type::handle_of(v).attr("__name__"));
    if (t == "bool" || t == "bool_" || t == "str" || !py::hasattr(v, "__float__"))
        throw py::type_error(name + " must be a number, got " + t);
    return v.cast<double>();
}
std::string as_str(py::handle v, const std::string& name) {
    if (!py::isinstance<py::str>(v)) throw py::type_error(name + " must be a str");
    return v.cast<std::string>();
}
std::vector<py::object> as_seq(py::handle v) {
    std::vector<py::object> out;
    for (py::handle x : v) out.push_back(py::reinterpret_borrow<py::object>(x));
    return out;
}
bool is_seq(py::handle v) { return !py::isinstance<py::str>(v) && py::hasattr(v, "__iter__"); }
// One integer or one per channel (tau): count values checked by check_tau.
std::vector<uint32_t> as_taus(py::handle v, const std::string& name, size_t count) {
    std::vector<uint64_t> raw;
    if (is_seq(v)) {
        for (auto& x : as_seq(v)) raw.push_back(as_count(x, name));
        if (raw.size() != 1 && raw.size() != count)
            throw pipeline::ParamError(name, name + ": expected one value or " + std::to_string(count) + " (one per channel), got " +
                                  std::to_string(raw.size()));
    } else {
        raw.push_back(as_count(v, name));
    }
    std::vector<uint32_t> out;
    for (size_t i = 0; i < count; ++i) {
        const uint64_t t = raw[raw.size() == 1 ? 0 : i];
        pipeline::check_tau(name.c_str(), t);
        out.push_back(uint32_t(t));
    }
    return out;
}
// A patch or tile size: n (square), (a, b), or "AxB" as the CLI takes it.
std::array<uint32_t, 2> as_pair(py::handle v, const std::string& name, uint32_t max) {
    if (py::isinstance<py::str>(v)) return pipeline::parse_pair(name.c_str(), v.cast<std::string>(), max);
    std::vector<uint64_t> p;
    if (is_seq(v)) {
        for (auto& x : as_seq(v)) p.push_back(as_count(x, name, 1, max));
        if (p.size() != 2) throw pipeline::ParamError(name, name + ": expected (a, b), got " + std::to_string(p.size()) + " values");
    } else {
        p.assign(2, as_count(v, name, 1, max));
    }
    return {uint32_t(p[0]), uint32_t(p[1])};
}
// Channels: "YUV", "Y,U,V" or ["Y", "U"].
std::string as_channels(py::handle v, const std::string& name) {
    if (py::isinstance<py::str>(v)) return v.cast<std::string>();
    std::string s;
    for (auto& x : as_seq(v)) s += (s.empty() ? "" : ",") + as_str(x, name);
    return s;
}

using Setter = std::function<void(py::handle)>;
// Applies kwargs through the setters; an unknown keyword is a TypeError listing the known ones.
void apply(const char* fn, const py::kwargs& kw, const std::map<std::string, Setter>& setters) {
    for (auto item : kw) {
        const std::string k = py::str(item.first);
        auto it = setters.find(k);
        if (it == setters.end()) {
            std::string known;
            for (const auto& s : setters) known += (known.empty() ? "" : ", ") + s.first;
            throw py::type_error(std::string(fn) + "() got an unexpected keyword argument '" + k + "' (parameters: " + known + ")");
        }
        it->second(item.second);
    }
}

// Runs f with the GIL released and the pipeline's exceptions turned into Python ones.
template <class F>
auto run_released(F&& f) {
    try {
        py::gil_scoped_release nogil;
        return f();
    } catch (const pipeline::ParamError&) {
        throw;  // the translator registered below: btfz.ParamError
    } catch (const pipeline::InputError& e) {
        raise_error(e.what(), py::none(), BTFZ_ERROR_CORRUPT, "", py::none());
    } catch (const btfz::FormatError& e) {
        raise_error(e.what(), py::int_(e.issue_id), e.kind == ErrorKind::MissingEnsemble ? BTFZ_ERROR_ENSEMBLE : BTFZ_ERROR_CORRUPT, e.chunk,
                    py::int_(e.offset));
    } catch (const btfz::IoError& e) {
        raise_error(e.what(), py::none(), BTFZ_ERROR_IO, "", py::none());
    } catch (const py::error_already_set&) {
        throw;  // a callback raised (or KeyboardInterrupt): as it is
    } catch (const std::bad_alloc&) {
        throw;  // pybind11: MemoryError
    } catch (const std::invalid_argument& e) {
        throw py::value_error(e.what());
    } catch (const std::runtime_error& e) {
        // Sources that cannot be opened (io::open_source names the path), engine failures.
        raise_error(e.what(), py::none(), BTFZ_ERROR_IO, "", py::none());
    }
}

// Calls a Python callable from the pipeline (GIL released around it); checks for Ctrl-C. Holds a
// pointer to the caller's object, never a reference count: the pipeline copies and destroys its
// hooks without the GIL.
struct Callback {
    const py::object* fn;
    template <class MakeArg>
    void operator()(MakeArg make_arg) const {
        py::gil_scoped_acquire gil;
        if (!fn->is_none()) (*fn)(make_arg());
        if (PyErr_CheckSignals() != 0) throw py::error_already_set();
    }
};

// Turns a numpy array and its direction tables into an ArraySource.
std::vector<Direction> direction_table(py::handle t, const char* name) {
    if (t.is_none()) throw py::type_error(std::string("an array source needs ") + name + "= (n x 2 theta, phi in radians, or n x 3 vectors)");
    py::array_t<double, py::array::c_style | py::array::forcecast> a(py::reinterpret_borrow<py::object>(t));
    if (a.ndim() != 2 || (a.shape(1) != 2 && a.shape(1) != 3))
        throw py::value_error(std::string(name) + " must have shape (n, 2) (theta, phi) or (n, 3) (unit vectors)");
    std::vector<Direction> out;
    auto r = a.unchecked<2>();
    for (py::ssize_t i = 0; i < a.shape(0); ++i) {
        if (a.shape(1) == 2) {
            out.push_back(Direction{float(r(i, 0)), float(r(i, 1))});
        } else {
            const double x = r(i, 0), y = r(i, 1), z = r(i, 2);
            out.push_back(Direction{float(std::atan2(std::hypot(x, y), z)), float(std::atan2(y, x))});
        }
    }
    return out;
}

std::unique_ptr<ArraySource> array_source(py::handle data, py::handle lights, py::handle views) {
    py::array_t<float, py::array::c_style | py::array::forcecast> a(py::reinterpret_borrow<py::object>(data));
    if (a.ndim() != 5 || a.shape(4) != 3)
        throw py::value_error("an array source must have shape (views, lights, height, width, 3) (as Material.decode_all), got ndim " +
                              std::to_string(a.ndim()));
    std::vector<Direction> L = direction_table(lights, "lights"), V = direction_table(views, "views");
    if (py::ssize_t(L.size()) != a.shape(1) || py::ssize_t(V.size()) != a.shape(0))
        throw py::value_error("the array has " + std::to_string(a.shape(0)) + " views x " + std::to_string(a.shape(1)) + " lights; the tables " +
                              std::to_string(V.size()) + " views and " + std::to_string(L.size()) + " lights");
    if (a.shape(2) > 0xFFFFFF || a.shape(3) > 0xFFFFFF) throw py::value_error("the array is too large");
    std::vector<float> v(a.data(), a.data() + a.size());
    try {
        return std::make_unique<ArraySource>(std::move(v), uint32_t(a.shape(3)), uint32_t(a.shape(2)), std::move(L), std::move(V),
                                             "numpy array " + std::to_string(a.shape(3)) + " x " + std::to_string(a.shape(2)) + " texels");
    } catch (const std::invalid_argument& e) {
        throw py::value_error(e.what());
    }
}

bool same_file(const std::string& a, const std::string& b) {
    std::error_code ec1, ec2;
    const auto ca = std::filesystem::weakly_canonical(a, ec1), cb = std::filesystem::weakly_canonical(b, ec2);
    return !ec1 && !ec2 && ca == cb;
}

// As the command line does before any work (tools/main.cpp): the output's folder must exist and be writable.
void check_out_dir(const std::string& out) {
    namespace fs = std::filesystem;
    const fs::path dir = fs::path(out).has_parent_path() ? fs::path(out).parent_path() : fs::path(".");
    std::error_code ec;
    if (!fs::is_directory(dir, ec))
        raise_error("cannot write " + out + ": folder " + dir.string() + " does not exist", py::none(), BTFZ_ERROR_IO, "", py::none());
    if (::access(dir.c_str(), W_OK) != 0)
        raise_error("cannot write " + out + ": folder " + dir.string() + " is not writable", py::none(), BTFZ_ERROR_IO, "", py::none());
    if (fs::is_directory(out, ec)) raise_error("cannot write " + out + ": it is a folder", py::none(), BTFZ_ERROR_IO, "", py::none());
}

py::dict progress_dict(const engine::CompressProgress& p) {
    return py::dict("patches_done"_a = p.patches_done, "patch_count"_a = p.patch_count, "seconds"_a = p.seconds, "mean_error"_a = p.mean_error);
}

py::object compress(py::handle src, py::handle out_h, py::handle lights, py::handle views, py::object note, py::object progress,
                    const py::kwargs& kw) {
    const std::string out = path_arg(out_h, "out");
    pipeline::CompressParams p;
    std::map<std::string, Setter> s = {
        {"ensemble", [&](py::handle v) { p.ensemble = v.is_none() ? "" : path_arg(v, "ensemble"); }},
        {"default_ensemble", [&](py::handle v) { p.default_ensemble = as_bool(v, "default_ensemble"); }},
        {"link_ensemble", [&](py::handle v) { p.link_ensemble = as_bool(v, "link_ensemble"); }},
        {"dicts", [&](py::handle v) { p.dicts = uint32_t(as_count(v, "dicts", 0, 1u << 30)); }},
        {"seed", [&](py::handle v) { p.seed = as_count(v, "seed"); }},
        {"tau", [&](py::handle v) { const auto t = as_taus(v, "tau", 3); p.tau = std::array<uint32_t, 3>{t[0], t[1], t[2]}; }},
        {"budget_latents", [&](py::handle v) { p.budget_latents = as_number(v, "budget_latents"); }},
        {"budget_bytes", [&](py::handle v) { p.budget_bytes = as_count(v, "budget_bytes", 1); }},
        {"budget_space", [&](py::handle v) { p.budget_space = as_str(v, "budget_space"); }},
        {"budget_weights", [&](py::handle v) {
             const auto w = as_seq(v);
             if (w.size() != 3) throw pipeline::ParamError("budget_weights", "budget_weights: expected (Y, U, V)");
             p.budget_weights = std::array<double, 3>{as_number(w[0], "budget_weights"), as_number(w[1], "budget_weights"),
                                                      as_number(w[2], "budget_weights")};
         }},
        {"budget_chroma", [&](py::handle v) { p.budget_chroma = as_number(v, "budget_chroma"); }},
        {"value_drop_bits", [&](py::handle v) {
             if (v.is_none()) p.value_drop_bits.reset();
             else p.value_drop_bits = uint32_t(as_count(v, "value_drop_bits", 0, 10));
         }},
        {"norm_table", [&](py::handle v) {  // spec 6.12: "f32" (NORM), "f16" (NRMH, v1.4); None: the default
             if (v.is_none()) { p.norm_table.reset(); return; }
             const std::string t = as_str(v, "norm_table");
             if (t != "f32" && t != "f16")
                 throw pipeline::ParamError("norm_table", "{norm_table} '" + t + "': expected 'f32' (NORM) or 'f16' (NRMH, v1.4)");
             p.norm_table = t == "f16" ? NormTable::F16 : NormTable::F32;
         }},
        {"ratio_chroma", [&](py::handle v) { if (v.is_none()) p.ratio_chroma.reset(); else p.ratio_chroma = as_bool(v, "ratio_chroma"); }},
        {"chroma_offset", [&](py::handle v) { if (v.is_none()) p.chroma_offset.reset(); else p.chroma_offset = as_number(v, "chroma_offset"); }},
        {"budget_border", [&](py::handle v) { p.budget_border = as_number(v, "budget_border"); }},
        {"border_refit", [&](py::handle v) {  // a weight >= 0, or "auto" (border_refit_auto)
             if (py::isinstance<py::str>(v)) {
                 const std::string t = as_str(v, "border_refit");
                 if (t != "auto")
                     throw pipeline::ParamError("border_refit", "{border_refit} '" + t + "': expected a number or 'auto'");
                 p.border_refit_auto = true;
                 return;
             }
             p.border_refit = as_number(v, "border_refit");
         }},
        {"seam_target", [&](py::handle v) { p.seam_target = as_number(v, "seam_target"); }},
        {"seam_pairs", [&](py::handle v) { p.seam_pairs = as_count(v, "seam_pairs", 1, uint64_t(1) << 32); }},
        {"zstd_level", [&](py::handle v) { p.zstd_level = int(as_count(v, "zstd_level", 1, 22)); }},
        {"budget_tau_max", [&](py::handle v) { p.budget_tau_max = uint32_t(as_count(v, "budget_tau_max", 1, pipeline::kTauMax)); }},
        {"epsilon", [&](py::handle v) { p.epsilon = as_number(v, "epsilon"); }},
        {"channels", [&](py::handle v) { p.channels = as_channels(v, "channels"); }},
        {"patch", [&](py::handle v) { p.patch = as_pair(v, "patch", pipeline::kPatchMax); }},
        {"tile", [&](py::handle v) { p.tile = as_pair(v, "tile", pipeline::kTileMax); }},
        {"batch", [&](py::handle v) { p.batch = uint32_t(as_count(v, "batch", 1, 0xFFFFFFFFu)); }},
        {"log", [&](py::handle v) { if (v.is_none()) p.log.reset(); else p.log = as_bool(v, "log"); }},
        {"yuv", [&](py::handle v) { if (v.is_none()) p.yuv.reset(); else p.yuv = as_bool(v, "yuv"); }},
        {"normalize", [&](py::handle v) { if (v.is_none()) p.normalize.reset(); else p.normalize = as_bool(v, "normalize"); }},
        {"early_stop", [&](py::handle v) { p.early_stop = as_bool(v, "early_stop"); }},
        {"stream_encoding", [&](py::handle v) {
             const std::string e = as_str(v, "stream_encoding");
             if (e != "layered" && e != "plain")
                 throw pipeline::ParamError("stream_encoding", "stream_encoding '" + e + "': expected 'layered' (v1.1) or 'plain' (v1.0)");
             p.stream_encoding = e == "plain" ? StreamEncoding::Plain : StreamEncoding::Layered;
         }},
        {"device", [&](py::handle v) { p.device = as_str(v, "device"); }},
        {"reference", [&](py::handle v) { p.reference = as_bool(v, "reference"); }},
    };
    apply("compress", kw, s);
    check_out_dir(out);

    pipeline::CompressHooks hooks;
    const Callback note_cb{&note}, progress_cb{&progress};
    hooks.note = [note_cb](const std::string& line) { note_cb([&] { return py::str(line); }); };
    hooks.progress = [progress_cb](const engine::CompressProgress& pr) { progress_cb([&] { return progress_dict(pr); }); };

    pipeline::CompressReport r;
    if (py::isinstance<py::array>(src)) {
        std::unique_ptr<ArraySource> a = array_source(src, lights, views);
        run_released([&] { r = pipeline::compress(*a, out, p, hooks); return 0; });
    } else {
        if (!lights.is_none() || !views.is_none()) throw py::type_error("lights= and views= go with an array source only");
        const std::string spec = path_arg(src, "src");
        if (same_file(spec, out)) throw py::value_error("out " + out + " names the source");
        if (!p.ensemble.empty() && same_file(p.ensemble, out)) throw py::value_error("out " + out + " names the ensemble");
        run_released([&] { r = pipeline::compress(spec, out, p, hooks); return 0; });
    }
    return json_loads(r.json());
}

py::object train(py::handle inputs_h, py::handle out_h, py::handle lights, py::handle views, py::object note,
                 py::object progress, const py::kwargs& kw) {
    const std::string out = path_arg(out_h, "out");
    pipeline::TrainParams p;
    // Paths, synth: strings and numpy arrays (the decode_all layout, with lights= and views=).
    const auto add = [&](py::handle x) {
        if (py::isinstance<py::array>(x)) p.sources.push_back(std::shared_ptr<io::Source>(array_source(x, lights, views)));
        else p.inputs.push_back(path_arg(x, "inputs"));
    };
    if (py::isinstance<py::str>(inputs_h) || py::hasattr(inputs_h, "__fspath__") || py::isinstance<py::array>(inputs_h)) {
        add(inputs_h);
    } else {
        for (auto& x : as_seq(inputs_h)) add(x);
    }
    if (p.sources.empty() && (!lights.is_none() || !views.is_none()))
        throw py::type_error("lights= and views= go with array inputs only");
    bool have_tau = false;
    std::map<std::string, Setter> s = {
        {"dicts", [&](py::handle v) { p.dicts = uint32_t(as_count(v, "dicts", 0, 1u << 30)); }},
        {"tau", [&](py::handle v) {
             p.tau.clear();
             for (auto& x : is_seq(v) ? as_seq(v) : std::vector<py::object>{py::reinterpret_borrow<py::object>(v)}) {
                 const uint64_t t = as_count(x, "tau");
                 pipeline::check_tau("tau", t);
                 p.tau.push_back(uint32_t(t));
             }
             have_tau = true;
         }},
        {"epsilon", [&](py::handle v) { p.epsilon = as_number(v, "epsilon"); }},
        {"channels", [&](py::handle v) { p.channels = as_channels(v, "channels"); }},
        {"seed", [&](py::handle v) { p.seed = as_count(v, "seed"); }},
        {"max_points", [&](py::handle v) { p.max_points = as_count(v, "max_points"); }},
        {"patch", [&](py::handle v) { p.patch = as_pair(v, "patch", pipeline::kPatchMax); }},
        {"batch", [&](py::handle v) { p.batch = uint32_t(as_count(v, "batch", 1, 0xFFFFFFFFu)); }},
        {"max_iterations", [&](py::handle v) { p.max_iterations = uint32_t(as_count(v, "max_iterations", 0, 0xFFFFFFFFu)); }},
        {"max_rounds", [&](py::handle v) { p.max_rounds = uint32_t(as_count(v, "max_rounds", 0, 0xFFFFFFFFu)); }},
        {"dict_tol", [&](py::handle v) { p.dict_tol = as_number(v, "dict_tol"); }},
        {"binary_tol", [&](py::handle v) { p.binary_tol = as_number(v, "binary_tol"); }},
        {"error_scale", [&](py::handle v) {
             const std::string e = as_str(v, "error_scale");
             if (e != "total" && e != "per_element")
                 throw pipeline::ParamError("error_scale", "error_scale '" + e + "': expected 'per_element' or 'total'");
             p.error_scale = e == "total" ? engine::ErrorScale::total : engine::ErrorScale::per_element;
         }},
        {"beta_start", [&](py::handle v) { p.beta_start = as_number(v, "beta_start"); }},
        {"beta_scale", [&](py::handle v) { p.beta_scale = as_number(v, "beta_scale"); }},
        {"perturb", [&](py::handle v) { p.perturb = as_number(v, "perturb"); }},
        {"joint_rank", [&](py::handle v) {
             // An int for every channel or a list, one per channel (0: that channel separable).
             p.joint_rank.clear();
             for (auto& x : is_seq(v) ? as_seq(v) : std::vector<py::object>{py::reinterpret_borrow<py::object>(v)})
                 p.joint_rank.push_back(uint32_t(as_count(x, "joint_rank", 0, 1u << 24)));
         }},
        {"log", [&](py::handle v) { p.log = as_bool(v, "log"); }},
        {"yuv", [&](py::handle v) { p.yuv = as_bool(v, "yuv"); }},
        {"normalize", [&](py::handle v) { p.normalize = as_bool(v, "normalize"); }},
        {"ratio_chroma", [&](py::handle v) { p.ratio_chroma = as_bool(v, "ratio_chroma"); }},
        {"cache_mb", [&](py::handle v) { p.cache_mb = as_count(v, "cache_mb"); }},
        {"checkpoint", [&](py::handle v) { p.checkpoint = v.is_none() ? "" : path_arg(v, "checkpoint"); }},
        {"resume", [&](py::handle v) { p.resume = v.is_none() ? "" : path_arg(v, "resume"); }},
        {"device", [&](py::handle v) { p.device = as_str(v, "device"); }},
    };
    apply("train", kw, s);
    check_out_dir(out);
    if (!have_tau) throw py::type_error("train() needs tau= (coefficients per data point: one value, or one per channel)");
    for (const auto& in : p.inputs)
        if (same_file(in, out)) throw py::value_error("out " + out + " names the input " + in);

    // Ctrl-C asks the pipeline to stop after the current iteration (checkpointed), then raises
    // KeyboardInterrupt naming the checkpoint; an exception in a callback propagates at once.
    std::atomic<bool> stop{false};
    bool interrupted = false;
    pipeline::TrainHooks hooks;
    hooks.stop = &stop;
    // Captured by reference (the objects live in this frame): copies of the hooks hold no reference counts.
    hooks.note = [&note](const std::string& line) {
        py::gil_scoped_acquire gil;
        if (!note.is_none()) note(py::str(line));
    };
    hooks.progress = [&](char channel, const engine::TrainProgress& pr) {
        py::gil_scoped_acquire gil;
        if (interrupted) return;
        if (!progress.is_none()) try {
            progress(py::dict("channel"_a = std::string(1, channel), "round"_a = pr.round, "iteration"_a = pr.iteration, "beta"_a = pr.beta,
                              "points_done"_a = pr.points_done, "points_total"_a = pr.points_total, "mean_error"_a = pr.mean_error,
                              "binary"_a = pr.binary, "points_per_s"_a = pr.points_per_s, "seconds_left"_a = pr.seconds_left));
        } catch (py::error_already_set& e) {
            // Ctrl-C lands in the callback's Python code as often as not: the same graceful stop.
            if (!e.matches(PyExc_KeyboardInterrupt)) throw;
            interrupted = true;
            stop = true;
            return;
        }
        if (PyErr_CheckSignals() != 0) {
            if (!PyErr_ExceptionMatches(PyExc_KeyboardInterrupt)) throw py::error_already_set();
            PyErr_Clear();
            interrupted = true;
            stop = true;
        }
    };
    pipeline::TrainReport r = run_released([&] { return pipeline::train(p, out, hooks); });
    if (interrupted || !r.finished) {
        const std::string msg = "training stopped after the last complete iteration; its checkpoint " + r.checkpoint +
                                " resumes it (btfz.train(..., resume=" + py::repr(py::str(r.checkpoint)).cast<std::string>() + "))";
        PyErr_SetString(PyExc_KeyboardInterrupt, msg.c_str());
        throw py::error_already_set();
    }
    py::list chans;
    for (const auto& c : r.channels)
        chans.append(py::dict("name"_a = std::string(1, c.name), "rounds"_a = c.rounds, "beta"_a = c.beta, "seconds"_a = c.seconds));
    return py::dict("file"_a = out, "finished"_a = r.finished, "points"_a = r.points, "device"_a = r.device, "channels"_a = chans);
}

py::object compare(py::handle src, py::handle file_h, py::handle lights, py::handle views, py::object note,
                   const py::kwargs& kw) {
    const std::string file = path_arg(file_h, "file");
    std::unique_ptr<ArraySource> array;
    std::string spec;
    if (py::isinstance<py::array>(src)) {
        array = array_source(src, lights, views);
    } else {
        if (!lights.is_none() || !views.is_none()) throw py::type_error("lights= and views= go with an array source only");
        spec = path_arg(src, "src");
    }
    pipeline::CompareParams cp;
    engine::CompareParams& p = cp.engine;
    bool baseline_extra = false;
    std::map<std::string, Setter> s = {
        {"pairs", [&](py::handle v) {
             if (py::isinstance<py::str>(v) && v.cast<std::string>() == "all") p.pairs = 0;
             else if (v.is_none()) p.pairs = 0;
             else p.pairs = as_count(v, "pairs", 1);
         }},
        {"seed", [&](py::handle v) { p.seed = as_count(v, "seed"); }},
        {"baseline", [&](py::handle v) {
             if (v.is_none()) p.baseline = false;
             else if (py::isinstance<py::str>(v)) {
                 if (v.cast<std::string>() != "pca")
                     throw pipeline::ParamError("baseline", "baseline '" + v.cast<std::string>() + "': only 'pca'");
                 p.baseline = true;
             } else p.baseline = as_bool(v, "baseline");
         }},
        {"pca_transform", [&](py::handle v) {
             std::vector<std::string> names;
             if (py::isinstance<py::str>(v)) names = pipeline::split(v.cast<std::string>(), ',');
             else for (auto& x : as_seq(v)) names.push_back(as_str(x, "pca_transform"));
             p.pca.transforms.clear();
             for (const auto& n : names) {
                 bool found = false;
                 for (auto t : {engine::PcaTransform::LinearRgb, engine::PcaTransform::LogYRatioUV, engine::PcaTransform::YuvOfLogRgb})
                     if (n == engine::pca_transform_name(t)) {
                         if (std::find(p.pca.transforms.begin(), p.pca.transforms.end(), t) == p.pca.transforms.end())
                             p.pca.transforms.push_back(t);
                         found = true;
                     }
                 if (!found)
                     throw pipeline::ParamError("pca_transform", "pca_transform: unknown transform '" + n +
                                                                     "' (known: rgb, logY-U/Y-V/Y, yuv-of-logRGB)");
             }
             baseline_extra = true;
         }},
        {"baseline_bytes", [&](py::handle v) {
             for (auto& x : is_seq(v) ? as_seq(v) : std::vector<py::object>{py::reinterpret_borrow<py::object>(v)})
                 p.baseline_sweep.push_back(as_count(x, "baseline_bytes", 1));
             baseline_extra = true;
         }},
        {"baseline_latents", [&](py::handle v) {
             for (auto& x : is_seq(v) ? as_seq(v) : std::vector<py::object>{py::reinterpret_borrow<py::object>(v)})
                 cp.baseline_latents.push_back(as_number(x, "baseline_latents"));
             baseline_extra = true;
         }},
        {"memory_limit", [&](py::handle v) { p.pca.limits.memory_limit_bytes = as_count(v, "memory_limit", 1, 1ull << 24) << 20; }},
        {"cache_mb", [&](py::handle v) { p.cache_limit_bytes = as_count(v, "cache_mb", 0, 1ull << 24) << 20; }},
        {"threads", [&](py::handle v) {
             p.threads = uint32_t(as_count(v, "threads", 0, 256));
             p.pca.limits.threads = p.threads;
         }},
        {"heatmap", [&](py::handle v) { p.heatmap = as_bool(v, "heatmap"); }},
    };
    apply("compare", kw, s);
    if (baseline_extra && !p.baseline)
        throw pipeline::ParamError("baseline", "pca_transform, baseline_bytes and baseline_latents need baseline='pca'");
    pipeline::Note log;
    if (!note.is_none())
        log = [&note](const std::string& line) {
            py::gil_scoped_acquire gil;
            note(py::str(line));
        };
    const pipeline::CompareReport rep = run_released([&] {
        return array ? pipeline::compare(*array, file, cp, log) : pipeline::compare(spec, file, cp, log);
    });
    py::dict out = json_loads(rep.json());
    if (p.heatmap) {
        auto image = [&](const std::vector<float>& h) {
            py::array_t<float> a(std::vector<py::ssize_t>{rep.result.height, rep.result.width});
            if (h.size() == size_t(a.size())) std::copy(h.begin(), h.end(), a.mutable_data());
            return a;
        };
        out["heatmap"] = image(rep.result.heatmap);
        if (rep.result.has_baseline) out["heatmap_baseline"] = image(rep.result.heatmap_baseline);
    }
    return std::move(out);
}

// The whole source in memory, as compress takes an array: (data, lights, views), data view x
// light x height x width x 3 float32, the tables (theta, phi) in radians.
py::tuple read_source(py::handle src, uint64_t max_bytes) {
    const std::string spec = path_arg(src, "src");
    std::unique_ptr<io::Source> s = run_released([&] { return io::open_source(spec); });
    const uint32_t W = s->width(), H = s->height(), nL = uint32_t(s->lights().size()), nV = uint32_t(s->views().size());
    const uint64_t bytes = uint64_t(nV) * nL * H * W * 3 * sizeof(float);
    if (bytes > max_bytes)
        throw py::value_error("read_source: " + std::to_string(nV) + " views x " + std::to_string(nL) + " lights x " + std::to_string(H) +
                              " x " + std::to_string(W) + " texels x 3 float32 = " + std::to_string(bytes) + " bytes exceeds max_bytes = " +
                              std::to_string(max_bytes));
    py::array_t<float> data(std::vector<py::ssize_t>{nV, nL, H, W, 3});
    float* dst = data.mutable_data();
    run_released([&] {
        std::vector<float> img(size_t(3) * W * H);
        const size_t n = size_t(W) * H;
        for (uint32_t v = 0; v < nV; ++v)
            for (uint32_t l = 0; l < nL; ++l) {
                s->read_image(l, v, img.data());
                float* o = dst + (size_t(v) * nL + l) * n * 3;
                for (size_t i = 0; i < n; ++i)
                    for (int c = 0; c < 3; ++c) o[3 * i + c] = img[c * n + i];
            }
        return 0;
    });
    auto table = [](const std::vector<Direction>& t) {
        py::array_t<float> a(std::vector<py::ssize_t>{py::ssize_t(t.size()), 2});
        auto w = a.mutable_unchecked<2>();
        for (size_t i = 0; i < t.size(); ++i) {
            w(py::ssize_t(i), 0) = t[i].theta;
            w(py::ssize_t(i), 1) = t[i].phi;
        }
        return a;
    };
    return py::make_tuple(data, table(s->lights()), table(s->views()));
}

}  // namespace
#endif

void register_pipeline(py::module_& m) {
    // ParamError: a bad pipeline parameter, named as its keyword (.param).
    py::object param_error = py::reinterpret_steal<py::object>(PyErr_NewExceptionWithDoc(
        "btfz.ParamError", "A pipeline parameter out of range or in conflict with another; .param names the keyword.",
        PyExc_ValueError, nullptr));
    m.attr("ParamError") = param_error;
#ifdef BTFZ_PYTHON_PIPELINE
    static py::handle param_error_type = param_error.inc_ref();  // kept for the interpreter's life
    py::register_exception_translator([](std::exception_ptr p) {
        try {
            if (p) std::rethrow_exception(p);
        } catch (const pipeline::ParamError& e) {
            // what() names the parameters as keywords ("{tau}" -> "tau"), .param the first.
            py::object err = py::reinterpret_borrow<py::object>(param_error_type)(std::string(e.what()));
            err.attr("param") = e.param();
            PyErr_SetObject(param_error_type.ptr(), err.ptr());
        }
    });
    m.attr("has_pipeline") = true;
    // btfz_pipeline built with MPI: under mpirun, btfz.train splits the points over the ranks as
    // `btfz train` does (README "Many machines (MPI)").
    m.attr("has_mpi") = pipeline::mpi::built();
    m.def("compress", &compress, "src"_a, "out"_a, py::kw_only(), "lights"_a = py::none(), "views"_a = py::none(), "note"_a = py::none(),
          "progress"_a = py::none(),
          "Compresses src into the material file out, as `btfz compress SRC --out OUT` does (the same library, "
          "btfz_pipeline). src: a path (Bonn .btf, image folder, .btfz), a 'synth:PRESET[,size=N][,sampling=S][,seed=S][,scale=X]' "
          "string, or a numpy array view x light x height x width x 3 of linear RGB (the layout of "
          "Material.decode_all) with lights= and views= (n x 2 theta, phi in radians, or n x 3 unit vectors). "
          "Keywords are CompressParams' fields, the command line's flags with '_' for '-': ensemble, "
          "default_ensemble, link_ensemble, dicts, seed, tau (int or (Y, U, V)), budget_latents, budget_bytes, "
          "budget_space, budget_weights, budget_tau_max, epsilon, channels, patch, tile, batch, log, yuv, "
          "normalize, early_stop, stream_encoding ('layered' or 'plain'), value_drop_bits, norm_table, ratio_chroma, "
          "chroma_offset, budget_chroma, budget_border, border_refit (a weight or auto), seam_target, seam_pairs, zstd_level, device, reference. note(str) receives "
          "status lines, progress(dict) progress; Ctrl-C stops at the next progress call. Returns the "
          "`btfz compress --json` report as a dict. Bad parameters raise btfz.ParamError (a ValueError).");
    m.def("read_source", &read_source, "src"_a, py::kw_only(), "max_bytes"_a = uint64_t(1) << 30,
          "Reads a source (compress's path or synth: syntax) into memory: (data, lights, views), data view x light "
          "x height x width x 3 float32 linear RGB, the tables n x 2 (theta, phi) in radians: what compress takes "
          "as an array source. Refused (ValueError naming the size) over max_bytes (default 1 GiB).");
    m.def("compare", &compare, "src"_a, "file"_a, py::kw_only(), "lights"_a = py::none(), "views"_a = py::none(),
          "note"_a = py::none(),
          "Measures file (a .btfz) against src (a path, a synth: string, or a numpy array in decode_all's layout "
          "with lights= and views=), as `btfz compare SRC FILE --json` does "
          "(btfz_pipeline): psnr_rgb, psnr_log, mre, snr, seam_score, colour_error, bytes (engine/compare.hpp "
          "defines each). Keywords: pairs ('all' or N), seed, baseline ('pca'), pca_transform, baseline_bytes, "
          "baseline_latents, memory_limit (MiB), cache_mb, threads, heatmap (True: the per-texel mean error as "
          "height x width arrays 'heatmap' and 'heatmap_baseline'). Returns the --json report as a dict.");
    m.def("train", &train, "inputs"_a, "out"_a, py::kw_only(), "lights"_a = py::none(), "views"_a = py::none(),
          "note"_a = py::none(), "progress"_a = py::none(),
          "Trains an ensemble .btfz from the patches of inputs (one source or a list; compress's path or synth: "
          "syntax, or numpy arrays in decode_all's layout sharing lights= and views=), as `btfz train --input ... --out OUT` does (btfz_pipeline). tau= is required (one value, or "
          "one per channel). Keywords are TrainParams' fields: dicts, tau, epsilon, channels, seed, max_points, "
          "patch, batch, max_iterations, max_rounds, dict_tol, binary_tol, error_scale ('per_element' or "
          "'total'), beta_start, beta_scale, perturb, joint_rank (0: separable; R: joint angular dictionaries "
          "of rank R, spec 6.9; an int for every channel or a list, one per channel, e.g. [128, 0, 0]), log, yuv, normalize, cache_mb, checkpoint, resume, device. "
          "progress(dict) is called after every batch (its 'channel' names the channel). Ctrl-C stops after the "
          "current iteration and raises KeyboardInterrupt naming the checkpoint that resumes it. Returns "
          "{file, finished, points, device, channels: [{name, rounds, beta, seconds}]}.");
#else
    m.attr("has_pipeline") = false;
    m.attr("has_mpi") = false;
    // Built without btfz_pipeline (no Vulkan engine): the names exist and say why they cannot run.
    for (const char* name : {"compress", "train", "compare", "read_source"})
        m.def(name, [name](py::args, py::kwargs) {
            raise_error(std::string("btfz.") + name + ": this module was built without the btfz_pipeline library (BTFZ_VULKAN off)",
                        py::none(), BTFZ_ERROR_UNSUPPORTED, "", py::none());
        });
#endif
}

}  // namespace btfz::python
