//! The serial devices' per-tick service: the URG on its pty and on TCP (one emulated sensor per
//! client), the GP9 on its pty. Bytes in are stamped with the time they were seen; output goes
//! out without ever waiting for a client.

use super::limits::{MAX_ACCEPTS_PER_TICK, MAX_PENDING, MAX_READ_PER_TICK, MAX_TCP_CLIENTS};
use super::nonblocking::{flush_pending, read_stream};
use super::pty::Pty;
use super::sim::Sim;
use crate::devices::gp9::Gp9Emulator;
use crate::devices::urg::{UrgEmulator, UrgEmulatorConfig};
use std::net::{TcpListener, TcpStream};

/// One TCP client of the URG, with its own emulated sensor.
struct TcpClient {
    stream: TcpStream,
    urg: UrgEmulator,
    pending: Vec<u8>,
}

/// The serial devices a session serves and their clients.
pub(super) struct Devices {
    /// The URG on a pty, if served.
    pub(super) urg_pty: Option<(Pty, UrgEmulator)>,
    /// The URG's TCP listener, if served.
    pub(super) urg_tcp: Option<TcpListener>,
    /// The GP9 on a pty, if served.
    pub(super) gp9_pty: Option<(Pty, Gp9Emulator)>,
    tcp_clients: Vec<TcpClient>,
    input: Vec<u8>,
    output: Vec<u8>,
}

impl Devices {
    /// Serves what is given (opened by the caller).
    pub(super) fn new(
        urg_pty: Option<(Pty, UrgEmulator)>,
        urg_tcp: Option<TcpListener>,
        gp9_pty: Option<(Pty, Gp9Emulator)>,
    ) -> Self {
        Self {
            urg_pty,
            urg_tcp,
            gp9_pty,
            tcp_clients: Vec::new(),
            input: Vec::with_capacity(4096),
            output: Vec::with_capacity(8192),
        }
    }

    /// Takes new URG TCP connections (at most [`MAX_ACCEPTS_PER_TICK`]); past
    /// [`MAX_TCP_CLIENTS`] a connection is closed at once.
    pub(super) fn accept(&mut self) {
        let Some(l) = &self.urg_tcp else {
            return;
        };
        for _ in 0..MAX_ACCEPTS_PER_TICK {
            let Ok((stream, _)) = l.accept() else {
                break;
            };
            // Past the limit the connection is closed at once (dropped here).
            if self.tcp_clients.len() < MAX_TCP_CLIENTS && stream.set_nonblocking(true).is_ok() {
                let _ = stream.set_nodelay(true);
                self.tcp_clients.push(TcpClient {
                    stream,
                    urg: UrgEmulator::new(UrgEmulatorConfig::default()),
                    pending: Vec::new(),
                });
            }
        }
    }

    /// Hands what clients wrote to their emulators, stamped `now_us` (µs since the start);
    /// drops a TCP client that hung up or overflowed its sensor's request queue.
    pub(super) fn read(&mut self, now_us: u64) {
        let input = &mut self.input;
        if let Some((pty, urg)) = self.urg_pty.as_mut() {
            input.clear();
            pty.read_into(input);
            if !input.is_empty() {
                urg.receive(now_us, input);
            }
        }
        self.tcp_clients.retain_mut(|c| {
            input.clear();
            let open = read_stream(&mut c.stream, input, MAX_READ_PER_TICK);
            if !input.is_empty() {
                c.urg.receive(now_us, input);
            }
            // A client that writes requests faster than the sensor answers them is dropped.
            open && c.urg.overflowed_requests() == 0
        });
        if let Some((pty, gp9)) = self.gp9_pty.as_mut() {
            input.clear();
            pty.read_into(input);
            if !input.is_empty() {
                gp9.receive(now_us, input);
            }
        }
    }

    /// Lets every emulator advance to `now_us` (µs since the start) on the state of `sim`
    /// and writes their output; drops a TCP client that lets [`MAX_PENDING`] bytes pile up.
    pub(super) fn answer(&mut self, sim: &mut Sim<'_>, now_us: u64) {
        let output = &mut self.output;
        if let Some((pty, urg)) = self.urg_pty.as_mut() {
            output.clear();
            sim.poll_urg(urg, now_us, output);
            pty.write(output);
        }
        self.tcp_clients.retain_mut(|c| {
            output.clear();
            sim.poll_urg(&mut c.urg, now_us, output);
            c.pending.extend_from_slice(output);
            // Never waited for: what the kernel does not take now waits for the next loop, and
            // a client that lets MAX_PENDING bytes pile up (it does not read) is dropped.
            flush_pending(&mut c.stream, &mut c.pending) && c.pending.len() <= MAX_PENDING
        });
        if let Some((pty, gp9)) = self.gp9_pty.as_mut() {
            let reading = sim.gp9_reading();
            gp9.poll(now_us, &reading);
            output.clear();
            gp9.drain_output(output);
            pty.write(output);
        }
    }

    /// Closes the ptys (their links go with the [`Cleanup`](super::endpoints::Cleanup)).
    pub(super) fn close_ptys(&mut self) {
        self.urg_pty = None;
        self.gp9_pty = None;
    }
}
