// The `btfz` Python module (pybind11): open .btfz materials and evaluate them through the C API of
// btfz/btfz.h (the values are the C API's, bit for bit), read what `btfz info --json` and
// `btfz validate` report, and (when built with the pipeline library) compress, train and compare
// as the command line does (pipeline.cpp).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <cstdint>
#include <memory>
#include <mutex>
#include <shared_mutex>
#include <string>
#include <vector>

#include "btfz/btfz.h"
#include "btfz/format.hpp"
#include "btfz/info.hpp"
#include "btfz/validate.hpp"
#include "module.hpp"

namespace py = pybind11;
using namespace pybind11::literals;

namespace btfz::python {

namespace {
py::handle g_error_type;  // btfz.Error, created in the module init (kept for the interpreter's life)

std::string code_text(int code) { return std::string(btfz_result_name(code)) + " (" + std::to_string(code) + ")"; }
}  // namespace

[[noreturn]] void raise_error(const std::string& message, py::object issue, int code, const std::string& chunk, py::object offset) {
    // The instance is built here, so its attributes are there before anyone catches it.
    py::object e = py::reinterpret_borrow<py::object>(g_error_type)(message);
    e.attr("issue") = issue;
    e.attr("code") = code;
    e.attr("code_name") = std::string(btfz_result_name(code));
    e.attr("chunk") = chunk.empty() ? py::object(py::none()) : py::object(py::str(chunk));
    e.attr("offset") = offset;
    e.attr("message") = message;
    PyErr_SetObject(g_error_type.ptr(), e.ptr());
    throw py::error_already_set();
}

namespace {

// A failed btfz_open_file: the C API gives a code and a message; the issue id (spec section 10)
// comes from the C++ reader, which the C API runs, read again to recover it.
[[noreturn]] void raise_open_error(const std::string& path, int code, const std::string& c_message) {
    py::object issue = py::none(), offset = py::none();
    std::string chunk, what = c_message;
    try {
        (void)btfz::read_material(path);
    } catch (const btfz::FormatError& e) {
        issue = py::int_(e.issue_id);
        offset = py::int_(e.offset);
        chunk = e.chunk;
        what = e.what();
    } catch (const std::exception&) {
    }
    // The reader stops at the first defect it meets, and a material whose external ensemble does not
    // fit reads as "not found" (7007) because the folder holds no matching ensemble. The validator
    // names what is wrong (7008, another shape): when it does not list the reader's id among its
    // errors, its first error is reported, as `btfz validate` would.
    try {
        const btfz::ValidationResult v = btfz::validate_file(path);
        const btfz::Message* first = nullptr;
        bool listed = false;
        for (const auto& m : v.messages) {
            if (m.severity == btfz::Severity::Warning) continue;
            if (!first) first = &m;
            if (!issue.is_none() && m.id == issue.cast<int>()) listed = true;
        }
        if (first && !listed) {
            what = (first->chunk.empty() ? std::string() : first->chunk + ": ") + first->message + " [issue " + std::to_string(first->id) +
                   "] (the reader: " + what + ")";
            issue = py::int_(first->id);
            chunk = first->chunk;
            offset = first->offset < 0 ? py::object(py::none()) : py::object(py::int_(first->offset));
        }
    } catch (const std::exception&) {
    }
    // The reader's messages end in "[issue N]" already (reader.cpp what_of); the C API code follows.
    std::string msg = path + ": " + what;
    if (!issue.is_none() && what.find("issue " + std::to_string(issue.cast<int>())) == std::string::npos)
        msg += " [issue " + std::to_string(issue.cast<int>()) + "]";
    msg += " [" + code_text(code) + "]";
    raise_error(msg, issue, code, chunk, offset);
}

[[noreturn]] void raise_call_error(const char* what, int code) {
    // A reader failure inside the call (a tile's chunks) names its issue id as "[issue N]" (reader.cpp).
    const std::string msg = btfz_error_message();
    py::object issue = py::none();
    const size_t at = msg.rfind("[issue ");
    if (at != std::string::npos) {
        try {
            issue = py::int_(std::stoi(msg.substr(at + 7)));
        } catch (const std::exception&) {
        }
    }
    raise_error(std::string(what) + ": " + msg + " [" + code_text(code) + "]", issue, code, "", py::none());
}

py::object json_loads(const std::string& text) { return py::module_::import("json").attr("loads")(text); }

// str or os.PathLike (pathlib.Path) -> the path as a string.
std::string fspath(py::handle h) {
    if (!py::isinstance<py::str>(h) && !py::hasattr(h, "__fspath__"))
        throw py::type_error("expected a path (str or os.PathLike), got " + py::str(py::type::handle_of(h).attr("__name__")).cast<std::string>());
    py::object p = py::module_::import("os").attr("fspath")(h);
    if (!py::isinstance<py::str>(p)) throw py::type_error("expected a str path, got bytes");
    return p.cast<std::string>();
}

// Whole-number array arguments: ints (or arrays of ints) only, so that 1.7 is not silently texel 1.
py::array_t<int64_t> index_array(py::handle a, const char* name) {
    py::module_ np = py::module_::import("numpy");
    py::object arr = np.attr("asarray")(a);
    const std::string kind = py::str(arr.attr("dtype").attr("kind"));
    if (kind != "i" && kind != "u")
        throw py::type_error(std::string(name) + " must be integers (an int or an integer array), got dtype " +
                             std::string(py::str(arr.attr("dtype"))));
    return np.attr("asarray")(arr, "dtype"_a = "int64", "order"_a = "C").cast<py::array_t<int64_t>>();
}

struct FileCloser {
    void operator()(btfz_file* f) const { btfz_close(f); }
};

class Material {
public:
    Material(const std::string& path, bool streaming) : path_(path), streaming_(streaming) {
        btfz_file* f = nullptr;
        int rc;
        std::string msg;
        {
            py::gil_scoped_release nogil;
            rc = streaming ? btfz_open_file_streaming(path.c_str(), nullptr, &f) : btfz_open_file(path.c_str(), nullptr, &f);
            if (rc != BTFZ_OK) msg = btfz_error_message();
        }
        if (rc != BTFZ_OK) raise_open_error(path, rc, msg);
        file_ = std::shared_ptr<btfz_file>(f, FileCloser{});
        btfz_get_info(f, &info_);
        try {
            info_dict_ = json_loads(btfz::info_json(path));
        } catch (const std::exception& e) {
            // The file was read a moment ago; a failure now means it changed underneath.
            raise_error(path + ": info: " + e.what(), py::none(), BTFZ_ERROR_IO, "", py::none());
        }
    }

    // The handle, shared with the call in flight: close() from another thread while a call runs
    // without the GIL frees it only when that call is done.
    std::shared_ptr<const btfz_file> handle() const {
        if (!file_) throw py::value_error("the material is closed");
        return file_;
    }
    const btfz_file* file() const { return handle().get(); }
    void close() { file_.reset(); }

    py::object info() const { return info_dict_; }
    uint32_t width() const { return info_.width; }
    uint32_t height() const { return info_.height; }
    uint32_t light_count() const { return info_.light_count; }
    uint32_t view_count() const { return info_.view_count; }
    // The dictionary kind per channel (spec 6.9): 0 separable, r > 0 joint angular with r atoms.
    std::vector<uint32_t> joint_rank() const {
        std::vector<uint32_t> out;
        for (uint32_t c = 0; c < info_.channel_count; ++c) {
            uint32_t r = 0;
            btfz_get_joint_rank(file(), c, &r);
            out.push_back(r);
        }
        return out;
    }
    std::string dictionary_kind() const {
        const std::vector<uint32_t> r = joint_rank();
        bool same = true, any = false;
        for (uint32_t x : r) same &= x == r[0], any |= x != 0;
        return !same ? "mixed" : any ? "joint" : "separable";
    }
    const std::string& path() const { return path_; }

    py::list channels() const {
        py::list out;
        for (uint32_t c = 0; c < info_.channel_count; ++c) {
            btfz_channel_info ci{};
            btfz_get_channel(file(), c, &ci);
            out.append(py::dict("name"_a = std::string(1, ci.name), "tau"_a = ci.tau, "epsilon"_a = ci.epsilon,
                                "coefficients"_a = ci.coefficient_count));
        }
        return out;
    }

    // (light, view): unit vectors (n x 3, float32, as the evaluator forms them from the stored angles,
    // interp.hpp) or, with spherical=True, the stored (theta, phi) in radians (n x 2).
    py::tuple directions(bool spherical) const {
        auto table = [&](int t, uint32_t n) {
            py::array_t<float> a(std::vector<py::ssize_t>{py::ssize_t(n), spherical ? 2 : 3});
            auto w = a.mutable_unchecked<2>();
            for (uint32_t i = 0; i < n; ++i) {
                float th = 0, ph = 0;
                btfz_get_direction(file(), t, i, &th, &ph);
                if (spherical) {
                    w(i, 0) = th;
                    w(i, 1) = ph;
                } else {
                    w(i, 0) = std::sin(th) * std::cos(ph);
                    w(i, 1) = std::sin(th) * std::sin(ph);
                    w(i, 2) = std::cos(th);
                }
            }
            return a;
        };
        return py::make_tuple(table(0, info_.light_count), table(1, info_.view_count));
    }

    // Linear RGB at sampled directions, numpy-broadcast over the four index arguments.
    // The broadcast (x, y, l, v) queries, each index checked; `shape` receives the broadcast shape.
    std::vector<btfz_sample_query> sample_queries(py::handle x, py::handle y, py::handle l, py::handle v, std::vector<py::ssize_t>& shape) const {
        py::module_ np = py::module_::import("numpy");
        py::tuple b = np.attr("broadcast_arrays")(index_array(x, "x"), index_array(y, "y"), index_array(l, "l"), index_array(v, "v"));
        const char* names[4] = {"x", "y", "l", "v"};
        const int64_t limit[4] = {info_.width, info_.height, info_.light_count, info_.view_count};
        std::vector<py::array_t<int64_t>> a;
        for (int k = 0; k < 4; ++k) a.push_back(np.attr("asarray")(b[k], "order"_a = "C").cast<py::array_t<int64_t>>());
        const size_t n = size_t(a[0].size());
        std::vector<btfz_sample_query> q(n);
        for (int k = 0; k < 4; ++k) {
            const int64_t* p = a[k].data();
            for (size_t i = 0; i < n; ++i) {
                if (p[i] < 0 || p[i] >= limit[k])
                    throw py::index_error(std::string(names[k]) + " = " + std::to_string(p[i]) + " out of range [0, " +
                                          std::to_string(limit[k]) + ") at flat position " + std::to_string(i));
                uint32_t* dst = k == 0 ? &q[i].x : k == 1 ? &q[i].y : k == 2 ? &q[i].light : &q[i].view;
                *dst = uint32_t(p[i]);
            }
        }
        shape.assign(a[0].shape(), a[0].shape() + a[0].ndim());
        return q;
    }

    // Linear RGB at sampled directions, numpy-broadcast over the four index arguments.
    py::array_t<float> eval(py::handle x, py::handle y, py::handle l, py::handle v, uint32_t threads) const {
        const auto keep = handle();
        const btfz_file* f = keep.get();
        std::vector<py::ssize_t> shape;
        const std::vector<btfz_sample_query> q = sample_queries(x, y, l, v, shape);
        shape.push_back(3);
        py::array_t<float> out(shape);
        float* rgb = out.mutable_data();
        int rc;
        {
            py::gil_scoped_release nogil;
            std::shared_lock<std::shared_mutex> lock(mu_);  // not beside load_tile / drop_tile
            rc = btfz_eval_sampled_batch(f, q.data(), q.size(), rgb, threads);
        }
        if (rc != BTFZ_OK) raise_call_error("eval", rc);
        return out;
    }

    // One channel's normalised-space value (spec 8.1, before the pre-processing is undone).
    py::array_t<float> eval_channel(int64_t c, py::handle x, py::handle y, py::handle l, py::handle v) const {
        const auto keep = handle();
        const btfz_file* f = keep.get();
        if (c < 0 || c >= int64_t(info_.channel_count))
            throw py::index_error("channel = " + std::to_string(c) + " out of range [0, " + std::to_string(info_.channel_count) + ")");
        std::vector<py::ssize_t> shape;
        const std::vector<btfz_sample_query> q = sample_queries(x, y, l, v, shape);
        py::array_t<float> out(shape);
        float* dst = out.mutable_data();
        int rc = BTFZ_OK;
        {
            py::gil_scoped_release nogil;
            std::shared_lock<std::shared_mutex> lock(mu_);  // not beside load_tile / drop_tile
            for (size_t i = 0; i < q.size() && rc == BTFZ_OK; ++i)
                rc = btfz_eval_channel(f, uint32_t(c), q[i].x, q[i].y, q[i].light, q[i].view, dst + i);
        }
        if (rc != BTFZ_OK) raise_call_error("eval_channel", rc);
        return out;
    }

    // Linear RGB at arbitrary directions (spec 8.3), angles in radians as btfz_eval_direction takes them.
    py::array_t<float> eval_angles(py::handle x, py::handle y, py::handle lt, py::handle lp, py::handle vt, py::handle vp,
                                   uint32_t threads) const {
        const auto keep = handle();
        const btfz_file* f = keep.get();
        py::module_ np = py::module_::import("numpy");
        py::tuple b = np.attr("broadcast_arrays")(index_array(x, "x"), index_array(y, "y"), np.attr("asarray")(lt, "dtype"_a = "float32"),
                                                  np.attr("asarray")(lp, "dtype"_a = "float32"), np.attr("asarray")(vt, "dtype"_a = "float32"),
                                                  np.attr("asarray")(vp, "dtype"_a = "float32"));
        auto xi = np.attr("asarray")(b[0], "order"_a = "C").cast<py::array_t<int64_t>>();
        auto yi = np.attr("asarray")(b[1], "order"_a = "C").cast<py::array_t<int64_t>>();
        std::vector<py::array_t<float>> ang;
        for (int k = 2; k < 6; ++k) ang.push_back(np.attr("asarray")(b[k], "order"_a = "C").cast<py::array_t<float>>());
        std::vector<py::ssize_t> shape(xi.shape(), xi.shape() + xi.ndim());
        return eval_directions(f, xi, yi, ang[0].data(), ang[1].data(), ang[2].data(), ang[3].data(), shape, threads);
    }

    // Linear RGB at direction vectors wi (towards the light) and wo (towards the viewer), shape (..., 3)
    // in the material's local frame (z the normal); broadcast with x and y over the leading dimensions.
    py::array_t<float> eval_dirs(py::handle x, py::handle y, py::handle wi, py::handle wo, uint32_t threads) const {
        const auto keep = handle();
        const btfz_file* f = keep.get();
        py::module_ np = py::module_::import("numpy");
        py::object wia = np.attr("asarray")(wi, "dtype"_a = "float64"), woa = np.attr("asarray")(wo, "dtype"_a = "float64");
        for (auto [name, arr] : {std::pair<const char*, py::object>{"wi", wia}, {"wo", woa}}) {
            const py::tuple s = arr.attr("shape");
            if (s.size() < 1 || s[s.size() - 1].cast<py::ssize_t>() != 3) {
                const std::string got = py::repr(s);
                throw py::value_error(std::string(name) + " must have shape (..., 3), got " + got);
            }
        }
        // Broadcast everything over the leading dimensions; the vectors keep their last axis.
        py::object xe = np.attr("asarray")(index_array(x, "x"))[py::make_tuple(py::ellipsis(), py::none())];
        py::object ye = np.attr("asarray")(index_array(y, "y"))[py::make_tuple(py::ellipsis(), py::none())];
        py::tuple b = np.attr("broadcast_arrays")(xe, ye, wia, woa);
        auto xi = np.attr("asarray")(b[0][py::make_tuple(py::ellipsis(), 0)], "order"_a = "C").cast<py::array_t<int64_t>>();
        auto yi = np.attr("asarray")(b[1][py::make_tuple(py::ellipsis(), 0)], "order"_a = "C").cast<py::array_t<int64_t>>();
        auto w1 = np.attr("asarray")(b[2], "order"_a = "C").cast<py::array_t<double>>();
        auto w2 = np.attr("asarray")(b[3], "order"_a = "C").cast<py::array_t<double>>();
        const size_t n = size_t(xi.size());
        std::vector<float> ang[4];
        for (auto& a : ang) a.resize(n);
        const double* d[2] = {w1.data(), w2.data()};
        for (int k = 0; k < 2; ++k)
            for (size_t i = 0; i < n; ++i) {
                const double* w = d[k] + 3 * i;
                const double r = std::hypot(w[0], w[1]);
                if (!std::isfinite(w[0]) || !std::isfinite(w[1]) || !std::isfinite(w[2]) || (r == 0 && w[2] == 0))
                    throw py::value_error(std::string(k ? "wo" : "wi") + " at flat position " + std::to_string(i) +
                                          " is not a finite non-zero vector");
                // theta from +z, phi = atan2(y, x): the table's convention (btfz.h).
                ang[2 * k][i] = float(std::atan2(r, w[2]));
                ang[2 * k + 1][i] = float(std::atan2(w[1], w[0]));
            }
        std::vector<py::ssize_t> shape(xi.shape(), xi.shape() + xi.ndim());
        return eval_directions(f, xi, yi, ang[0].data(), ang[1].data(), ang[2].data(), ang[3].data(), shape, threads);
    }

    // One (light, view) image, height x width x 3.
    py::array_t<float> image(int64_t l, int64_t v, uint32_t threads) const {
        const auto keep = handle();
        const btfz_file* f = keep.get();
        if (l < 0 || l >= info_.light_count) throw py::index_error("l = " + std::to_string(l) + " out of range [0, " + std::to_string(info_.light_count) + ")");
        if (v < 0 || v >= info_.view_count) throw py::index_error("v = " + std::to_string(v) + " out of range [0, " + std::to_string(info_.view_count) + ")");
        py::array_t<float> out(std::vector<py::ssize_t>{py::ssize_t(info_.height), py::ssize_t(info_.width), 3});
        float* dst = out.mutable_data();
        std::vector<btfz_sample_query> q;
        int rc;
        {
            py::gil_scoped_release nogil;
            std::shared_lock<std::shared_mutex> lock(mu_);  // not beside load_tile / drop_tile
            rc = image_into(f, uint32_t(l), uint32_t(v), q, dst, threads);
        }
        if (rc != BTFZ_OK) raise_call_error("image", rc);
        return out;
    }

    // Every sampled pair: view_count x light_count x height x width x 3, refused over max_bytes.
    py::array_t<float> decode_all(uint64_t max_bytes, uint32_t threads) const {
        const auto keep = handle();
        const btfz_file* f = keep.get();
        const uint64_t image_floats = uint64_t(info_.width) * info_.height * 3;
        const uint64_t bytes = uint64_t(info_.view_count) * info_.light_count * image_floats * sizeof(float);
        if (bytes > max_bytes)
            throw py::value_error("decode_all: " + std::to_string(info_.view_count) + " views x " + std::to_string(info_.light_count) +
                                  " lights x " + std::to_string(info_.height) + " x " + std::to_string(info_.width) +
                                  " texels x 3 float32 = " + std::to_string(bytes) + " bytes (" + mib(bytes) +
                                  ") exceeds max_bytes = " + std::to_string(max_bytes) + " (" + mib(max_bytes) +
                                  "); pass a larger max_bytes, or use image(l, v) pair by pair");
        py::array_t<float> out(std::vector<py::ssize_t>{py::ssize_t(info_.view_count), py::ssize_t(info_.light_count),
                                                        py::ssize_t(info_.height), py::ssize_t(info_.width), 3});
        float* dst = out.mutable_data();
        int rc = BTFZ_OK;
        {
            py::gil_scoped_release nogil;
            std::shared_lock<std::shared_mutex> lock(mu_);  // not beside load_tile / drop_tile
            std::vector<btfz_sample_query> q;
            for (uint32_t v = 0; v < info_.view_count && rc == BTFZ_OK; ++v) {
                for (uint32_t l = 0; l < info_.light_count && rc == BTFZ_OK; ++l)
                    rc = image_into(f, l, v, q, dst + (uint64_t(v) * info_.light_count + l) * image_floats, threads);
                // Ctrl-C between views.
                py::gil_scoped_acquire gil;
                if (PyErr_CheckSignals() != 0) throw py::error_already_set();
            }
        }
        if (rc != BTFZ_OK) raise_call_error("decode_all", rc);
        return out;
    }

    // Streaming handles (open(..., streaming=True)): tiles of tile_patches patches, loaded on demand.
    uint32_t tile_count() const { return info_.tiles_x * info_.tiles_y; }
    uint32_t tile_of(int64_t x, int64_t y) const {
        if (x < 0 || x >= info_.width || y < 0 || y >= info_.height)
            throw py::index_error("texel (" + std::to_string(x) + ", " + std::to_string(y) + ") outside " + std::to_string(info_.width) + " x " +
                                  std::to_string(info_.height));
        uint32_t t = 0;
        const auto keep = handle();
        py::gil_scoped_release nogil;
        std::shared_lock<std::shared_mutex> lock(mu_);
        btfz_tile_of_texel(keep.get(), uint32_t(x), uint32_t(y), &t);
        return t;
    }
    void check_tile(int64_t t) const {
        if (t < 0 || t >= int64_t(tile_count()))
            throw py::index_error("tile " + std::to_string(t) + " out of range [0, " + std::to_string(tile_count()) + ")");
    }
    void load_tile(int64_t t, py::object max_coefficients) {
        check_tile(t);
        uint32_t prefix = BTFZ_ALL_COEFFICIENTS;
        if (!max_coefficients.is_none()) {
            const long long n = max_coefficients.cast<long long>();
            if (n < 0 || n >= 0xFFFFFFFFll) throw py::value_error("max_coefficients must be >= 0 (None: all)");
            prefix = uint32_t(n);
        }
        if (!streaming_) throw py::value_error("load_tile needs a streaming handle: btfz.open(path, streaming=True)");
        const std::shared_ptr<btfz_file> keep = file_;
        if (!keep) throw py::value_error("the material is closed");
        int rc;
        {
            // btfz.h: load and drop must not run beside any other call on the handle.
            py::gil_scoped_release nogil;
            std::unique_lock<std::shared_mutex> lock(mu_);
            rc = btfz_load_tile(keep.get(), uint32_t(t), prefix);
        }
        if (rc != BTFZ_OK) raise_call_error("load_tile", rc);
    }
    void drop_tile(int64_t t) {
        check_tile(t);
        if (!streaming_) throw py::value_error("drop_tile needs a streaming handle: btfz.open(path, streaming=True)");
        const std::shared_ptr<btfz_file> keep = file_;
        if (!keep) throw py::value_error("the material is closed");
        int rc;
        {
            py::gil_scoped_release nogil;
            std::unique_lock<std::shared_mutex> lock(mu_);
            rc = btfz_drop_tile(keep.get(), uint32_t(t));
        }
        if (rc != BTFZ_OK) raise_call_error("drop_tile", rc);
    }
    py::object residency(int64_t t) const {
        check_tile(t);
        int resident = 0;
        uint32_t prefix = 0;
        {
            const auto keep = handle();
            // The lock is only ever waited for without the GIL, so a holder may take the GIL (decode_all).
            py::gil_scoped_release nogil;
            std::shared_lock<std::shared_mutex> lock(mu_);
            btfz_get_residency(keep.get(), uint32_t(t), &resident, &prefix);
        }
        if (!resident) return py::none();
        return prefix == BTFZ_ALL_COEFFICIENTS ? py::object(py::str("all")) : py::object(py::int_(prefix));
    }
    uint64_t resident_bytes() const {
        uint64_t b = 0;
        const auto keep = handle();
        py::gil_scoped_release nogil;
        std::shared_lock<std::shared_mutex> lock(mu_);
        btfz_resident_bytes(keep.get(), &b);
        return b;
    }
    bool streaming() const { return streaming_; }

    std::string repr() const {
        std::string chans;
        for (uint32_t c = 0; c < info_.channel_count; ++c) {
            btfz_channel_info ci{};
            if (file_) btfz_get_channel(file_.get(), c, &ci);
            chans += ci.name;
        }
        return "<btfz.Material '" + path_ + "': " + std::to_string(info_.width) + " x " + std::to_string(info_.height) + " texels, " +
               std::to_string(info_.light_count) + " lights x " + std::to_string(info_.view_count) + " views, K = " +
               std::to_string(info_.K) + ", channels " + chans + (file_ ? "" : ", closed") + ">";
    }

private:
    static std::string mib(uint64_t b) {
        char s[64];
        std::snprintf(s, sizeof s, "%.1f MiB", double(b) / (1024.0 * 1024.0));
        return s;
    }
    int image_into(const btfz_file* f, uint32_t l, uint32_t v, std::vector<btfz_sample_query>& q, float* dst, uint32_t threads) const {
        q.resize(size_t(info_.width) * info_.height);
        size_t i = 0;
        for (uint32_t y = 0; y < info_.height; ++y)
            for (uint32_t x = 0; x < info_.width; ++x) q[i++] = btfz_sample_query{x, y, l, v};
        return btfz_eval_sampled_batch(f, q.data(), q.size(), dst, threads);
    }
    py::array_t<float> eval_directions(const btfz_file* f, const py::array_t<int64_t>& xi, const py::array_t<int64_t>& yi, const float* lt,
                                       const float* lp, const float* vt, const float* vp, std::vector<py::ssize_t> shape,
                                       uint32_t threads) const {
        const size_t n = size_t(xi.size());
        std::vector<btfz_direction_query> q(n);
        const int64_t* xs = xi.data();
        const int64_t* ys = yi.data();
        for (size_t i = 0; i < n; ++i) {
            if (xs[i] < 0 || xs[i] >= info_.width)
                throw py::index_error("x = " + std::to_string(xs[i]) + " out of range [0, " + std::to_string(info_.width) + ") at flat position " + std::to_string(i));
            if (ys[i] < 0 || ys[i] >= info_.height)
                throw py::index_error("y = " + std::to_string(ys[i]) + " out of range [0, " + std::to_string(info_.height) + ") at flat position " + std::to_string(i));
            if (!std::isfinite(lt[i]) || !std::isfinite(lp[i]) || !std::isfinite(vt[i]) || !std::isfinite(vp[i]))
                throw py::value_error("direction angles at flat position " + std::to_string(i) + " are not finite");
            q[i] = btfz_direction_query{uint32_t(xs[i]), uint32_t(ys[i]), lt[i], lp[i], vt[i], vp[i]};
        }
        shape.push_back(3);
        py::array_t<float> out(shape);
        float* rgb = out.mutable_data();
        int rc;
        {
            py::gil_scoped_release nogil;
            std::shared_lock<std::shared_mutex> lock(mu_);  // not beside load_tile / drop_tile
            rc = btfz_eval_direction_batch(f, q.data(), n, rgb, threads);
        }
        if (rc != BTFZ_OK) raise_call_error("eval", rc);
        return out;
    }

    std::string path_;
    bool streaming_ = false;
    std::shared_ptr<btfz_file> file_;
    mutable std::shared_mutex mu_;  // evaluations shared, load_tile / drop_tile exclusive (btfz.h)
    btfz_info info_{};
    py::object info_dict_;
};

py::list validate(const std::string& path) {
    btfz::ValidationResult r;
    try {
        py::gil_scoped_release nogil;
        r = btfz::validate_file(path);
    } catch (const btfz::IoError& e) {
        raise_error(path + ": " + e.what() + " [" + code_text(BTFZ_ERROR_IO) + "]", py::none(), BTFZ_ERROR_IO, "", py::none());
    }
    py::list out;
    for (const auto& m : r.messages)
        out.append(py::dict("id"_a = m.id, "severity"_a = std::string(btfz::severity_name(m.severity)),
                            "chunk"_a = m.chunk.empty() ? py::object(py::none()) : py::object(py::str(m.chunk)),
                            "offset"_a = m.offset < 0 ? py::object(py::none()) : py::object(py::int_(m.offset)), "message"_a = m.message));
    return out;
}

py::object info(const std::string& path) {
    std::string text;
    try {
        py::gil_scoped_release nogil;
        text = btfz::info_json(path);
    } catch (const btfz::FormatError& e) {
        raise_error(path + ": " + e.what(), py::int_(e.issue_id), BTFZ_ERROR_CORRUPT, e.chunk,
                    py::int_(e.offset));
    } catch (const btfz::IoError& e) {
        raise_error(path + ": " + e.what() + " [" + code_text(BTFZ_ERROR_IO) + "]", py::none(), BTFZ_ERROR_IO, "", py::none());
    }
    return json_loads(text);
}

}  // namespace
}  // namespace btfz::python

PYBIND11_MODULE(btfz, m) {
    using namespace btfz::python;
    using namespace pybind11::literals;
    m.doc() =
        "btfz: read and evaluate .btfz BTF materials (spec/btfz-v1.md) through the C API of btfz.h; "
        "compress, train and compare as the btfz command line does.";
    m.attr("__version__") = std::string(btfz_version());
    m.attr("c_api_version") = btfz_c_api_version();

    py::object error = py::reinterpret_steal<py::object>(PyErr_NewExceptionWithDoc(
        "btfz.Error",
        "A .btfz file that cannot be read (or a btfz operation that failed). Attributes: issue (the "
        "validation id of spec section 10, e.g. 2005; None for I/O failures), code and code_name (the C "
        "API's return code), chunk and offset (where, when known), message.",
        PyExc_RuntimeError, nullptr));
    m.attr("Error") = error;
    g_error_type = error.release();  // one reference kept for the interpreter's life

    py::class_<Material>(m, "Material",
                         "An opened .btfz material (btfz.open). Every evaluation goes through the C API's batch calls; "
                         "results are float32 linear RGB.")
        .def_property_readonly("info", &Material::info, "What `btfz info --json` reports, as a dict.")
        .def_property_readonly("path", &Material::path)
        .def_property_readonly("width", &Material::width)
        .def_property_readonly("height", &Material::height)
        .def_property_readonly("light_count", &Material::light_count)
        .def_property_readonly("view_count", &Material::view_count)
        .def_property_readonly("joint_rank", &Material::joint_rank,
                               "one int per channel: 0 for separable dictionaries; r > 0 for the joint angular kind "
                               "(spec 6.9): one (light_count view_count) x r basis over the light-view pairs instead "
                               "of U3, U4 (channels may differ, e.g. [128, 0, 0])")
        .def_property_readonly("dictionary_kind", &Material::dictionary_kind,
                               "'separable' or 'joint' (every channel), 'mixed' (channels of different kinds or ranks; spec 6.9)")
        .def_property_readonly("channels", &Material::channels, "[{name, tau, epsilon, coefficients}] per channel")
        .def("directions", &Material::directions, "spherical"_a = false,
             "(light, view) direction tables: unit vectors (n x 3, float32), or with spherical=True the stored "
             "(theta, phi) in radians (n x 2; theta from +z, phi = atan2(y, x)).")
        .def("eval", &Material::eval, "x"_a, "y"_a, "l"_a, "v"_a, py::kw_only(), "threads"_a = 0,
             "Linear RGB at texel (x, y), sampled light l and view v (spec 8.1, 8.2): integer scalars or arrays, "
             "broadcast together; returns shape broadcast + (3,), float32, equal to btfz_eval_sampled.")
        .def("eval_channel", &Material::eval_channel, "channel"_a, "x"_a, "y"_a, "l"_a, "v"_a,
             "Channel `channel`'s (index into .channels) normalised-space value at sampled directions (spec 8.1, "
             "before denormalisation and the colour transform), broadcast as eval; equal to btfz_eval_channel.")
        .def("eval_dirs", &Material::eval_dirs, "x"_a, "y"_a, "wi"_a, "wo"_a, py::kw_only(), "threads"_a = 0,
             "Linear RGB at direction vectors wi (towards the light) and wo (towards the viewer), arrays of shape "
             "(..., 3) in the local frame (z = normal, need not be unit length), by nearest-two angular "
             "interpolation (spec 8.3). x, y broadcast with the leading dimensions. Equal to btfz_eval_direction "
             "at theta = atan2(hypot(w_x, w_y), w_z), phi = atan2(w_y, w_x) (computed in double, passed as float).")
        .def("eval_angles", &Material::eval_angles, "x"_a, "y"_a, "light_theta"_a, "light_phi"_a, "view_theta"_a, "view_phi"_a,
             py::kw_only(), "threads"_a = 0, "As eval_dirs with the angles (radians, float32) btfz_eval_direction takes.")
        .def("image", &Material::image, "l"_a, "v"_a, py::kw_only(), "threads"_a = 0,
             "The image of sampled pair (l, v): height x width x 3 float32.")
        .def("decode_all", &Material::decode_all, py::kw_only(), "max_bytes"_a = uint64_t(1) << 30, "threads"_a = 0,
             "Every sampled pair: view_count x light_count x height x width x 3 float32. Refused (ValueError naming "
             "the size) when that is more than max_bytes (default 1 GiB).")
        .def_property_readonly("streaming", &Material::streaming)
        .def_property_readonly("tile_count", &Material::tile_count)
        .def("tile_of", &Material::tile_of, "x"_a, "y"_a, "The tile holding texel (x, y).")
        .def("load_tile", &Material::load_tile, "tile"_a, "max_coefficients"_a = py::none(),
             "Streaming handles: reads, checks and decodes a tile, keeping at most max_coefficients coefficients "
             "per patch (None: all; the coefficients are stored by decreasing magnitude, so a prefix is the best "
             "approximation with that many terms). btfz_load_tile.")
        .def("drop_tile", &Material::drop_tile, "tile"_a, "Streaming handles: frees a tile; its texels then raise btfz.Error (BTFZ_ERROR_NOT_RESIDENT).")
        .def("residency", &Material::residency, "tile"_a, "None when the tile is not loaded, else its prefix (an int, or 'all').")
        .def_property_readonly("resident_bytes", &Material::resident_bytes,
                               "Coefficient data held, counted as the file stores it (spec 6.7).")
        .def("close", &Material::close, "Frees the decoded material; later calls raise ValueError.")
        .def("__enter__", [](py::object self) { return self; })
        .def("__exit__", [](Material& self, py::args) { self.close(); })
        .def("__repr__", &Material::repr);

    m.def(
        "open", [](py::handle path, bool streaming) { return std::make_unique<Material>(fspath(path), streaming); }, "path"_a,
        py::kw_only(), "streaming"_a = false,
        "Opens and decodes a .btfz material (btfz_open_file; an external ensemble is looked up in the file's "
        "folder). A missing, unreadable or invalid file raises btfz.Error with the issue id. streaming=True "
        "reads the header, index and metadata only (btfz_open_file_streaming): tiles are then loaded with "
        "load_tile, and evaluating a texel of a tile not loaded raises btfz.Error (code_name "
        "BTFZ_ERROR_NOT_RESIDENT).");
    m.def("info", [](py::handle p) { return info(fspath(p)); }, "path"_a, "What `btfz info --json PATH` prints, as a dict (materials and ensemble files).");
    m.def("validate", [](py::handle p) { return validate(fspath(p)); }, "path"_a,
          "Every finding of `btfz validate PATH` as a list of dicts {id, severity, chunk, offset, message}; "
          "empty for a clean file.");

    register_pipeline(m);
}
