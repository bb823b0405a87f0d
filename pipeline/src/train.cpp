// train: Algorithm 1 (dictionary-ensemble training) over patches streamed from any sources, with a
// checkpoint after every iteration, resume, and an ensemble-only .btfz as output.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "btfz/engine/backend.hpp"
#include "btfz/engine/kernels.hpp"
#include "btfz/io/btfz_source.hpp"
#include "btfz/io/preprocess.hpp"
#include "btfz/io/source.hpp"
#include "btfz/json_text.hpp"
#include "btfz/pipeline/distributed.hpp"
#include "btfz/pipeline/pipeline.hpp"
#include "training_set.hpp"

namespace btfz::pipeline {

namespace {

const char kChannelNames[3] = {'Y', 'U', 'V'};

std::string g(double v) {
    std::ostringstream o;
    o << v;
    return o.str();
}

}  // namespace

engine::ErrorScale parse_error_scale(const char* name, const std::string& v) {
    if (v == "total") return engine::ErrorScale::total;
    if (v == "per-element" || v == "per_element") return engine::ErrorScale::per_element;
    throw ParamError(name, std::string("{") + name + "} '" + v + "': expected total or per-element");
}

std::string TrainReport::json() const {
    std::ostringstream o;
    o << "{\n  \"file\": " << json::str(file) << ",\n  \"finished\": " << (finished ? "true" : "false")
      << ",\n  \"checkpoint\": " << json::str(checkpoint) << ",\n  \"points\": " << points
      << ",\n  \"device\": " << json::str(device) << ",\n  \"channels\": [";
    for (size_t i = 0; i < channels.size(); ++i)
        o << (i ? ",\n" : "\n") << "    {\"name\": \"" << channels[i].name << "\", \"rounds\": " << channels[i].rounds
          << ", \"final_beta\": " << json::num(channels[i].beta) << ", \"seconds\": " << json::num(channels[i].seconds) << "}";
    o << "\n  ]\n}\n";
    return o.str();
}

void TrainParams::validate() const {
    if (inputs.empty() && sources.empty()) throw ParamError("inputs", "no {inputs} given (at least one source is needed)");
    for (const auto& src : sources)
        if (!src) throw ParamError("inputs", "{inputs}: a null source");
    check_K("dicts", dicts);
    if (tau.empty()) throw ParamError("tau", "{tau} is required (one value, or one per channel)");
    if (ratio_chroma && !yuv) throw ParamError("ratio_chroma", "{ratio_chroma} needs the YUV transform (leave {yuv} on)");
    for (uint32_t t : tau) check_tau("tau", t);
    if (!(epsilon >= 0) || !std::isfinite(epsilon)) throw ParamError("epsilon", "{epsilon} must be a finite number >= 0");
    if (!channels.empty()) parse_channels("channels", channels);
    for (uint32_t v : patch)
        if (v < 1 || v > kPatchMax)
            throw ParamError("patch", "{patch}: sizes must be 1.." + std::to_string(kPatchMax));
    if (batch < 1) throw ParamError("batch", "{batch} must be >= 1");
    if (max_iterations < 1) throw ParamError("max_iterations", "{max_iterations} must be >= 1");
    if (max_rounds < 1) throw ParamError("max_rounds", "{max_rounds} must be >= 1");
    if (!(dict_tol >= 0) || !std::isfinite(dict_tol)) throw ParamError("dict_tol", "{dict_tol} must be a finite number >= 0");
    if (!(binary_tol >= 0) || !std::isfinite(binary_tol))
        throw ParamError("binary_tol", "{binary_tol} must be a finite number >= 0");
    if (!(beta_start >= 0) || !std::isfinite(beta_start))
        throw ParamError("beta_start", "{beta_start} must be 'auto' (0) or a number > 0");
    if (!(beta_scale > 0) || !std::isfinite(beta_scale)) throw ParamError("beta_scale", "{beta_scale} must be > 0");
    if (!(perturb >= 0) || !(perturb < 1)) throw ParamError("perturb", "{perturb} must be in [0, 1)");
}

std::string TrainParams::canonical_json() const {
    // The same text the command line wrote before the pipeline library: old checkpoints resume.
    std::ostringstream pj;
    pj << "{\"inputs\":[";
    for (size_t i = 0; i < inputs.size(); ++i) pj << (i ? "," : "") << json::str(inputs[i]);
    for (size_t i = 0; i < sources.size(); ++i) pj << (i || !inputs.empty() ? "," : "") << json::str(sources[i]->describe());
    pj << "],\"dicts\":" << dicts << ",\"tau\":[";
    for (size_t i = 0; i < tau.size(); ++i) pj << (i ? "," : "") << tau[i];
    pj << "],\"epsilon\":" << float(epsilon) << ",\"channels\":\"" << channels << "\",\"seed\":" << seed
       << ",\"max_points\":" << max_points << ",\"patch\":[" << patch[0] << "," << patch[1] << "],\"batch\":" << batch
       << ",\"max_iterations\":" << max_iterations << ",\"max_rounds\":" << max_rounds << ",\"dict_tol\":" << dict_tol
       << ",\"binary_tol\":" << binary_tol << ",\"error_scale\":\"" << engine::error_scale_name(error_scale)
       << "\",\"beta_start\":" << beta_start << ",\"beta_scale\":" << beta_scale << ",\"perturb\":" << perturb
       << ",\"log\":" << log << ",\"yuv\":" << yuv << ",\"normalize\":" << normalize;
    if (ratio_chroma) pj << ",\"ratio_chroma\":1";  // absent when off: older checkpoints resume
    // Absent when every channel is separable (older checkpoints resume), one number when all
    // channels have the same rank (as before the per-channel kind), else one per channel.
    bool same = true, any = false;
    for (uint32_t r : joint_rank) same &= r == joint_rank[0], any |= r != 0;
    if (any && same) pj << ",\"joint_rank\":" << joint_rank[0];
    if (!same) {
        pj << ",\"joint_rank\":[";
        for (size_t i = 0; i < joint_rank.size(); ++i) pj << (i ? "," : "") << joint_rank[i];
        pj << "]";
    }
    pj << "}";
    return pj.str();
}

TrainReport train(const TrainParams& prm, const std::string& out, const TrainHooks& hooks) {
    prm.validate();
    // Under MPI (pipeline/distributed.hpp) every rank runs this function; rank 0 alone reads the
    // source statistics, writes and speaks. The result does not depend on the number of ranks.
    const mpi::World world = mpi::world();
    const auto dist = mpi::make_train_distribution();
    const bool writer = world.rank == 0;
    const auto note = [&](const std::string& s) {
        if (hooks.note && writer) hooks.note(s);
    };
    const uint32_t m1 = prm.patch[0], m2 = prm.patch[1];
    io::PreprocessOptions po;
    po.log = prm.log;
    po.yuv = prm.yuv;
    po.normalize = prm.normalize;
    po.ratio_chroma = prm.ratio_chroma;

    // Sources: all must share the light and view samples (one data point shape).
    std::vector<TrainingInput> in;
    Shape shape;
    std::vector<std::string> input_names = prm.inputs;  // for messages: the spec, or the source's description
    for (const auto& src : prm.sources) input_names.push_back(src->describe());
    for (size_t i = 0; i < input_names.size(); ++i) {
        TrainingInput x;
        if (i >= prm.inputs.size()) {
            x.src = prm.sources[i - prm.inputs.size()];
        } else {
            try {
                x.src = io::open_source(prm.inputs[i]);
            } catch (const std::exception& e) {
                throw IoError("input " + prm.inputs[i] + ": " + e.what());
            }
        }
        if (!x.src->has_rgb()) {
            x.coded = dynamic_cast<const io::BtfzSource*>(x.src.get());
            if (!x.coded) throw InputError("input " + input_names[i] + ": has no RGB values to train on");
            const auto& cm = x.coded->material();
            if (cm.m1 != m1 || cm.m2 != m2)
                throw InputError("input " + input_names[i] + ": holds coefficients of " + std::to_string(cm.m1) + "x" +
                                 std::to_string(cm.m2) + " patches (no RGB to cut " + std::to_string(m1) + "x" +
                                 std::to_string(m2) + " patches from); use patch " + std::to_string(cm.m1) + "x" +
                                 std::to_string(cm.m2));
        }
        const Shape s{m1, m2, uint32_t(x.src->lights().size()), uint32_t(x.src->views().size())};
        if (i == 0) shape = s;
        if (s != shape)
            throw InputError("input " + input_names[i] + ": " + std::to_string(s.nL) + " lights x " +
                             std::to_string(s.nV) + " views, but " + input_names[0] + " has " + std::to_string(shape.nL) +
                             " x " + std::to_string(shape.nV));
        in.push_back(std::move(x));
    }
    // Channels: default Y, U, V; with coefficient-only inputs, the channels all of those hold.
    std::string names = prm.channels;
    if (names.empty())
        for (char n : kChannelNames) {
            bool all = true;
            for (const auto& x : in)
                if (x.coded && !find_channel(*x.coded, n)) all = false;
            if (all) names += n;
        }
    names = parse_channels("channels", names);
    for (char c : names)
        for (size_t i = 0; i < in.size(); ++i)
            if (in[i].coded && !find_channel(*in[i].coded, c))
                throw InputError("input " + input_names[i] + ": has no RGB and stores channel(s) " +
                                 in[i].coded->channel_list() + " only; channel " + std::string(1, c) +
                                 " cannot be trained from it");
    std::vector<uint32_t> taus = prm.tau;
    if (taus.size() == 1) taus.assign(names.size(), taus[0]);
    if (taus.size() != names.size())
        throw ParamError("tau", "{tau}: give one value or one per channel (" + std::to_string(names.size()) + ")");
    // The dictionary kind per channel (spec 6.9), given like tau: one value or one per channel.
    std::vector<uint32_t> ranks = prm.joint_rank;
    if (ranks.empty()) ranks.assign(names.size(), 0);
    if (ranks.size() == 1) ranks.assign(names.size(), ranks[0]);
    if (ranks.size() != names.size())
        throw ParamError("joint_rank", "{joint_rank}: give one value or one per channel (" + std::to_string(names.size()) +
                                           ", channels " + names + "), " + std::to_string(prm.joint_rank.size()) + " given");
    const uint64_t pairs = uint64_t(shape.nL) * shape.nV;
    for (size_t k = 0; k < names.size(); ++k) {
        if (ranks[k] > pairs)
            throw ParamError("joint_rank", "{joint_rank} " + std::to_string(ranks[k]) + " for channel " + std::string(1, names[k]) +
                                               " must be in 0.." + std::to_string(pairs) + " (0 separable; nL*nV = " +
                                               std::to_string(shape.nL) + "*" + std::to_string(shape.nV) +
                                               " light-view pairs of the inputs)");
        const uint64_t core = ranks[k] ? uint64_t(m1) * m2 * ranks[k] : shape.size();
        if (taus[k] > core)
            throw ParamError("tau", "{tau} " + std::to_string(taus[k]) + " for channel " + std::string(1, names[k]) +
                                        (ranks[k] ? " exceeds the joint core size " + std::to_string(core) + " (" +
                                                        std::to_string(m1) + "x" + std::to_string(m2) + "x" +
                                                        std::to_string(ranks[k]) + ", {joint_rank})"
                                                  : " exceeds the data point size " + std::to_string(shape.size()) +
                                                        " (" + std::to_string(m1) + "x" + std::to_string(m2) + "x" +
                                                        std::to_string(shape.nL) + "x" + std::to_string(shape.nV) +
                                                        ")"));
    }
    const bool any_joint = std::any_of(ranks.begin(), ranks.end(), [](uint32_t r) { return r != 0; });
    auto kinds_text = [&] {
        std::string o;
        for (size_t k = 0; k < names.size(); ++k)
            o += std::string(k ? ", " : "") + names[k] + (ranks[k] ? " joint rank " + std::to_string(ranks[k]) : std::string(" separable"));
        return o;
    };
    if (shape.size() >= kMaxShapeSize)
        throw ParamError("patch", "data point size " + std::to_string(shape.size()) + " is not below 2^24 ({patch} too large)");

    // Canonical parameters (with the channels resolved): a checkpoint only resumes the same run.
    TrainParams canon = prm;
    canon.channels = names;
    canon.joint_rank = ranks;
    const std::string params_json = canon.canonical_json();
    engine::TrainCheckpoint ck;
    ck.params_json = params_json;
    if (!prm.resume.empty()) {
        ck = engine::read_train_checkpoint(prm.resume);
        if (ck.params_json != params_json)
            throw InputError("resume " + prm.resume + ": the checkpoint was made with other parameters:\n  " +
                             ck.params_json + "\nthis run has:\n  " + params_json);
    }
    const std::string ckpt_path = !prm.checkpoint.empty() ? prm.checkpoint : !prm.resume.empty() ? prm.resume : out + ".ckpt";

    // Statistics and the patch list (evenly spaced subset with max_points).
    std::vector<std::pair<uint32_t, uint32_t>> all_points;
    for (uint32_t i = 0; i < in.size(); ++i) {
        uint32_t patches = 0;
        if (in[i].coded) {
            note(in[i].src->describe() + ": no RGB; patches rebuilt from its coefficients (" +
                 in[i].coded->channel_list() + ")");
            patches = in[i].coded->material().patch_count();
        } else {
            note("statistics of " + in[i].src->describe() + " ...");
            if (writer) in[i].pre = io::compute_statistics(*in[i].src, po);
            if (dist) mpi::broadcast(in[i].pre);
            in[i].stream = std::make_unique<io::PatchStream>(*in[i].src, in[i].pre, m1, m2);
            patches = in[i].stream->patch_count();
        }
        for (uint32_t p = 0; p < patches; ++p) all_points.push_back({i, p});
    }
    std::vector<std::pair<uint32_t, uint32_t>> points = all_points;
    if (prm.max_points > 0 && prm.max_points < all_points.size()) {
        points.clear();
        for (uint64_t i = 0; i < prm.max_points; ++i) points.push_back(all_points[i * all_points.size() / prm.max_points]);
    }

    // This rank's points: those of its blocks (engine::kTrainBlockBatches batches each).
    std::pair<uint64_t, uint64_t> own{0, points.size()};
    if (dist) {
        const auto [b0, b1] = dist->blocks(engine::train_block_count(points.size(), prm.batch));
        own = engine::train_block_points(b0, b1, points.size(), prm.batch);
        note("MPI: " + std::to_string(world.size) + " ranks; rank 0 holds points " + std::to_string(own.first) + ".." +
             std::to_string(own.second) + " of " + std::to_string(points.size()));
    }

    // "local-rank": one device per rank of a machine (either dictionary kind).
    engine::Backend dev(mpi::device_for_rank(prm.device), 0);
    auto backend = dev.make_train_backend();
    note("training on " + std::to_string(points.size()) + " patches (" + std::to_string(m1) + "x" + std::to_string(m2) +
         "x" + std::to_string(shape.nL) + "x" + std::to_string(shape.nV) + ") from " + std::to_string(in.size()) +
         " input(s), K = " + std::to_string(prm.dicts) +
         (any_joint ? ", dictionaries " + kinds_text() : std::string()) + ", device " + dev.name());

    engine::TrainParams base;
    base.K = prm.dicts;
    base.epsilon = float(prm.epsilon);
    base.seed = prm.seed;
    base.error_scale = prm.error_scale;
    base.batch = prm.batch;
    base.max_iterations = prm.max_iterations;
    base.max_rounds = prm.max_rounds;
    base.dict_tol = prm.dict_tol;
    base.binary_tol = prm.binary_tol;
    base.beta_start = prm.beta_start;
    base.beta_scale = prm.beta_scale;
    base.perturb = prm.perturb;

    TrainReport report;
    report.checkpoint = ckpt_path;
    report.points = points.size();
    report.device = dev.name();
    EnsembleSet set;
    std::ostringstream tj;
    tj << "{\"writer\":\"btfz train\",\"parameters\":" << params_json;
    {
        // The kind of the run: "joint" with one rank when every channel has it (as before the
        // per-channel kind), "mixed" with one rank per channel; absent when all are separable.
        bool same = true;
        for (uint32_t r : ranks) same &= r == ranks[0];
        if (any_joint && same) tj << ",\"kind\":\"joint\",\"joint_rank\":" << ranks[0];
        if (!same) {
            tj << ",\"kind\":\"mixed\",\"joint_rank\":[";
            for (size_t k = 0; k < ranks.size(); ++k) tj << (k ? "," : "") << ranks[k];
            tj << "]";
        }
    }
    tj << ",\"points\":" << points.size()
       << ",\"device\":" << json::str(dev.name()) << ",\"channels\":[";
    for (size_t c = 0; c < names.size(); ++c) {
        engine::TrainParams p = base;
        p.tau = taus[c];
        p.joint_rank = ranks[c];  // each channel's ensemble has its own kind (spec 6.9)
        const int channel = names[c] == 'Y' ? 0 : names[c] == 'U' ? 1 : 2;
        SourcesTrainingSet data(in, points, shape, channel, prm.cache_mb << 20, dev, own);
        engine::TrainState st;
        if (c < ck.states.size()) {
            st = ck.states[c];
        } else {
            if (p.joint_rank) note("channel " + std::string(1, names[c]) + ": joint basis from the pair-mode Gram of " +
                                   std::to_string(points.size()) + " patches ...");
            st = engine::initial_train_state(data, p);  // joint kind: J from the data
            ck.channel_names.push_back(names[c]);
            ck.states.push_back(st);
            if (writer) engine::write_train_checkpoint(ckpt_path, ck);
        }
        engine::TrainHooks eh;
        eh.stop = hooks.stop;
        eh.distribution = dist.get();
        if (hooks.progress && writer) eh.progress = [&](const engine::TrainProgress& pr) { hooks.progress(names[c], pr); };
        eh.checkpoint = [&](const engine::TrainState& s) {
            ck.states[c] = s;
            if (writer) engine::write_train_checkpoint(ckpt_path, ck);
        };
        if (!engine::train(data, p, *backend, st, eh)) return report;  // stopped: finished = false
        report.channels.push_back(TrainReport::Channel{names[c], uint32_t(st.rounds.size()), st.beta, st.seconds});
        EnsembleChannel ec;
        ec.name = names[c];
        ec.tau = p.tau;
        ec.epsilon = p.epsilon;
        ec.ensemble = st.ensemble;
        set.channels.push_back(std::move(ec));
        tj << (c ? "," : "") << "{\"name\":\"" << names[c] << "\",\"training\":" << engine::train_state_json(p, st) << "}";
    }
    tj << "]}";
    set.training_json = tj.str();
    if (dist) {
        const mpi::CommStats cs = mpi::comm_stats();
        note("MPI: " + std::to_string(cs.combines) + " passes combined, " + g(cs.seconds) + " s in communication on rank 0 (" +
             g(cs.combines ? cs.seconds / double(cs.combines) : 0) + " s per pass), " + std::to_string(cs.bytes_received) +
             " bytes received");
    }
    if (writer) {
        write_ensemble(out, set);
        if (prm.checkpoint.empty()) std::remove(ckpt_path.c_str());
    }
    report.finished = true;
    report.file = out;
    return report;
}

}  // namespace btfz::pipeline
