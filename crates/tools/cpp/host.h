// The harness's Mitsuba host: instantiate any BSDF from XML and query it.
// Reached from Rust through the cxx bridge in src/ffi.rs.
#pragma once

#include "rust/cxx.h"
#include <cstdint>
#include <memory>

namespace lamina::host {

struct HostCtx;
struct HostDir;
struct HostSpec;
struct HostEval;
struct HostSample;
struct HostRand;

class HostBsdf {
public:
    virtual ~HostBsdf() = default;
    virtual HostSpec eval(const HostCtx &ctx, HostDir wi, HostDir wo, HostSpec wavelengths) const = 0;
    virtual float pdf(const HostCtx &ctx, HostDir wi, HostDir wo, HostSpec wavelengths) const = 0;
    virtual HostEval eval_pdf(const HostCtx &ctx, HostDir wi, HostDir wo, HostSpec wavelengths) const = 0;
    virtual HostSample sample(const HostCtx &ctx, HostDir wi, float u1, float u2x, float u2y,
                              HostSpec wavelengths) const = 0;

    // Batches: query i uses wi[i] and wo[i] (or u[i]) and writes out[i].
    // In the JIT variants each call is one Dr.Jit evaluation.
    virtual void eval_batch(const HostCtx &ctx, rust::Slice<const HostDir> wi, rust::Slice<const HostDir> wo,
                            HostSpec wavelengths, rust::Slice<HostSpec> out) const = 0;
    virtual void pdf_batch(const HostCtx &ctx, rust::Slice<const HostDir> wi, rust::Slice<const HostDir> wo,
                           HostSpec wavelengths, rust::Slice<float> out) const = 0;
    virtual void eval_pdf_batch(const HostCtx &ctx, rust::Slice<const HostDir> wi,
                                rust::Slice<const HostDir> wo, HostSpec wavelengths,
                                rust::Slice<HostEval> out) const = 0;
    virtual void sample_batch(const HostCtx &ctx, rust::Slice<const HostDir> wi, rust::Slice<const HostRand> u,
                              HostSpec wavelengths, rust::Slice<HostSample> out) const = 0;

    virtual uint32_t flags() const = 0;
    virtual uint32_t component_count() const = 0;
    virtual uint32_t component_flags(uint32_t index) const = 0;
    virtual uint32_t channels() const = 0;
    virtual bool is_jit() const = 0;
    virtual rust::String describe() const = 0;
};

void init_host(rust::Str plugin_dir);
void init_llvm(rust::Str libllvm);
std::unique_ptr<HostBsdf> load_bsdf(rust::Str variant, rust::Str xml);

} // namespace lamina::host
