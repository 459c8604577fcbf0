//! Reading files the user names, with a size limit that holds whatever the
//! file is: a regular file, a device (`/dev/zero`, `/dev/urandom`), a pipe or
//! `/dev/stdin` — at most `limit` + 1 bytes are ever read.

use std::io::Read;
use std::path::Path;

/// Read the UTF-8 text of `path`, refusing anything over `limit` bytes.
/// The error is a sentence naming the problem (the caller names the file).
///
/// ```
/// use nonholonomic_models::read_limited::read_text;
/// let err = read_text(std::path::Path::new("/dev/zero"), 1024).unwrap_err();
/// assert!(err.contains("more than 1024 bytes"), "{err}");
/// ```
pub fn read_text(path: &Path, limit: usize) -> Result<String, String> {
    let file = std::fs::File::open(path).map_err(|e| e.to_string())?;
    if file.metadata().is_ok_and(|m| m.is_dir()) {
        return Err("it is a directory, not a file".into());
    }
    let mut bytes = Vec::new();
    file.take(limit as u64 + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| e.to_string())?;
    if bytes.len() > limit {
        return Err(format!(
            "it has more than {limit} bytes, the limit for such files"
        ));
    }
    String::from_utf8(bytes).map_err(|e| {
        format!(
            "it is not UTF-8 text (invalid byte at offset {})",
            e.utf8_error().valid_up_to()
        )
    })
}
