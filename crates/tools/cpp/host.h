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

class HostBsdf {
public:
    virtual ~HostBsdf() = default;
    virtual HostSpec eval(const HostCtx &ctx, HostDir wi, HostDir wo, HostSpec wavelengths) const = 0;
    virtual float pdf(const HostCtx &ctx, HostDir wi, HostDir wo, HostSpec wavelengths) const = 0;
    virtual HostEval eval_pdf(const HostCtx &ctx, HostDir wi, HostDir wo, HostSpec wavelengths) const = 0;
    virtual HostSample sample(const HostCtx &ctx, HostDir wi, float u1, float u2x, float u2y,
                              HostSpec wavelengths) const = 0;
    virtual uint32_t flags() const = 0;
    virtual uint32_t component_count() const = 0;
    virtual uint32_t component_flags(uint32_t index) const = 0;
    virtual uint32_t channels() const = 0;
    virtual rust::String describe() const = 0;
};

void init_host(rust::Str plugin_dir);
std::unique_ptr<HostBsdf> load_bsdf(rust::Str variant, rust::Str xml);

} // namespace lamina::host
