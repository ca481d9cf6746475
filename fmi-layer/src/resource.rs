//! fmuResourceLocation as FMI 2.0 masters really pass it (FMI 2.0 §2.1.6, RFC 8089), read as a
//! path of the platform the FMU runs on.

use std::path::PathBuf;

/// How the platform writes paths.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Platform {
    Posix,
    Windows,
}

impl Platform {
    /// The platform this binary was built for.
    pub const NATIVE: Platform = if cfg!(windows) {
        Platform::Windows
    } else {
        Platform::Posix
    };
}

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

/// `/C:/dir` or `/C|/dir` (RFC 8089's drive letter after the authority), as `C:/dir`.
fn drive_path(path: &str) -> Option<String> {
    let b = path.as_bytes();
    let drive = b.len() >= 3 && b[0] == b'/' && b[1].is_ascii_alphabetic();
    let colon = drive && (b[2] == b':' || b[2] == b'|') && (b.len() == 3 || b[3] == b'/');
    colon.then(|| format!("{}:{}", &path[1..2], &path[3..]))
}

/// The resources directory of `location` on `platform`: from `file:///p`, `file:/p`,
/// `file://localhost/p` or a plain path; on Windows also `file:///C:/p` (and the other two forms
/// with a drive), as `C:\p`, and `file://server/share/p` as the UNC path `\\server\share\p`.
/// Percent escapes are decoded. `None` for an empty string. Other schemes, and a remote host on
/// POSIX, are refused with a message.
pub fn parse(location: &str, platform: Platform) -> Result<Option<String>, String> {
    if location.is_empty() {
        return Ok(None);
    }
    let Some(rest) = location.strip_prefix("file:") else {
        if location.contains("://") {
            return Err(format!(
                "fmuResourceLocation '{location}' is not a file: URI or a path"
            ));
        }
        return Ok(Some(location.to_string()));
    };
    let (host, path) = match rest.strip_prefix("//") {
        Some(after) => after.split_at(after.find('/').unwrap_or(after.len())),
        None => ("", rest),
    };
    let remote = !(host.is_empty() || host.eq_ignore_ascii_case("localhost"));
    if !path.starts_with('/') {
        return Err(format!(
            "fmuResourceLocation '{location}' has no absolute path"
        ));
    }
    let path = percent_decode(path)?;
    match platform {
        Platform::Posix if remote => Err(format!(
            "fmuResourceLocation '{location}' names a remote host '{host}': this platform has no path for it"
        )),
        Platform::Posix => Ok(Some(path)),
        Platform::Windows if remote => {
            let host = percent_decode(host)?;
            Ok(Some(format!(r"\\{host}{}", path.replace('/', r"\"))))
        }
        Platform::Windows => match drive_path(&path) {
            Some(p) => Ok(Some(p.replace('/', r"\"))),
            None => Err(format!(
                "fmuResourceLocation '{location}' has no drive letter (file:///C:/...) or server (file://server/share/...)"
            )),
        },
    }
}

/// The resources directory of `location` on this platform (see [`parse`]).
pub fn resource_dir(location: &str) -> Result<Option<PathBuf>, String> {
    parse(location, Platform::NATIVE).map(|p| p.map(PathBuf::from))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn posix(s: &str) -> Result<Option<String>, String> {
        parse(s, Platform::Posix)
    }

    fn windows(s: &str) -> Result<Option<String>, String> {
        parse(s, Platform::Windows)
    }

    #[test]
    fn every_form_masters_use_on_posix() {
        let want = Some("/tmp/my fmu/resources".to_string());
        for s in [
            "file:///tmp/my%20fmu/resources",
            "file:/tmp/my%20fmu/resources",
            "file://localhost/tmp/my%20fmu/resources",
            "file://LOCALHOST/tmp/my%20fmu/resources",
        ] {
            assert_eq!(posix(s).unwrap(), want, "{s}");
        }
        assert_eq!(
            posix("file:///tmp/fm%C3%BC").unwrap().as_deref(),
            Some("/tmp/fmü")
        );
        assert_eq!(
            posix("/tmp/plain/resources").unwrap().as_deref(),
            Some("/tmp/plain/resources")
        );
        assert_eq!(posix("").unwrap(), None);
        assert!(posix("http://example.org/r").is_err());
        let e = posix("file://server/share").unwrap_err();
        assert!(e.contains("remote host 'server'"), "{e}");
        assert!(posix("file:///bad%zz").is_err());
        assert!(posix("file:relative/path").is_err());
    }

    #[test]
    fn every_form_masters_use_on_windows() {
        let want = Some(r"C:\my fmu\resources".to_string());
        for s in [
            "file:///C:/my%20fmu/resources",
            "file:/C:/my%20fmu/resources",
            "file://localhost/C:/my%20fmu/resources",
            "file:///C|/my%20fmu/resources",
        ] {
            assert_eq!(windows(s).unwrap(), want, "{s}");
        }
        assert_eq!(
            windows("file:///d:/arm%20fm%C3%BC/").unwrap().as_deref(),
            Some(r"d:\arm fmü\")
        );
        assert_eq!(windows("file:///C:").unwrap().as_deref(), Some("C:"));
        assert_eq!(
            windows("file://server/share/arm%20fmu/resources")
                .unwrap()
                .as_deref(),
            Some(r"\\server\share\arm fmu\resources")
        );
        assert_eq!(
            windows(r"C:\plain\resources").unwrap().as_deref(),
            Some(r"C:\plain\resources")
        );
        assert_eq!(windows("").unwrap(), None);
        let e = windows("file:///tmp/resources").unwrap_err();
        assert!(e.contains("no drive letter"), "{e}");
        assert!(windows("http://example.org/r").is_err());
        assert!(windows("file:///C:/bad%zz").is_err());
        assert!(windows("file:///CC:/x").is_err());
    }
}
