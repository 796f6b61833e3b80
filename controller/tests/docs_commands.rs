//! Every `qzs` command line the README and the docs show runs as written: the lines after a
//! `$ qzs …` prompt in a code block, and the commands in backticks in the prose that carry
//! options. A command whose shown output is a `qzs: error:` line must fail with exactly that
//! line; any other must succeed and print the first line shown (shown excerpts, such as the
//! notes only or a `tail`, start anywhere in the output). Files the commands write
//! (`--plot`, `--out`) go to a temporary folder, not into the checkout.

use std::path::{Path, PathBuf};
use std::process::Command;

/// A command found in a document and what the document shows it printing.
#[derive(Debug)]
struct Example {
    file: String,
    args: Vec<String>,
    /// The first line shown after the prompt, if any.
    shown: Option<String>,
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The arguments of a shown command line: the pipe and the comment dropped.
fn arguments(line: &str) -> Vec<String> {
    let line = line.split('|').next().unwrap_or("");
    let line = line.split(" #").next().unwrap_or("");
    line.split_whitespace().skip(1).map(String::from).collect()
}

/// The `$ qzs` lines of the code blocks of `text`, with the line shown after each.
fn prompted(file: &str, text: &str) -> Vec<Example> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = vec![];
    let mut in_block = false;
    for (i, line) in lines.iter().enumerate() {
        if line.starts_with("```") {
            in_block = !in_block;
        } else if in_block && line.starts_with("$ qzs ") {
            let next = lines.get(i + 1).copied().unwrap_or("```");
            let shown = (!next.starts_with("```") && !next.starts_with("$ ")).then(|| next.into());
            out.push(Example {
                file: file.into(),
                args: arguments(&line[2..]),
                shown,
            });
        }
    }
    out
}

/// The commands with options in backticks in the prose of `text`.
fn in_prose(file: &str, text: &str) -> Vec<Example> {
    let mut out = vec![];
    let mut in_block = false;
    for line in text.lines() {
        if line.starts_with("```") {
            in_block = !in_block;
            continue;
        }
        if in_block {
            continue;
        }
        for (k, part) in line.split('`').enumerate() {
            if k % 2 == 1 && part.starts_with("qzs ") && part.contains(" --") {
                out.push(Example {
                    file: file.into(),
                    args: arguments(part),
                    shown: None,
                });
            }
        }
    }
    out
}

/// The examples of the README and of every page of docs/.
fn examples() -> Vec<Example> {
    let mut files = vec![root().join("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root().join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.sort();
    files.extend(docs);
    files
        .iter()
        .flat_map(|f| {
            let text = std::fs::read_to_string(f).unwrap();
            let name = f.file_name().unwrap().to_string_lossy().into_owned();
            let mut all = prompted(&name, &text);
            all.extend(in_prose(&name, &text));
            all
        })
        .collect()
}

/// Files the examples read that the docs describe in a comment.
const FIXTURES: [(&str, &str); 1] = [("bad.toml", "[tyre]\nc = -5.0\n")];

/// The arguments with written files sent to `scratch`.
fn in_scratch(args: &[String], scratch: &Path) -> Vec<String> {
    let mut out: Vec<String> = vec![];
    for (i, a) in args.iter().enumerate() {
        let previous = i.checked_sub(1).map(|j| args[j].as_str());
        if matches!(previous, Some("--plot" | "--out")) {
            let file = Path::new(a).file_name().unwrap();
            out.push(scratch.join(file).to_string_lossy().into_owned());
        } else {
            out.push(a.clone());
        }
    }
    out
}

#[test]
fn every_command_in_the_readme_and_the_docs_runs_as_written() {
    let fmu = qzs_model_description::build_fmu().expect("the FMU builds");
    let scratch = std::env::temp_dir().join(format!("qzs-docs-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).unwrap();
    // A command that reads a fixture runs in the scratch folder, which has the fixtures and a
    // link to configs/, so that it reads them by the names the docs use.
    for (name, content) in FIXTURES {
        std::fs::write(scratch.join(name), content).unwrap();
    }
    let link = scratch.join("configs");
    if !link.exists() {
        std::os::unix::fs::symlink(root().join("configs"), &link).unwrap();
    }
    let all = examples();
    assert!(all.len() >= 15, "too few examples found: {all:?}");
    for ex in &all {
        let args = in_scratch(&ex.args, &scratch);
        let reads_fixture = args.iter().any(|a| FIXTURES.iter().any(|(n, _)| a == n));
        let o = Command::new(env!("CARGO_BIN_EXE_qzs"))
            .args(&args)
            .current_dir(if reads_fixture {
                scratch.clone()
            } else {
                root()
            })
            .env("QZS_FMU", &fmu)
            .output()
            .expect("qzs runs");
        let (stdout, stderr) = (
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr),
        );
        let at = format!("{}: qzs {}", ex.file, ex.args.join(" "));
        match &ex.shown {
            Some(error) if error.starts_with("qzs: error:") => {
                assert!(!o.status.success(), "{at} should fail");
                assert!(
                    stderr.lines().any(|l| l == error),
                    "{at}: shows {error:?}, prints {stderr:?}"
                );
            }
            shown => {
                assert!(o.status.success(), "{at} failed: {stderr}");
                if let Some(first) = shown {
                    assert!(
                        stdout.lines().any(|l| l == first),
                        "{at}: shows {first:?}, which it does not print:\n{stdout}"
                    );
                }
            }
        }
    }
    std::fs::remove_dir_all(&scratch).ok();
}
