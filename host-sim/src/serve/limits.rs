//! The session's fixed limits: loop period, per-client budgets, client counts, timeouts and the
//! "stands at the goal" thresholds.

use std::time::Duration;

/// How often the device loop runs, at most.
pub const IO_TICK: Duration = Duration::from_millis(2);
/// Bytes of unsent output kept per client: past it a pty's queue is dropped (a serial line
/// nobody reads), a TCP client is disconnected (a client not reading).
pub const MAX_PENDING: usize = 64 * 1024;
/// Bytes read from one client (pty or TCP) per loop at most, so a client writing as fast as it
/// can does not keep the loop reading.
pub const MAX_READ_PER_TICK: usize = 16 * 1024;
/// URG TCP clients served at once; a connection past it is closed at once.
pub const MAX_TCP_CLIENTS: usize = 128;
/// Base-socket clients served at once (one thread each); a connection past it gets an
/// [`ErrorCode::TooManyClients`](super::base_socket::ErrorCode::TooManyClients) frame and is
/// closed.
pub const MAX_BASE_CLIENTS: usize = 8;
/// Connections accepted per listener per loop at most.
pub(super) const MAX_ACCEPTS_PER_TICK: usize = 16;
/// A base-socket reply that cannot be written within this long (the client does not read its
/// replies) closes the connection.
pub const BASE_WRITE_LIMIT: Duration = Duration::from_millis(500);
/// Base-socket threads wait at most this long in one read or write, so they see a stop.
pub(super) const BASE_IO_SLICE: Duration = Duration::from_millis(50);
/// The robot "stands at the goal" within this distance of it, metres.
pub const GOAL_RADIUS_M: f64 = 0.15;
/// ... and below this speed, m/s.
pub(super) const STANDING_SPEED_M_S: f64 = 0.02;
