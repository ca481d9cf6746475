//! fmuResourceLocation as FMI 2.0 masters really pass it.

use std::path::PathBuf;

fn percent_decode(s: &str) -> Result<String, String> {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = bytes
                .get(i + 1..i + 3)
                .and_then(|h| std::str::from_utf8(h).ok())
                .and_then(|h| u8::from_str_radix(h, 16).ok())
                .ok_or_else(|| format!("bad percent escape in '{s}'"))?;
            out.push(hex);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).map_err(|_| format!("'{s}' does not decode to UTF-8"))
}

/// The resources directory from `file:///p`, `file:/p`, `file://localhost/p` or a plain path;
/// `None` for an empty string. Other schemes and hosts are refused.
pub fn resource_dir(location: &str) -> Result<Option<PathBuf>, String> {
    if location.is_empty() {
        return Ok(None);
    }
    let Some(rest) = location.strip_prefix("file:") else {
        if location.contains("://") {
            return Err(format!(
                "fmuResourceLocation '{location}' is not a file: URI or a path"
            ));
        }
        return Ok(Some(PathBuf::from(location)));
    };
    let path = if let Some(after) = rest.strip_prefix("//") {
        // file://host/path: only an empty host or localhost is local.
        let (host, path) = after.split_at(after.find('/').unwrap_or(after.len()));
        if !(host.is_empty() || host.eq_ignore_ascii_case("localhost")) {
            return Err(format!(
                "fmuResourceLocation '{location}' names a remote host '{host}'"
            ));
        }
        path
    } else {
        rest
    };
    if !path.starts_with('/') {
        return Err(format!(
            "fmuResourceLocation '{location}' has no absolute path"
        ));
    }
    Ok(Some(PathBuf::from(percent_decode(path)?)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_form_masters_use() {
        let want = Some(PathBuf::from("/tmp/my fmu/resources"));
        for s in [
            "file:///tmp/my%20fmu/resources",
            "file:/tmp/my%20fmu/resources",
            "file://localhost/tmp/my%20fmu/resources",
        ] {
            assert_eq!(resource_dir(s).unwrap(), want, "{s}");
        }
        assert_eq!(
            resource_dir("/tmp/plain/resources").unwrap(),
            Some(PathBuf::from("/tmp/plain/resources"))
        );
        assert_eq!(resource_dir("").unwrap(), None);
        assert!(resource_dir("http://example.org/r").is_err());
        assert!(resource_dir("file://server/share").is_err());
        assert!(resource_dir("file:///bad%zz").is_err());
    }
}
