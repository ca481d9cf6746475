//! Packaging: the `.fmu` archives (FMI 2.0 §2.3, FMI 3.0 §2.5) from the built shared object, which
//! exports both editions' C functions.

use crate::instance::Edition;
use crate::model::Model;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use zip::write::SimpleFileOptions;

fn read(path: &Path) -> Result<Vec<u8>, String> {
    fs::read(path).map_err(|e| {
        format!(
            "cannot read {}: {e} (build it with cargo run -p fmu-pack)",
            path.display()
        )
    })
}

/// Writes `<out_dir>/<modelIdentifier>.fmu` of `edition` with modelDescription.xml, the binary
/// (FMI 2.0: binaries/linux64/<modelIdentifier>.so, with `win64` binaries/win64/….dll; FMI 3.0:
/// binaries/x86_64-linux/….so and binaries/x86_64-windows/….dll) and documentation/index.html.
/// The model description is the same for both platforms.
pub fn write_fmu<M: Model>(
    edition: Edition,
    shared_object: &Path,
    win64: Option<&Path>,
    out_dir: &Path,
) -> Result<PathBuf, String> {
    let id = M::INFO.model_identifier;
    let binary = read(shared_object)?;
    let dll = win64.map(read).transpose()?;
    let (xml, linux, windows) = match edition {
        Edition::Fmi2 => (
            crate::fmi2::xml::model_description::<M>()?,
            "linux64",
            "win64",
        ),
        Edition::Fmi3 => (
            crate::fmi3::xml::model_description::<M>()?,
            "x86_64-linux",
            "x86_64-windows",
        ),
    };
    let html = crate::doc::index_html::<M>(edition);
    fs::create_dir_all(out_dir).map_err(|e| format!("cannot create {}: {e}", out_dir.display()))?;
    let path = out_dir.join(format!("{id}.fmu"));
    let file =
        fs::File::create(&path).map_err(|e| format!("cannot create {}: {e}", path.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    let options = SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
    let mut entries: Vec<(String, &[u8], u32)> = vec![
        ("modelDescription.xml".into(), xml.as_bytes(), 0o644),
        (format!("binaries/{linux}/{id}.so"), &binary, 0o755),
        ("documentation/index.html".into(), html.as_bytes(), 0o644),
    ];
    if let Some(dll) = &dll {
        entries.push((format!("binaries/{windows}/{id}.dll"), dll, 0o755));
    }
    for (name, data, mode) in entries {
        zip.start_file(name.as_str(), options.unix_permissions(mode))
            .and_then(|_| zip.write_all(data).map_err(Into::into))
            .map_err(|e| format!("cannot write {name} into {}: {e}", path.display()))?;
    }
    zip.finish()
        .map_err(|e| format!("cannot finish {}: {e}", path.display()))?;
    Ok(path)
}

/// Entry point of an FMU crate's packaging binary: the cdylib `lib_file` is looked up beside
/// the running executable (the same target profile directory) and the FMU is written to
/// `<target>/fmu/` (FMI 2.0) and `<target>/fmu/fmi3/` (FMI 3.0). The first argument, if any, is
/// the model's Windows DLL (fmu-pack builds it).
pub fn main<M: Model>(lib_file: &str) {
    let win64 = std::env::args_os().nth(1).map(PathBuf::from);
    let result = std::env::current_exe()
        .map_err(|e| e.to_string())
        .and_then(|exe| {
            let profile_dir = exe.parent().ok_or("no executable directory")?.to_path_buf();
            let target_dir = profile_dir
                .parent()
                .ok_or("no target directory")?
                .to_path_buf();
            let fmu_dir = target_dir.join("fmu");
            let lib = profile_dir.join(lib_file);
            let fmi2 = write_fmu::<M>(Edition::Fmi2, &lib, win64.as_deref(), &fmu_dir)?;
            let fmi3 =
                write_fmu::<M>(Edition::Fmi3, &lib, win64.as_deref(), &fmu_dir.join("fmi3"))?;
            Ok((fmi2, fmi3))
        });
    match result {
        Ok((fmi2, fmi3)) => println!("wrote {} and {}", fmi2.display(), fmi3.display()),
        Err(e) => {
            eprintln!("error: packaging {} failed: {e}", M::INFO.model_identifier);
            std::process::exit(1);
        }
    }
}
