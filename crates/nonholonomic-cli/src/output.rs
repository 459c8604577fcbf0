//! Files of outcomes: CSV of sampled motions and their time-response plots.
//!
//! Every output is checked before the work starts ([`check_output`]) and
//! written through a temporary file in the same folder that is renamed into
//! place only when complete ([`write_atomically`]): a failure never leaves a
//! truncated file or overwrites the user's old one.

use std::io::Write;
use std::path::Path;

use anyhow::{Context, Result};
use nonholonomic::sim::Trajectory;
use nonholonomic_models::api::Sampled;

/// Check an output path before any work: its folder exists, it is not a
/// folder, and (for pictures) its extension is one of `formats`.
pub fn check_output(flag: &str, path: &Path, formats: &[nonholonomic_viz::Format]) -> Result<()> {
    if !formats.is_empty() {
        nonholonomic_viz::format_of(path, formats).with_context(|| flag.to_string())?;
    }
    if path.is_dir() {
        anyhow::bail!("{flag} '{}' is a folder; give a file name", path.display());
    }
    let parent = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !parent.is_dir() {
        anyhow::bail!(
            "{flag} '{}': the folder '{}' does not exist",
            path.display(),
            parent.display()
        );
    }
    // Can the file be written there? Try the temporary file it goes through.
    let tmp = partial_path(path)?;
    match std::fs::File::create(&tmp) {
        Ok(_) => {
            let _ = std::fs::remove_file(&tmp);
            Ok(())
        }
        Err(e) => anyhow::bail!(
            "{flag} '{}': cannot write in the folder '{}': {e}",
            path.display(),
            parent.display()
        ),
    }
}

/// The temporary file beside `path` that [`write_atomically`] writes first
/// (same extension, so that writers that pick the format by it still do).
fn partial_path(path: &Path) -> Result<std::path::PathBuf> {
    let name = path
        .file_name()
        .with_context(|| format!("'{}' has no file name", path.display()))?
        .to_string_lossy()
        .into_owned();
    let ext = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    Ok(path.with_file_name(format!(".{name}.partial-{}{ext}", std::process::id())))
}

/// Write `path` through a temporary file beside it, renamed into place when
/// `write` succeeds and removed when it fails (errors name `path`, not the
/// temporary file).
pub fn write_atomically(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let tmp = partial_path(path)?;
    let _registered = crate::interrupt::Partial::new(&tmp);
    match write(&tmp) {
        Ok(()) => std::fs::rename(&tmp, path).with_context(|| {
            let _ = std::fs::remove_file(&tmp);
            format!("cannot write '{}'", path.display())
        }),
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            let (t, p) = (tmp.display().to_string(), path.display().to_string());
            let text = format!("{e:#}");
            if text.contains(&t) {
                Err(anyhow::anyhow!("{}", text.replace(&t, &p)))
            } else {
                Err(e)
            }
        }
    }
}

/// Write a sampled motion as CSV (`csv`) and as a plot (`plot`), when asked.
pub fn write_sampled(s: &Sampled, csv: Option<&Path>, plot: Option<&Path>) -> Result<()> {
    if let Some(path) = csv {
        write_atomically(path, |tmp| {
            write_csv_named(tmp, &s.names, &s.inputs, &s.trajectory)
        })?;
    }
    let Some(path) = plot else {
        return Ok(());
    };
    write_atomically(path, |tmp| Ok(nonholonomic_viz::write_sampled(tmp, s)?))
}

/// Write t, states and controls as CSV with the given column names.
pub fn write_csv_named(
    path: &Path,
    states: &[String],
    inputs: &[String],
    t: &Trajectory,
) -> Result<()> {
    let file = std::fs::File::create(path)
        .with_context(|| format!("cannot create '{}'", path.display()))?;
    let mut w = std::io::BufWriter::new(file);
    let header: Vec<String> = std::iter::once("t".to_string())
        .chain(states.iter().cloned())
        .chain(inputs.iter().cloned())
        .collect();
    writeln!(w, "{}", header.join(","))?;
    for k in 0..t.t.len() {
        let row: Vec<String> = std::iter::once(t.t[k])
            .chain(t.q[k].iter().copied())
            .chain(t.u[k].iter().copied())
            .map(|v| format!("{v:.17e}"))
            .collect();
        writeln!(w, "{}", row.join(","))?;
    }
    w.flush()
        .with_context(|| format!("cannot write '{}'", path.display()))?;
    Ok(())
}
