// packet_call.h: calling native code once per SIMD packet from inside Dr.Jit's
// LLVM kernels, in symbolic mode (Mitsuba's default: the path tracer's loop
// and its virtual call recorded into one megakernel) and in evaluated mode.
//
// Dr.Jit has no public node that calls an opaque host function from a
// kernel, but it has the one Mitsuba's CPU ray tracers use:
// `jit_llvm_ray_trace` inserts a call `func(valid, scene, context, rayhit)`
// per packet, whose `rayhit` argument is a structure-of-arrays buffer laid
// out like Embree's RTCRayHitN. This file is the only place that knows that
// layout (Dr.Jit 1.5.0, src/llvm_eval.cpp: jitc_llvm_ray_trace and
// jitc_llvm_render_trace); `self_test()` checks it at run time, and a
// mismatch is an error naming this file, never a silent wrong value.
//
// One node carries 10 inputs (nine float slots and one uint32 slot of the
// ray, as raw 32-bit patterns) and 5 outputs (tfar, u, v, primID, instID;
// geomID is kept 0 so that Dr.Jit reads tfar back). A call with more of
// either becomes a chain of nodes, each taking the previous one's geomID as
// its `id` input, so Dr.Jit emits them in order; as no caller sees geomID,
// evaluating some outputs early (a kernel split) makes Dr.Jit record the
// chain again rather than run half of it. The inputs are staged and the
// outputs kept between the nodes of a chain in a thread-local table keyed by
// the chain's number (a packet runs its whole chain on one thread before the
// next packet starts). The node's `flags` input carries the node's index,
// the `scene` pointer the chain's record (a kernel parameter: nothing that
// changes between traces is a literal of the kernel, so Dr.Jit compiles a
// render's kernel once and finds it in its cache afterwards).

#pragma once

#include <drjit-core/jit.h>
#include <drjit/jit.h>

#include <immintrin.h>

#include <atomic>
#include <cstdint>
#include <cstring>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

namespace lamina_jit {

using F32 = drjit::LLVMArray<float>;
using U32 = drjit::LLVMArray<uint32_t>;
using U64 = drjit::LLVMArray<uint64_t>;
using B = drjit::LLVMArray<bool>;

/// Lanes per packet at most (AVX-512).
constexpr uint32_t MaxWidth = 16;
/// 32-bit values in and out of one node.
constexpr uint32_t InPerNode = 10, OutPerNode = 5;
/// Values of one call at most (a coat's slots and a combined query; the
/// later rounds of a coat over a nested Mitsuba BSDF also take the answers
/// of the earlier ones, plugins.cpp). The staging table is allocated per
/// thread and touched only where used.
constexpr uint32_t MaxIn = 640, MaxOut = 32;

struct Site;
/// Computes one packet: `in` holds `n_in` rows of `width` 32-bit values
/// (floats or uint32 bit patterns), `out` receives `n_out` rows. `valid[l]`
/// is -1 for an active lane and 0 otherwise (NULL: every lane is active);
/// inactive lanes must be written too (zeros).
using RunFn = void (*)(const Site &site, uint32_t width, const int32_t *valid, const uint32_t *in, uint32_t *out);

/// What a chain computes. `call` copies it into a record that Dr.Jit owns:
/// freed (and `owner` released) when the last variable that refers to it
/// is, so a kernel can run after the caller dropped the owner (as
/// mi.chi2.BSDFAdapter does: it builds a plugin per call and evaluates the
/// results later).
struct Site {
    const void *owner = nullptr;
    RunFn run = nullptr;
    /// Keep `owner` alive while a kernel may call it (may be NULL).
    void (*retain)(const void *owner) = nullptr;
    void (*release)(const void *owner) = nullptr;
    uint32_t op = 0, mode = 0, type_mask = 0, component = 0;
    /// Which of the caller's `stages` chains of one query this is (a coat
    /// over a nested Mitsuba BSDF replays its query over several).
    uint32_t stage = 0, stages = 1;
    uint32_t n_in = 0, n_out = 0;
    /// The chain's number (set by `call`): its entry in the staging table.
    uint32_t chain = 0;
};

namespace detail {

/// The fields of Embree's RTCRayHitN after `valid`, each `width` 32-bit lanes.
enum Field : uint32_t {
    OrgX = 0, OrgY, OrgZ, TNear, DirX, DirY, DirZ, Time, TFar,
    RayMask, RayId, RayFlags,
    NgX, NgY, NgZ, HitU, HitV, PrimId, GeomId, InstId
};
/// The ray inputs that carry data, in order: the nine floats and `mask`.
constexpr Field InFields[InPerNode] = { OrgX, OrgY, OrgZ, TNear, DirX, DirY, DirZ, Time, TFar, RayMask };
/// The hit outputs Dr.Jit reads back (jitc_llvm_render_trace), in order.
constexpr Field OutFields[OutPerNode] = { TFar, HitU, HitV, PrimId, InstId };

inline uint32_t *field(uint8_t *buf, Field f, uint32_t width) {
    return reinterpret_cast<uint32_t *>(buf + (size_t) f * 4 * width);
}

inline uint32_t in_nodes(uint32_t n_in) { return n_in == 0 ? 1 : (n_in + InPerNode - 1) / InPerNode; }
inline uint32_t out_nodes(uint32_t n_out) { return n_out == 0 ? 1 : (n_out + OutPerNode - 1) / OutPerNode; }

struct Entry {
    uint32_t in[MaxIn * MaxWidth];
    uint32_t out[MaxOut * MaxWidth];
};

/// The staging table of this thread (allocated on its first node).
inline Entry &entry(uint32_t chain) {
    thread_local std::unique_ptr<Entry[]> table;
    if (!table)
        table.reset(new Entry[256]);
    return table[chain & 255];
}

/// One node of a chain, for one packet (`width` a template parameter for
/// the usual packet widths, so that the row copies compile to a few vector
/// moves instead of calls to memcpy).
template <uint32_t W>
inline void node_w(const int32_t *valid, const Site *site, uint8_t *buf, uint32_t width_) {
    const uint32_t width = W ? W : width_;
    uint32_t k = field(buf, RayFlags, width)[0];
    Entry &e = entry(site->chain); // one thread-local look-up per node
    uint32_t n_in_nodes = in_nodes(site->n_in);
    if (k < n_in_nodes) {
        for (uint32_t j = 0; j < InPerNode; ++j) {
            uint32_t row = k * InPerNode + j;
            if (row < site->n_in)
                std::memcpy(e.in + row * width, field(buf, InFields[j], width), 4 * width);
        }
    }
    if (k == n_in_nodes - 1)
        site->run(*site, width, valid, e.in, e.out);
    for (uint32_t j = 0; j < OutPerNode; ++j) {
        uint32_t *dst = field(buf, OutFields[j], width);
        uint32_t row = k + 1 >= n_in_nodes ? (k + 1 - n_in_nodes) * OutPerNode + j : UINT32_MAX;
        if (row < site->n_out)
            std::memcpy(dst, e.out + row * width, 4 * width);
        else
            std::memset(dst, 0, 4 * width);
    }
    // geomID != ~0 marks a hit, so that Dr.Jit returns tfar as it is.
    std::memset(field(buf, GeomId, width), 0, 4 * width);
}

/// The entry points Dr.Jit calls: packets of more than one lane get the
/// valid mask first; one-lane kernels pass no mask.
inline void node_packet(const int32_t *valid, void *site, void * /* context */, uint8_t *buf) {
    // Dr.Jit's kernels are AVX-512/AVX code and call us with the vector
    // registers' upper halves dirty; lamina's Rust code is SSE-encoded, and
    // every SSE instruction then pays for the dirty state (measured with
    // perf: three quarters of the shim's time on one instruction). Clear it.
    _mm256_zeroupper();
    const Site *s = static_cast<const Site *>(site);
    switch (uint32_t w = jit_llvm_vector_width()) {
        case 4: node_w<4>(valid, s, buf, w); break;
        case 8: node_w<8>(valid, s, buf, w); break;
        case 16: node_w<16>(valid, s, buf, w); break;
        default: node_w<0>(valid, s, buf, w); break;
    }
}
inline void node_single(void *site, void * /* context */, uint8_t *buf) {
    _mm256_zeroupper();
    node_w<1>(nullptr, static_cast<const Site *>(site), buf, 1);
}

/// Records whose variables are gone. Dr.Jit releases a kernel's variables
/// when it launches the kernel, which then runs asynchronously: a record is
/// freed only after a later synchronisation (reap), never in the callback.
struct Graveyard {
    std::mutex lock;
    std::vector<Site *> dead;
};
inline Graveyard &graveyard() {
    static Graveyard *g = new Graveyard(); // never destroyed: callbacks may come late at exit
    return *g;
}

inline void free_site(uint32_t /* index */, int free, void *payload) {
    if (!free)
        return;
    Graveyard &g = graveyard();
    std::lock_guard<std::mutex> guard(g.lock);
    g.dead.push_back(static_cast<Site *>(payload));
}

/// Free the records of variables gone since the last call, once every
/// kernel launched so far has finished.
inline void reap() {
    std::vector<Site *> dead;
    {
        Graveyard &g = graveyard();
        std::lock_guard<std::mutex> guard(g.lock);
        dead.swap(g.dead);
    }
    if (dead.empty())
        return;
    jit_sync_all_devices();
    for (Site *s : dead) {
        if (s->release)
            s->release(s->owner);
        delete s;
    }
}

inline uint32_t next_chain() {
    static std::atomic<uint32_t> counter{ 0 };
    return counter.fetch_add(1, std::memory_order_relaxed) & 0xFFFFFF;
}

} // namespace detail

/// Record a call of `site` on the rows `in` (32-bit patterns, each of the
/// call's size or a literal) for the lanes of `active`; returns `site.n_out`
/// rows. Records nodes only: evaluation is Dr.Jit's (symbolic or not).
inline std::vector<U32> call(const Site &site, const std::vector<U32> &in, const B &active) {
    using namespace detail;
    uint32_t width = jit_llvm_vector_width();
    if (width > MaxWidth)
        throw std::runtime_error("lamina: Dr.Jit's LLVM packets of " + std::to_string(width) +
                                 " lanes are wider than packet_call.h supports (" + std::to_string(MaxWidth) + ")");
    if (in.size() != site.n_in || site.n_in > MaxIn || site.n_out > MaxOut)
        throw std::runtime_error("lamina: packet call with " + std::to_string(in.size()) + " inputs and " +
                                 std::to_string(site.n_out) + " outputs (the site declares " +
                                 std::to_string(site.n_in) + "; at most " + std::to_string(MaxIn) + " and " +
                                 std::to_string(MaxOut) + ")");
    if (jit_flag(JitFlag::FreezingScope))
        throw std::runtime_error("lamina's plugins cannot be used inside a frozen function (dr.freeze): a frozen "
                                 "kernel is replayed without the records of its native calls; call the function "
                                 "without dr.freeze");
    void *entry_point = width > 1 ? (void *) &node_packet : (void *) &node_single;
    U64 func = U64::steal(jit_var_pointer(JitBackend::LLVM, entry_point, 0, 0));
    // The record the kernel reads, owned by its pointer variable (a kernel
    // parameter, so kernels stay cached), whose callback hands it to the
    // graveyard once the nodes that refer to it are gone. (Unique: the
    // record's address is not reused before it is reaped, so no other
    // pointer variable merges with it.)
    reap();
    Site *record = new Site(site);
    if (record->retain)
        record->retain(record->owner);
    U64 scene = U64::steal(jit_var_pointer(JitBackend::LLVM, record, 0, 0));
    jit_var_set_callback(scene.index(), &free_site, record);
    record->chain = next_chain();
    uint32_t n_in_nodes = in_nodes(site.n_in), n_nodes = n_in_nodes + out_nodes(site.n_out) - 1;
    B coherent(false);
    U32 dep(0u), zero(0u);
    F32 fzero(0.f);
    std::vector<U32> out;
    out.reserve(site.n_out);
    for (uint32_t k = 0; k < n_nodes; ++k) {
        std::vector<F32> f(9, fzero);
        U32 mask_slot = zero;
        for (uint32_t j = 0; j < InPerNode; ++j) {
            uint32_t row = k * InPerNode + j;
            if (k >= n_in_nodes || row >= site.n_in)
                continue;
            if (j < 9)
                f[j] = drjit::reinterpret_array<F32>(in[row]);
            else
                mask_slot = in[row];
        }
        // The node's index: a literal, the same in every trace, so that the
        // kernel's IR (and Dr.Jit's cache of compiled kernels) does not change
        // from one trace to the next; the chain's number is in the record.
        U32 header(k);
        uint32_t args[14] = { coherent.index(), active.index(), f[0].index(), f[1].index(), f[2].index(),
                              f[3].index(), f[4].index(), f[5].index(), f[6].index(), f[7].index(),
                              f[8].index(), mask_slot.index(), dep.index(), header.index() };
        uint32_t res[8];
        jit_llvm_ray_trace(func.index(), scene.index(), 0, args, res);
        F32 t = F32::steal(res[1]), u = F32::steal(res[2]), v = F32::steal(res[3]);
        U32 prim = U32::steal(res[4]), geom = U32::steal(res[5]), inst = U32::steal(res[6]);
        jit_var_dec_ref(res[0]);
        jit_var_dec_ref(res[7]);
        if (k + 1 >= n_in_nodes) {
            U32 rows[OutPerNode] = { drjit::reinterpret_array<U32>(t), drjit::reinterpret_array<U32>(u),
                                     drjit::reinterpret_array<U32>(v), prim, inst };
            for (uint32_t j = 0; j < OutPerNode && out.size() < site.n_out; ++j)
                out.push_back(rows[j]);
        }
        // The next node depends on this one through geomID, a value only this
        // chain holds: were it an output the caller evaluates on its own, a
        // later node could run in another kernel than the one that staged its
        // inputs; as it is, a later kernel records the whole chain again.
        dep = geom;
    }
    return out;
}

namespace detail {
/// The self test's computation: out[j] = in[j mod n_in] * 3 + j + 1 (as
/// integers), zero in inactive lanes.
inline void probe_run(const Site &s, uint32_t width, const int32_t *valid, const uint32_t *in, uint32_t *out) {
    for (uint32_t j = 0; j < s.n_out; ++j)
        for (uint32_t l = 0; l < width; ++l)
            out[j * width + l] = (!valid || valid[l]) ? in[(j % s.n_in) * width + l] * 3u + j + 1u : 0u;
}
} // namespace detail

/// Checks, once per process, that Dr.Jit lays out and calls the node as this
/// file assumes (a chain of several input and output nodes over a size that
/// is not a multiple of the packet width, with inactive lanes); throws a
/// message naming this file otherwise. Call outside any symbolic region.
inline void self_test() {
    static std::atomic<int> state{ 0 }; // 0 untested, 1 passed
    if (state.load() == 1)
        return;
    Site site;
    site.run = &detail::probe_run;
    site.n_in = 23;
    site.n_out = 12;
    const uint32_t n = 2 * MaxWidth + 5;
    std::vector<U32> in;
    for (uint32_t j = 0; j < site.n_in; ++j)
        in.push_back(drjit::arange<U32>(n) * (j + 2u) + 7u * j);
    B active = drjit::neq(drjit::arange<U32>(n) % 3u, 1u);
    std::vector<U32> out = call(site, in, active);
    for (U32 &o : out)
        drjit::eval(o);
    for (uint32_t j = 0; j < site.n_out; ++j) {
        std::vector<uint32_t> got(n);
        for (uint32_t l = 0; l < n; ++l)
            jit_var_read(out[j].index(), l, &got[l]);
        for (uint32_t l = 0; l < n; ++l) {
            uint32_t i = j % site.n_in;
            uint32_t want = (l % 3 != 1) ? (l * (i + 2u) + 7u * i) * 3u + j + 1u : 0u;
            if (got[l] != want)
                throw std::runtime_error(
                    "lamina: Dr.Jit's ray-tracing node does not behave as packet_call.h assumes (output " +
                    std::to_string(j) + ", lane " + std::to_string(l) + ": got " + std::to_string(got[l]) +
                    ", expected " + std::to_string(want) + "); the plugin's LLVM variants need drjit 1.5.0");
        }
    }
    state.store(1);
}

} // namespace lamina_jit
