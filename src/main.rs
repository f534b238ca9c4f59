//! The `oocyte` command-line tool. See `oocyte --help`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod point;

/// Mechanical profiling of cells by indentation (units: um, s, kPa, nN).
#[derive(Debug, Parser)]
#[command(name = "oocyte", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run one material through a homogeneous deformation path (material-point driver);
    /// writes DIR/stress.csv (time_s,s11,s22,s33,s12,s13,s23; Cauchy, kPa).
    Point {
        /// Point file (TOML): a [material] table and a [path] table.
        file: PathBuf,
        /// Output directory (created if missing).
        #[arg(long)]
        out: PathBuf,
    },
}

/// An error of a command, printed on one line.
#[derive(Debug, thiserror::Error)]
enum CliError {
    #[error(transparent)]
    File(#[from] oocyte::files::FileError),
    #[error("{file}: {source}")]
    Material {
        file: PathBuf,
        source: oocyte::constitutive::TntError,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Point { file, out } => point::run(&file, &out),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", e.to_string().replace('\n', " "));
            ExitCode::FAILURE
        }
    }
}
