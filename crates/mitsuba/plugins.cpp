// The Mitsuba 3 shim: one adapter class that registers every lamina model as
// a Mitsuba BSDF plugin and reaches the models only through the C ABI
// (include/lamina.h).
//
// The adapter maps Mitsuba's conventions once: si.wi / bs.wo are already
// lamina's wi / wo in the local shading frame, eval includes the cosine on
// both sides, BSDFFlags bits are lamina's flag bits. Parameters that may be
// textures are evaluated at the shading point and passed to lamina per call
// as slots; constant scalars are baked into the material (and re-baked by
// parameters_changed after mi.traverse edits).
//
// Supported variants: scalar_rgb, scalar_spectral, llvm_ad_rgb and
// llvm_ad_spectral. In the LLVM variants a query records a native call per
// SIMD packet into Dr.Jit's kernel (packet_call.h), so the plugins work in
// Mitsuba's default symbolic mode and in evaluated mode alike; the textures
// are evaluated by Dr.Jit and passed in as slot values. A nested Mitsuba
// BSDF under a coat is a Dr.Jit BSDF there, which the packet call cannot
// call per lane: the query is replayed over a fixed number of rounds, each
// answering more of lamina's calls of its base from the nested BSDF's
// values that Dr.Jit computed between the rounds (`jit_query`, `Replay`;
// docs/llvm.md#nested-mitsuba-bsdfs). Every other variant
// is registered with a constructor that throws a message naming the
// supported ones, so a user sees why the plugin cannot load.

#include "lamina.h"
#include "packet_call.h"

#include <mitsuba/core/properties.h>
#include <mitsuba/core/string.h>
#include <mitsuba/render/bsdf.h>
#include <mitsuba/render/ior.h>
#include <mitsuba/render/texture.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <sstream>
#include <string>
#include <vector>

NAMESPACE_BEGIN(mitsuba)

namespace lamina_shim {

/// How a Mitsuba property becomes a field of lamina's JSON description.
enum class Kind {
    Spectrum,          ///< texture (bounded), may vary per point: a slot unless constant
    UnboundedSpectrum, ///< texture without the [0, 1] bound (eta, k, sigma_a)
    Scalar,            ///< scalar texture: baked when constant, else a slot
    Number,            ///< plain number
    Bool,
    Choice,            ///< string, lower-cased (option names)
    Text,              ///< string, verbatim
    Ior,               ///< number or Mitsuba's named IOR (lookup_ior)
};

struct Field {
    std::string name;
    Kind kind;
};

/// One plugin, as lamina declares it (`lamina_model_field`): its name (also
/// lamina's JSON `type`), its plain fields, and what the adapter reads
/// beyond them. Parameters that are absent are left out of the JSON, so
/// lamina's documented defaults apply.
struct ModelSpec {
    std::string name;
    std::vector<Field> fields;
    /// `material` or `eta`/`k`: resolved with Mitsuba's conductor data.
    bool conductor = false;
    /// Coats a nested BSDF.
    bool coating = false;
    /// IORs passed always, with the documented default name resolved by
    /// Mitsuba (a coat's int_ior and ext_ior).
    std::vector<std::pair<std::string, std::string>> fixed_iors;
};

/// The documented default without its quotes (`"bk7"` is bk7).
inline std::string unquote(const char *s) {
    std::string v = s ? s : "";
    if (v.size() >= 2 && v.front() == '"' && v.back() == '"')
        v = v.substr(1, v.size() - 2);
    return v;
}

/// Every model of the library that a Mitsuba scene can name (all but the
/// host-side `external`), built once from lamina's own field declarations.
inline const std::vector<ModelSpec> &models() {
    static const std::vector<ModelSpec> table = [] {
        std::vector<ModelSpec> out;
        for (uint32_t i = 0, n = lamina_model_count(); i < n; ++i) {
            const char *name = lamina_model_name(i);
            if (!name)
                continue;
            ModelSpec m;
            m.name = name;
            bool plugin = true;
            for (uint32_t j = 0, nf = lamina_model_field_count(i); j < nf; ++j) {
                lamina_field_info f;
                if (lamina_model_field(i, j, &f) != LAMINA_OK)
                    continue;
                switch (f.kind) {
                    case LAMINA_FIELD_TEXTURE: m.fields.push_back({ f.name, Kind::Spectrum }); break;
                    case LAMINA_FIELD_UNBOUNDED_TEXTURE: m.fields.push_back({ f.name, Kind::UnboundedSpectrum }); break;
                    case LAMINA_FIELD_SCALAR_TEXTURE: m.fields.push_back({ f.name, Kind::Scalar }); break;
                    case LAMINA_FIELD_NUMBER: m.fields.push_back({ f.name, Kind::Number }); break;
                    case LAMINA_FIELD_BOOL: m.fields.push_back({ f.name, Kind::Bool }); break;
                    case LAMINA_FIELD_CHOICE: m.fields.push_back({ f.name, Kind::Choice }); break;
                    case LAMINA_FIELD_TEXT: m.fields.push_back({ f.name, Kind::Text }); break;
                    case LAMINA_FIELD_IOR: m.fields.push_back({ f.name, Kind::Ior }); break;
                    case LAMINA_FIELD_COAT_IOR: m.fixed_iors.push_back({ f.name, unquote(f.default_value) }); break;
                    case LAMINA_FIELD_CONDUCTOR: m.conductor = true; break;
                    case LAMINA_FIELD_BASE: m.coating = true; break;
                    case LAMINA_FIELD_INDEX: plugin = false; break;
                }
            }
            if (plugin)
                out.push_back(std::move(m));
        }
        return out;
    }();
    return table;
}

inline const ModelSpec *find_model(std::string_view name) {
    for (const ModelSpec &m : models())
        if (name == m.name)
            return &m;
    return nullptr;
}

/// At most this many texture-valued parameters per material.
constexpr size_t MaxSlots = 16;

/// A finite number as JSON (callers check finiteness with the parameter's name).
inline std::string json_number(double v) {
    char buf[64];
    std::snprintf(buf, sizeof(buf), "%.9g", v);
    return buf;
}

inline std::string json_string(std::string_view s) {
    std::string out = "\"";
    for (char c : s) {
        if (c == '"' || c == '\\') { out += '\\'; out += c; }
        else if ((unsigned char) c < 0x20) { char b[8]; std::snprintf(b, sizeof(b), "\\u%04x", c); out += b; }
        else out += c;
    }
    return out + "\"";
}

inline const char *supported_variants() { return "scalar_rgb, scalar_spectral, llvm_ad_rgb, llvm_ad_spectral"; }

/// A number of a variant's array type as a double (its first lane in the
/// LLVM variants: constants, read outside any symbolic region).
template <typename T> double scalar_of(const T &x) {
    if constexpr (drjit::is_jit_v<T>)
        return (double) drjit::slice(x, 0);
    else
        return (double) x;
}

} // namespace lamina_shim

template <typename Float, typename Spectrum>
class LaminaBSDF final : public BSDF<Float, Spectrum> {
public:
    MI_IMPORT_BASE(BSDF, m_flags, m_components)
    MI_IMPORT_TYPES(Texture)

    LaminaBSDF(const Properties &props, const lamina_shim::ModelSpec &spec) : Base(props), m_type(spec.name) {
        if constexpr (Jit) {
            try {
                lamina_jit::self_test();
            } catch (const std::exception &e) {
                Throw("%s: %s", m_type, e.what());
            }
        }
        if (spec.coating)
            read_nested(props);
        else
            reject_nested(props);
        if (spec.conductor)
            read_conductor(props);
        read_fields(props, spec.fields);
        // A coat's IORs (lamina's defaults bk7 under air, Mitsuba 0.6's too)
        // are resolved by Mitsuba, so a scene reads the same in either.
        for (const auto &[key, name] : spec.fixed_iors)
            m_fixed += ",\"" + key + "\":" + number(key.c_str(), ior(props, key.c_str(), name.c_str()));
        rebuild();
    }

    ~LaminaBSDF() override { lamina_material_destroy(m_material); }

    void traverse(TraversalCallback *cb) override {
        for (size_t i = 0; i < m_textures.size(); ++i)
            cb->put(m_names[i], m_textures[i], ParamFlags::Differentiable);
        if (m_nested)
            cb->put("base", m_nested, ParamFlags::Differentiable);
    }

    void parameters_changed(const std::vector<std::string> &keys) override {
        rebuild();
        Base::parameters_changed(keys);
    }

    std::pair<BSDFSample3f, Spectrum> sample(const BSDFContext &ctx, const SurfaceInteraction3f &si,
                                             Float sample1, const Point2f &sample2,
                                             Mask active) const override {
        if constexpr (Jit) {
            auto out = jit_query(OpSample, ctx, si, nullptr, &sample1, &sample2, active);
            return jit_sample(out, 0);
        } else {
            float slots[4 * lamina_shim::MaxSlots];
            lamina_context c = context(ctx, si, slots);
            lamina_bsdf_sample out;
            if (lamina_sample(m_material, &c, vec(si.wi), sample1, sample2.x(), sample2.y(), &out) != LAMINA_OK)
                return { dr::zeros<BSDFSample3f>(), 0.f };
            return to_mitsuba(out);
        }
    }

    Spectrum eval(const BSDFContext &ctx, const SurfaceInteraction3f &si, const Vector3f &wo,
                  Mask active) const override {
        if constexpr (Jit) {
            auto out = jit_query(OpEvalPdf, ctx, si, &wo, nullptr, nullptr, active);
            return jit_spectrum(out, 0);
        } else {
            float slots[4 * lamina_shim::MaxSlots];
            lamina_context c = context(ctx, si, slots);
            lamina_spectrum out;
            if (lamina_eval(m_material, &c, vec(si.wi), vec(wo), &out) != LAMINA_OK)
                return 0.f;
            return spectrum(out);
        }
    }

    Float pdf(const BSDFContext &ctx, const SurfaceInteraction3f &si, const Vector3f &wo,
              Mask active) const override {
        if constexpr (Jit) {
            auto out = jit_query(OpEvalPdf, ctx, si, &wo, nullptr, nullptr, active);
            return jit_float(out[Channels]);
        } else {
            float slots[4 * lamina_shim::MaxSlots];
            lamina_context c = context(ctx, si, slots);
            float out = 0.f;
            if (lamina_pdf(m_material, &c, vec(si.wi), vec(wo), &out) != LAMINA_OK)
                return 0.f;
            return out;
        }
    }

    std::pair<Spectrum, Float> eval_pdf(const BSDFContext &ctx, const SurfaceInteraction3f &si,
                                        const Vector3f &wo, Mask active) const override {
        if constexpr (Jit) {
            auto out = jit_query(OpEvalPdf, ctx, si, &wo, nullptr, nullptr, active);
            return { jit_spectrum(out, 0), jit_float(out[Channels]) };
        } else {
            float slots[4 * lamina_shim::MaxSlots];
            lamina_context c = context(ctx, si, slots);
            lamina_spectrum v;
            float p = 0.f;
            if (lamina_eval_pdf(m_material, &c, vec(si.wi), vec(wo), &v, &p) != LAMINA_OK)
                return { 0.f, 0.f };
            return { spectrum(v), p };
        }
    }

    /// eval_pdf and sample at one shading point (what Mitsuba's path
    /// tracer calls per vertex): the textures evaluated once, one call into
    /// lamina.
    std::tuple<Spectrum, Float, BSDFSample3f, Spectrum> eval_pdf_sample(const BSDFContext &ctx,
                                                                        const SurfaceInteraction3f &si,
                                                                        const Vector3f &wo, Float sample1,
                                                                        const Point2f &sample2,
                                                                        Mask active) const override {
        if constexpr (Jit) {
            auto out = jit_query(OpEvalPdfSample, ctx, si, &wo, &sample1, &sample2, active);
            auto [bs, weight] = jit_sample(out, Channels + 1);
            return { jit_spectrum(out, 0), jit_float(out[Channels]), bs, weight };
        } else {
            float slots[4 * lamina_shim::MaxSlots];
            lamina_context c = context(ctx, si, slots);
            lamina_spectrum v;
            float p = 0.f;
            lamina_bsdf_sample out;
            if (lamina_eval_pdf_sample(m_material, &c, vec(si.wi), vec(wo), sample1, sample2.x(), sample2.y(), &v,
                                       &p, &out) != LAMINA_OK)
                return { 0.f, 0.f, dr::zeros<BSDFSample3f>(), 0.f };
            auto [bs, weight] = to_mitsuba(out);
            return { spectrum(v), p, bs, weight };
        }
    }

    std::string to_string() const override {
        std::ostringstream oss;
        oss << "lamina::" << m_type << "[" << std::endl << "  material = " << m_json;
        for (size_t i = 0; i < m_textures.size(); ++i)
            oss << "," << std::endl << "  " << m_names[i] << " = " << string::indent(m_textures[i]);
        if (m_nested)
            oss << "," << std::endl << "  base = " << string::indent(m_nested);
        if (!m_warnings.empty())
            oss << "," << std::endl << "  warnings = \"" << m_warnings << "\"";
        oss << std::endl << "]";
        return oss.str();
    }

    MI_DECLARE_CLASS(LaminaBSDF)

private:
    static constexpr bool Jit = dr::is_jit_v<Float>;
    /// Channels of a query's spectrum: 3 (RGB) or 4 wavelengths.
    static constexpr uint32_t Channels = (uint32_t) dr::size_v<UnpolarizedSpectrum>;

    /// The queries of the LLVM variants' packet calls. Rows in: wi, [wo],
    /// [u1, u2x, u2y], [wavelengths], slot values (one row for a scalar
    /// slot, `Channels` otherwise). Rows out: eval_pdf gives the value
    /// (`Channels`) and the pdf; sample gives wo, pdf, eta, sampled type and
    /// component (uint32 bits), and the weight (`Channels`); the combined
    /// query gives the first then the second.
    enum Op : uint32_t { OpEvalPdf = 0, OpSample = 1, OpEvalPdfSample = 2 };
    static constexpr uint32_t SampleRows = 7 + Channels;

    static constexpr bool has_wo(uint32_t op) { return op != OpSample; }
    static constexpr bool has_sample(uint32_t op) { return op != OpEvalPdf; }
    static constexpr uint32_t out_rows(uint32_t op) {
        return (has_wo(op) ? Channels + 1 : 0) + (has_sample(op) ? SampleRows : 0);
    }

    /// Record one query of the LLVM variants: the textures evaluated by
    /// Dr.Jit at `si`, everything else by lamina per packet. Over a nested
    /// Mitsuba BSDF: `external_rounds(op)` packet calls that each record the
    /// first eval_pdf (at wi, wo) and the first sample (at wi, u) of the
    /// calls lamina makes of its base that no earlier round answered, each
    /// followed by Dr.Jit's evaluation of the nested BSDF on those requests,
    /// whose answers (with the requests, matched by value) the later rounds
    /// take as inputs; lamina's computation is deterministic given its
    /// inputs and those answers, so the last call, with every answer, is
    /// the result.
    std::vector<lamina_jit::U32> jit_query(uint32_t op, const BSDFContext &ctx, const SurfaceInteraction3f &si,
                                           const Vector3f *wo, const Float *s1, const Point2f *s2,
                                           const Mask &active) const {
        if constexpr (Jit) {
            std::vector<lamina_jit::U32> in;
            auto put = [&](const Float &x) {
                in.push_back(dr::reinterpret_array<lamina_jit::U32>(lamina_jit::F32::borrow(x.index())));
            };
            put(si.wi.x()); put(si.wi.y()); put(si.wi.z());
            if (wo) { put(wo->x()); put(wo->y()); put(wo->z()); }
            if (s1) { put(*s1); put(s2->x()); put(s2->y()); }
            if constexpr (is_spectral_v<Spectrum>)
                for (size_t i = 0; i < 4; ++i)
                    put(si.wavelengths[i]);
            for (const auto &[tex, scalar] : m_slots) {
                if (scalar) {
                    put(tex->eval_1(si, active));
                } else {
                    UnpolarizedSpectrum v = tex->eval(si, active);
                    for (uint32_t j = 0; j < Channels; ++j)
                        put(v[j]);
                }
            }
            lamina_jit::B mask = lamina_jit::B::borrow(active.index());
            if (!m_ext)
                return lamina_jit::call(site(op, ctx, (uint32_t) in.size()), in, mask);
            // A nested Mitsuba BSDF (docs/llvm.md#nested-mitsuba-bsdfs): its
            // per-point albedo first, then rounds of record and replay.
            if (m_ext_albedo) {
                UnpolarizedSpectrum a = unpolarized_spectrum(m_ext->eval_diffuse_reflectance(si, active));
                for (uint32_t j = 0; j < Channels; ++j)
                    put(a[j]);
            }
            const uint32_t rounds = external_rounds(op);
            lamina_jit::B pending = mask;
            for (uint32_t r = 0; r < rounds; ++r) {
                lamina_jit::Site s = site(op, ctx, (uint32_t) in.size());
                s.stage = r;
                s.stages = rounds + 1;
                s.n_out = RequestRows;
                // Lanes that made no request in the last round are done:
                // they sit out the later rounds but the last.
                std::vector<lamina_jit::U32> req = lamina_jit::call(s, in, pending);
                pending = pending && drjit::neq(req[0], 0u);
                req[0] = drjit::select(pending, req[0], lamina_jit::U32(0u));
                for (lamina_jit::U32 &a : jit_answer(req, ctx, si))
                    in.push_back(std::move(a));
            }
            lamina_jit::Site s = site(op, ctx, (uint32_t) in.size());
            s.stages = rounds + 1;
            s.stage = rounds;
            return lamina_jit::call(s, in, mask);
        } else {
            return {};
        }
    }

    /// What a query's packet calls compute (lamina_jit::call keeps this BSDF
    /// alive until the kernels that call it have run).
    lamina_jit::Site site(uint32_t op, const BSDFContext &ctx, uint32_t n_in) const {
        lamina_jit::Site s;
        s.owner = this;
        s.run = op == OpEvalPdf ? &LaminaBSDF::jit_run<OpEvalPdf>
              : op == OpSample  ? &LaminaBSDF::jit_run<OpSample>
                                : &LaminaBSDF::jit_run<OpEvalPdfSample>;
        s.retain = [](const void *o) { static_cast<const Object *>(o)->inc_ref(); };
        s.release = [](const void *o) { static_cast<const Object *>(o)->dec_ref(); };
        s.op = op;
        s.mode = ctx.mode == TransportMode::Importance ? 1u : 0u;
        s.type_mask = ctx.type_mask;
        s.component = ctx.component;
        s.n_in = n_in;
        s.n_out = out_rows(op);
        return s;
    }

    /// One packet of a query, on the thread of Dr.Jit's kernel. The query
    /// kind is a template parameter and everything that does not vary per
    /// lane is set up once per packet: this loop is the per-lane overhead of
    /// the LLVM variants over the scalar ones (docs/llvm.md#speed).
    template <uint32_t OpK>
    static void jit_run(const lamina_jit::Site &s, uint32_t width, const int32_t *valid, const uint32_t *in,
                        uint32_t *out) {
        constexpr bool Wo = has_wo(OpK), Smp = has_sample(OpK);
        const LaminaBSDF *self = static_cast<const LaminaBSDF *>(s.owner);
        std::memset(out, 0, sizeof(uint32_t) * s.n_out * width);
        auto get = [&](uint32_t row, uint32_t l) {
            float x;
            std::memcpy(&x, in + row * width + l, 4);
            return x;
        };
        auto put = [&](uint32_t row, uint32_t l, float x) { std::memcpy(out + row * width + l, &x, 4); };
        lamina_context c;
        c.mode = s.mode;
        c.type_mask = s.type_mask;
        c.component = s.component;
        c.n_channels = is_spectral_v<Spectrum> ? 4 : 3;
        for (int i = 0; i < 4; ++i)
            c.wavelengths[i] = 0.f;
        float slots[4 * lamina_shim::MaxSlots] = {};
        c.slots = slots;
        c.user = nullptr;
        constexpr uint32_t First = 3 + (Wo ? 3 : 0) + (Smp ? 3 : 0); // wavelengths, then slots
        const size_t n_slots = self->m_slots.size();
        // A nested Mitsuba BSDF: this round answers the calls the earlier
        // rounds recorded (rows Dr.Jit computed), records the first other
        // eval_pdf and the first other sample.
        const bool ext = self->m_ext != nullptr, last = s.stage + 1 == s.stages;
        Replay rep;
        if (ext) {
            rep.round = s.stage;
            rep.mode = s.mode;
            rep.type_mask = s.type_mask;
            rep.component = base_component(s.component, self->m_ext_layers);
            c.user = &rep;
        }
        uint32_t first_answer = 0;
        for (size_t k = 0; k < n_slots; ++k)
            first_answer += self->m_slots[k].second ? 1 : Channels;
        const uint32_t first_albedo = First + (is_spectral_v<Spectrum> ? 4 : 0) + first_answer;
        first_answer = first_albedo + (self->m_ext_albedo ? Channels : 0);
        for (uint32_t l = 0; l < width; ++l) {
            if (valid && !valid[l])
                continue;
            if (ext) {
                rep.missed = false;
                rep.flags = 0;
                for (uint32_t j = 0; j < Channels && self->m_ext_albedo; ++j)
                    rep.albedo[j] = get(first_albedo + j, l);
                for (uint32_t k = 0; k < s.stage; ++k)
                    for (uint32_t j = 0; j < AnswerRows; ++j)
                        rep.answers[k * AnswerRows + j] = in[(first_answer + k * AnswerRows + j) * width + l];
            }
            lamina_vec3 wi{ get(0, l), get(1, l), get(2, l) }, wo{ 0.f, 0.f, 1.f };
            if constexpr (Wo)
                wo = lamina_vec3{ get(3, l), get(4, l), get(5, l) };
            float u[3] = { 0.f, 0.f, 0.f };
            if constexpr (Smp)
                for (uint32_t i = 0; i < 3; ++i)
                    u[i] = get((Wo ? 6 : 3) + i, l);
            uint32_t r = First;
            if constexpr (is_spectral_v<Spectrum>)
                for (int i = 0; i < 4; ++i)
                    c.wavelengths[i] = get(r++, l);
            for (size_t k = 0; k < n_slots; ++k) {
                uint32_t n = self->m_slots[k].second ? 1 : Channels;
                for (uint32_t j = 0; j < n; ++j)
                    slots[4 * k + j] = get(r++, l);
            }
            lamina_spectrum value;
            float pdf = 0.f;
            lamina_bsdf_sample bs;
            lamina_status st;
            if constexpr (OpK == OpEvalPdf)
                st = lamina_eval_pdf(self->m_material, &c, wi, wo, &value, &pdf);
            else if constexpr (OpK == OpSample)
                st = lamina_sample(self->m_material, &c, wi, u[0], u[1], u[2], &bs);
            else
                st = lamina_eval_pdf_sample(self->m_material, &c, wi, wo, u[0], u[1], u[2], &value, &pdf, &bs);
            if (ext && !last) {
                // A round before the last: its requests (flags 0: none).
                out[l] = rep.flags;
                for (uint32_t j = 0; j < 6; ++j) {
                    put(1 + j, l, rep.eval_request[j]);
                    put(7 + j, l, rep.sample_request[j]);
                }
                continue;
            }
            // A call the rounds did not answer (none by the bound that
            // tests/external_calls.rs checks): a zero value, no sample.
            if (st != LAMINA_OK || (ext && rep.missed))
                continue;
            uint32_t o = 0;
            if constexpr (Wo) {
                for (uint32_t j = 0; j < Channels; ++j)
                    put(o++, l, value.v[j]);
                put(o++, l, pdf);
            }
            if constexpr (Smp) {
                if (bs.pdf > 0.f) {
                    put(o + 0, l, bs.wo.x);
                    put(o + 1, l, bs.wo.y);
                    put(o + 2, l, bs.wo.z);
                    put(o + 3, l, bs.pdf);
                    put(o + 4, l, bs.eta);
                    out[(o + 5) * width + l] = bs.sampled_type;
                    out[(o + 6) * width + l] = bs.sampled_component;
                    for (uint32_t j = 0; j < Channels; ++j)
                        put(o + 7 + j, l, bs.weight.v[j]);
                }
            }
        }
    }

    /// Rounds of record and replay of a query over a nested Mitsuba BSDF,
    /// each answering the first eval_pdf and the first sample call not yet
    /// answered: eval_pdf 1; sample and both 2 under any number of layers
    /// (the eval part's call and the base's sample in the first round, then
    /// the whole stack's eval_pdf at the sampled direction, for the weight:
    /// lamina weights a sample once, at the top; tests/external_calls.rs
    /// checks it).
    uint32_t external_rounds(uint32_t op) const { return op == OpEvalPdf || m_ext_layers == 0 ? 1 : 2; }

    /// The component index the base of `layers` coats is queried with
    /// (coating.rs's inner_context once per layer; tests/external_calls.rs
    /// checks the rule).
    static uint32_t base_component(uint32_t c, uint32_t layers) {
        for (uint32_t i = 0; i < layers; ++i)
            c = c == UINT32_MAX ? UINT32_MAX : c == 0 ? UINT32_MAX - 1 : c - 1;
        return c;
    }

    /// Rows of a round's requests: flags (1: an eval_pdf, 2: a sample),
    /// the eval_pdf's wi and wo, the sample's wi, u1 and u2.
    static constexpr uint32_t RequestRows = 13;
    /// Rows of a round's answers: the requests again (matched by value in
    /// the later rounds), the eval_pdf's value (Channels) and pdf, the
    /// sample's wo, pdf, eta, type, component and weight (Channels).
    static constexpr uint32_t EvalAnswer = RequestRows, SampleAnswer = EvalAnswer + Channels + 1;
    static constexpr uint32_t AnswerRows = SampleAnswer + 7 + Channels;
    /// At most this many rounds (16 layers, MAX_LAYERS in coating.rs).
    static constexpr uint32_t MaxRounds = 1 + 16;

    /// One lane's replay of a query over a nested Mitsuba BSDF: what the
    /// external callbacks (jit_external_*) answer from and record into.
    struct Replay {
        uint32_t round = 0;
        /// The context every call must carry (the query's, shifted).
        uint32_t mode = 0, type_mask = 0, component = 0;
        /// Whether a call found no answer (the result is not final).
        bool missed = false;
        float albedo[4] = {};
        /// The rows of the earlier rounds, AnswerRows per round.
        uint32_t answers[MaxRounds * AnswerRows];
        /// This round's requests.
        uint32_t flags = 0;
        float eval_request[6] = {}, sample_request[6] = {};

        float at(const uint32_t *a, uint32_t j) const {
            float x;
            std::memcpy(&x, a + j, 4);
            return x;
        }
        /// The answer rows of the round that recorded this call (the same
        /// kind and the same bits), or NULL: then the call is recorded if
        /// it is this round's first of its kind.
        const uint32_t *next(const lamina_context *c, uint32_t kind, const float *req) {
            if (c->mode != mode || c->type_mask != type_mask || c->component != component)
                return nullptr; // another context than the shim evaluates with: a failure
            const uint32_t first = kind == 1 ? 1 : 7;
            for (uint32_t k = 0; k < round; ++k) {
                const uint32_t *a = answers + k * AnswerRows;
                if ((a[0] & kind) && std::memcmp(a + first, req, 24) == 0)
                    return a;
            }
            missed = true;
            if (!(flags & kind)) {
                flags |= kind;
                std::memcpy(kind == 1 ? eval_request : sample_request, req, 24);
            }
            return nullptr;
        }
    };

    static lamina_status jit_external_eval_pdf(const void *, const lamina_context *c, lamina_vec3 wi,
                                               lamina_vec3 wo, lamina_spectrum *value, float *pdf) {
        Replay *r = static_cast<Replay *>(const_cast<void *>(c->user));
        float req[6] = { wi.x, wi.y, wi.z, wo.x, wo.y, wo.z };
        const uint32_t *a = r ? r->next(c, 1, req) : nullptr;
        if (!a)
            return LAMINA_ERROR_ARGUMENT;
        for (uint32_t j = 0; j < 4; ++j)
            value->v[j] = j < Channels ? r->at(a, EvalAnswer + j) : 0.f;
        *pdf = r->at(a, EvalAnswer + Channels);
        return LAMINA_OK;
    }

    static lamina_status jit_external_sample(const void *, const lamina_context *c, lamina_vec3 wi, float u1,
                                             float u2x, float u2y, lamina_bsdf_sample *out) {
        Replay *r = static_cast<Replay *>(const_cast<void *>(c->user));
        float req[6] = { wi.x, wi.y, wi.z, u1, u2x, u2y };
        const uint32_t *a = r ? r->next(c, 2, req) : nullptr;
        if (!a)
            return LAMINA_ERROR_ARGUMENT;
        a += SampleAnswer;
        out->wo = lamina_vec3{ r->at(a, 0), r->at(a, 1), r->at(a, 2) };
        out->pdf = r->at(a, 3);
        out->eta = r->at(a, 4);
        out->sampled_type = a[5];
        out->sampled_component = a[6];
        for (uint32_t j = 0; j < 4; ++j)
            out->weight.v[j] = j < Channels ? r->at(a, 7 + j) : 0.f;
        return LAMINA_OK;
    }

    static lamina_status jit_external_albedo(const void *, const lamina_context *c, lamina_spectrum *out) {
        const Replay *r = static_cast<const Replay *>(c->user);
        if (!r)
            return LAMINA_ERROR_ARGUMENT;
        for (uint32_t j = 0; j < 4; ++j)
            out->v[j] = j < Channels ? r->albedo[j] : 0.f;
        return LAMINA_OK;
    }

    /// Dr.Jit's answers to one round's requests (whose flags are zero in
    /// the lanes that are done): the nested BSDF evaluated and sampled at
    /// the coat's shading point with wi replaced, as the scalar variants'
    /// callbacks do per query, each masked by its flag.
    std::vector<lamina_jit::U32> jit_answer(const std::vector<lamina_jit::U32> &req, const BSDFContext &ctx,
                                            const SurfaceInteraction3f &si) const {
        using U = lamina_jit::U32;
        UInt32 flags(req[0]);
        Mask is_eval = dr::neq(flags & 1u, 0u), is_sample = dr::neq(flags & 2u, 0u);
        BSDFContext nctx(ctx.mode, ctx.type_mask, base_component(ctx.component, m_ext_layers));
        SurfaceInteraction3f se = si, ss = si;
        se.wi = Vector3f(jit_float(req[1]), jit_float(req[2]), jit_float(req[3]));
        ss.wi = Vector3f(jit_float(req[7]), jit_float(req[8]), jit_float(req[9]));
        Vector3f wo(jit_float(req[4]), jit_float(req[5]), jit_float(req[6]));
        auto [v, p] = m_ext->eval_pdf(nctx, se, wo, is_eval);
        auto [bs, w] = m_ext->sample(nctx, ss, jit_float(req[10]), Point2f(jit_float(req[11]), jit_float(req[12])),
                                     is_sample);
        UnpolarizedSpectrum uv = unpolarized_spectrum(v), uw = unpolarized_spectrum(w);
        auto bits = [](const Float &x) { return dr::reinterpret_array<U>(lamina_jit::F32::borrow(x.index())); };
        auto ubits = [](const UInt32 &x) { return U::borrow(x.index()); };
        std::vector<U> out(req.begin(), req.end());
        for (uint32_t j = 0; j < Channels; ++j)
            out.push_back(bits(uv[j]));
        out.push_back(bits(p));
        for (const U &x : { bits(bs.wo.x()), bits(bs.wo.y()), bits(bs.wo.z()), bits(bs.pdf), bits(bs.eta),
                            ubits(bs.sampled_type), ubits(bs.sampled_component) })
            out.push_back(x);
        for (uint32_t j = 0; j < Channels; ++j)
            out.push_back(bits(uw[j]));
        return out;
    }

    static Float jit_float(const lamina_jit::U32 &bits) {
        return Float(dr::reinterpret_array<lamina_jit::F32>(bits));
    }

    static Spectrum jit_spectrum(const std::vector<lamina_jit::U32> &out, size_t first) {
        UnpolarizedSpectrum r;
        for (uint32_t j = 0; j < Channels; ++j)
            r[j] = jit_float(out[first + j]);
        return r;
    }

    /// The sample rows from `first` as Mitsuba's record (pdf 0: no sample).
    static std::pair<BSDFSample3f, Spectrum> jit_sample(const std::vector<lamina_jit::U32> &out, size_t first) {
        BSDFSample3f bs = dr::zeros<BSDFSample3f>();
        bs.wo = Vector3f(jit_float(out[first]), jit_float(out[first + 1]), jit_float(out[first + 2]));
        bs.pdf = jit_float(out[first + 3]);
        bs.eta = jit_float(out[first + 4]);
        bs.sampled_type = UInt32(out[first + 5]);
        bs.sampled_component = UInt32(out[first + 6]);
        return { bs, jit_spectrum(out, first + 7) };
    }

    /// Register a texture-valued parameter.
    void add_texture(const std::string &name, ref<Texture> tex, bool scalar) {
        m_names.push_back(name);
        m_textures.push_back(tex);
        m_scalar.push_back(scalar);
    }

    /// Plain fields: present ones only, so lamina's defaults apply.
    void read_fields(const Properties &props, const std::vector<lamina_shim::Field> &fields) {
        using K = lamina_shim::Kind;
        for (const lamina_shim::Field &f : fields) {
            const char *n = f.name.c_str();
            if (!props.has_property(n))
                continue;
            std::string key = std::string(",\"") + n + "\":";
            switch (f.kind) {
                case K::Spectrum: add_texture(n, props.get_texture<Texture>(n), false); break;
                case K::UnboundedSpectrum: add_texture(n, props.get_unbounded_texture<Texture>(n), false); break;
                case K::Scalar: add_texture(n, props.get_unbounded_texture<Texture>(n), true); break;
                case K::Number:
                    m_fixed += key + number(n, props.type(n) == Properties::Type::Integer
                                                        ? (double) props.get<int64_t>(n)
                                                        : props.get<double>(n));
                    break;
                case K::Bool: m_fixed += key + (props.get<bool>(n) ? "true" : "false"); break;
                case K::Choice:
                    m_fixed += key + lamina_shim::json_string(string::to_lower(props.get<std::string_view>(n)));
                    break;
                case K::Text: m_fixed += key + lamina_shim::json_string(props.get<std::string_view>(n)); break;
                case K::Ior: m_fixed += key + number(n, ior(props, n, 1.f)); break;
            }
        }
    }

    /// A conductor's complex IOR: eta/k textures, or Mitsuba's named
    /// conductors (data/ior/<name>.{eta,k}.spd), so spectral variants see the
    /// per-wavelength data and RGB variants the same values as Mitsuba's
    /// conductors. Left out when the model is given a dielectric IOR.
    void read_conductor(const Properties &props) {
        bool dielectric = props.has_property("int_ior") || props.has_property("ext_ior");
        bool conductor = props.has_property("eta") || props.has_property("k") || props.has_property("material");
        if (dielectric) {
            if (conductor)
                Throw("%s: give either a conductor ('eta'/'k' or 'material') or a dielectric ('int_ior'/'ext_ior'), "
                      "not both", m_type);
            return;
        }
        std::string_view material = props.get<std::string_view>("material", "none");
        if (material == "none") {
            add_texture("eta", props.get_unbounded_texture<Texture>("eta", 0.f), false);
            add_texture("k", props.get_unbounded_texture<Texture>("k", 1.f), false);
        } else {
            if (props.has_property("eta") || props.has_property("k"))
                Throw("%s: give either 'eta'/'k' or 'material', not both", m_type);
            try {
                auto [eta, k] = complex_ior_from_file<Spectrum, Texture>(material);
                add_texture("eta", eta, false);
                add_texture("k", k, false);
            } catch (const std::exception &e) {
                Throw("%s: parameter 'material': no conductor named \"%s\" (%s)", m_type, material, e.what());
            }
        }
    }

    /// The one nested BSDF of a coating.
    void read_nested(const Properties &props) {
        for (auto &prop : props.objects()) {
            if (Base *bsdf = prop.try_get<Base>()) {
                if (m_nested)
                    Throw("%s: exactly one nested BSDF is allowed (found a second one)", m_type);
                m_nested = bsdf;
            }
        }
        if (!m_nested)
            Throw("%s: a nested BSDF (the base to coat) is required", m_type);
    }

    /// Models other than the coatings take no nested BSDF (Mitsuba would
    /// only report an unreferenced object "_arg_0").
    void reject_nested(const Properties &props) const {
        for (auto &prop : props.objects())
            if (prop.try_get<Base>())
                Throw("%s: takes no nested BSDF (only roughcoating and coating coat one)", m_type);
    }

    /// A number as JSON; a non-finite one is an error naming the parameter.
    std::string number(const std::string &name, double v) const {
        if (!std::isfinite(v))
            Throw("%s: parameter '%s' must be a finite number (got %f)", m_type, name, v);
        return lamina_shim::json_number(v);
    }

    /// Mitsuba's lookup_ior (a number or a named IOR; `def` a number or a
    /// name), its error naming the parameter.
    template <typename Default> float ior(const Properties &props, const char *name, Default def) const {
        try {
            return lookup_ior(props, name, def);
        } catch (const std::exception &e) {
            Throw("%s: parameter '%s': %s", m_type, name, e.what());
        }
    }

    /// The JSON object of this plugin (and, for a coating, of its base),
    /// registering textured parameters as slots and non-lamina bases as
    /// externals in the lists of the outermost material.
    std::string describe(std::vector<std::pair<const Texture *, bool>> &slots, std::vector<const Base *> &externals,
                         std::vector<std::string> &warnings) const {
        std::string json = "{\"type\":\"" + m_type + "\"" + m_fixed;
        for (size_t i = 0; i < m_textures.size(); ++i) {
            const Texture *tex = m_textures[i].get();
            bool constant = !tex->is_spatially_varying();
            if (m_scalar[i] && constant) {
                json += ",\"" + m_names[i] + "\":" + number(m_names[i], lamina_shim::scalar_of(tex->mean()));
                continue;
            }
            if (slots.size() >= lamina_shim::MaxSlots)
                Throw("%s: too many textured parameters in one material (at most %zu)", m_type, lamina_shim::MaxSlots);
            if (constant) {
                // Validate constant spectra once (lamina clamps slot values).
                double mean = lamina_shim::scalar_of(tex->mean());
                if (!std::isfinite(mean) || mean < 0.0)
                    Throw("%s: parameter '%s' must be a finite number >= 0 (got %f)", m_type, m_names[i], mean);
                if constexpr (!is_spectral_v<Spectrum>) {
                    // RGB: bake the constant colour into the material (no
                    // texture evaluation and no slot per query), where lamina
                    // validates and warns about it like any other constant.
                    UnpolarizedSpectrum v = tex->eval(dr::zeros<SurfaceInteraction3f>());
                    json += ",\"" + m_names[i] + "\":[" + number(m_names[i], lamina_shim::scalar_of(v[0])) + "," +
                            number(m_names[i], lamina_shim::scalar_of(v[1])) + "," +
                            number(m_names[i], lamina_shim::scalar_of(v[2])) + "]";
                    continue;
                } else {
                    // Spectral: the spectrum stays a slot (evaluated per
                    // wavelength), so its warning is raised here, with the
                    // rule of lamina's parser (material.rs, `spectrum`).
                    const std::string &n = m_names[i];
                    bool albedo_like = string::ends_with(n, "reflectance") || string::ends_with(n, "transmittance") ||
                                       n == "color";
                    float max = 0.f;
                    try { max = tex->max(); } catch (...) { }
                    if (albedo_like && max > 1.f)
                        warnings.push_back("'" + n + "' exceeds 1: the surface may reflect more light than it "
                                           "receives (energy is not conserved)");
                }
            }
            json += ",\"" + m_names[i] + "\":{\"slot\":" + std::to_string(slots.size()) + "}";
            slots.emplace_back(tex, m_scalar[i]);
        }
        if (m_nested) {
            if (auto *lamina = dynamic_cast<const LaminaBSDF *>(m_nested.get())) {
                json += ",\"base\":" + lamina->describe(slots, externals, warnings);
            } else {
                json += ",\"base\":{\"type\":\"external\",\"index\":" + std::to_string(externals.size()) + "}";
                externals.push_back(m_nested.get());
            }
        }
        return json + "}";
    }

    /// Compose the JSON description and create the lamina material.
    void rebuild() {
        std::vector<std::pair<const Texture *, bool>> slots;
        std::vector<const Base *> externals;
        std::vector<std::string> warnings;
        std::string json = describe(slots, externals, warnings);

        m_ext_flags.assign(externals.size(), {});
        std::vector<lamina_external_bsdf> table(externals.size());
        if constexpr (Jit) {
            if (!externals.empty()) {
                // Record and replay (docs/llvm.md#nested-mitsuba-bsdfs) needs a
                // bound on a query's calls of its base; the walk has none.
                if (json.find("\"mode\":\"reference\"") != std::string::npos)
                    Throw("%s: mode \"reference\" (the random walk) over a nested Mitsuba BSDF (%s) works in the "
                          "scalar variants only (the walk calls its base once per scattering event, without a "
                          "bound); use mode \"closed\" or a lamina base in %s",
                          m_type, externals[0]->class_name(), "the LLVM variants");
            }
        }
        for (size_t k = 0; k < externals.size(); ++k) {
            const Base *b = externals[k];
            for (size_t c = 0; c < b->component_count(); ++c)
                m_ext_flags[k].push_back((uint32_t) b->flags(c));
            lamina_external_bsdf &e = table[k];
            e.user = b;
            if constexpr (Jit) {
                e.eval_pdf = &LaminaBSDF::jit_external_eval_pdf;
                e.sample = &LaminaBSDF::jit_external_sample;
            } else {
                e.eval_pdf = &LaminaBSDF::external_eval_pdf;
                e.sample = &LaminaBSDF::external_sample;
            }
            e.component_count = (uint32_t) m_ext_flags[k].size();
            e.component_flags = m_ext_flags[k].data();
            e.albedo = estimate_albedo(b);
            uint32_t f = (uint32_t) b->flags();
            bool diffuse = f & (uint32_t) BSDFFlags::Diffuse, glossy = f & (uint32_t) (BSDFFlags::Glossy | BSDFFlags::Delta);
            e.diffuse_fraction = diffuse ? (glossy ? 0.5f : 1.f) : 0.f;
            // A purely diffuse base knows its albedo at each point and
            // wavelength (eval_diffuse_reflectance); others use the estimate.
            e.albedo_at = nullptr;
            if (diffuse && !glossy) {
                if constexpr (Jit)
                    e.albedo_at = &LaminaBSDF::jit_external_albedo;
                else
                    e.albedo_at = &LaminaBSDF::external_albedo;
            }
        }

        lamina_material *material = nullptr;
        char err[512];
        uint32_t mode = is_spectral_v<Spectrum> ? LAMINA_COLOR_SPECTRAL : LAMINA_COLOR_RGB;
        if (lamina_material_create_with_externals(json.c_str(), mode, table.data(), table.size(), &material, err,
                                                  sizeof(err)) != LAMINA_OK)
            Throw("%s: %s", m_type, err);
        // The layers of lamina's stack above the nested Mitsuba BSDF (there
        // is one at most: every coat has one base, other models none): one
        // component each, then the base's (an index-matched coat without
        // absorption vanishes from the stack; tests/external_calls.rs
        // checks the count).
        uint32_t layers = 0;
        if (!externals.empty()) {
            uint32_t all = 0;
            lamina_material_component_count(material, &all);
            layers = all >= m_ext_flags[0].size() ? all - (uint32_t) m_ext_flags[0].size() : 0;
        }
        if constexpr (Jit) {
            // (lamina allows 16 coats, within both bounds: a guard for changes.)
            uint32_t rows = 9 + (is_spectral_v<Spectrum> ? 4 : 0) + Channels; // the combined query, albedo
            for (const auto &sl : slots)
                rows += sl.second ? 1 : Channels;
            rows += (1 + layers) * AnswerRows;
            if (!externals.empty() && (layers + 1 > MaxRounds || rows > lamina_jit::MaxIn)) {
                lamina_material_destroy(material);
                Throw("%s: %u coats and %zu textured parameters over a nested Mitsuba BSDF (%s) need %u rounds and "
                      "%u values per query in the LLVM variants, more than the %u and %u they pass; use fewer coats "
                      "or textures",
                      m_type, layers, slots.size(), externals[0]->class_name(), layers + 1, rows, MaxRounds,
                      lamina_jit::MaxIn);
            }
        }
        lamina_material_destroy(m_material);
        m_material = material;
        m_json = json;
        char buf[1024];
        if (lamina_material_warnings(m_material, buf, sizeof(buf)) == LAMINA_OK && buf[0])
            warnings.insert(warnings.begin(), buf);
        m_warnings.clear();
        for (const std::string &w : warnings)
            m_warnings += (m_warnings.empty() ? "" : "; ") + w;
        if (!m_warnings.empty())
            Log(Warn, "%s: %s", m_type, m_warnings);
        m_slots = std::move(slots);
        m_externals.clear();
        for (const Base *b : externals)
            m_externals.emplace_back(const_cast<Base *>(b));
        m_ext = Jit && !externals.empty() ? externals[0] : nullptr;
        m_ext_layers = layers;
        m_ext_albedo = m_ext && table[0].albedo_at;

        uint32_t flags = 0, count = 0;
        lamina_material_flags(m_material, &flags);
        lamina_material_component_count(m_material, &count);
        m_flags = flags;
        m_components.clear();
        for (uint32_t i = 0; i < count; ++i) {
            uint32_t f = 0;
            lamina_material_component_flags(m_material, i, &f);
            m_components.push_back(f);
        }
    }

    /// Directional albedo of a nested Mitsuba BSDF at 45 degrees, per channel
    /// in RGB (the channel mean in spectral, where the query's wavelengths
    /// vary), from 256 stratified samples at the shading point uv = (0.5, 0.5).
    static lamina_spectrum estimate_albedo(const Base *b) {
        lamina_spectrum out{ { .5f, .5f, .5f, .5f } };
        try {
            const int n = 16;
            // The LLVM variants take the n * n samples as one array, in the
            // scalar variants' order (the same estimate).
            SurfaceInteraction3f si = dr::zeros<SurfaceInteraction3f>(Jit ? n * n : 1);
            si.n = Normal3f(0.f, 0.f, 1.f);
            si.sh_frame = Frame3f(si.n);
            si.uv = Point2f(.5f, .5f);
            si.wi = Vector3f(0.70710678f, 0.f, 0.70710678f);
            if constexpr (is_spectral_v<Spectrum>)
                si.wavelengths = Wavelength(550.f);
            BSDFContext ctx;
            double acc[4] = { 0, 0, 0, 0 };
            constexpr size_t C = dr::size_v<UnpolarizedSpectrum>;
            if constexpr (Jit) {
                std::vector<float> u1, ux, uy;
                for (int a = 0; a < n; ++a)
                    for (int c = 0; c < n; ++c) {
                        u1.push_back((a + .5f) / n);
                        ux.push_back((c + .5f) / n);
                        uy.push_back((a * 7 % n + .5f) / n);
                    }
                auto [bs, w] = b->sample(ctx, si, dr::load<Float>(u1.data(), u1.size()),
                                         Point2f(dr::load<Float>(ux.data(), ux.size()),
                                                 dr::load<Float>(uy.data(), uy.size())));
                UnpolarizedSpectrum u = unpolarized_spectrum(w);
                dr::eval(u);
                for (size_t j = 0; j < C && j < 4; ++j) {
                    std::vector<float> v(n * n);
                    for (size_t i = 0; i < v.size(); ++i)
                        v[i] = dr::width(u[j]) == 1 ? (float) dr::slice(u[j], 0) : (float) dr::slice(u[j], i);
                    for (float x : v)
                        if (std::isfinite(x))
                            acc[j] += x;
                }
            } else {
                for (int a = 0; a < n; ++a)
                    for (int c = 0; c < n; ++c) {
                        auto [bs, w] = b->sample(ctx, si, (a + .5f) / n, Point2f((c + .5f) / n, (a * 7 % n + .5f) / n));
                        UnpolarizedSpectrum u = unpolarized_spectrum(w);
                        for (size_t j = 0; j < C && j < 4; ++j)
                            if (std::isfinite((float) u[j]))
                                acc[j] += u[j];
                    }
            }
            double mean = 0.0;
            for (size_t j = 0; j < C && j < 4; ++j)
                mean += acc[j] / (n * n) / C;
            for (size_t j = 0; j < 4; ++j) {
                double v = is_spectral_v<Spectrum> ? mean : (j < C ? acc[j] / (n * n) : 0.0);
                out.v[j] = (float) std::min(1.0, std::max(0.0, v));
            }
        } catch (...) {
        }
        return out;
    }

    /// Callbacks through which lamina evaluates a nested Mitsuba BSDF: the
    /// query's user pointer is the coat's SurfaceInteraction3f, whose frame
    /// the base shares; only wi is replaced (by the refracted direction).
    /// The nested BSDF, the coat's shading point with wi replaced by the
    /// refracted direction, and the context of a callback.
    static std::tuple<const Base *, SurfaceInteraction3f, BSDFContext> nested_query(const void *user,
                                                                                 const lamina_context *c,
                                                                                 lamina_vec3 wi) {
        SurfaceInteraction3f si = *static_cast<const SurfaceInteraction3f *>(c->user);
        si.wi = Vector3f(wi.x, wi.y, wi.z);
        BSDFContext ctx(c->mode == 1 ? TransportMode::Importance : TransportMode::Radiance, c->type_mask,
                        c->component);
        return { static_cast<const Base *>(user), si, ctx };
    }

    static lamina_status external_eval_pdf(const void *user, const lamina_context *c, lamina_vec3 wi,
                                           lamina_vec3 wo, lamina_spectrum *value, float *pdf) {
        try {
            auto [b, si, ctx] = nested_query(user, c, wi);
            auto [v, p] = b->eval_pdf(ctx, si, Vector3f(wo.x, wo.y, wo.z));
            UnpolarizedSpectrum u = unpolarized_spectrum(v);
            for (size_t j = 0; j < 4; ++j)
                value->v[j] = j < dr::size_v<UnpolarizedSpectrum> ? (float) u[j] : 0.f;
            *pdf = p;
            return LAMINA_OK;
        } catch (...) {
            return LAMINA_ERROR_PANIC;
        }
    }

    static lamina_status external_albedo(const void *user, const lamina_context *c, lamina_spectrum *out) {
        try {
            const Base *b = static_cast<const Base *>(user);
            const SurfaceInteraction3f &si = *static_cast<const SurfaceInteraction3f *>(c->user);
            UnpolarizedSpectrum u = unpolarized_spectrum(b->eval_diffuse_reflectance(si));
            for (size_t j = 0; j < 4; ++j)
                out->v[j] = j < dr::size_v<UnpolarizedSpectrum> ? (float) u[j] : 0.f;
            return LAMINA_OK;
        } catch (...) {
            return LAMINA_ERROR_PANIC;
        }
    }

    static lamina_status external_sample(const void *user, const lamina_context *c, lamina_vec3 wi, float u1,
                                         float u2x, float u2y, lamina_bsdf_sample *out) {
        try {
            auto [b, si, ctx] = nested_query(user, c, wi);
            auto [bs, w] = b->sample(ctx, si, u1, Point2f(u2x, u2y));
            UnpolarizedSpectrum u = unpolarized_spectrum(w);
            out->wo = lamina_vec3{ bs.wo.x(), bs.wo.y(), bs.wo.z() };
            out->pdf = bs.pdf;
            out->eta = bs.eta;
            out->sampled_type = bs.sampled_type;
            out->sampled_component = bs.sampled_component;
            for (size_t j = 0; j < 4; ++j)
                out->weight.v[j] = j < dr::size_v<UnpolarizedSpectrum> ? (float) u[j] : 0.f;
            return LAMINA_OK;
        } catch (...) {
            return LAMINA_ERROR_PANIC;
        }
    }

    /// A lamina sample as Mitsuba's (a zero record for pdf 0: no sample).
    static std::pair<BSDFSample3f, Spectrum> to_mitsuba(const lamina_bsdf_sample &out) {
        BSDFSample3f bs = dr::zeros<BSDFSample3f>();
        if (out.pdf == 0.f)
            return { bs, 0.f };
        bs.wo = Vector3f(out.wo.x, out.wo.y, out.wo.z);
        bs.pdf = out.pdf;
        bs.eta = out.eta;
        bs.sampled_type = out.sampled_type;
        bs.sampled_component = out.sampled_component;
        return { bs, spectrum(out.weight) };
    }

    /// A query's context: inlined into every query (a few stores), the
    /// slots' textures evaluated out of line where the material has any.
    MI_INLINE lamina_context context(const BSDFContext &ctx, const SurfaceInteraction3f &si, float *slots) const {
        lamina_context c;
        c.mode = ctx.mode == TransportMode::Importance ? 1u : 0u;
        c.type_mask = ctx.type_mask;
        c.component = ctx.component;
        if constexpr (is_spectral_v<Spectrum>) {
            static_assert(dr::size_v<Wavelength> == 4, "four wavelengths per query");
            c.n_channels = (uint32_t) dr::size_v<Wavelength>;
            for (size_t i = 0; i < 4; ++i)
                c.wavelengths[i] = si.wavelengths[i];
        } else {
            c.n_channels = 3;
            for (int i = 0; i < 4; ++i)
                c.wavelengths[i] = 0.f;
        }
        if (!m_slots.empty()) {
            // Inlined in the spectral variants (14 instructions a path
            // vertex of the coat over a spectral Lambert base), out of line
            // in RGB, where inlined it cost the queries without slots 6
            // (register allocation; docs/bench.md).
            if constexpr (is_spectral_v<Spectrum>)
                slot_values(si, slots);
            else
                eval_slots(si, slots);
        }
        c.slots = slots;
        c.user = &si;
        return c;
    }

    /// The slot values of a query: each texture at `si`, four floats per
    /// slot (the channels a texture does not fill 0). The list's bounds
    /// are read once: indexed, the loop reloaded them after every texture's
    /// virtual call (docs/bench.md).
    MI_NOINLINE void eval_slots(const SurfaceInteraction3f &si, float *slots) const { slot_values(si, slots); }

    /// [`eval_slots`]'s loop, inlined where it is called.
    MI_INLINE void slot_values(const SurfaceInteraction3f &si, float *slots) const {
        constexpr size_t N = dr::size_v<UnpolarizedSpectrum> < 4 ? dr::size_v<UnpolarizedSpectrum> : 4;
        for (const auto &[texture, scalar] : m_slots) {
            if (scalar) {
                slots[0] = texture->eval_1(si);
                slots[1] = slots[2] = slots[3] = 0.f;
            } else {
                UnpolarizedSpectrum v = texture->eval(si);
                for (size_t j = 0; j < 4; ++j)
                    slots[j] = j < N ? v[j] : 0.f;
            }
            slots += 4;
        }
    }

    static lamina_vec3 vec(const Vector3f &v) { return lamina_vec3{ v.x(), v.y(), v.z() }; }

    static Spectrum spectrum(const lamina_spectrum &s) {
        UnpolarizedSpectrum r;
        for (size_t j = 0; j < dr::size_v<UnpolarizedSpectrum>; ++j)
            r[j] = s.v[j];
        return r;
    }

    /// The lamina material (first: it is what every query reads).
    lamina_material *m_material = nullptr;
    std::string m_type, m_fixed, m_json, m_warnings;
    std::vector<std::string> m_names;
    std::vector<ref<Texture>> m_textures;
    std::vector<bool> m_scalar;
    /// The nested BSDF of a coating.
    ref<Base> m_nested;
    /// Textures of the whole (flattened) stack, in slot order, and whether scalar.
    std::vector<std::pair<const Texture *, bool>> m_slots;
    /// Non-lamina BSDFs reached through lamina's external callbacks, and
    /// their component flags (lamina copies them; kept for clarity).
    std::vector<ref<Base>> m_externals;
    std::vector<std::vector<uint32_t>> m_ext_flags;
    /// The LLVM variants' nested Mitsuba BSDF (NULL without one or in the
    /// scalar variants), the coats above it, and whether its per-point
    /// albedo is passed in (a purely diffuse base, as in scalar).
    const Base *m_ext = nullptr;
    uint32_t m_ext_layers = 0;
    bool m_ext_albedo = false;

    MI_TRAVERSE_CB(Base, m_textures, m_nested)
};

namespace lamina_shim {

template <typename Float, typename Spectrum>
ref<Object> create(void *, const Properties &props) {
    const ModelSpec *spec = find_model(props.plugin_name());
    if (!spec)
        Throw("lamina: no plugin named '%s'", props.plugin_name());
    return new LaminaBSDF<Float, Spectrum>(props, *spec);
}

inline ref<Object> unsupported(void *, const Properties &props) {
    Throw("lamina plugin '%s' supports only the variants %s (not the one requested)",
          props.plugin_name(), supported_variants());
}

inline void register_model(std::string_view name, PluginRegisterFn fn) {
    using RGB = LaminaBSDF<float, Color<float, 3>>;
    using LlvmFloat = dr::DiffArray<JitBackend::LLVM, float>;
    fn(name, "scalar_rgb", RGB::Type, create<float, Color<float, 3>>);
    fn(name, "scalar_spectral", RGB::Type, create<float, mitsuba::Spectrum<float, 4>>);
    fn(name, "llvm_ad_rgb", RGB::Type, create<LlvmFloat, Color<LlvmFloat, 3>>);
    fn(name, "llvm_ad_spectral", RGB::Type, create<LlvmFloat, mitsuba::Spectrum<LlvmFloat, 4>>);
    for (const char *v : { "scalar_spectral_polarized", "llvm_ad_mono",
                           "llvm_ad_mono_polarized", "llvm_ad_spectral_polarized",
                           "cuda_ad_rgb", "cuda_ad_mono", "cuda_ad_mono_polarized", "cuda_ad_spectral",
                           "cuda_ad_spectral_polarized" })
        fn(name, v, RGB::Type, unsupported);
}

} // namespace lamina_shim

NAMESPACE_END(mitsuba)

/// Called from the Rust-exported `init_plugin` (src/lib.rs).
extern "C" void lamina_mitsuba_init_plugin(const char *name, size_t len, void *register_fn) {
    using namespace mitsuba;
    using namespace mitsuba::lamina_shim;
    std::string_view n(name, len);
    auto fn = (PluginRegisterFn) register_fn;
    try {
        if (find_model(n)) {
            register_model(n, fn);
        } else {
            std::string known;
            for (const ModelSpec &m : models())
                known += (known.empty() ? "" : ", ") + std::string(m.name);
            std::fprintf(stderr, "lamina: no plugin named '%.*s' (known: %s)\n", (int) len, name, known.c_str());
        }
    } catch (const std::exception &e) {
        std::fprintf(stderr, "lamina: registering '%.*s' failed: %s\n", (int) len, name, e.what());
    }
}
