//! # qzs-model-description
//!
//! Generates `modelDescription.xml` and `documentation/index.html` for the QZS sensor FMU from
//! its variable table, and packs the `.fmu` archive. [`build_fmu`] does it all from a checkout:
//! it compiles the `qzs-fmu` cdylib (release) and writes `target/fmu/QzsSensor.fmu`.

#![forbid(unsafe_code)]

pub mod docs;
pub mod xml;

use qzs_fmu::MODEL_IDENTIFIER;
use std::fs::File;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::process::Command;
use zip::write::SimpleFileOptions;

/// The FMI platform folder of the machine this runs on, e.g. `linux64`.
pub fn platform_folder() -> &'static str {
    match (std::env::consts::OS, std::env::consts::ARCH) {
        ("linux", "x86_64") | ("linux", "aarch64") => "linux64",
        ("linux", _) => "linux32",
        ("macos", _) => "darwin64",
        ("windows", "x86_64") => "win64",
        ("windows", _) => "win32",
        _ => "linux64",
    }
}

/// Packs the shared library at `shared_lib` with a fresh `modelDescription.xml` and
/// documentation into the archive `out` (written to a temporary file, then renamed, so that a
/// reader never sees half an archive).
pub fn pack_fmu(shared_lib: &Path, out: &Path) -> io::Result<()> {
    let binary = std::fs::read(shared_lib)
        .map_err(|e| io::Error::new(e.kind(), format!("reading {}: {e}", shared_lib.display())))?;
    if let Some(dir) = out.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let tmp = out.with_extension(format!("fmu.tmp{}", std::process::id()));
    {
        let mut zip = zip::ZipWriter::new(File::create(&tmp)?);
        let opts =
            SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
        zip.start_file("modelDescription.xml", opts)?;
        zip.write_all(xml::model_description().as_bytes())?;
        zip.add_directory("binaries/", opts)?;
        zip.add_directory(format!("binaries/{}/", platform_folder()), opts)?;
        zip.start_file(
            format!(
                "binaries/{}/{MODEL_IDENTIFIER}{}",
                platform_folder(),
                std::env::consts::DLL_SUFFIX
            ),
            opts.unix_permissions(0o755),
        )?;
        zip.write_all(&binary)?;
        zip.add_directory("documentation/", opts)?;
        zip.start_file("documentation/index.html", opts)?;
        zip.write_all(docs::index_html().as_bytes())?;
        zip.finish()?;
    }
    std::fs::rename(&tmp, out)
}

/// The workspace root (the folder holding the top-level `Cargo.toml`).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("crate lives in the workspace")
        .to_path_buf()
}

/// Where [`build_fmu`] writes the archive: `target/fmu/QzsSensor.fmu`.
pub fn default_fmu_path() -> PathBuf {
    workspace_root()
        .join("target")
        .join("fmu")
        .join(format!("{MODEL_IDENTIFIER}.fmu"))
}

/// Compiles the FMU's shared library in release mode and packs `target/fmu/QzsSensor.fmu`.
///
/// The library is built in its own target folder (`target/fmu-build`) so that this works while
/// another cargo command holds the lock on `target/` (from a test, or under `cargo run`).
pub fn build_fmu() -> io::Result<PathBuf> {
    let root = workspace_root();
    let target = root.join("target").join("fmu-build");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let status = Command::new(cargo)
        .current_dir(&root)
        .args([
            "build",
            "--quiet",
            "--release",
            "--lib",
            "-p",
            "qzs-fmu",
            "--target-dir",
        ])
        .arg(&target)
        .status()?;
    if !status.success() {
        return Err(io::Error::other(format!(
            "building the qzs-fmu shared library failed ({status})"
        )));
    }
    let lib = target.join("release").join(format!(
        "{}qzs_fmu{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    ));
    let out = default_fmu_path();
    pack_fmu(&lib, &out)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use qzs_fmu::variables::VARIABLES;

    #[test]
    fn every_unit_has_a_definition_and_every_variable_is_written() {
        let x = xml::model_description();
        for v in &VARIABLES {
            assert!(
                x.contains(&format!(
                    "name=\"{}\" valueReference=\"{}\"",
                    v.name,
                    v.vr()
                )),
                "{}",
                v.name
            );
        }
        assert_eq!(x.matches("<ScalarVariable").count(), VARIABLES.len());
        assert!(x.contains(&qzs_fmu::variables::guid()));
    }

    #[test]
    fn readme_variable_table_is_the_generated_one() {
        let readme =
            std::fs::read_to_string(workspace_root().join("README.md")).expect("README.md");
        for row in docs::markdown_table().lines() {
            assert!(readme.contains(row), "README.md lacks or has a stale row (regenerate with `qzs-pack --markdown`):\n{row}");
        }
    }

    #[test]
    fn documentation_lists_every_variable() {
        let html = docs::index_html();
        for v in &VARIABLES {
            assert!(
                html.contains(&format!("<code>{}</code>", v.name)),
                "{}",
                v.name
            );
        }
    }
}
