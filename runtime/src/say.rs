//! A process's messages to its log. `eprintln!` panics when stderr cannot be written, and a
//! process's stderr is its log file in the run directory: on a full disk every process then
//! died at its first message (exit 101 all round). [`say!`](crate::say) drops a line
//! that cannot be written instead; what matters goes out through exit codes and samples.

/// Writes one line to stderr, ignoring a failed write.
#[macro_export]
macro_rules! say {
    ($($arg:tt)*) => {{
        use ::std::io::Write as _;
        let _ = ::std::writeln!(::std::io::stderr(), $($arg)*);
    }};
}
