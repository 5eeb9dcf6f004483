//! The live status line, as a terminal and a log file each expect it: on a terminal one line
//! rewritten in place and cut to the terminal's width (so it never wraps, whatever the width or
//! a resize); into a pipe or a file one plain line now and then, as cargo and dora do; nothing
//! with `--quiet`.

use std::io::{IsTerminal, Write};
use std::os::fd::AsRawFd;
use std::time::{Duration, Instant};

/// How often a live line is rewritten on a terminal.
pub const LIVE_EVERY: Duration = Duration::from_millis(200);
/// How often a plain progress line is written when stderr is not a terminal.
pub const PLAIN_EVERY: Duration = Duration::from_secs(5);

/// Where the status goes.
#[derive(Debug)]
pub enum Progress {
    /// A terminal: one line rewritten in place.
    Live {
        last: Option<Instant>,
    },
    /// A pipe or a file: a plain line every [`PLAIN_EVERY`].
    Plain {
        last: Option<Instant>,
    },
    Quiet,
}

/// The columns of the terminal on `fd`, if it is one.
pub fn terminal_columns(fd: &impl AsRawFd) -> Option<usize> {
    let mut size = libc::winsize {
        ws_row: 0,
        ws_col: 0,
        ws_xpixel: 0,
        ws_ypixel: 0,
    };
    // SAFETY: TIOCGWINSZ fills the winsize we own; the fd is open for the call.
    let rc = unsafe { libc::ioctl(fd.as_raw_fd(), libc::TIOCGWINSZ, &mut size) };
    (rc == 0 && size.ws_col > 0).then_some(size.ws_col as usize)
}

/// `line` cut to fit `columns` without wrapping: at most `columns - 1` characters, since a
/// character in the last column makes some terminals wrap before the next `\r`.
pub fn fit(line: &str, columns: usize) -> &str {
    let max = columns.saturating_sub(1).max(1);
    match line.char_indices().nth(max) {
        Some((i, _)) => &line[..i],
        None => line,
    }
}

impl Progress {
    pub fn new(quiet: bool) -> Self {
        if quiet {
            Progress::Quiet
        } else if std::io::stderr().is_terminal() {
            Progress::Live { last: None }
        } else {
            Progress::Plain { last: None }
        }
    }

    /// Shows `line` if it is time to.
    pub fn update(&mut self, line: impl FnOnce() -> String) {
        let now = Instant::now();
        match self {
            Progress::Quiet => {}
            Progress::Live { last } => {
                if last.is_none_or(|t| now - t >= LIVE_EVERY) {
                    *last = Some(now);
                    live(&line());
                }
            }
            Progress::Plain { last } => {
                if last.is_none_or(|t| now - t >= PLAIN_EVERY) {
                    *last = Some(now);
                    runtime::say!("{}", line());
                }
            }
        }
    }

    /// The last status, once, at the end.
    pub fn finish(&mut self, line: String) {
        match self {
            Progress::Quiet => {}
            Progress::Live { .. } => {
                live(&line);
                runtime::say!();
            }
            Progress::Plain { .. } => runtime::say!("{line}"),
        }
    }
}

fn live(line: &str) {
    let stderr = std::io::stderr();
    let columns = terminal_columns(&stderr).unwrap_or(80);
    let mut e = stderr.lock();
    let _ = write!(e, "\r{}\x1b[K", fit(line, columns));
    let _ = e.flush();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_is_cut_to_the_width_and_never_split_inside_a_character() {
        let line = "cycle    12  true pose (+0.123, -0.456, +0.78 rad)  to goal 2.345 m  e2e 301 us (worst 7835)  misses 0  driving";
        assert!(line.chars().count() > 80);
        assert_eq!(fit(line, 80).chars().count(), 79);
        assert_eq!(fit("short", 80), "short");
        assert_eq!(fit("éééé", 3), "éé");
        assert_eq!(fit("abc", 0), "a");
    }
}
