//! The pseudo-terminal pair standing in for the USB serial port.

use nix::fcntl::{fcntl, FcntlArg, FdFlag, OFlag};
use nix::sys::termios::{cfmakeraw, tcgetattr, tcsetattr, SetArg};
use std::io;
use std::os::fd::{AsFd, AsRawFd, OwnedFd, RawFd};
use std::path::{Path, PathBuf};

/// A pty pair in raw mode. The slave fd stays open for the pair's lifetime (otherwise reads of the
/// master return EIO while no host has the port open); the master is non-blocking.
#[derive(Debug)]
pub struct Pty {
    master: OwnedFd,
    _slave: OwnedFd,
    slave_path: PathBuf,
}

fn err(what: &str, e: impl std::fmt::Display) -> io::Error {
    io::Error::other(format!("{what}: {e}"))
}

impl Pty {
    pub fn open() -> io::Result<Self> {
        let pair = nix::pty::openpty(None, None).map_err(|e| err("openpty", e))?;
        // Raw mode on the slave before anything is written: a fresh pty is cooked (echo, CR/LF
        // translation, XON/XOFF swallowing 0x11/0x13).
        let mut t =
            tcgetattr(pair.slave.as_fd()).map_err(|e| err("tcgetattr on the pty slave", e))?;
        cfmakeraw(&mut t);
        tcsetattr(pair.slave.as_fd(), SetArg::TCSANOW, &t)
            .map_err(|e| err("tcsetattr (raw mode) on the pty slave", e))?;
        // Close-on-exec, both ends: a process spawned meanwhile (a test's serial-io) must not
        // hold the "hardware" end open, or closing it (the port vanishing) would not hang up
        // the host's side.
        for (end, fd) in [
            ("master", pair.master.as_fd()),
            ("slave", pair.slave.as_fd()),
        ] {
            fcntl(fd, FcntlArg::F_SETFD(FdFlag::FD_CLOEXEC))
                .map_err(|e| err(&format!("fcntl(FD_CLOEXEC) on the pty {end}"), e))?;
        }
        let flags = fcntl(pair.master.as_fd(), FcntlArg::F_GETFL)
            .map_err(|e| err("fcntl(F_GETFL) on the pty master", e))?;
        fcntl(
            pair.master.as_fd(),
            FcntlArg::F_SETFL(OFlag::from_bits_truncate(flags) | OFlag::O_NONBLOCK),
        )
        .map_err(|e| err("fcntl(O_NONBLOCK) on the pty master", e))?;
        let slave_path = nix::unistd::ttyname(pair.slave.as_fd())
            .map_err(|e| err("ttyname of the pty slave", e))?;
        Ok(Self {
            master: pair.master,
            _slave: pair.slave,
            slave_path,
        })
    }

    pub fn slave_path(&self) -> &Path {
        &self.slave_path
    }

    pub fn master_fd(&self) -> RawFd {
        self.master.as_raw_fd()
    }

    /// Non-blocking write to the master; `Ok(0)` when the pty's buffer is full.
    pub fn write(&self, bytes: &[u8]) -> io::Result<usize> {
        match nix::unistd::write(&self.master, bytes) {
            Ok(n) => Ok(n),
            Err(nix::errno::Errno::EAGAIN) => Ok(0),
            Err(e) => Err(err("write to the pty master", e)),
        }
    }

    /// Non-blocking read from the master; `Ok(0)` when nothing is there.
    pub fn read(&self, buf: &mut [u8]) -> io::Result<usize> {
        match nix::unistd::read(&self.master, buf) {
            Ok(n) => Ok(n),
            Err(nix::errno::Errno::EAGAIN) => Ok(0),
            Err(e) => Err(err("read from the pty master", e)),
        }
    }

    /// Points `link` at this pty's slave, replacing whatever `link` was, atomically.
    pub fn link_at(&self, link: &Path) -> io::Result<()> {
        let mut tmp = link.as_os_str().to_owned();
        tmp.push(".tmp");
        let tmp = PathBuf::from(tmp);
        let _ = std::fs::remove_file(&tmp);
        std::os::unix::fs::symlink(&self.slave_path, &tmp).map_err(|e| {
            err(
                &format!("symlink {} -> {}", tmp.display(), self.slave_path.display()),
                e,
            )
        })?;
        std::fs::rename(&tmp, link).map_err(|e| {
            err(
                &format!("rename {} to {}", tmp.display(), link.display()),
                e,
            )
        })
    }
}

/// The pty behind a symlink, which can vanish and come back as a new pty at the same path.
pub struct PtyLink {
    pub pty: Option<Pty>,
    path: PathBuf,
}

impl PtyLink {
    pub fn open(path: &Path) -> Result<Self, Box<dyn std::error::Error>> {
        let pty = Pty::open().map_err(|e| format!("virtual-mcu: creating the pty: {e}"))?;
        pty.link_at(path)?;
        Ok(Self {
            pty: Some(pty),
            path: path.to_path_buf(),
        })
    }

    pub fn vanish(&mut self) {
        self.pty = None;
        let _ = std::fs::remove_file(&self.path);
    }

    pub fn reappear(&mut self) -> Result<(), Box<dyn std::error::Error>> {
        let pty = Pty::open().map_err(|e| format!("virtual-mcu: re-creating the pty: {e}"))?;
        pty.link_at(&self.path)?;
        runtime::say!(
            "virtual-mcu: port back: {} -> {}",
            self.path.display(),
            pty.slave_path().display()
        );
        self.pty = Some(pty);
        Ok(())
    }
}

impl Drop for PtyLink {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::{Read, Write};

    #[test]
    fn bytes_cross_the_pair_unchanged() {
        let pty = Pty::open().unwrap();
        let dir = std::env::temp_dir().join(format!("vmcu-pty-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let link = dir.join("port");
        pty.link_at(&link).unwrap();
        assert_eq!(std::fs::read_link(&link).unwrap(), pty.slave_path());
        let mut host = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(&link)
            .unwrap();
        // Bytes a cooked tty would mangle: XON/XOFF, CR, LF, 0x00, 0x7F.
        let bytes = [0x11u8, 0x13, b'\r', b'\n', 0, 0x7F, 0x03, 0xFF];
        assert_eq!(pty.write(&bytes).unwrap(), bytes.len());
        let mut got = [0u8; 8];
        host.read_exact(&mut got).unwrap();
        assert_eq!(got, bytes);
        host.write_all(&bytes).unwrap();
        let mut back = [0u8; 8];
        let mut n = 0;
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(5);
        while n < 8 && std::time::Instant::now() < deadline {
            n += pty.read(&mut back[n..]).unwrap();
        }
        assert_eq!(back, bytes);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
