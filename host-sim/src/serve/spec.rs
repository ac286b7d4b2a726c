//! What a session serves ([`ServeSpec`]) and how each endpoint is announced ([`Endpoint`]).

use crate::noise::NoiseModel;
use crate::world::Pose;
use std::net::SocketAddr;
use std::path::PathBuf;

/// What to serve and where.
#[derive(Debug, Clone)]
pub struct ServeSpec {
    /// Start pose of the true robot, world frame.
    pub start: Pose,
    /// The world's goal, if it has one (for the `reached` outcome), world frame, metres.
    pub goal: Option<(f64, f64)>,
    /// Noise model.
    pub noise: NoiseModel,
    /// Seed for every noise source.
    pub seed: u64,
    /// Symlink to create for the URG's pty.
    pub urg_pty: Option<PathBuf>,
    /// Address to serve the URG on over TCP (port 0: any free port).
    pub urg_tcp: Option<SocketAddr>,
    /// Symlink to create for the GP9's pty.
    pub gp9_pty: Option<PathBuf>,
    /// Path of the wheel controllers' Unix socket.
    pub base_socket: Option<PathBuf>,
    /// Network interface to serve the wheel controllers on as an EtherCAT segment.
    pub base_ethercat: Option<String>,
    /// Stop by itself after this long (seconds of wall time), if set.
    pub duration_s: Option<f64>,
    /// Print progress to stderr.
    pub progress: bool,
}

/// One line per served device, as printed: what it is and where.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Endpoint {
    /// `urg-pty`, `urg-tcp`, `gp9-pty`, `base-socket` or `base-ethercat`.
    pub kind: &'static str,
    /// The path or address clients use.
    pub address: String,
    /// For a pty: the `/dev/pts/N` the link points at.
    pub device: Option<String>,
}

impl core::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match &self.device {
            Some(d) => write!(f, "{} {} -> {}", self.kind, self.address, d),
            None => write!(f, "{} {}", self.kind, self.address),
        }
    }
}
