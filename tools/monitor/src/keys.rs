//! Keys from the terminal, read directly with poll(2) and read(2) on the tty.
//!
//! Not crossterm's event reader: when the terminal goes away (its tmux
//! session killed, an ssh link dropped) the tty reads end-of-file, and that
//! reader retries the read forever inside its own loop, spinning a CPU and
//! never returning to look at the stop flag. Here end-of-file, a hang-up or a
//! read error is [`Input::Gone`], and the monitor exits. Every wait is a
//! poll(2) with a timeout: nothing spins; a signal ends the wait early.

use std::fs::File;
use std::os::fd::{AsRawFd, RawFd};
use std::time::Duration;

/// What a key asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Key {
    /// Quit (`q`, Esc, Ctrl-C).
    Quit,
    /// Move the selection up (↑, `k`).
    Up,
    /// Move the selection down (↓, `j`).
    Down,
    /// Open the selected run (Enter).
    Enter,
    /// Open run number N (1-based, `1`–`9`).
    Number(usize),
    /// Anything else.
    Other,
}

/// What one wait brought.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Input {
    /// A key.
    Key(Key),
    /// Nothing within the timeout (or a signal came).
    Nothing,
    /// The terminal is gone (end-of-file, hang-up, read error).
    Gone,
}

/// The bytes of one read, as a key (raw mode: Ctrl-C is byte 3).
pub fn parse(bytes: &[u8]) -> Key {
    match bytes {
        [b'q'] | [0x1b] | [0x03] => Key::Quit,
        [b'\r'] | [b'\n'] => Key::Enter,
        [b'k'] | [0x1b, b'[' | b'O', b'A'] => Key::Up,
        [b'j'] | [0x1b, b'[' | b'O', b'B'] => Key::Down,
        [c @ b'1'..=b'9'] => Key::Number(usize::from(c - b'0')),
        _ => Key::Other,
    }
}

/// The terminal's input: stdin when it is a terminal, else `/dev/tty`, else
/// none (the monitor then only stops on a signal).
pub struct Keys {
    fd: Option<RawFd>,
    _tty: Option<File>,
}

impl Keys {
    /// Finds the terminal to read.
    pub fn open() -> Self {
        // SAFETY: isatty only inspects the descriptor.
        if unsafe { libc::isatty(0) } == 1 {
            return Self {
                fd: Some(0),
                _tty: None,
            };
        }
        match File::open("/dev/tty") {
            Ok(f) => Self {
                fd: Some(f.as_raw_fd()),
                _tty: Some(f),
            },
            Err(_) => Self {
                fd: None,
                _tty: None,
            },
        }
    }

    /// Waits up to `timeout` for a key.
    pub fn wait(&mut self, timeout: Duration) -> Input {
        let Some(fd) = self.fd else {
            std::thread::sleep(timeout);
            return Input::Nothing;
        };
        let mut p = libc::pollfd {
            fd,
            events: libc::POLLIN,
            revents: 0,
        };
        let ms = libc::c_int::try_from(timeout.as_millis()).unwrap_or(libc::c_int::MAX);
        // SAFETY: one valid pollfd, its count, a finite timeout.
        let n = unsafe { libc::poll(&mut p, 1, ms) };
        if n < 0 {
            return match std::io::Error::last_os_error().kind() {
                std::io::ErrorKind::Interrupted => Input::Nothing,
                _ => Input::Gone,
            };
        }
        if n == 0 {
            return Input::Nothing;
        }
        if p.revents & libc::POLLIN == 0 {
            // POLLHUP, POLLERR or POLLNVAL without data.
            return Input::Gone;
        }
        let mut buf = [0u8; 64];
        // SAFETY: reads at most buf.len() bytes into buf.
        let got = unsafe { libc::read(fd, buf.as_mut_ptr().cast(), buf.len()) };
        match got {
            0 => Input::Gone,
            n if n > 0 => Input::Key(parse(&buf[..n as usize])),
            _ => match std::io::Error::last_os_error().kind() {
                std::io::ErrorKind::Interrupted | std::io::ErrorKind::WouldBlock => Input::Nothing,
                _ => Input::Gone,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_mean_what_the_help_says() {
        assert_eq!(parse(b"q"), Key::Quit);
        assert_eq!(parse(&[0x1b]), Key::Quit);
        assert_eq!(parse(&[0x03]), Key::Quit, "Ctrl-C in raw mode");
        assert_eq!(parse(b"\r"), Key::Enter);
        assert_eq!(parse(b"\x1b[A"), Key::Up);
        assert_eq!(parse(b"\x1bOB"), Key::Down);
        assert_eq!(parse(b"k"), Key::Up);
        assert_eq!(parse(b"3"), Key::Number(3));
        assert_eq!(parse(b"0"), Key::Other);
        assert_eq!(parse(b"\x1b[C"), Key::Other);
    }

    #[test]
    fn an_input_at_end_of_file_is_gone_not_a_spin() {
        let (r, w) = {
            let mut fds = [0; 2];
            // SAFETY: pipe(2) fills two descriptors.
            assert_eq!(unsafe { libc::pipe(fds.as_mut_ptr()) }, 0);
            (fds[0], fds[1])
        };
        let mut keys = Keys {
            fd: Some(r),
            _tty: None,
        };
        assert_eq!(keys.wait(Duration::from_millis(10)), Input::Nothing);
        // SAFETY: writes one byte from a valid buffer, then closes our end.
        unsafe {
            libc::write(w, b"q".as_ptr().cast(), 1);
        }
        assert_eq!(keys.wait(Duration::from_millis(10)), Input::Key(Key::Quit));
        // SAFETY: closes the write end we own.
        unsafe { libc::close(w) };
        assert_eq!(keys.wait(Duration::from_secs(5)), Input::Gone);
        // SAFETY: closes the read end we own.
        unsafe { libc::close(r) };
    }
}
