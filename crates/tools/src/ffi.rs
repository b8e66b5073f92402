//! The cxx bridge: the only Rust file that knows about C++.
//!
//! It carries the calls that go from Rust into C++: the harness's Mitsuba
//! host (instantiate any Mitsuba BSDF from XML and query it). The plugin
//! (crates/mitsuba) reaches the models through the C ABI instead.

#[cxx::bridge(namespace = "lamina::host")]
pub mod bridge {
    /// Mitsuba's BSDFContext.
    #[derive(Clone, Copy, Debug)]
    struct HostCtx {
        mode: u32,
        type_mask: u32,
        component: u32,
    }

    #[derive(Clone, Copy, Debug, Default, PartialEq)]
    struct HostDir {
        x: f32,
        y: f32,
        z: f32,
    }

    /// Up to four channel values, or four wavelengths (nm).
    #[derive(Clone, Copy, Debug, Default, PartialEq)]
    struct HostSpec {
        v: [f32; 4],
    }

    #[derive(Clone, Copy, Debug, Default, PartialEq)]
    struct HostEval {
        value: HostSpec,
        pdf: f32,
    }

    #[derive(Clone, Copy, Debug, Default, PartialEq)]
    struct HostSample {
        wo: HostDir,
        pdf: f32,
        eta: f32,
        weight: HostSpec,
        sampled_type: u32,
        sampled_component: u32,
    }

    /// The random numbers of one sample() query.
    #[derive(Clone, Copy, Debug, Default, PartialEq)]
    struct HostRand {
        u1: f32,
        u2x: f32,
        u2y: f32,
    }

    unsafe extern "C++" {
        include!("lamina-tools/cpp/host.h");

        /// A Mitsuba BSDF instantiated in one variant.
        type HostBsdf;

        /// Initialise libmitsuba once (threads, logger, colour tables, file
        /// resolver with the wheel's folder and `plugin_dir`).
        fn init_host(plugin_dir: &str) -> Result<()>;
        /// Start Dr.Jit's LLVM back end once, with `libllvm` as
        /// DRJIT_LIBLLVM_PATH (for the llvm_ad_* variants); an error names
        /// DRJIT_LIBLLVM_PATH when it cannot start.
        fn init_llvm(libllvm: &str) -> Result<()>;
        /// Instantiate one `<bsdf>` from an XML fragment in `variant`
        /// (scalar_rgb, scalar_spectral, or after `init_llvm` llvm_ad_rgb,
        /// llvm_ad_spectral).
        fn load_bsdf(variant: &str, xml: &str) -> Result<UniquePtr<HostBsdf>>;

        fn eval(self: &HostBsdf, ctx: &HostCtx, wi: HostDir, wo: HostDir, wavelengths: HostSpec) -> Result<HostSpec>;
        fn pdf(self: &HostBsdf, ctx: &HostCtx, wi: HostDir, wo: HostDir, wavelengths: HostSpec) -> Result<f32>;
        fn eval_pdf(
            self: &HostBsdf,
            ctx: &HostCtx,
            wi: HostDir,
            wo: HostDir,
            wavelengths: HostSpec,
        ) -> Result<HostEval>;
        #[allow(clippy::too_many_arguments)]
        fn sample(
            self: &HostBsdf,
            ctx: &HostCtx,
            wi: HostDir,
            u1: f32,
            u2x: f32,
            u2y: f32,
            wavelengths: HostSpec,
        ) -> Result<HostSample>;
        /// Batches: query i reads wi[i] and wo[i] (or u[i]) and writes
        /// out[i]; every slice of a call has the same length (else an error
        /// naming the parameter). One Dr.Jit evaluation per call in the JIT
        /// variants, a loop over the single queries in the scalar ones.
        fn eval_batch(
            self: &HostBsdf,
            ctx: &HostCtx,
            wi: &[HostDir],
            wo: &[HostDir],
            wavelengths: HostSpec,
            out: &mut [HostSpec],
        ) -> Result<()>;
        fn pdf_batch(
            self: &HostBsdf,
            ctx: &HostCtx,
            wi: &[HostDir],
            wo: &[HostDir],
            wavelengths: HostSpec,
            out: &mut [f32],
        ) -> Result<()>;
        fn eval_pdf_batch(
            self: &HostBsdf,
            ctx: &HostCtx,
            wi: &[HostDir],
            wo: &[HostDir],
            wavelengths: HostSpec,
            out: &mut [HostEval],
        ) -> Result<()>;
        fn sample_batch(
            self: &HostBsdf,
            ctx: &HostCtx,
            wi: &[HostDir],
            u: &[HostRand],
            wavelengths: HostSpec,
            out: &mut [HostSample],
        ) -> Result<()>;
        fn flags(self: &HostBsdf) -> u32;
        fn component_count(self: &HostBsdf) -> u32;
        fn component_flags(self: &HostBsdf, index: u32) -> u32;
        /// Number of spectral channels of the variant (3 or 4).
        fn channels(self: &HostBsdf) -> u32;
        /// Whether the variant is a Dr.Jit one (queries best made in batches).
        fn is_jit(self: &HostBsdf) -> bool;
        fn describe(self: &HostBsdf) -> String;
    }
}
