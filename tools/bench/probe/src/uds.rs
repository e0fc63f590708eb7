//! The Unix-domain-socket ping-pong: what a user would write without iceoryx2.
//!
//! Same protocol and payloads as [`super::ipc`]: the ping side writes the bytes
//! of a [`JointCommand`], the pong side answers with the bytes of a
//! [`PlantState`] of the same tick, over one `SOCK_STREAM` connection. By
//! default both sides block in `read` (the ordinary way); with `spin` both set
//! the socket non-blocking and busy-poll, which removes the wake-up cost and
//! leaves the kernel's copy and syscall cost alone.

use std::io::{ErrorKind, Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use hdrhistogram::Histogram;
use shared::msg::{JointCommand, PlantState};

use super::ipc::{PEER_TIMEOUT, STOP};
use super::stats;

const CMD_BYTES: usize = std::mem::size_of::<JointCommand>();
const STATE_BYTES: usize = std::mem::size_of::<PlantState>();

/// Reads exactly `buf.len()` bytes, busy-polling a non-blocking socket when
/// `spin` is set. Returns `false` on a clean end of stream.
fn read_all(s: &mut UnixStream, buf: &mut [u8], spin: bool) -> Result<bool> {
    let mut got = 0;
    let start = Instant::now();
    while got < buf.len() {
        match s.read(&mut buf[got..]) {
            Ok(0) => return Ok(false),
            Ok(n) => got += n,
            Err(e) if e.kind() == ErrorKind::WouldBlock && spin => {
                if start.elapsed() > PEER_TIMEOUT {
                    bail!("peer silent for {} s", PEER_TIMEOUT.as_secs());
                }
                std::hint::spin_loop();
            }
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            Err(e) => return Err(e).context("socket read failed"),
        }
    }
    Ok(true)
}

fn write_all(s: &mut UnixStream, buf: &[u8]) -> Result<()> {
    let mut put = 0;
    while put < buf.len() {
        match s.write(&buf[put..]) {
            Ok(n) => put += n,
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::Interrupted) => {
                std::hint::spin_loop();
            }
            Err(e) => return Err(e).context("socket write failed"),
        }
    }
    Ok(())
}

/// The tick stored in the first 8 bytes of either message (both start with it).
fn tick_of(buf: &[u8]) -> u64 {
    let mut b = [0u8; 8];
    b.copy_from_slice(&buf[..8]);
    u64::from_ne_bytes(b)
}

/// The pong peer: listens on `socket`, accepts one connection, answers every
/// command with a state-sized message of the same tick until [`STOP`].
pub fn uds_pong(socket: &Path, spin: bool) -> Result<()> {
    let _ = std::fs::remove_file(socket);
    let listener = UnixListener::bind(socket)
        .with_context(|| format!("cannot listen on {}", socket.display()))?;
    listener.set_nonblocking(true)?;
    let start = Instant::now();
    let mut s = loop {
        match listener.accept() {
            Ok((s, _)) => break s,
            Err(e) if e.kind() == ErrorKind::WouldBlock => {
                if start.elapsed() > PEER_TIMEOUT {
                    bail!("no ping peer connected within {} s", PEER_TIMEOUT.as_secs());
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            Err(e) => return Err(e).context("accept failed"),
        }
    };
    let _ = std::fs::remove_file(socket);
    s.set_nonblocking(spin)?;
    s.set_read_timeout(Some(PEER_TIMEOUT))?;
    let mut cmd = [0u8; CMD_BYTES];
    let mut state = [0u8; STATE_BYTES];
    loop {
        if !read_all(&mut s, &mut cmd, spin)? {
            return Ok(());
        }
        let tick = tick_of(&cmd);
        if tick == STOP {
            return Ok(());
        }
        state[..8].copy_from_slice(&tick.to_ne_bytes());
        write_all(&mut s, &state)?;
    }
}

/// The ping peer: connects to `socket`, `warmup` then `samples` round trips.
pub fn uds_ping(socket: &Path, spin: bool, samples: u64, warmup: u64) -> Result<Histogram<u64>> {
    let start = Instant::now();
    let mut s = loop {
        match UnixStream::connect(socket) {
            Ok(s) => break s,
            Err(_) if start.elapsed() < PEER_TIMEOUT => {
                std::thread::sleep(Duration::from_millis(2))
            }
            Err(e) => {
                return Err(e).with_context(|| format!("cannot connect to {}", socket.display()))
            }
        }
    };
    s.set_nonblocking(spin)?;
    s.set_read_timeout(Some(PEER_TIMEOUT))?;
    let mut cmd = [0u8; CMD_BYTES];
    let mut state = [0u8; STATE_BYTES];
    let mut h = stats::new_histogram();
    for i in 1..=(warmup + samples) {
        cmd[..8].copy_from_slice(&i.to_ne_bytes());
        let t0 = Instant::now();
        write_all(&mut s, &cmd)?;
        if !read_all(&mut s, &mut state, spin)? {
            bail!("pong peer closed the socket at round trip {i}");
        }
        if tick_of(&state) != i {
            bail!("answer out of order at round trip {i}");
        }
        if i > warmup {
            stats::record(&mut h, t0.elapsed().as_nanos() as u64);
        }
    }
    cmd[..8].copy_from_slice(&STOP.to_ne_bytes());
    write_all(&mut s, &cmd)?;
    Ok(h)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uds_ping_pong_in_two_threads_counts_every_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let sock = dir.path().join("pp.sock");
        let s2 = sock.clone();
        let pong = std::thread::spawn(move || uds_pong(&s2, false));
        let h = uds_ping(&sock, false, 200, 10).unwrap();
        assert_eq!(h.len(), 200);
        pong.join().unwrap().unwrap();
    }
}
