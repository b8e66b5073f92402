//! The `lamina` command: check, report, models, stability, bench, slab.

use clap::{Parser, Subcommand};
use lamina_tools::harness::{self, MitsubaSubject, Options};
use lamina_tools::host::MitsubaBsdf;
use std::path::PathBuf;

#[derive(Parser)]
#[command(name = "lamina", version, about = "Physically based BSDFs for Mitsuba 3, with a conformance harness")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Check any Mitsuba BSDF: chi-square sampling test, eval/pdf/sample
    /// consistency, energy, reciprocity, hygiene, flags.
    ///
    /// Exit status: 0 all checks passed, 1 a check failed, 2 the BSDF could not
    /// be loaded or the arguments are wrong.
    Check {
        /// An XML fragment ('<bsdf type="roughconductor">...</bsdf>') or a path
        /// to an XML file holding one <bsdf>.
        bsdf: String,
        /// scalar_rgb, scalar_spectral, llvm_ad_rgb or llvm_ad_spectral (the
        /// LLVM variants need libLLVM 19+: DRJIT_LIBLLVM_PATH, docs/llvm.md).
        #[arg(long, default_value = "scalar_rgb")]
        variant: String,
        /// Incident zenith angles in degrees, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "0,30,60,85")]
        wi: Vec<f32>,
        /// Samples per chi-square test (at least 1e6 for the stated power).
        #[arg(long, default_value_t = 1_000_000)]
        samples: usize,
        #[arg(long, default_value_t = 7)]
        seed: u64,
        /// Write the JSON report here.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Folder for the PNG images of failed chi-square tests.
        #[arg(long, default_value = "target/check")]
        images: PathBuf,
        /// Judge reciprocity (otherwise it is reported only).
        #[arg(long)]
        expect_reciprocal: bool,
    },
    /// Render the bundled comparison scenes and write target/report/index.html.
    Report {
        /// Output folder.
        #[arg(long, default_value = "target/report")]
        out: PathBuf,
        /// Render one section only: comparisons, gallery, coating, conformance or stability.
        #[arg(long)]
        only: Option<String>,
    },
    /// Print the table of every model's JSON fields (Markdown).
    Models,
    /// Randomised stability sweep: counts of NaN, Inf, negative values, large
    /// sample weights and zero-pdf samples per model family; then the
    /// precision table (f32 against an f64 evaluation of the same formulas).
    ///
    /// Exit status 1 when a count that must be 0 is not, or a formula exceeds
    /// its tolerance on the well-conditioned grid.
    Stability {
        /// Queries per model family.
        #[arg(long, default_value_t = 10_000_000)]
        queries: u64,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Only the precision table (no sweep).
        #[arg(long)]
        precision_only: bool,
    },
    /// What accuracy costs in time: the accuracy ladder of the bench stacks
    /// (published, lossless and physical closed forms, the random walk at N = 1 to
    /// 256) against a converged reference, with ns per eval and sample and
    /// bytes per material; a log-log plot of error against time with the
    /// Pareto fronts; what each effect costs; render times inside Mitsuba
    /// beside roughplastic and roughconductor.
    Bench {
        /// Where to write the plot (SVG).
        #[arg(long, default_value = "target/bench/bench.svg")]
        plot: PathBuf,
        /// Only these stacks (ids, comma-separated; default all).
        #[arg(long, value_delimiter = ',')]
        stacks: Vec<String>,
        /// Walks per evaluation of the converged reference.
        #[arg(long, default_value_t = 8192)]
        n_ref: u32,
        /// Interleaved timing rounds.
        #[arg(long, default_value_t = 9)]
        rounds: usize,
        /// Parts to run: ladder, slab (the ladder against the geometric slab), effects, mitsuba,
        /// instructions (instruction counts of the Mitsuba pairs under valgrind's callgrind;
        /// skipped with a message where valgrind is missing), llvm (render times in Mitsuba's
        /// LLVM variants beside the scalar ones and the built-ins) (comma-separated).
        #[arg(long, value_delimiter = ',', default_value = "ladder,slab,effects,mitsuba,instructions,llvm")]
        parts: Vec<String>,
        /// A shorter run: reference N 2048, 5 timing rounds, 3 render repetitions, RGB only,
        /// instructions at GGX 0.2 only.
        #[arg(long)]
        quick: bool,
        /// Seeds of the error × time part's renders per material, α and view (their MSE's
        /// standard error falls as one over the square root).
        #[arg(long, default_value_t = 6)]
        mse_seeds: usize,
    },
    /// The per-call workload `lamina bench --parts instructions` counts
    /// under callgrind (bench::call_loop): pair PAIR of the per-call table
    /// in VARIANT.
    #[command(hide = true)]
    CallLoop { variant: String, pair: usize },
    /// The physical reference of layered materials (issue #12): each stack
    /// built from Mitsuba's own geometry (rough dielectric rectangles over a
    /// base rectangle, absorbing media between them) and measured with a
    /// radiancemeter (directional albedo, lobe values in small environment
    /// caps), beside the lamina material in its closed forms, the random walk
    /// and roughplastic; relative differences with standard errors from
    /// independent seeds, and the default form's verdict against the issue's
    /// targets. See docs/slab.md.
    ///
    /// Exit status: 0 every row of the default form within target, 1 a miss,
    /// 2 bad input or a failed render.
    Slab {
        /// Built-in stacks (ids, comma-separated; default all; --list shows them).
        #[arg(long, value_delimiter = ',')]
        stacks: Vec<String>,
        /// A stack of your own as lamina JSON (or a path to a file holding it); repeatable.
        #[arg(long)]
        material: Vec<String>,
        /// Samples per pixel per render (each render has 8 pixels, independent replicates).
        #[arg(long, default_value_t = 4096)]
        spp: u32,
        /// Samples per pixel of the walk's renders (default spp / 4).
        #[arg(long)]
        walk_spp: Option<u32>,
        /// Walks per evaluation of the walk (mode = "reference").
        #[arg(long, default_value_t = 16)]
        nsamples: u32,
        /// Independent seeds.
        #[arg(long, default_value_t = 4)]
        seeds: u32,
        /// Views (zenith angles of wo, degrees), comma-separated; default each stack's own (0, 45, 70, 80).
        #[arg(long, value_delimiter = ',')]
        views: Vec<f32>,
        /// Half-angle of the lobe caps, degrees.
        #[arg(long, default_value_t = 10.0)]
        cap: f32,
        /// Measures: albedo, lobe-mirror, lobe-off (comma-separated).
        #[arg(long, value_delimiter = ',', default_value = "albedo,lobe-mirror,lobe-off")]
        measures: Vec<String>,
        /// Renderers beside the slab: physical, lossless, published, walk, roughplastic.
        #[arg(long, value_delimiter = ',', default_value = "physical,lossless,published,walk,roughplastic")]
        renderers: Vec<String>,
        /// Write every number here (JSON).
        #[arg(long)]
        json: Option<PathBuf>,
        /// List the built-in stacks and exit.
        #[arg(long)]
        list: bool,
    },
}

fn main() {
    let cli = Cli::parse();
    let code = match cli.command {
        Command::CallLoop { variant, pair } => match lamina_tools::bench::call_loop(&variant, pair) {
            Ok(()) => 0,
            Err(e) => {
                eprintln!("lamina call-loop: {e}");
                2
            }
        },
        Command::Models => {
            print!("{}", lamina_core::material::fields_markdown());
            0
        }
        Command::Report { out, only } => match lamina_tools::report::run(&out, only.as_deref()) {
            Ok(()) => 0,
            Err(e) => {
                eprintln!("lamina report: {e}");
                1
            }
        },
        Command::Stability { queries, seed, precision_only } => stability(queries, seed, precision_only),
        Command::Bench { plot, stacks, n_ref, rounds, parts, quick, mse_seeds } => {
            bench(&plot, &stacks, n_ref, rounds, &parts, quick, mse_seeds)
        }
        Command::Slab {
            stacks,
            material,
            spp,
            walk_spp,
            nsamples,
            seeds,
            views,
            cap,
            measures,
            renderers,
            json,
            list,
        } => {
            let o = lamina_tools::slab::Options {
                spp,
                walk_spp,
                nsamples,
                seeds,
                views: (!views.is_empty()).then_some(views),
                cap_deg: cap,
                measures,
                renderers,
                progress: true,
                ..Default::default()
            };
            slab(&stacks, &material, &o, json, list)
        }
        Command::Check { bsdf, variant, wi, samples, seed, json, images, expect_reciprocal } => {
            check(&bsdf, &variant, wi, samples, seed, json, images, expect_reciprocal)
        }
    };
    std::process::exit(code);
}

#[allow(clippy::too_many_arguments)]
fn check(
    bsdf: &str,
    variant: &str,
    wi: Vec<f32>,
    samples: usize,
    seed: u64,
    json: Option<PathBuf>,
    images: PathBuf,
    expect_reciprocal: bool,
) -> i32 {
    if let Some(bad) = wi.iter().find(|a| !a.is_finite() || **a < 0.0 || **a >= 90.0) {
        eprintln!("lamina check: --wi angle {bad} must be a finite zenith angle in [0, 90) degrees");
        return 2;
    }
    if wi.is_empty() || samples == 0 {
        eprintln!("lamina check: need at least one --wi angle and --samples > 0");
        return 2;
    }
    let xml = if bsdf.trim_start().starts_with('<') {
        bsdf.to_string()
    } else {
        match std::fs::read_to_string(bsdf) {
            Ok(t) => t,
            Err(e) => {
                eprintln!("lamina check: {bsdf}: {e}");
                return 2;
            }
        }
    };
    let subject = match MitsubaBsdf::load(variant, &xml) {
        Ok(b) => MitsubaSubject(b),
        Err(e) => {
            eprintln!("lamina check: cannot load the BSDF: {e}");
            return 2;
        }
    };
    let opts = Options { wi_deg: wi, samples, seed, expect_reciprocal, progress: true, ..Options::default() };
    let start = std::time::Instant::now();
    let mut report = harness::check(&subject, &opts);
    let queried = start.elapsed();
    report.subject = format!("{} ({variant})", xml.split_whitespace().collect::<Vec<_>>().join(" "));
    let has_delta = subject.0.flags() & lamina_core::bsdf::flags::DELTA != 0;
    let scratch = images.join("scenes");
    // The renders use the same variant (Mitsuba's renderer, one process each).
    report.results.extend(harness::render_checks(&xml, variant, has_delta, &scratch));
    print!("{}", report.table());
    println!(
        "{variant}: {:.1} s ({:.1} s of queries, {:.1} s of renders)",
        start.elapsed().as_secs_f64(),
        queried.as_secs_f64(),
        (start.elapsed() - queried).as_secs_f64()
    );
    for (k, c) in report.failed_chi2.iter().enumerate() {
        match harness::write_chi2_images(c, &images, &format!("chi2_{k}")) {
            Ok(paths) => println!(
                "{}: images {}",
                c.label,
                paths.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
            ),
            Err(e) => eprintln!("lamina check: writing chi-square images: {e}"),
        }
    }
    if let Some(path) = json {
        let text = serde_json::to_string_pretty(&report.to_json()).unwrap();
        if let Err(e) = std::fs::write(&path, text) {
            eprintln!("lamina check: {}: {e}", path.display());
            return 2;
        }
    }
    if report.passed() {
        0
    } else {
        1
    }
}

fn stability(queries: u64, seed: u64, precision_only: bool) -> i32 {
    let clean = precision_only || sweeps(queries, seed);
    println!();
    let t = std::time::Instant::now();
    let rows = lamina_tools::precision::run();
    print!("{}", lamina_tools::precision::table(&rows));
    println!("({:.1} s)", t.elapsed().as_secs_f64());
    if clean && rows.iter().all(|r| r.ok()) {
        0
    } else {
        1
    }
}

fn sweeps(queries: u64, seed: u64) -> bool {
    use lamina_tools::stability::{families, sweep, WEIGHT_BOUND};
    println!(
        "{:<16} {:>12} {:>6} {:>6} {:>9} {:>14} {:>10} {:>11}",
        "family", "queries", "NaN", "Inf", "negative", "weight>bound", "pdf=0", "max weight"
    );
    let mut clean = true;
    for family in families() {
        let t = std::time::Instant::now();
        let c = sweep(family, queries, seed);
        clean &= c.clean();
        println!(
            "{:<16} {:>12} {:>6} {:>6} {:>9} {:>14} {:>10} {:>11.3}   ({:.1} s)",
            family,
            c.queries,
            c.nan,
            c.inf,
            c.negative,
            c.weight_above_bound,
            c.zero_pdf_samples,
            c.max_weight,
            t.elapsed().as_secs_f64()
        );
    }
    println!("weight bound {WEIGHT_BOUND}; NaN, Inf, negative and pdf=0 counts must be 0");
    clean
}

fn bench(
    plot: &std::path::Path,
    ids: &[String],
    n_ref: u32,
    rounds: usize,
    parts: &[String],
    quick: bool,
    mse_seeds: usize,
) -> i32 {
    use lamina_tools::bench::{self, InstructionOptions, MitsubaOptions, Options, Parts, STACKS};
    const PARTS: [&str; 6] = ["ladder", "slab", "effects", "mitsuba", "instructions", "llvm"];
    if let Some(bad) = parts.iter().find(|p| !PARTS.contains(&p.as_str())) {
        eprintln!("lamina bench: unknown part {bad:?} (parts: {})", PARTS.join(", "));
        return 2;
    }
    let has = |p: &str| parts.iter().any(|x| x == p);
    let parts = Parts {
        ladder: has("ladder"),
        effects: has("effects"),
        mitsuba: has("mitsuba"),
        slab: has("slab"),
        instructions: has("instructions"),
        llvm: has("llvm"),
    };
    let stacks: Vec<_> = if ids.is_empty() {
        STACKS.to_vec()
    } else {
        let mut v = Vec::new();
        for id in ids {
            match STACKS.iter().find(|s| s.id == id) {
                Some(s) => v.push(*s),
                None => {
                    let known: Vec<_> = STACKS.iter().map(|s| s.id).collect();
                    eprintln!("lamina bench: unknown stack {id:?} (known: {})", known.join(", "));
                    return 2;
                }
            }
        }
        v
    };
    if n_ref < 2 || rounds == 0 {
        eprintln!("lamina bench: need --n-ref >= 2 and --rounds >= 1");
        return 2;
    }
    if mse_seeds < 2 {
        eprintln!("lamina bench: need --mse-seeds >= 2 (the standard error needs two)");
        return 2;
    }
    let mut opts = Options { n_ref, rounds, ..Options::default() };
    let mut m = MitsubaOptions { mse_reps: mse_seeds, ..MitsubaOptions::default() };
    if quick {
        opts.n_ref = opts.n_ref.min(2048);
        opts.rounds = opts.rounds.min(5);
        m.reps = 3;
        m.variants = vec!["scalar_rgb"];
    }
    let mut instructions = InstructionOptions::default();
    if quick {
        instructions.distributions = vec!["ggx"];
        instructions.alphas = vec![0.2];
    }
    match bench::run(&stacks, &opts, plot, parts, &m, &instructions) {
        Ok(_) => 0,
        Err(e) => {
            eprintln!("lamina bench: {e}");
            1
        }
    }
}

fn slab(
    ids: &[String],
    materials: &[String],
    o: &lamina_tools::slab::Options,
    json: Option<PathBuf>,
    list: bool,
) -> i32 {
    use lamina_tools::slab;
    if list {
        for s in slab::builtin() {
            println!("{:<28} {}", s.id, s.title);
        }
        return 0;
    }
    let mut stacks = if ids.is_empty() && !materials.is_empty() {
        Vec::new()
    } else {
        match slab::select(ids) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("lamina slab: {e}");
                return 2;
            }
        }
    };
    for (k, m) in materials.iter().enumerate() {
        let text = if m.trim_start().starts_with('{') {
            m.clone()
        } else {
            match std::fs::read_to_string(m) {
                Ok(t) => t,
                Err(e) => {
                    eprintln!("lamina slab: {m}: {e}");
                    return 2;
                }
            }
        };
        let id = if materials.len() == 1 { "custom".to_string() } else { format!("custom{}", k + 1) };
        stacks.push(slab::StackSpec::new(&id, m, &text));
    }
    let t = std::time::Instant::now();
    let rows = match slab::measure(&stacks, o) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("lamina slab: {e}");
            return 2;
        }
    };
    print!("{}", slab::table(&rows));
    println!("({:.0} s)", t.elapsed().as_secs_f64());
    if let Some(path) = json {
        let text = serde_json::to_string_pretty(&slab::to_json(&rows, o)).unwrap();
        if let Err(e) = std::fs::write(&path, text) {
            eprintln!("lamina slab: {}: {e}", path.display());
            return 2;
        }
    }
    if rows.iter().all(|r| r.verdict() != Some(false)) {
        0
    } else {
        1
    }
}
