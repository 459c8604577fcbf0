//! Writing to standard output without panicking: a closed pipe (`| head`)
//! ends the program quietly, as command-line tools do; any other write error
//! (`> /dev/full`) is reported and exits 2.

use std::io::Write;

/// Write `text` and a newline to standard output.
pub fn line(text: &str) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    match writeln!(out, "{text}").and_then(|()| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => std::process::exit(0),
        Err(e) => Err(anyhow::anyhow!("cannot write to standard output: {e}")),
    }
}

/// `println!` that returns the write error instead of panicking.
#[macro_export]
macro_rules! outln {
    () => {
        $crate::stdout::line("")
    };
    ($($arg:tt)*) => {
        $crate::stdout::line(&format!($($arg)*))
    };
}
