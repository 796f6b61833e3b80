//! Numbers in messages and tables: short, exact enough, no trailing zeros.

/// A number for a table or a message: at most 6 decimals (trailing zeros trimmed), or 4-digit
/// scientific notation outside [1e-3, 1e6).
pub fn short(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 1e-3 && v.abs() < 1e6 {
        let s = format!("{v:.6}");
        let s = s.trim_end_matches('0').trim_end_matches('.').to_string();
        if s.len() > 12 {
            format!("{v:.4e}")
        } else {
            s
        }
    } else {
        format!("{v:.4e}")
    }
}
