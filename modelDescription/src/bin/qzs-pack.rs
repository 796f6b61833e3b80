//! `qzs-pack`: builds the FMU's shared library and writes `target/fmu/QzsSensor.fmu`
//! (`--xml` prints modelDescription.xml, `--markdown` the variable table, instead).

#![forbid(unsafe_code)]

use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("--xml") => {
            print!("{}", qzs_model_description::xml::model_description());
            ExitCode::SUCCESS
        }
        Some("--markdown") => {
            print!("{}", qzs_model_description::docs::markdown_table());
            ExitCode::SUCCESS
        }
        Some("--help") | Some("-h") => {
            println!("usage: qzs-pack          build and pack target/fmu/QzsSensor.fmu\n       qzs-pack --xml    print modelDescription.xml\n       qzs-pack --markdown  print the variable table as Markdown");
            ExitCode::SUCCESS
        }
        Some(other) => {
            eprintln!("qzs-pack: unknown argument {other:?} (try --help)");
            ExitCode::from(2)
        }
        None => match qzs_model_description::build_fmu() {
            Ok(path) => {
                println!("{}", path.display());
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("qzs-pack: {e}");
                ExitCode::FAILURE
            }
        },
    }
}
