//! The `lamina` command: report, models.

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "lamina",
    version,
    about = "Physically based BSDFs for Mitsuba 3, with a conformance harness"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render the bundled comparison scenes and write target/report/index.html.
    Report {
        /// Output folder.
        #[arg(long, default_value = "target/report")]
        out: std::path::PathBuf,
    },
    /// Print the table of every model's JSON fields (Markdown).
    Models,
}

fn main() {
    let cli = Cli::parse();
    let code = match cli.command {
        Command::Models => {
            print!("{}", lamina::material::fields_markdown());
            0
        }
        Command::Report { out } => match lamina::report::run(&out) {
            Ok(()) => 0,
            Err(e) => {
                eprintln!("lamina report: {e}");
                1
            }
        },
    };
    std::process::exit(code);
}
