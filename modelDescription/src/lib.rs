//! # qzs-model-description
//!
//! Generates `modelDescription.xml` and `documentation/index.html` for the QZS sensor FMU from
//! its variable table, and packs the `.fmu` archive. [`build_fmu`] does it all from a checkout:
//! it compiles the `qzs-fmu` cdylib (release) and writes `target/fmu/QzsSensor.fmu`.

#![forbid(unsafe_code)]

pub mod docs;
pub mod structure;
pub mod xml;

use qzs_model::MODEL_IDENTIFIER;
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
/// `carries` says which platforms the binary runs on, for the documentation.
pub fn pack_fmu(shared_lib: &Path, out: &Path, carries: &str) -> io::Result<()> {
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
        zip.write_all(docs::index_html(carries).as_bytes())?;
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

/// The oldest glibc the packed library is built for when `cargo-zigbuild` is available
/// (RHEL/CentOS 7, Ubuntu 14.04 and every later distribution).
pub const GLIBC_BASELINE: &str = "2.17";

/// The Rust target of the portable Linux build.
const PORTABLE_TARGET: &str = "x86_64-unknown-linux-gnu";

/// How the shared library is built: for the host's own glibc, or with `cargo-zigbuild` for the
/// [`GLIBC_BASELINE`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Build {
    /// `cargo build` for the host (needs the host's glibc or newer).
    Host,
    /// `cargo-zigbuild` at this path, for `x86_64-unknown-linux-gnu.2.17`.
    Portable(PathBuf),
}

impl Build {
    /// The portable build when this is x86-64 Linux and `cargo-zigbuild` is installed (in the
    /// project's `.venv`, by `scripts/setup.sh`, or on `PATH`), unless `QZS_PORTABLE=0`.
    pub fn choose() -> Build {
        let wanted = std::env::var("QZS_PORTABLE").map_or(true, |v| v != "0");
        let linux64 = std::env::consts::OS == "linux" && std::env::consts::ARCH == "x86_64";
        if !(wanted && linux64) {
            return Build::Host;
        }
        let venv = workspace_root()
            .join(".venv")
            .join("bin")
            .join("cargo-zigbuild");
        let on_path = std::env::var_os("PATH").and_then(|paths| {
            std::env::split_paths(&paths)
                .map(|d| d.join("cargo-zigbuild"))
                .find(|p| p.is_file())
        });
        match Some(venv).filter(|p| p.is_file()).or(on_path) {
            Some(zigbuild) => Build::Portable(zigbuild),
            None => Build::Host,
        }
    }

    /// The platforms a library built this way runs on.
    pub fn carries(&self) -> String {
        match self {
            Build::Portable(_) => format!(
                "<code>binaries/{}</code>: x86-64 Linux with glibc {GLIBC_BASELINE} or newer (RHEL/CentOS 7, Ubuntu 14.04, Debian 8 and every later release), built with cargo-zigbuild",
                platform_folder()
            ),
            Build::Host => format!(
                "<code>binaries/{}</code>: {} {}, built for the glibc of the build machine or newer (cargo-zigbuild was not installed, so the glibc {GLIBC_BASELINE} baseline does not apply)",
                platform_folder(),
                std::env::consts::OS,
                std::env::consts::ARCH
            ),
        }
    }

    /// The command that builds the `qzs-fmu` cdylib into `target_dir`, and where it leaves it.
    fn command(&self, target_dir: &Path) -> (Command, PathBuf) {
        let common = [
            "--quiet",
            "--release",
            "--lib",
            "-p",
            "qzs-fmu",
            "--target-dir",
        ];
        let lib = format!(
            "{}qzs_fmu{}",
            std::env::consts::DLL_PREFIX,
            std::env::consts::DLL_SUFFIX
        );
        match self {
            Build::Host => {
                let mut c = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
                c.arg("build").args(common).arg(target_dir);
                (c, target_dir.join("release").join(lib))
            }
            Build::Portable(zigbuild) => {
                let mut c = Command::new(zigbuild);
                c.arg("zigbuild").args(common).arg(target_dir);
                c.arg("--target")
                    .arg(format!("{PORTABLE_TARGET}.{GLIBC_BASELINE}"));
                // zig comes from the `ziglang` package, run by the Python next to cargo-zigbuild.
                if let Some(bin) = zigbuild.parent() {
                    let path = std::env::var_os("PATH").unwrap_or_default();
                    let dirs =
                        std::iter::once(bin.to_path_buf()).chain(std::env::split_paths(&path));
                    c.env("PATH", std::env::join_paths(dirs).unwrap_or(path));
                }
                (
                    c,
                    target_dir.join(PORTABLE_TARGET).join("release").join(lib),
                )
            }
        }
    }
}

/// Compiles the FMU's shared library in release mode ([`Build::choose`]) and packs
/// `target/fmu/QzsSensor.fmu`.
///
/// The library is built in its own target folder (`target/fmu-build`) so that this works while
/// another cargo command holds the lock on `target/` (from a test, or under `cargo run`).
pub fn build_fmu() -> io::Result<PathBuf> {
    let root = workspace_root();
    let build = Build::choose();
    let (mut command, lib) = build.command(&root.join("target").join("fmu-build"));
    let status = command.current_dir(&root).status()?;
    if !status.success() {
        return Err(io::Error::other(format!(
            "building the qzs-fmu shared library ({build:?}) failed ({status})"
        )));
    }
    let out = default_fmu_path();
    pack_fmu(&lib, &out, &build.carries())?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use qzs_model::variables::VARIABLES;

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
        assert!(x.contains(&qzs_model::variables::guid()));
    }

    #[test]
    fn documented_variable_table_is_the_generated_one() {
        let doc = std::fs::read_to_string(workspace_root().join("docs").join("variables.md"))
            .expect("docs/variables.md");
        for row in docs::markdown_table().lines() {
            assert!(doc.contains(row), "docs/variables.md lacks or has a stale row (regenerate with `qzs-pack --markdown`):\n{row}");
        }
    }

    #[test]
    fn documentation_lists_every_variable() {
        let html = docs::index_html("test");
        for v in &VARIABLES {
            assert!(
                html.contains(&format!("<code>{}</code>", v.name)),
                "{}",
                v.name
            );
        }
    }
}
