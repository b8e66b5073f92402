/*
 * lamina.h: the C ABI of lamina (C99).
 *
 * Materials are created from JSON descriptions (the same model names, fields
 * and defaults as the Mitsuba plugins; see docs/models.md) and queried in the
 * local shading frame (z is the normal; wi towards the viewer, wo the other
 * direction, both pointing away from the surface). eval includes the cosine
 * of wo; sample returns the weight f * cos / pdf, the pdf, the lobe and eta.
 *
 * Guarantees:
 *  - every entry point is panic-safe: an internal error returns
 *    LAMINA_ERROR_PANIC, never aborts or unwinds into the caller;
 *  - a material handle is immutable after creation and may be shared by any
 *    number of threads without locking;
 *  - eval, pdf, eval_pdf, sample and their batched forms never allocate;
 *  - NaN, infinite or non-normalised directions (length off 1 by more than
 *    1e-3) give zero values, zero pdfs and failed samples, never NaN.
 */

#ifndef LAMINA_H
#define LAMINA_H

/* Generated from crates/clib/src/lib.rs by cbindgen (see cbindgen.toml); do not edit. */

#include <stddef.h>
#include <stdint.h>

// Version of this ABI; bumped on any incompatible change of `lamina.h`.
#define LAMINA_ABI_VERSION 1

// Largest number of spectral channels in a query.
#define LAMINA_MAX_CHANNELS 4

// Queries carry linear RGB (three channels).
#define LAMINA_COLOR_RGB 0

// Queries carry one channel per wavelength (up to four).
#define LAMINA_COLOR_SPECTRAL 1

// `lamina_context.component` value selecting every component.
#define LAMINA_ALL_COMPONENTS UINT32_MAX

// `lamina_context.type_mask` value enabling every lobe type.
#define LAMINA_ALL_LOBES 511

// Status code returned by every function.
typedef enum {
  LAMINA_OK = 0,
  // A required pointer argument was NULL.
  LAMINA_ERROR_NULL = 1,
  // The JSON description was malformed or named an unknown model/field.
  LAMINA_ERROR_JSON = 2,
  // A parameter value was out of range or of the wrong kind.
  LAMINA_ERROR_PARAM = 3,
  // Another argument was invalid (color mode, channel count, batch size).
  LAMINA_ERROR_ARGUMENT = 4,
  // An internal error (a bug in lamina); the call had no effect.
  LAMINA_ERROR_PANIC = 5,
} lamina_status;

// How a host passes a field of a model (`lamina_field_info.kind`).
typedef enum {
  // A spectrum in [0, 1] per channel that may vary over the surface (a
  // constant, or a slot).
  LAMINA_FIELD_TEXTURE = 0,
  // A spectrum >= 0 without the upper bound that may vary (sigma_a).
  LAMINA_FIELD_UNBOUNDED_TEXTURE = 1,
  // A number that may vary over the surface.
  LAMINA_FIELD_SCALAR_TEXTURE = 2,
  // A plain number.
  LAMINA_FIELD_NUMBER = 3,
  LAMINA_FIELD_BOOL = 4,
  // An option name, case-insensitive.
  LAMINA_FIELD_CHOICE = 5,
  // A string taken verbatim.
  LAMINA_FIELD_TEXT = 6,
  // An index of refraction: a number or a name the host may resolve.
  LAMINA_FIELD_IOR = 7,
  // As LAMINA_FIELD_IOR; the host passes it always, resolving the
  // default name (`default_value`) itself (a coat's int_ior, ext_ior).
  LAMINA_FIELD_COAT_IOR = 8,
  // Part of a conductor: `material` (a name the host may resolve) or
  // `eta` and `k` (spectra >= 0).
  LAMINA_FIELD_CONDUCTOR = 9,
  // The material under a coating (in a host, a nested BSDF).
  LAMINA_FIELD_BASE = 10,
  // An index into the host's list of external BSDFs.
  LAMINA_FIELD_INDEX = 11,
} lamina_field_kind;

// An immutable material created from JSON.
typedef struct lamina_material lamina_material;

// One field of a model, as declared by lamina (the same declarations make
// the docs' model table and the JSON parser's list of known fields).
// The strings are static and NUL-terminated.
typedef struct {
  const char *name;
  lamina_field_kind kind;
  // The documented default, as the docs show it (e.g. `0.5`, `"bk7"`
  // with its quotes, `required`, or `—` where there is none).
  const char *default_value;
} lamina_field_info;

// Per-call inputs besides the directions.
typedef struct {
  // 0: radiance (from the camera), 1: importance (from the lights).
  uint32_t mode;
  // Allowed lobe types (`LAMINA_ALL_LOBES` for all; Mitsuba's BSDFFlags bits).
  uint32_t type_mask;
  // Component index, or `LAMINA_ALL_COMPONENTS`.
  uint32_t component;
  // Number of channels: 3 in RGB mode, 1..4 wavelengths in spectral mode.
  uint32_t n_channels;
  // Wavelengths in nm (spectral mode only).
  float wavelengths[4];
  // Slot values: `LAMINA_MAX_CHANNELS` floats per slot declared in the JSON
  // (`{"slot": n}`), a scalar in the first. May be NULL when the material
  // has no slots.
  const float *slots;
  // Opaque per-query pointer, handed unchanged to the callbacks of
  // external BSDFs (e.g. the renderer's shading point). May be NULL.
  const void *user;
} lamina_context;

// A direction in the local shading frame (z is the normal).
typedef struct {
  float x;
  float y;
  float z;
} lamina_vec3;

// Channel values: RGB in `v[0..3]`, or one value per wavelength.
typedef struct {
  float v[4];
} lamina_spectrum;

// Callback of an external BSDF: f·|cos θo| into `value` and the pdf of
// sampling `wo` into `pdf`.
typedef lamina_status (*lamina_external_eval_pdf_fn)(const void *user,
                                                     const lamina_context *ctx,
                                                     lamina_vec3 wi,
                                                     lamina_vec3 wo,
                                                     lamina_spectrum *value,
                                                     float *pdf);

// The result of `lamina_sample`. `pdf == 0` means no direction was drawn.
typedef struct {
  lamina_vec3 wo;
  // Solid-angle density of `wo`.
  float pdf;
  // Relative IOR along the path (1 for reflection).
  float eta;
  // The lobe type drawn (one BSDFFlags bit).
  uint32_t sampled_type;
  uint32_t sampled_component;
  // f · |cos θo| / pdf.
  lamina_spectrum weight;
} lamina_bsdf_sample;

// Callback of an external BSDF: sample a direction (pdf 0 on failure).
typedef lamina_status (*lamina_external_sample_fn)(const void *user,
                                                   const lamina_context *ctx,
                                                   lamina_vec3 wi,
                                                   float u1,
                                                   float u2x,
                                                   float u2y,
                                                   lamina_bsdf_sample *out);

// Optional callback of an external BSDF: its hemispherical albedo at the
// query's shading point and wavelengths (better than the constant estimate
// where the base is textured or the query spectral).
typedef lamina_status (*lamina_external_albedo_fn)(const void *user,
                                                   const lamina_context *ctx,
                                                   lamina_spectrum *out);

// A BSDF of the host renderer, usable as the base of a coating: the JSON
// `{"type": "external", "index": i}` refers to `externals[i]` of
// `lamina_material_create_with_externals`. The callbacks receive `user`, a
// context whose `user` is the query's, and lamina's conventions (local
// frame, eval includes the cosine, a failed sample has pdf 0). They must be
// thread-safe, must not unwind (catch exceptions and return a non-zero
// status: lamina then treats the value as zero or the sample as failed),
// and `user` must outlive the material.
typedef struct {
  const void *user;
  lamina_external_eval_pdf_fn eval_pdf;
  lamina_external_sample_fn sample;
  // Number of entries of `component_flags`.
  uint32_t component_count;
  // Lobe flags of each component (Mitsuba's BSDFFlags bits).
  const uint32_t *component_flags;
  // Estimate of the hemispherical albedo per channel (sampling weights,
  // internal reflection series of the coating above).
  lamina_spectrum albedo;
  // How diffuse the reflection is: 1 Lambertian, 0 glossy.
  float diffuse_fraction;
  // Per-query albedo, or NULL to use `albedo`.
  lamina_external_albedo_fn albedo_at;
} lamina_external_bsdf;

#ifdef __cplusplus
extern "C" {
#endif // __cplusplus

// The library version as a NUL-terminated string (e.g. "0.1.0").
const char *lamina_version(void);

// `LAMINA_ABI_VERSION` of the library actually loaded.
uint32_t lamina_abi_version(void);

// How many models lamina has (each a JSON `type`; all but `external` are
// also Mitsuba plugins).
uint32_t lamina_model_count(void);

// The JSON `type` of model `model` (0 .. lamina_model_count() - 1) as a
// static NUL-terminated string, or NULL past the end.
const char *lamina_model_name(uint32_t model);

// How many fields model `model` declares (0 past the end).
uint32_t lamina_model_field_count(uint32_t model);

// Field `field` of model `model` into `*out`; LAMINA_ERROR_ARGUMENT past
// the end of either.
lamina_status lamina_model_field(uint32_t model, uint32_t field, lamina_field_info *out);

// Create a material from a NUL-terminated JSON description, e.g.
// `{"type": "torrancesparrow", "alpha": 0.2, "eta": 0.2, "k": 3.9}`.
// `color_mode` is `LAMINA_COLOR_RGB` or `LAMINA_COLOR_SPECTRAL`.
// On success stores a handle in `*out`; on failure stores NULL and writes a
// message naming the offending field into `err` (at most `err_len` bytes,
// NUL-terminated; `err` may be NULL).
lamina_status lamina_material_create(const char *json,
                                     uint32_t color_mode,
                                     lamina_material **out,
                                     char *err,
                                     size_t err_len);

// `lamina_material_create` for descriptions with external bases:
// `externals` holds `n_externals` host BSDFs (copied; may be NULL when 0).
lamina_status lamina_material_create_with_externals(const char *json,
                                                    uint32_t color_mode,
                                                    const lamina_external_bsdf *externals,
                                                    size_t n_externals,
                                                    lamina_material **out,
                                                    char *err,
                                                    size_t err_len);

// Destroy a material (NULL is ignored).
void lamina_material_destroy(lamina_material *material);

// Union of the lobe flags of a material (Mitsuba's BSDFFlags bits).
lamina_status lamina_material_flags(const lamina_material *material, uint32_t *out);

// Number of components (lobes that can be selected by index).
lamina_status lamina_material_component_count(const lamina_material *material, uint32_t *out);

// Flags of component `index`.
lamina_status lamina_material_component_flags(const lamina_material *material,
                                              uint32_t index,
                                              uint32_t *out);

// Warnings about the material's parameters (e.g. a reflectance above 1),
// one per line, written NUL-terminated into `buf` (truncated to `len`);
// an empty string when there are none.
lamina_status lamina_material_warnings(const lamina_material *material, char *buf, size_t len);

// Number of slots a query on this material must supply in `slots`.
lamina_status lamina_material_slot_count(const lamina_material *material, uint32_t *out);

// f(wi, wo) · |cos θo| into `*out`.
lamina_status lamina_eval(const lamina_material *material,
                          const lamina_context *ctx,
                          lamina_vec3 wi,
                          lamina_vec3 wo,
                          lamina_spectrum *out);

// Solid-angle density of sampling `wo` from `wi` into `*out`.
lamina_status lamina_pdf(const lamina_material *material,
                         const lamina_context *ctx,
                         lamina_vec3 wi,
                         lamina_vec3 wo,
                         float *out);

// `lamina_eval` and `lamina_pdf` in one call.
lamina_status lamina_eval_pdf(const lamina_material *material,
                              const lamina_context *ctx,
                              lamina_vec3 wi,
                              lamina_vec3 wo,
                              lamina_spectrum *out_value,
                              float *out_pdf);

// Sample a direction from `wi` with random numbers `u1` (lobe choice) and
// `(u2x, u2y)` (direction), all in [0, 1). A failed sample is `LAMINA_OK`
// with `out->pdf == 0` and a zero weight.
lamina_status lamina_sample(const lamina_material *material,
                            const lamina_context *ctx,
                            lamina_vec3 wi,
                            float u1,
                            float u2x,
                            float u2y,
                            lamina_bsdf_sample *out);

// `lamina_eval_pdf` at `wo` and `lamina_sample` from `wi` in one call
// (what a path tracer needs at a vertex: the light connection and the
// continuation), with the material bound once; the results are those of
// the two calls.
lamina_status lamina_eval_pdf_sample(const lamina_material *material,
                                     const lamina_context *ctx,
                                     lamina_vec3 wi,
                                     lamina_vec3 wo,
                                     float u1,
                                     float u2x,
                                     float u2y,
                                     lamina_spectrum *out_value,
                                     float *out_pdf,
                                     lamina_bsdf_sample *out_sample);

// Batched `lamina_eval_pdf` over `n` direction pairs. `slots`, when not
// NULL, holds per-item slot values (`slot_count * LAMINA_MAX_CHANNELS`
// floats per item) and overrides `ctx->slots`. `out_pdf` may be NULL.
// `n == 0` is a no-op.
lamina_status lamina_eval_batch(const lamina_material *material,
                                const lamina_context *ctx,
                                size_t n,
                                const lamina_vec3 *wi,
                                const lamina_vec3 *wo,
                                const float *slots,
                                lamina_spectrum *out_value,
                                float *out_pdf);

// Batched `lamina_sample`: `u` holds three random numbers per item
// (u1, u2x, u2y). `slots` as in `lamina_eval_batch`.
lamina_status lamina_sample_batch(const lamina_material *material,
                                  const lamina_context *ctx,
                                  size_t n,
                                  const lamina_vec3 *wi,
                                  const float *u,
                                  const float *slots,
                                  lamina_bsdf_sample *out);

#ifdef __cplusplus
}  // extern "C"
#endif  // __cplusplus

#endif  /* LAMINA_H */
