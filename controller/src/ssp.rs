//! An SSP 1.0 package (System Structure and Parameterization): the FMU as the one component of
//! a system, and the parameter sets of `configs/` as SSV files, written from the same variable
//! table and configs as everything else.
//!
//! Layout of the archive:
//! - `SystemStructure.ssd`: system `QzsPaper` with component `qzs` (`resources/QzsSensor.fmu`),
//!   a connector per FMU output, and on the component a parameter binding to the default set
//!   (the first one given);
//! - `<config name>.ssd`: the same system bound to each set (`SystemStructure.ssd` is the
//!   default one's);
//! - `resources/QzsSensor.fmu`;
//! - `resources/<config name>.ssv`: each parameter set, its names relative to the component
//!   (`sensor.m`), every value the config sets explicitly. The coded switches (`plant`,
//!   `road.source`, …) are written as `ssv:Integer`, as the FMU declares them.
//!
//! What the importers need (docs/fmu.md): libcosim applies only bindings on a component and
//! ignores a binding's `prefix`, and it requires `startElement` on every connection, which a
//! connection from a system input cannot have; fmpy's `simulate_ssp` fails on a component input
//! that no connection feeds. So the system has no inputs and the component lists its outputs
//! only: to drive `road.z_in` or `actuator.f_ext`, use the FMU itself.

use crate::config::Config;
/// Why an SSP package could not be written.
#[derive(Debug, thiserror::Error)]
pub enum SspError {
    /// A path without the file name the package needs.
    #[error("{0}: no file name")]
    NoFileName(String),
    /// No parameter set given.
    #[error("an SSP needs at least one parameter set")]
    NoParameterSet,
    /// A parameter set that is not a valid configuration.
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    /// A file could not be read or written.
    #[error(transparent)]
    File(#[from] crate::file::FileError),
    /// The archive could not be assembled.
    #[error("writing the SSP archive")]
    Zip(#[from] zip::result::ZipError),
}

/// Result of the SSP writer.
pub type Result<T> = std::result::Result<T, SspError>;

/// An I/O failure `what` (`reading`, `writing`) on `path`.
fn io<'a>(what: &'static str, path: &'a Path) -> impl FnOnce(std::io::Error) -> SspError + 'a {
    let file = crate::file::FileError::of(what, path);
    move |source| SspError::File(file(source))
}
use quick_xml::events::{BytesDecl, Event};
use quick_xml::Writer;
use qzs_model::variables::{Causality, Kind, VARIABLES};
use std::io::Write;
use std::path::Path;
use zip::write::SimpleFileOptions;

/// Name of the system and of the package.
pub const SYSTEM: &str = "QzsPaper";
/// Name of the FMU's component in the system.
pub const COMPONENT: &str = "qzs";

const NS_SSD: &str = "http://ssp-standard.org/SSP1/SystemStructureDescription";
const NS_SSC: &str = "http://ssp-standard.org/SSP1/SystemStructureCommon";
const NS_SSV: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterValues";

/// One parameter set: its name (the SSV's file stem), a description and its values.
#[derive(Clone, Debug)]
pub struct ParameterSet {
    /// File stem and `name` attribute, e.g. `paper-sec4-platform`.
    pub name: String,
    /// What the set is.
    pub description: String,
    /// The values.
    pub config: Config,
}

impl ParameterSet {
    /// The set in a TOML config file (name from its stem, description from its first comment).
    pub fn from_file(path: &Path) -> Result<ParameterSet> {
        let name = path
            .file_stem()
            .and_then(|s| s.to_str())
            .ok_or_else(|| SspError::NoFileName(path.display().to_string()))?
            .to_string();
        let text = std::fs::read_to_string(path).map_err(io("reading", path))?;
        let description = text
            .lines()
            .take_while(|l| l.starts_with('#'))
            .map(|l| l.trim_start_matches('#').trim())
            .collect::<Vec<_>>()
            .join(" ");
        let config = Config::from_sources(Some(path), &[])?;
        config.parameters()?;
        Ok(ParameterSet {
            name,
            description,
            config,
        })
    }

    /// The SSV file.
    pub fn ssv(&self) -> String {
        document(|w| {
            w.create_element("ssv:ParameterSet")
                .with_attributes([
                    ("xmlns:ssv", NS_SSV),
                    ("xmlns:ssc", NS_SSC),
                    ("version", "1.0"),
                    ("name", self.name.as_str()),
                ])
                .write_inner_content(|w| {
                    w.create_element("ssv:Parameters")
                        .write_inner_content(|w| self.write_parameters(w))?;
                    Ok(())
                })?;
            Ok(())
        })
    }

    fn write_parameters(&self, w: &mut Writer<Vec<u8>>) -> std::io::Result<()> {
        let (reals, ints) = self.config.assignments();
        let entries = reals
            .iter()
            .map(|&(n, v)| (n, "ssv:Real", format!("{v:?}")))
            .chain(ints.iter().map(|&(n, v)| (n, "ssv:Integer", v.to_string())));
        for (name, element, value) in entries {
            w.create_element("ssv:Parameter")
                .with_attribute(("name", name))
                .write_inner_content(|w| {
                    w.create_element(element)
                        .with_attribute(("value", value.as_str()))
                        .write_empty()?;
                    Ok(())
                })?;
        }
        Ok(())
    }
}

/// An XML document: the declaration, then what `body` writes.
fn document(body: impl FnOnce(&mut Writer<Vec<u8>>) -> std::io::Result<()>) -> String {
    let mut w = Writer::new_with_indent(Vec::new(), b' ', 2);
    w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))
        .and_then(|()| body(&mut w))
        .expect("writing to a Vec cannot fail");
    String::from_utf8(w.into_inner()).expect("UTF-8")
}

/// An SSD of the system bound to the parameter set `set` (`SystemStructure.ssd` for the
/// default set).
pub fn ssd(set: &ParameterSet, fmu_name: &str) -> String {
    let source = format!("resources/{fmu_name}");
    let binding = format!("resources/{}.ssv", set.name);
    document(|w| {
        w.create_element("ssd:SystemStructureDescription")
            .with_attributes([
                ("xmlns:ssd", NS_SSD),
                ("xmlns:ssc", NS_SSC),
                ("xmlns:ssv", NS_SSV),
                ("version", "1.0"),
                ("name", SYSTEM),
            ])
            .write_inner_content(|w| {
                w.create_element("ssd:System")
                    .with_attributes([
                        ("name", SYSTEM),
                        (
                            "description",
                            "The QZS sensor FMU with the paper's parameter sets",
                        ),
                    ])
                    .write_inner_content(|w| write_component(w, &binding, &source))?;
                w.create_element("ssd:DefaultExperiment")
                    .with_attributes([("startTime", "0.0"), ("stopTime", "10.0")])
                    .write_empty()?;
                Ok(())
            })?;
        Ok(())
    })
}

/// The system's one element: the component with the FMU at `source`, its output connectors
/// and its binding to the SSV `binding`.
fn write_component(w: &mut Writer<Vec<u8>>, binding: &str, source: &str) -> std::io::Result<()> {
    w.create_element("ssd:Elements").write_inner_content(|w| {
        w.create_element("ssd:Component")
            .with_attributes([
                ("name", COMPONENT),
                ("type", "application/x-fmu-sharedlibrary"),
                ("source", source),
            ])
            .write_inner_content(|w| {
                write_connectors(w)?;
                w.create_element("ssd:ParameterBindings")
                    .write_inner_content(|w| {
                        w.create_element("ssd:ParameterBinding")
                            .with_attribute(("source", binding))
                            .write_empty()?;
                        Ok(())
                    })?;
                Ok(())
            })?;
        Ok(())
    })?;
    Ok(())
}

/// A connector for every output of the FMU.
fn write_connectors(w: &mut Writer<Vec<u8>>) -> std::io::Result<()> {
    w.create_element("ssd:Connectors")
        .write_inner_content(|w| {
            for v in VARIABLES
                .iter()
                .filter(|v| v.causality == Causality::Output)
            {
                let element = match v.kind {
                    Kind::Real { .. } => "ssc:Real",
                    Kind::Integer { .. } => "ssc:Integer",
                };
                w.create_element("ssd:Connector")
                    .with_attributes([("name", v.name), ("kind", "output")])
                    .write_inner_content(|w| {
                        w.create_element(element).write_empty()?;
                        Ok(())
                    })?;
            }
            Ok(())
        })?;
    Ok(())
}

/// Writes the package `out` from the FMU at `fmu` and the parameter sets (the first is
/// `SystemStructure.ssd`'s binding; each also has its own SSD). Written to a temporary file and
/// renamed.
pub fn write(fmu: &Path, sets: &[ParameterSet], out: &Path) -> Result<()> {
    let default = sets.first().ok_or(SspError::NoParameterSet)?;
    let fmu_bytes = std::fs::read(fmu).map_err(io("reading", fmu))?;
    let fmu_name = fmu
        .file_name()
        .and_then(|s| s.to_str())
        .ok_or_else(|| SspError::NoFileName(fmu.display().to_string()))?;
    if let Some(dir) = out.parent() {
        std::fs::create_dir_all(dir).map_err(io("writing", dir))?;
    }
    let tmp = out.with_extension(format!("ssp.tmp{}", std::process::id()));
    {
        let file = std::fs::File::create(&tmp).map_err(io("writing", &tmp))?;
        let mut zip = zip::ZipWriter::new(file);
        let opts =
            SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
        zip.start_file("SystemStructure.ssd", opts)?;
        zip.write_all(ssd(default, fmu_name).as_bytes())
            .map_err(io("writing", &tmp))?;
        zip.add_directory("resources/", opts)?;
        zip.start_file(format!("resources/{fmu_name}"), opts)?;
        zip.write_all(&fmu_bytes).map_err(io("writing", &tmp))?;
        for set in sets {
            zip.start_file(format!("{}.ssd", set.name), opts)?;
            zip.write_all(ssd(set, fmu_name).as_bytes())
                .map_err(io("writing", &tmp))?;
            zip.start_file(format!("resources/{}.ssv", set.name), opts)?;
            zip.write_all(set.ssv().as_bytes())
                .map_err(io("writing", &tmp))?;
        }
        zip.finish()?;
    }
    std::fs::rename(&tmp, out).map_err(io("writing", out))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_ssv_holds_every_value_the_config_sets_relative_to_the_component() {
        let mut config = Config::default();
        config.apply_assignment("sensor.m=1.44").unwrap();
        config.apply_assignment("plant=1").unwrap();
        let set = ParameterSet {
            name: "test".into(),
            description: String::new(),
            config,
        };
        let ssv = set.ssv();
        assert!(ssv.contains(r#"<ssv:Parameter name="sensor.m">"#), "{ssv}");
        assert!(ssv.contains(r#"<ssv:Real value="1.44"/>"#), "{ssv}");
        assert!(ssv.contains(r#"<ssv:Integer value="1"/>"#), "{ssv}");
        let ssd = ssd(&set, "QzsSensor.fmu");
        assert!(ssd.contains(r#"source="resources/test.ssv""#));
        assert!(ssd.contains(r#"<ssd:Connector name="body.x" kind="output">"#));
        assert!(!ssd.contains("road.z_in") && !ssd.contains("ssd:Connection"));
        let component = &ssd[ssd.find("<ssd:Component").unwrap()..];
        assert!(component.contains("<ssd:ParameterBinding "), "{ssd}");
    }
}
