// The harness's Mitsuba host (see host.h).
#include "lamina-tools/cpp/host.h"
#include "lamina-tools/src/ffi.rs.h"

#include <mitsuba/core/fresolver.h>
#include <mitsuba/core/logger.h>
#include <mitsuba/core/parser.h>
#include <mitsuba/core/spectrum.h>
#include <mitsuba/core/thread.h>
#include <mitsuba/core/util.h>
#include <mitsuba/render/bsdf.h>
#include <mitsuba/render/interaction.h>

#include <algorithm>
#include <cstdlib>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

namespace lamina::host {

using namespace mitsuba;

namespace {

std::once_flag g_init;

/// Every use of Dr.Jit by the host (loading, queries, releasing a BSDF) holds
/// this lock. Dr.Jit keeps per-thread state, and the harness queries from
/// several rayon threads; a batch is one kernel that Dr.Jit itself spreads
/// over all cores, so serialising the batches costs little.
std::mutex &jit_mutex() {
    static std::mutex m;
    return m;
}

/// Throw unless every named length equals `n` (the number of queries).
void check_lengths(const char *what, size_t n, std::initializer_list<std::pair<const char *, size_t>> others) {
    for (auto &[name, len] : others)
        if (len != n)
            throw std::invalid_argument(std::string(what) + ": " + name + " has " + std::to_string(len) +
                                        " entries for " + std::to_string(n) + " queries");
    if (n > (size_t) std::numeric_limits<uint32_t>::max())
        throw std::invalid_argument(std::string(what) + ": " + std::to_string(n) +
                                    " queries exceed a Dr.Jit array's 2^32 - 1 entries");
}

template <typename Float, typename Spectrum> class HostBsdfImpl final : public HostBsdf {
public:
    MI_IMPORT_TYPES()
    using BSDFT = mitsuba::BSDF<Float, Spectrum>;
    static constexpr bool Jit = dr::is_jit_v<Float>;

    explicit HostBsdfImpl(ref<BSDFT> bsdf) : m_bsdf(std::move(bsdf)) {}

    ~HostBsdfImpl() override {
        if constexpr (Jit) {
            std::lock_guard<std::mutex> guard(jit_mutex());
            m_bsdf = nullptr;
        }
    }

    // ---- single queries: direct in the scalar variants, a batch of one in
    // the JIT ones.

    HostSpec eval(const HostCtx &ctx, HostDir wi, HostDir wo, HostSpec wl) const override {
        if constexpr (Jit) {
            HostSpec r{};
            eval_batch(ctx, one(wi), one(wo), wl, rust::Slice<HostSpec>(&r, 1));
            return r;
        } else {
            auto si = interaction(wi, wl);
            return spec(m_bsdf->eval(context(ctx), si, dir(wo)));
        }
    }

    float pdf(const HostCtx &ctx, HostDir wi, HostDir wo, HostSpec wl) const override {
        if constexpr (Jit) {
            float r = 0.f;
            pdf_batch(ctx, one(wi), one(wo), wl, rust::Slice<float>(&r, 1));
            return r;
        } else {
            auto si = interaction(wi, wl);
            return m_bsdf->pdf(context(ctx), si, dir(wo));
        }
    }

    HostEval eval_pdf(const HostCtx &ctx, HostDir wi, HostDir wo, HostSpec wl) const override {
        if constexpr (Jit) {
            HostEval r{};
            eval_pdf_batch(ctx, one(wi), one(wo), wl, rust::Slice<HostEval>(&r, 1));
            return r;
        } else {
            auto si = interaction(wi, wl);
            auto [v, p] = m_bsdf->eval_pdf(context(ctx), si, dir(wo));
            HostEval r;
            r.value = spec(v);
            r.pdf = p;
            return r;
        }
    }

    HostSample sample(const HostCtx &ctx, HostDir wi, float u1, float u2x, float u2y,
                      HostSpec wl) const override {
        if constexpr (Jit) {
            HostRand u{ u1, u2x, u2y };
            HostSample r{};
            sample_batch(ctx, one(wi), rust::Slice<const HostRand>(&u, 1), wl, rust::Slice<HostSample>(&r, 1));
            return r;
        } else {
            auto si = interaction(wi, wl);
            auto [bs, w] = m_bsdf->sample(context(ctx), si, u1, Point2f(u2x, u2y));
            HostSample r;
            r.wo = HostDir{ bs.wo.x(), bs.wo.y(), bs.wo.z() };
            r.pdf = bs.pdf;
            r.eta = bs.eta;
            r.weight = spec(w);
            r.sampled_type = bs.sampled_type;
            r.sampled_component = bs.sampled_component;
            return r;
        }
    }

    // ---- batches: a loop in the scalar variants, one Dr.Jit evaluation
    // (every output of the batch in one kernel) in the JIT ones.

    void eval_batch(const HostCtx &ctx, rust::Slice<const HostDir> wi, rust::Slice<const HostDir> wo,
                    HostSpec wl, rust::Slice<HostSpec> out) const override {
        size_t n = wi.size();
        check_lengths("eval_batch", n, { { "wo", wo.size() }, { "out", out.size() } });
        if constexpr (Jit) {
            if (n == 0)
                return;
            std::lock_guard<std::mutex> guard(jit_mutex());
            auto si = interaction_jit(wi, wl);
            Spectrum v = m_bsdf->eval(context(ctx), si, load_dirs(wo));
            dr::eval(v);
            store_spec(v, n, [&](size_t i) -> HostSpec & { return out[i]; });
        } else {
            for (size_t i = 0; i < n; ++i)
                out[i] = eval(ctx, wi[i], wo[i], wl);
        }
    }

    void pdf_batch(const HostCtx &ctx, rust::Slice<const HostDir> wi, rust::Slice<const HostDir> wo, HostSpec wl,
                   rust::Slice<float> out) const override {
        size_t n = wi.size();
        check_lengths("pdf_batch", n, { { "wo", wo.size() }, { "out", out.size() } });
        if constexpr (Jit) {
            if (n == 0)
                return;
            std::lock_guard<std::mutex> guard(jit_mutex());
            auto si = interaction_jit(wi, wl);
            Float p = m_bsdf->pdf(context(ctx), si, load_dirs(wo));
            dr::eval(p);
            std::vector<float> pv = values(p, n);
            std::copy(pv.begin(), pv.end(), out.begin());
        } else {
            for (size_t i = 0; i < n; ++i)
                out[i] = pdf(ctx, wi[i], wo[i], wl);
        }
    }

    void eval_pdf_batch(const HostCtx &ctx, rust::Slice<const HostDir> wi, rust::Slice<const HostDir> wo,
                        HostSpec wl, rust::Slice<HostEval> out) const override {
        size_t n = wi.size();
        check_lengths("eval_pdf_batch", n, { { "wo", wo.size() }, { "out", out.size() } });
        if constexpr (Jit) {
            if (n == 0)
                return;
            std::lock_guard<std::mutex> guard(jit_mutex());
            auto si = interaction_jit(wi, wl);
            auto [v, p] = m_bsdf->eval_pdf(context(ctx), si, load_dirs(wo));
            dr::eval(v, p);
            store_spec(v, n, [&](size_t i) -> HostSpec & { return out[i].value; });
            std::vector<float> pv = values(p, n);
            for (size_t i = 0; i < n; ++i)
                out[i].pdf = pv[i];
        } else {
            for (size_t i = 0; i < n; ++i)
                out[i] = eval_pdf(ctx, wi[i], wo[i], wl);
        }
    }

    void sample_batch(const HostCtx &ctx, rust::Slice<const HostDir> wi, rust::Slice<const HostRand> u,
                      HostSpec wl, rust::Slice<HostSample> out) const override {
        size_t n = wi.size();
        check_lengths("sample_batch", n, { { "u", u.size() }, { "out", out.size() } });
        if constexpr (Jit) {
            if (n == 0)
                return;
            std::lock_guard<std::mutex> guard(jit_mutex());
            auto si = interaction_jit(wi, wl);
            std::vector<float> u1(n), u2x(n), u2y(n);
            for (size_t i = 0; i < n; ++i) {
                u1[i] = u[i].u1;
                u2x[i] = u[i].u2x;
                u2y[i] = u[i].u2y;
            }
            Point2f u2(dr::load<Float>(u2x.data(), n), dr::load<Float>(u2y.data(), n));
            auto [bs, w] = m_bsdf->sample(context(ctx), si, dr::load<Float>(u1.data(), n), u2);
            dr::eval(bs, w);
            std::vector<float> x = values(bs.wo.x(), n), y = values(bs.wo.y(), n), z = values(bs.wo.z(), n),
                               pdf = values(bs.pdf, n), eta = values(bs.eta, n);
            std::vector<uint32_t> type = values(bs.sampled_type, n), comp = values(bs.sampled_component, n);
            store_spec(w, n, [&](size_t i) -> HostSpec & { return out[i].weight; });
            for (size_t i = 0; i < n; ++i) {
                HostSample &r = out[i];
                r.wo = HostDir{ x[i], y[i], z[i] };
                r.pdf = pdf[i];
                r.eta = eta[i];
                r.sampled_type = type[i];
                r.sampled_component = comp[i];
            }
        } else {
            for (size_t i = 0; i < n; ++i)
                out[i] = sample(ctx, wi[i], u[i].u1, u[i].u2x, u[i].u2y, wl);
        }
    }

    uint32_t flags() const override { return (uint32_t) m_bsdf->flags(); }
    uint32_t component_count() const override { return (uint32_t) m_bsdf->component_count(); }
    uint32_t component_flags(uint32_t index) const override {
        if (index >= m_bsdf->component_count())
            throw std::out_of_range("component index out of range");
        return (uint32_t) m_bsdf->flags((size_t) index);
    }
    uint32_t channels() const override { return (uint32_t) dr::size_v<UnpolarizedSpectrum>; }
    bool is_jit() const override { return Jit; }
    rust::String describe() const override {
        if constexpr (Jit) {
            std::lock_guard<std::mutex> guard(jit_mutex());
            return rust::String(m_bsdf->to_string());
        } else {
            return rust::String(m_bsdf->to_string());
        }
    }

private:
    static rust::Slice<const HostDir> one(const HostDir &d) { return rust::Slice<const HostDir>(&d, 1); }

    static Vector3f dir(HostDir d) { return Vector3f(d.x, d.y, d.z); }

    static BSDFContext context(const HostCtx &c) {
        return BSDFContext(c.mode == 1 ? TransportMode::Importance : TransportMode::Radiance,
                           c.type_mask, c.component);
    }

    static SurfaceInteraction3f interaction(HostDir wi, HostSpec wl) {
        SurfaceInteraction3f si = dr::zeros<SurfaceInteraction3f>();
        si.t = 1.f;
        si.p = Point3f(0.f, 0.f, 0.f);
        si.n = Normal3f(0.f, 0.f, 1.f);
        si.sh_frame = Frame3f(si.n);
        si.uv = Point2f(0.5f, 0.5f);
        si.wi = dir(wi);
        if constexpr (is_spectral_v<Spectrum>) {
            for (size_t i = 0; i < dr::size_v<Wavelength>; ++i)
                si.wavelengths[i] = wl.v[i];
        }
        return si;
    }

    static HostSpec spec(const Spectrum &s) {
        HostSpec r{};
        for (size_t i = 0; i < dr::size_v<Spectrum> && i < 4; ++i)
            r.v[i] = s[i];
        return r;
    }

    // ---- JIT helpers (called with the lock held).

    /// The directions of a batch as a Dr.Jit vector (one copy per component).
    static Vector3f load_dirs(rust::Slice<const HostDir> d) {
        size_t n = d.size();
        std::vector<float> x(n), y(n), z(n);
        for (size_t i = 0; i < n; ++i) {
            x[i] = d[i].x;
            y[i] = d[i].y;
            z[i] = d[i].z;
        }
        return Vector3f(dr::load<Float>(x.data(), n), dr::load<Float>(y.data(), n), dr::load<Float>(z.data(), n));
    }

    /// The shading point of `interaction`, one lane per query.
    static SurfaceInteraction3f interaction_jit(rust::Slice<const HostDir> wi, HostSpec wl) {
        SurfaceInteraction3f si = dr::zeros<SurfaceInteraction3f>(wi.size());
        si.t = 1.f;
        si.p = Point3f(0.f, 0.f, 0.f);
        si.n = Normal3f(0.f, 0.f, 1.f);
        si.sh_frame = Frame3f(si.n);
        si.uv = Point2f(0.5f, 0.5f);
        si.wi = load_dirs(wi);
        if constexpr (is_spectral_v<Spectrum>) {
            for (size_t i = 0; i < dr::size_v<Wavelength>; ++i)
                si.wavelengths[i] = wl.v[i];
        }
        return si;
    }

    /// The `n` lanes of an evaluated array on the host; a result that does
    /// not depend on the query (one lane, e.g. a constant) is broadcast.
    template <typename T> static std::vector<dr::scalar_t<T>> values(const T &a, size_t n) {
        using S = dr::scalar_t<T>;
        std::vector<S> r(n);
        if (a.size() == n) {
            dr::store(r.data(), a);
        } else if (a.size() == 1) {
            S v;
            dr::store(&v, a);
            std::fill(r.begin(), r.end(), v);
        } else {
            throw std::runtime_error("the BSDF returned " + std::to_string(a.size()) + " lanes for " +
                                     std::to_string(n) + " queries");
        }
        return r;
    }

    template <typename F> static void store_spec(const Spectrum &s, size_t n, F &&slot) {
        for (size_t k = 0; k < dr::size_v<Spectrum> && k < 4; ++k) {
            std::vector<float> c = values(s[k], n);
            for (size_t i = 0; i < n; ++i)
                slot(i).v[k] = c[i];
        }
        for (size_t k = dr::size_v<Spectrum>; k < 4; ++k)
            for (size_t i = 0; i < n; ++i)
                slot(i).v[k] = 0.f;
    }

    ref<BSDFT> m_bsdf;
};

template <typename Float, typename Spectrum>
std::unique_ptr<HostBsdf> wrap(ref<Object> obj) {
    auto *bsdf = dynamic_cast<mitsuba::BSDF<Float, Spectrum> *>(obj.get());
    if (!bsdf)
        throw std::runtime_error("the XML describes a " + std::string(obj->class_name()) +
                                 ", not a <bsdf>");
    return std::make_unique<HostBsdfImpl<Float, Spectrum>>(ref<mitsuba::BSDF<Float, Spectrum>>(bsdf));
}

/// Set by init_llvm: whether it ran, and why it failed (empty on success);
/// read and written under jit_mutex().
bool g_llvm_tried = false;
std::string g_llvm_error;

const char *SUPPORTED = "scalar_rgb, scalar_spectral, llvm_ad_rgb, llvm_ad_spectral";

} // namespace

void init_host(rust::Str plugin_dir) {
    std::string dir(plugin_dir);
    std::call_once(g_init, [] {
        Thread::static_initialization();
        Logger::static_initialization();
        color_management_static_initialization(false, false, false);
        Thread::thread()->logger()->set_log_level(mitsuba::LogLevel::Warn);
        ref<FileResolver> fr = file_resolver();
        fs::path base = util::library_path().parent_path();
        if (!fr->contains(base))
            fr->append(base);
    });
    ref<FileResolver> fr = file_resolver();
    if (!dir.empty() && !fr->contains(dir))
        fr->append(dir);
}

void init_llvm(rust::Str libllvm_) {
    std::string path(libllvm_);
    std::lock_guard<std::mutex> guard(jit_mutex());
    if (!g_llvm_tried) {
        g_llvm_tried = true;
        // Dr.Jit reads the variable when its LLVM back end starts.
        if (!path.empty())
            setenv("DRJIT_LIBLLVM_PATH", path.c_str(), 1);
        // Warnings and errors only (not the start-up messages nor every
        // kernel launch).
        jit_set_log_level_stderr(::LogLevel::Warn);
        jit_init(1u << (uint32_t) JitBackend::LLVM);
        if (!jit_has_backend(JitBackend::LLVM)) {
            g_llvm_error = "Dr.Jit could not start its LLVM back end with DRJIT_LIBLLVM_PATH=\"" + path +
                           "\": Mitsuba's LLVM variants need libLLVM 19 or newer (scripts/install-llvm.sh "
                           "installs one; or set DRJIT_LIBLLVM_PATH to its path)";
        } else {
            // As Mitsuba's Python module does for a JIT variant: the colour
            // tables of the LLVM back end (the scalar ones are set up again).
            color_management_static_initialization(false, true, false);
        }
    }
    if (!g_llvm_error.empty())
        throw std::runtime_error(g_llvm_error);
}

std::unique_ptr<HostBsdf> load_bsdf(rust::Str variant_, rust::Str xml_) {
    std::string variant(variant_), xml(xml_);
    bool llvm = variant == "llvm_ad_rgb" || variant == "llvm_ad_spectral";
    if (variant != "scalar_rgb" && variant != "scalar_spectral" && !llvm)
        throw std::runtime_error("unsupported variant \"" + variant + "\" (supported: " + SUPPORTED + ")");
    // Fragments without a version attribute are taken as Mitsuba 3 syntax.
    size_t open = xml.find('<');
    size_t close = xml.find('>', open);
    if (open != std::string::npos && close != std::string::npos &&
        xml.substr(open, close - open).find("version=") == std::string::npos) {
        size_t name_end = xml.find_first_of(" \t\n/>", open + 1);
        xml.insert(name_end, " version=\"3.0.0\"");
    }
    std::unique_lock<std::mutex> guard(jit_mutex(), std::defer_lock);
    if (llvm) {
        guard.lock();
        if (!g_llvm_tried || !g_llvm_error.empty())
            throw std::runtime_error("variant " + variant + ": Dr.Jit's LLVM back end is not initialised" +
                                     (g_llvm_error.empty() ? std::string(" (call init_llvm first)")
                                                           : ": " + g_llvm_error));
    }
    parser::ParserConfig config(variant);
    config.parallel = false;
    parser::ParserState state = parser::parse_string(config, xml);
    parser::transform_all(config, state);
    std::vector<ref<Object>> objects = parser::instantiate(config, state);
    if (objects.size() != 1)
        throw std::runtime_error("the XML must describe exactly one <bsdf>");
    using LlvmFloat = dr::DiffArray<JitBackend::LLVM, float>;
    std::unique_ptr<HostBsdf> r;
    if (variant == "scalar_rgb")
        r = wrap<float, Color<float, 3>>(objects[0]);
    else if (variant == "scalar_spectral")
        r = wrap<float, mitsuba::Spectrum<float, 4>>(objects[0]);
    else if (variant == "llvm_ad_rgb")
        r = wrap<LlvmFloat, Color<LlvmFloat, 3>>(objects[0]);
    else
        r = wrap<LlvmFloat, mitsuba::Spectrum<LlvmFloat, 4>>(objects[0]);
    // The parser's objects hold JIT variables too: they are released (with
    // `state`) before `guard`, under the lock.
    objects.clear();
    return r;
}

} // namespace lamina::host
