//! How the commands print and read quantities: byte sizes and RGB triples.

use glam::Vec3;

pub use vlf::memory::human_bytes;

/// An RGB triple in fixed columns.
pub fn fmt_rgb(v: Vec3) -> String {
    format!("{:>9.4} {:>9.4} {:>9.4}", v.x, v.y, v.z)
}

/// A size such as `512M`, `1.5G`, `2GiB`, `800MB` or `1000000` (bytes); the
/// suffixes K, M, G, T are powers of 1024, with or without `B`/`iB`.
pub fn parse_size(s: &str) -> Result<u64, String> {
    let t = s.trim();
    let digits = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (number, unit) = t.split_at(digits);
    let value: f64 = number
        .parse()
        .map_err(|_| format!("'{s}' is not a size (for example 512M or 2G)"))?;
    let scale = match unit.trim().to_ascii_uppercase().as_str() {
        "" | "B" => 1u64,
        "K" | "KB" | "KIB" => 1 << 10,
        "M" | "MB" | "MIB" => 1 << 20,
        "G" | "GB" | "GIB" => 1 << 30,
        "T" | "TB" | "TIB" => 1 << 40,
        other => {
            return Err(format!(
                "'{other}' in '{s}' is not a size unit (K, M, G, T)"
            ))
        }
    };
    let bytes = value * scale as f64;
    if !(bytes.is_finite() && bytes >= 1.0 && bytes < u64::MAX as f64) {
        return Err(format!("'{s}' is not a positive size"));
    }
    Ok(bytes as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_with_binary_units() {
        assert_eq!(parse_size("512M"), Ok(512 << 20));
        assert_eq!(parse_size("1.5G"), Ok(3 << 29));
        assert_eq!(parse_size("2GiB"), Ok(2 << 30));
        assert_eq!(parse_size("800 MB"), Ok(800 << 20));
        assert_eq!(parse_size("4096"), Ok(4096));
        for bad in ["", "G", "-1G", "0", "12Q", "1..2M"] {
            assert!(parse_size(bad).is_err(), "{bad}");
        }
    }
}
