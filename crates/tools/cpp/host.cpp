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

#include <mutex>
#include <stdexcept>
#include <string>

namespace lamina::host {

using namespace mitsuba;

namespace {

std::once_flag g_init;

template <typename Float, typename Spectrum> class HostBsdfImpl final : public HostBsdf {
public:
    MI_IMPORT_TYPES()
    using BSDFT = mitsuba::BSDF<Float, Spectrum>;

    explicit HostBsdfImpl(ref<BSDFT> bsdf) : m_bsdf(std::move(bsdf)) {}

    HostSpec eval(const HostCtx &ctx, HostDir wi, HostDir wo, HostSpec wl) const override {
        auto si = interaction(wi, wl);
        return spec(m_bsdf->eval(context(ctx), si, dir(wo)));
    }

    float pdf(const HostCtx &ctx, HostDir wi, HostDir wo, HostSpec wl) const override {
        auto si = interaction(wi, wl);
        return m_bsdf->pdf(context(ctx), si, dir(wo));
    }

    HostEval eval_pdf(const HostCtx &ctx, HostDir wi, HostDir wo, HostSpec wl) const override {
        auto si = interaction(wi, wl);
        auto [v, p] = m_bsdf->eval_pdf(context(ctx), si, dir(wo));
        HostEval r;
        r.value = spec(v);
        r.pdf = p;
        return r;
    }

    HostSample sample(const HostCtx &ctx, HostDir wi, float u1, float u2x, float u2y,
                      HostSpec wl) const override {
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

    uint32_t flags() const override { return (uint32_t) m_bsdf->flags(); }
    uint32_t component_count() const override { return (uint32_t) m_bsdf->component_count(); }
    uint32_t component_flags(uint32_t index) const override {
        if (index >= m_bsdf->component_count())
            throw std::out_of_range("component index out of range");
        return (uint32_t) m_bsdf->flags((size_t) index);
    }
    uint32_t channels() const override { return (uint32_t) dr::size_v<UnpolarizedSpectrum>; }
    rust::String describe() const override { return rust::String(m_bsdf->to_string()); }

private:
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

std::unique_ptr<HostBsdf> load_bsdf(rust::Str variant_, rust::Str xml_) {
    std::string variant(variant_), xml(xml_);
    if (variant != "scalar_rgb" && variant != "scalar_spectral")
        throw std::runtime_error("unsupported variant \"" + variant +
                                 "\" (supported: scalar_rgb, scalar_spectral)");
    // Fragments without a version attribute are taken as Mitsuba 3 syntax.
    size_t open = xml.find('<');
    size_t close = xml.find('>', open);
    if (open != std::string::npos && close != std::string::npos &&
        xml.substr(open, close - open).find("version=") == std::string::npos) {
        size_t name_end = xml.find_first_of(" \t\n/>", open + 1);
        xml.insert(name_end, " version=\"3.0.0\"");
    }
    parser::ParserConfig config(variant);
    config.parallel = false;
    parser::ParserState state = parser::parse_string(config, xml);
    parser::transform_all(config, state);
    std::vector<ref<Object>> objects = parser::instantiate(config, state);
    if (objects.size() != 1)
        throw std::runtime_error("the XML must describe exactly one <bsdf>");
    if (variant == "scalar_rgb")
        return wrap<float, Color<float, 3>>(objects[0]);
    return wrap<float, mitsuba::Spectrum<float, 4>>(objects[0]);
}

} // namespace lamina::host
