//! Option values with units: frequencies (`0.9Hz`), forces (`1.5kN`), lengths (`100mm`).

use anyhow::Result;

/// A frequency: a number in rad/s, or with a unit, `5.5rad/s` or `0.9Hz`.
pub(crate) fn frequency(s: &str) -> Result<f64, String> {
    let t = s.trim();
    let (number, factor) = if let Some(v) = t.strip_suffix("Hz").or_else(|| t.strip_suffix("hz")) {
        (v, 2.0 * std::f64::consts::PI)
    } else {
        (t.strip_suffix("rad/s").unwrap_or(t), 1.0)
    };
    number
        .trim()
        .parse::<f64>()
        .map(|v| v * factor)
        .map_err(|_| {
            format!("{s:?} is not a frequency (a number in rad/s, or with a unit: 5.5rad/s, 0.9Hz)")
        })
}

/// A number with an optional unit from `units` (suffix, factor to the base unit), the longest
/// suffix tried first.
pub(crate) fn with_unit(s: &str, units: &[(&str, f64)], what: &str) -> Result<f64, String> {
    let t = s.trim();
    let (number, factor) = units
        .iter()
        .find_map(|(u, f)| t.strip_suffix(u).map(|n| (n, *f)))
        .unwrap_or((t, 1.0));
    let names: Vec<&str> = units.iter().map(|(u, _)| *u).collect();
    number
        .trim()
        .parse::<f64>()
        .map(|v| v * factor)
        .map_err(|_| {
            format!(
                "{s:?} is not {what} (a number, or with a unit: {})",
                names.join(", ")
            )
        })
}

/// A force [N], or with a unit: `300N`, `1.5kN`.
pub(crate) fn force(s: &str) -> Result<f64, String> {
    with_unit(s, &[("kN", 1e3), ("N", 1.0)], "a force in N")
}

/// A length [m], or with a unit: `0.1m`, `100mm`, `10cm`.
pub(crate) fn length(s: &str) -> Result<f64, String> {
    with_unit(
        s,
        &[("mm", 1e-3), ("cm", 1e-2), ("m", 1.0)],
        "a length in m",
    )
}

/// A plot file: every `--plot` writes SVG, so its name ends in `.svg`.
pub(crate) fn svg_file(s: &str) -> Result<std::path::PathBuf, String> {
    let p = std::path::PathBuf::from(s);
    match p.extension().and_then(|e| e.to_str()) {
        Some(e) if e.eq_ignore_ascii_case("svg") => Ok(p),
        _ => Err(format!(
            "{s:?}: the plot is written as SVG, so give a file name ending in .svg"
        )),
    }
}
