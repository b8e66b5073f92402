/* The C ABI from the foreign side (compiled and run by tests/c_abi.rs).
 *
 * 1. Creates materials from JSON, evaluates and samples them at fixed
 *    queries and prints the results ("value" lines) for the Rust test to
 *    compare against the Rust API and the Mitsuba plugin.
 * 2. Exercises every error path and checks the status and the message.
 * 3. Checks the batched forms against the single calls.
 * 4. Shares one handle between threads and checks every thread sees the
 *    single-threaded values.
 * Prints "FAIL: ..." lines and exits 1 on any mismatch, "c_abi: N checks passed" otherwise. */
#include "lamina.h"

#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int g_failures = 0, g_checks = 0;

#define CHECK(cond, ...)                                                                           \
    do {                                                                                           \
        ++g_checks;                                                                                \
        if (!(cond)) {                                                                             \
            ++g_failures;                                                                          \
            printf("FAIL: line %d: ", __LINE__);                                                   \
            printf(__VA_ARGS__);                                                                   \
            printf("\n");                                                                          \
        }                                                                                          \
    } while (0)

static lamina_context rgb_context(void) {
    lamina_context c;
    memset(&c, 0, sizeof(c));
    c.mode = 0;
    c.type_mask = LAMINA_ALL_LOBES;
    c.component = LAMINA_ALL_COMPONENTS;
    c.n_channels = 3;
    c.slots = NULL;
    return c;
}

static lamina_vec3 dir(float theta_deg, float phi_deg) {
    float t = theta_deg * 3.14159265f / 180.f, p = phi_deg * 3.14159265f / 180.f;
    lamina_vec3 v = { sinf(t) * cosf(p), sinf(t) * sinf(p), cosf(t) };
    return v;
}

/* The materials whose values the Rust side re-computes (same order there). */
static const char *MATERIALS[] = {
    "{\"type\": \"lambert\", \"reflectance\": [0.2, 0.5, 0.8]}",
    "{\"type\": \"torrancesparrow\", \"distribution\": \"ggx\", \"alpha\": 0.3, "
    "\"eta\": [0.2, 0.9, 1.1], \"k\": [3.9, 2.4, 2.2]}",
    "{\"type\": \"torrancesparrow\", \"distribution\": \"beckmann\", \"alpha_u\": 0.1, \"alpha_v\": 0.4, "
    "\"masking\": \"vcavity\", \"int_ior\": 1.5}",
    "{\"type\": \"roughcoating\", \"alpha\": 0.05, \"distribution\": \"ggx\", \"base\": {\"type\": \"roughcoating\", "
    "\"alpha\": 0.3, \"int_ior\": 1.7, \"ext_ior\": 1.5046, \"sigma_a\": [0.2, 0.5, 1.0], \"base\": {\"type\": \"torrancesparrow\", "
    "\"alpha\": 0.2, \"eta\": [0.2, 0.9, 1.1], \"k\": [3.9, 2.4, 2.2]}}}",
};
#define N_MATERIALS (sizeof(MATERIALS) / sizeof(MATERIALS[0]))

static void print_values(void) {
    float wi_deg[] = { 0.f, 30.f, 60.f, 80.f };
    float wo_deg[] = { 0.f, 25.f, 50.f, 75.f, 89.f };
    for (size_t m = 0; m < N_MATERIALS; ++m) {
        lamina_material *mat = NULL;
        char err[256];
        lamina_status s = lamina_material_create(MATERIALS[m], LAMINA_COLOR_RGB, &mat, err, sizeof(err));
        CHECK(s == LAMINA_OK && mat != NULL, "create %s: %d %s", MATERIALS[m], (int) s, err);
        if (!mat)
            continue;
        lamina_context c = rgb_context();
        for (int i = 0; i < 4; ++i) {
            for (int o = 0; o < 5; ++o) {
                lamina_vec3 wi = dir(wi_deg[i], 10.f), wo = dir(wo_deg[o], 190.f + 20.f * o);
                lamina_spectrum v;
                float pdf = -1.f;
                CHECK(lamina_eval_pdf(mat, &c, wi, wo, &v, &pdf) == LAMINA_OK, "eval_pdf");
                printf("value eval %zu %.9g %.9g %.9g %.9g %.9g %.9g %.9g %.9g %.9g %.9g\n", m, wi.x, wi.y,
                       wi.z, wo.x, wo.y, wo.z, v.v[0], v.v[1], v.v[2], pdf);
            }
            for (int k = 0; k < 4; ++k) {
                lamina_bsdf_sample bs;
                float u1 = 0.1f + 0.2f * k, u2x = 0.15f + 0.2f * k, u2y = 0.8f - 0.17f * k;
                lamina_vec3 wi = dir(wi_deg[i], 10.f);
                CHECK(lamina_sample(mat, &c, wi, u1, u2x, u2y, &bs) == LAMINA_OK, "sample");
                printf("value sample %zu %.9g %.9g %.9g %.9g %.9g %.9g %.9g %.9g %.9g %.9g %.9g %.9g %.9g "
                       "%u\n",
                       m, wi.x, wi.y, wi.z, u1, u2x, u2y, bs.wo.x, bs.wo.y, bs.wo.z, bs.pdf, bs.weight.v[0],
                       bs.weight.v[1], bs.weight.v[2], bs.sampled_type);
            }
        }
        lamina_material_destroy(mat);
    }
}

static void expect_error(const char *json, uint32_t mode, lamina_status expected, const char *needle) {
    lamina_material *mat = (lamina_material *) 0x1;
    char err[256] = "";
    lamina_status s = lamina_material_create(json, mode, &mat, err, sizeof(err));
    CHECK(s == expected, "create(%s): status %d, expected %d (%s)", json ? json : "NULL", (int) s,
          (int) expected, err);
    CHECK(mat == NULL, "create(%s) must store NULL on failure", json ? json : "NULL");
    CHECK(strstr(err, needle) != NULL, "create(%s): message '%s' does not name '%s'", json ? json : "NULL",
          err, needle);
}

static void error_paths(void) {
    expect_error(NULL, LAMINA_COLOR_RGB, LAMINA_ERROR_NULL, "json");
    expect_error("{\"type\": \"lambert\"", LAMINA_COLOR_RGB, LAMINA_ERROR_JSON, "malformed JSON");
    expect_error("[1, 2]", LAMINA_COLOR_RGB, LAMINA_ERROR_JSON, "object");
    expect_error("{\"reflectance\": 0.5}", LAMINA_COLOR_RGB, LAMINA_ERROR_JSON, "type");
    expect_error("{\"type\": \"plastic\"}", LAMINA_COLOR_RGB, LAMINA_ERROR_JSON, "plastic");
    expect_error("{\"type\": \"lambert\", \"albedo\": 0.5}", LAMINA_COLOR_RGB, LAMINA_ERROR_JSON, "albedo");
    expect_error("{\"type\": \"lambert\", \"reflectance\": -0.5}", LAMINA_COLOR_RGB, LAMINA_ERROR_PARAM,
                 "reflectance");
    expect_error("{\"type\": \"lambert\", \"reflectance\": \"red\"}", LAMINA_COLOR_RGB, LAMINA_ERROR_PARAM,
                 "reflectance");
    expect_error("{\"type\": \"lambert\", \"reflectance\": [0.1, 0.2, 0.3]}", LAMINA_COLOR_SPECTRAL,
                 LAMINA_ERROR_PARAM, "reflectance");
    expect_error("{\"type\": \"torrancesparrow\", \"alpha\": -0.1}", LAMINA_COLOR_RGB, LAMINA_ERROR_PARAM,
                 "alpha");
    expect_error("{\"type\": \"torrancesparrow\", \"int_ior\": 0}", LAMINA_COLOR_RGB, LAMINA_ERROR_PARAM,
                 "int_ior");
    expect_error("{\"type\": \"torrancesparrow\", \"distribution\": \"phong\"}", LAMINA_COLOR_RGB,
                 LAMINA_ERROR_PARAM, "distribution");
    expect_error("{\"type\": \"lambert\"}", 7, LAMINA_ERROR_ARGUMENT, "color_mode");

    /* NULL out pointer. */
    char err[128] = "";
    CHECK(lamina_material_create("{\"type\": \"lambert\"}", LAMINA_COLOR_RGB, NULL, err, sizeof(err)) ==
              LAMINA_ERROR_NULL,
          "NULL out");
    /* A message buffer too small is truncated, not overrun. */
    lamina_material *m = NULL;
    char tiny[8];
    memset(tiny, 'x', sizeof(tiny));
    lamina_material_create("{\"type\": \"nonexistent\"}", LAMINA_COLOR_RGB, &m, tiny, sizeof(tiny));
    CHECK(tiny[7] == '\0', "message must be NUL-terminated within err_len");

    /* Query-time errors. */
    lamina_material_create("{\"type\": \"lambert\", \"reflectance\": {\"slot\": 0}}", LAMINA_COLOR_RGB, &m,
                           err, sizeof(err));
    CHECK(m != NULL, "slot material: %s", err);
    uint32_t slots = 0;
    CHECK(lamina_material_slot_count(m, &slots) == LAMINA_OK && slots == 1, "slot count %u", slots);
    lamina_context c = rgb_context();
    lamina_spectrum v;
    float pdf;
    lamina_vec3 z = { 0.f, 0.f, 1.f };
    CHECK(lamina_eval(m, &c, z, z, &v) == LAMINA_ERROR_NULL, "missing slots must be an error");
    float slot_values[4] = { 0.25f, 0.5f, 1.f, 0.f };
    c.slots = slot_values;
    CHECK(lamina_eval(m, &c, z, z, &v) == LAMINA_OK && fabsf(v.v[1] - 0.5f / 3.14159265f) < 1e-6f,
          "slot value used: %g", v.v[1]);
    c.n_channels = 4;
    CHECK(lamina_eval(m, &c, z, z, &v) == LAMINA_ERROR_ARGUMENT, "RGB material with 4 channels");
    c.n_channels = 3;
    CHECK(lamina_eval(NULL, &c, z, z, &v) == LAMINA_ERROR_NULL, "NULL material");
    CHECK(lamina_eval(m, NULL, z, z, &v) == LAMINA_ERROR_NULL, "NULL context");
    CHECK(lamina_eval(m, &c, z, z, NULL) == LAMINA_ERROR_NULL, "NULL out");
    CHECK(lamina_pdf(m, &c, z, z, NULL) == LAMINA_ERROR_NULL, "NULL pdf out");
    CHECK(lamina_eval_pdf(m, &c, z, z, &v, NULL) == LAMINA_ERROR_NULL, "NULL eval_pdf out");
    CHECK(lamina_sample(m, &c, z, 0.5f, 0.5f, 0.5f, NULL) == LAMINA_ERROR_NULL, "NULL sample out");
    /* NaN and non-normalised directions give zeros. */
    lamina_vec3 bad[] = { { NAN, 0.f, 1.f }, { 0.f, 0.f, 2.f }, { 0.f, 0.f, 0.f }, { INFINITY, 0.f, 0.f } };
    for (int i = 0; i < 4; ++i) {
        CHECK(lamina_eval_pdf(m, &c, bad[i], z, &v, &pdf) == LAMINA_OK && v.v[0] == 0.f && pdf == 0.f,
              "bad direction %d gives zero", i);
        lamina_bsdf_sample bs;
        CHECK(lamina_sample(m, &c, bad[i], 0.5f, 0.5f, 0.5f, &bs) == LAMINA_OK && bs.pdf == 0.f,
              "bad direction %d fails the sample", i);
    }
    /* Zero-length batches are no-ops, even with NULL arrays. */
    CHECK(lamina_eval_batch(m, &c, 0, NULL, NULL, NULL, NULL, NULL) == LAMINA_OK, "empty batch");
    CHECK(lamina_sample_batch(m, &c, 0, NULL, NULL, NULL, NULL) == LAMINA_OK, "empty sample batch");
    CHECK(lamina_eval_batch(m, &c, 3, NULL, NULL, NULL, NULL, NULL) == LAMINA_ERROR_NULL, "NULL batch arrays");
    uint32_t flags = 0, count = 0, cflags = 0;
    CHECK(lamina_material_flags(m, &flags) == LAMINA_OK && flags == 0x8002, "lambert flags %x", flags);
    CHECK(lamina_material_component_count(m, &count) == LAMINA_OK && count == 1, "components %u", count);
    CHECK(lamina_material_component_flags(m, 1, &cflags) == LAMINA_ERROR_ARGUMENT, "component out of range");
    lamina_material_destroy(m);
    lamina_material_destroy(NULL);
    CHECK(lamina_abi_version() == LAMINA_ABI_VERSION, "ABI version");
    CHECK(strlen(lamina_version()) > 0, "version string");
}

static void batches(void) {
    lamina_material *m = NULL;
    char err[128];
    lamina_material_create(MATERIALS[1], LAMINA_COLOR_RGB, &m, err, sizeof(err));
    lamina_context c = rgb_context();
    enum { N = 64 };
    lamina_vec3 wi[N], wo[N];
    lamina_spectrum values[N];
    float pdfs[N], u[3 * N];
    lamina_bsdf_sample samples[N];
    for (int i = 0; i < N; ++i) {
        wi[i] = dir(1.3f * i, 7.f * i);
        wo[i] = dir(88.f - 1.3f * i, 180.f + 3.f * i);
        u[3 * i] = (i + 0.5f) / N;
        u[3 * i + 1] = (i * 37 % N + 0.5f) / N;
        u[3 * i + 2] = (i * 11 % N + 0.5f) / N;
    }
    CHECK(lamina_eval_batch(m, &c, N, wi, wo, NULL, values, pdfs) == LAMINA_OK, "eval batch");
    CHECK(lamina_sample_batch(m, &c, N, wi, u, NULL, samples) == LAMINA_OK, "sample batch");
    for (int i = 0; i < N; ++i) {
        lamina_spectrum v;
        float p;
        lamina_bsdf_sample s;
        lamina_eval_pdf(m, &c, wi[i], wo[i], &v, &p);
        lamina_sample(m, &c, wi[i], u[3 * i], u[3 * i + 1], u[3 * i + 2], &s);
        CHECK(memcmp(&v, &values[i], sizeof(v)) == 0 && p == pdfs[i], "batch eval %d", i);
        CHECK(memcmp(&s, &samples[i], sizeof(s)) == 0, "batch sample %d", i);
    }
    lamina_material_destroy(m);
}

/* A white Lambertian BSDF implemented on the C side, coated by lamina
   through the external-BSDF callbacks. */
static lamina_status white_eval_pdf(const void *user, const lamina_context *ctx, lamina_vec3 wi, lamina_vec3 wo,
                                    lamina_spectrum *value, float *pdf) {
    (void) user;
    (void) ctx;
    float f = (wi.z > 0.f && wo.z > 0.f) ? wo.z / 3.14159265f : 0.f;
    for (int i = 0; i < 4; ++i)
        value->v[i] = f;
    *pdf = f;
    return LAMINA_OK;
}

static lamina_status white_sample(const void *user, const lamina_context *ctx, lamina_vec3 wi, float u1, float u2x,
                                  float u2y, lamina_bsdf_sample *out) {
    (void) user;
    (void) ctx;
    (void) u1;
    memset(out, 0, sizeof(*out));
    if (wi.z <= 0.f)
        return LAMINA_OK;
    float r = sqrtf(u2x), phi = 6.2831853f * u2y;
    out->wo.x = r * cosf(phi);
    out->wo.y = r * sinf(phi);
    out->wo.z = sqrtf(fmaxf(0.f, 1.f - u2x));
    out->pdf = out->wo.z / 3.14159265f;
    out->eta = 1.f;
    out->sampled_type = 0x2;
    for (int i = 0; i < 4; ++i)
        out->weight.v[i] = 1.f;
    return LAMINA_OK;
}

static void externals(void) {
    static const uint32_t flags[1] = { 0x8002 };
    lamina_external_bsdf white;
    memset(&white, 0, sizeof(white));
    white.eval_pdf = white_eval_pdf;
    white.sample = white_sample;
    white.component_count = 1;
    white.component_flags = flags;
    for (int i = 0; i < 4; ++i)
        white.albedo.v[i] = 1.f;
    white.diffuse_fraction = 1.f;
    char err[256];
    lamina_material *ext = NULL, *own = NULL;
    lamina_status s = lamina_material_create_with_externals(
        "{\"type\": \"roughcoating\", \"alpha\": 0.2, \"base\": {\"type\": \"external\", \"index\": 0}}",
        LAMINA_COLOR_RGB, &white, 1, &ext, err, sizeof(err));
    CHECK(s == LAMINA_OK, "coat over an external BSDF: %s", err);
    lamina_material_create("{\"type\": \"roughcoating\", \"alpha\": 0.2, \"base\": {\"type\": \"lambert\", \"reflectance\": 1}}",
                           LAMINA_COLOR_RGB, &own, err, sizeof(err));
    lamina_context c = rgb_context();
    for (int i = 0; i < 20; ++i) {
        lamina_vec3 wi = dir(4.f * i, 30.f), wo = dir(85.f - 4.f * i, 200.f);
        lamina_spectrum a, b;
        float pa, pb;
        lamina_eval_pdf(ext, &c, wi, wo, &a, &pa);
        lamina_eval_pdf(own, &c, wi, wo, &b, &pb);
        CHECK(fabsf(a.v[0] - b.v[0]) <= 1e-6f * fabsf(b.v[0]) + 1e-9f && fabsf(pa - pb) <= 1e-6f * pb + 1e-9f,
              "external white base vs lamina white Lambert: %g vs %g, pdf %g vs %g", a.v[0], b.v[0], pa, pb);
    }
    lamina_bsdf_sample bs;
    CHECK(lamina_sample(ext, &c, dir(30.f, 0.f), 0.9f, 0.3f, 0.6f, &bs) == LAMINA_OK && bs.pdf > 0.f,
          "sample through the external base");
    lamina_material_destroy(ext);
    lamina_material_destroy(own);
    /* Error paths of the externals. */
    const char *json = "{\"type\": \"roughcoating\", \"base\": {\"type\": \"external\", \"index\": 0}}";
    lamina_material *m = NULL;
    CHECK(lamina_material_create_with_externals(json, LAMINA_COLOR_RGB, NULL, 1, &m, err, sizeof(err)) ==
              LAMINA_ERROR_NULL,
          "NULL externals");
    CHECK(lamina_material_create_with_externals(json, LAMINA_COLOR_RGB, NULL, 0, &m, err, sizeof(err)) ==
                  LAMINA_ERROR_PARAM &&
              strstr(err, "base.index") != NULL,
          "index out of range names base.index: %s", err);
    lamina_external_bsdf broken = white;
    broken.sample = NULL;
    CHECK(lamina_material_create_with_externals(json, LAMINA_COLOR_RGB, &broken, 1, &m, err, sizeof(err)) ==
              LAMINA_ERROR_NULL,
          "NULL callback");
    broken = white;
    broken.component_count = 0;
    CHECK(lamina_material_create_with_externals(json, LAMINA_COLOR_RGB, &broken, 1, &m, err, sizeof(err)) ==
              LAMINA_ERROR_ARGUMENT,
          "no components");
}

typedef struct {
    const lamina_material *m;
    const float *expected;
    int mismatches;
} thread_job;

enum { QUERIES = 2000, THREADS = 8, ROUNDS = 20 };

static float query_value(const lamina_material *m, int q) {
    lamina_context c = rgb_context();
    lamina_spectrum v;
    float p;
    lamina_eval_pdf(m, &c, dir(q % 89, q * 3.7f), dir((q * 7) % 89, q * 11.f), &v, &p);
    return v.v[0] + v.v[1] + v.v[2] + p;
}

static void *thread_main(void *arg) {
    thread_job *job = (thread_job *) arg;
    for (int r = 0; r < ROUNDS; ++r)
        for (int q = 0; q < QUERIES; ++q)
            if (query_value(job->m, q) != job->expected[q])
                ++job->mismatches;
    return NULL;
}

static void threads(void) {
    lamina_material *m = NULL;
    char err[128];
    lamina_material_create(MATERIALS[1], LAMINA_COLOR_RGB, &m, err, sizeof(err));
    static float expected[QUERIES];
    for (int q = 0; q < QUERIES; ++q)
        expected[q] = query_value(m, q);
    pthread_t tid[THREADS];
    thread_job jobs[THREADS];
    for (int t = 0; t < THREADS; ++t) {
        jobs[t].m = m;
        jobs[t].expected = expected;
        jobs[t].mismatches = 0;
        pthread_create(&tid[t], NULL, thread_main, &jobs[t]);
    }
    int total = 0;
    for (int t = 0; t < THREADS; ++t) {
        pthread_join(tid[t], NULL);
        total += jobs[t].mismatches;
    }
    CHECK(total == 0, "%d mismatches between threads sharing one handle", total);
    lamina_material_destroy(m);
}

int main(void) {
    print_values();
    error_paths();
    batches();
    externals();
    threads();
    if (g_failures) {
        printf("c_abi: %d of %d checks failed\n", g_failures, g_checks);
        return 1;
    }
    printf("c_abi: %d checks passed\n", g_checks);
    return 0;
}
