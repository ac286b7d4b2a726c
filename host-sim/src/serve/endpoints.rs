//! Opening a session's endpoints: ptys and their links, the URG's TCP listener, the base
//! socket (replacing only a stale one) and the EtherCAT raw socket, in the order they are
//! announced; and removing what was created on the file system, however the session ends.

use super::devices::Devices;
use super::error::{IoStep, ServeError};
use super::pty::Pty;
use super::spec::{Endpoint, ServeSpec};
use crate::devices::gp9::{Gp9Emulator, Gp9EmulatorConfig};
use crate::devices::urg::{UrgEmulator, UrgEmulatorConfig};
use crate::ethercat::raw::RawSocket;
use crate::rig::DEFAULT_HOME;
use crate::world::World;
use rota_firmware::drivers::gp9::GeoPoint;
use std::io::ErrorKind;
use std::net::TcpListener;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};

/// Removes what `serve` created on the file system, whatever way it ends.
pub(super) struct Cleanup(Vec<PathBuf>);

impl Drop for Cleanup {
    fn drop(&mut self) {
        for p in &self.0 {
            let _ = std::fs::remove_file(p);
        }
    }
}

/// Everything a session serves, open and not yet announced.
pub(super) struct Opened {
    /// One line per endpoint, in announcement order.
    pub(super) endpoints: Vec<Endpoint>,
    /// The serial devices.
    pub(super) devices: Devices,
    /// The base socket's listener.
    pub(super) base_listener: Option<UnixListener>,
    /// The EtherCAT raw socket.
    pub(super) raw_socket: Option<RawSocket>,
    /// Links and socket files to remove at the end.
    pub(super) cleanup: Cleanup,
}

impl Opened {
    /// Opens every endpoint of `spec`; on an error what was created so far is removed.
    pub(super) fn open(world: &World, spec: &ServeSpec) -> Result<Self, ServeError> {
        let home = world
            .gp9_home()
            .map(|(lat_deg, lon_deg)| GeoPoint { lat_deg, lon_deg })
            .unwrap_or(DEFAULT_HOME);
        let mut cleanup = Cleanup(Vec::new());
        let mut endpoints = Vec::new();

        let urg_pty = match &spec.urg_pty {
            Some(link) => {
                let (pty, name) = Pty::open(link)?;
                cleanup.0.push(link.clone());
                endpoints.push(Endpoint {
                    kind: "urg-pty",
                    address: link.display().to_string(),
                    device: Some(name),
                });
                Some((pty, UrgEmulator::new(UrgEmulatorConfig::default())))
            }
            None => None,
        };
        let urg_tcp = match spec.urg_tcp {
            Some(addr) => {
                let l = TcpListener::bind(addr).map_err(ServeError::io(IoStep::Listen, addr))?;
                l.set_nonblocking(true)
                    .map_err(ServeError::io(IoStep::Configure, addr))?;
                let local = l
                    .local_addr()
                    .map_err(ServeError::io(IoStep::Configure, addr))?;
                endpoints.push(Endpoint {
                    kind: "urg-tcp",
                    address: local.to_string(),
                    device: None,
                });
                Some(l)
            }
            None => None,
        };
        let gp9_pty = match &spec.gp9_pty {
            Some(link) => {
                let (pty, name) = Pty::open(link)?;
                cleanup.0.push(link.clone());
                endpoints.push(Endpoint {
                    kind: "gp9-pty",
                    address: link.display().to_string(),
                    device: Some(name),
                });
                Some((
                    pty,
                    Gp9Emulator::new(Gp9EmulatorConfig {
                        home,
                        ..Default::default()
                    }),
                ))
            }
            None => None,
        };
        let base_listener = match &spec.base_socket {
            Some(path) => {
                remove_stale_socket(path)?;
                let l = UnixListener::bind(path)
                    .map_err(ServeError::io(IoStep::Listen, path.display()))?;
                cleanup.0.push(path.clone());
                l.set_nonblocking(true)
                    .map_err(ServeError::io(IoStep::Configure, path.display()))?;
                endpoints.push(Endpoint {
                    kind: "base-socket",
                    address: path.display().to_string(),
                    device: None,
                });
                Some(l)
            }
            None => None,
        };
        let raw_socket = match &spec.base_ethercat {
            Some(iface) => {
                let socket = RawSocket::open(iface).map_err(ServeError::Ethercat)?;
                endpoints.push(Endpoint {
                    kind: "base-ethercat",
                    address: iface.clone(),
                    device: None,
                });
                Some(socket)
            }
            None => None,
        };
        Ok(Self {
            endpoints,
            devices: Devices::new(urg_pty, urg_tcp, gp9_pty),
            base_listener,
            raw_socket,
            cleanup,
        })
    }
}

/// Removes a socket file nobody listens on (left by a `serve` that was killed); refuses a path
/// that is not a socket or that a live server answers on (a connection succeeds).
fn remove_stale_socket(path: &Path) -> Result<(), ServeError> {
    use std::os::unix::fs::FileTypeExt;
    match std::fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_socket() => match UnixStream::connect(path) {
            Ok(_) => Err(ServeError::SocketInUse {
                path: path.to_path_buf(),
            }),
            // Nobody listens: a stale file.
            Err(e) if e.kind() == ErrorKind::ConnectionRefused => {
                std::fs::remove_file(path).map_err(ServeError::io(IoStep::Remove, path.display()))
            }
            Err(error) => Err(ServeError::SocketUnknown {
                path: path.to_path_buf(),
                error,
            }),
        },
        Ok(_) => Err(ServeError::NotReplaceable {
            path: path.to_path_buf(),
            expected: "socket",
        }),
        Err(_) => Ok(()),
    }
}
