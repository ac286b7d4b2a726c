//! The firmware's [`BaseLink`] over a [`YoubotBus`].
//!
//! - [`EthercatBase`] (the robot): a thread of its own runs ethercrab and a process-data cycle
//!   every `ethercat.cycle_ms` (2 ms by default), re-sending the latest setpoints. `exchange`
//!   never waits on the bus: it leaves the setpoints for the next cycle and takes the newest
//!   statuses, failing when the last good cycle is more than `max_missed_cycles` old or the
//!   latest cycle found a wrong working counter or a SubDevice out of OP. `mailbox` is the one
//!   call that waits, at most `ethercat.mailbox_timeout_ms` (20 ms by default): the firmware's
//!   base driver uses the mailbox at start-up and when a wheel latches its timeout or I²t flag.
//! - [`LockstepBase`] (simulation): every `exchange` or `mailbox` call runs the bus on the
//!   calling thread until that one transaction is done, with frames through a [`FrameWire`].

use super::bus::YoubotBus;
use super::raw::{run_before_ordinary_threads, RawSocketError, RawWire};
use super::wire::{pump, FrameWire};
use super::EthercatError;
use crate::config::EthercatSettings;
use ethercrab::{MainDevice, MainDeviceConfig, PduRx, PduStorage, PduTx, RetryBehaviour, Timeouts};
use futures_lite::future;
use rota_firmware::drivers::base::{BaseLink, LinkError, Wheel, STATUS_LEN, WHEELS};
use rota_protocol::youbot::WHEEL_COMMAND_LEN;
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Frames in flight at once.
const MAX_FRAMES: usize = 16;
/// Largest frame payload, bytes (a full Ethernet frame).
const MAX_PDU_DATA: usize = PduStorage::element_size(1100);
/// How long bring-up may take, seconds (EEPROM reads, state transitions).
const BRING_UP_TIMEOUT: Duration = Duration::from_secs(30);

type Storage = PduStorage<MAX_FRAMES, MAX_PDU_DATA>;

/// Timeouts on a real bus: youbot_driver waits 500 µs for a frame; a PC's NIC and scheduler need
/// more slack.
fn bus_timeouts() -> Timeouts {
    Timeouts {
        pdu: Duration::from_millis(10),
        wait_loop_delay: Duration::from_millis(1),
        ..Timeouts::default()
    }
}

/// Timeouts in process: the segment answers before anything can time out, so a timeout there
/// comes from a frame the segment was told to lose, or from the host stalling a thread (a loaded
/// CI machine). Long enough that a stall never fails a simulation (a lost frame is resent once),
/// short enough that lost frames cost little wall time: 100 ms per lost frame.
fn in_process_timeouts() -> Timeouts {
    Timeouts {
        pdu: Duration::from_millis(100),
        eeprom: Duration::from_secs(2),
        state_transition: Duration::from_secs(10),
        wait_loop_delay: Duration::from_millis(1),
        ..Timeouts::default()
    }
}

/// A MainDevice with storage of its own. Both are leaked: ethercrab's storage must outlive every
/// frame, and a process brings a bus up once (tests a few times: 30 kB each).
fn main_device(
    timeouts: Timeouts,
) -> Result<(&'static MainDevice<'static>, PduTx<'static>, PduRx<'static>), EthercatError> {
    let storage: &'static Storage = Box::leak(Box::new(Storage::new()));
    let (tx, rx, pdu_loop) = storage.try_split().map_err(|()| EthercatError::Stopped)?;
    let config = MainDeviceConfig {
        // A lost frame is sent again once before it counts (ethercrab PR #102).
        retry_behaviour: RetryBehaviour::Count(1),
        ..MainDeviceConfig::default()
    };
    let md: &'static MainDevice<'static> =
        Box::leak(Box::new(MainDevice::new(pdu_loop, timeouts, config)));
    Ok((md, tx, rx))
}

fn link_error(e: EthercatError) -> LinkError<EthercatError> {
    match e {
        EthercatError::WorkingCounter { expected, received } => {
            LinkError::WorkingCounter { expected, received }
        }
        EthercatError::NotOperational { .. } => LinkError::NotOperational,
        EthercatError::MailboxTimeout { .. } => LinkError::MailboxTimeout,
        other => LinkError::Transport(other),
    }
}

/// The base in lockstep: each call runs the bus until its transaction is done (simulation).
pub struct LockstepBase<W: FrameWire> {
    bus: YoubotBus,
    tx: PduTx<'static>,
    rx: PduRx<'static>,
    wire: W,
    mailbox_timeout: Duration,
}

impl<W: FrameWire> LockstepBase<W> {
    /// Brings the segment behind `wire` up to OP.
    pub fn bring_up(wire: W, settings: &EthercatSettings) -> Result<Self, EthercatError> {
        let (md, mut tx, mut rx) = main_device(in_process_timeouts())?;
        let mut wire = wire;
        // DC is not used: a constant clock keeps the frames deterministic.
        let bus = future::block_on(future::or(
            YoubotBus::bring_up(md, || 0),
            pump(&mut tx, &mut rx, &mut wire),
        ))?;
        Ok(Self {
            bus,
            tx,
            rx,
            wire,
            mailbox_timeout: settings.mailbox_timeout(),
        })
    }

    /// What bring-up found.
    pub fn bus(&self) -> &YoubotBus {
        &self.bus
    }

    /// The segment.
    pub fn wire(&self) -> &W {
        &self.wire
    }

    /// The segment, to advance or fault it.
    pub fn wire_mut(&mut self) -> &mut W {
        &mut self.wire
    }
}

impl<W: FrameWire> BaseLink for LockstepBase<W> {
    type Error = EthercatError;

    fn exchange(
        &mut self,
        commands: &[[u8; WHEEL_COMMAND_LEN]; WHEELS],
        statuses: &mut [[u8; STATUS_LEN]; WHEELS],
    ) -> Result<(), LinkError<EthercatError>> {
        future::block_on(future::or(
            self.bus.cycle(commands, statuses),
            pump(&mut self.tx, &mut self.rx, &mut self.wire),
        ))
        .map_err(link_error)
    }

    fn mailbox(
        &mut self,
        wheel: Wheel,
        request: &[u8; 8],
    ) -> Result<[u8; 8], LinkError<EthercatError>> {
        future::block_on(future::or(
            self.bus.tmcl(wheel, request, self.mailbox_timeout),
            pump(&mut self.tx, &mut self.rx, &mut self.wire),
        ))
        .map_err(link_error)
    }
}

/// Where the frames go.
pub enum Transport {
    /// A network interface, through ethercrab's raw-socket task (needs `CAP_NET_RAW`).
    Interface(String),
    /// Something in this process (an emulated segment).
    InProcess(Box<dyn FrameWire + Send>),
}

/// What the cycle thread and the firmware's side share.
struct Shared {
    state: Mutex<State>,
    changed: Condvar,
}

struct State {
    outputs: [[u8; WHEEL_COMMAND_LEN]; WHEELS],
    inputs: [[u8; STATUS_LEN]; WHEELS],
    /// Time of the last good cycle.
    last_good: Option<Instant>,
    /// Good cycles so far.
    good_cycles: u64,
    /// Failed cycles in a row.
    missed: u32,
    /// The latest cycle's error, if it failed.
    error: Option<EthercatError>,
    /// A TMCL request waiting for the cycle thread: sequence number, wheel, bytes.
    request: Option<(u64, Wheel, [u8; 8])>,
    /// The answer to request `seq`.
    reply: Option<(u64, Result<[u8; 8], EthercatError>)>,
    seq: u64,
    stop: bool,
    /// Set when the thread has ended.
    ended: bool,
}

/// The base on the robot: a bus thread cycling on its own (see the module docs).
pub struct EthercatBase {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
    settings: EthercatSettings,
}

impl EthercatBase {
    /// Opens the transport, brings the segment to OP and starts cycling. Fails with a clear
    /// reason: the interface cannot be opened (no `CAP_NET_RAW`, no such interface), the segment
    /// is not a youBot base, or bring-up failed.
    pub fn start(transport: Transport, settings: &EthercatSettings) -> Result<Self, EthercatError> {
        let shared = Arc::new(Shared {
            state: Mutex::new(State {
                outputs: [[0; WHEEL_COMMAND_LEN]; WHEELS],
                inputs: [[0; STATUS_LEN]; WHEELS],
                last_good: None,
                good_cycles: 0,
                missed: 0,
                error: None,
                request: None,
                reply: None,
                seq: 0,
                stop: false,
                ended: false,
            }),
            changed: Condvar::new(),
        });
        let (up_tx, up_rx) = std::sync::mpsc::channel();
        let thread_shared = shared.clone();
        let s = settings.clone();
        let thread = std::thread::Builder::new()
            .name("ethercat".into())
            .spawn(move || {
                bus_thread(transport, &s, &thread_shared, up_tx);
                if let Ok(mut st) = thread_shared.state.lock() {
                    st.ended = true;
                }
                thread_shared.changed.notify_all();
            })
            .map_err(|_| EthercatError::Stopped)?;
        match up_rx.recv_timeout(BRING_UP_TIMEOUT) {
            Ok(Ok(info)) => {
                log::info!(
                    "EtherCAT: youBot base in OP: {} (wheels at {:?})",
                    info.names.join(", "),
                    info.wheels.map(|w| w.address)
                );
                Ok(Self {
                    shared,
                    thread: Some(thread),
                    settings: settings.clone(),
                })
            }
            Ok(Err(e)) => {
                let _ = thread.join();
                Err(e)
            }
            Err(_) => {
                if let Ok(mut st) = shared.state.lock() {
                    st.stop = true;
                }
                Err(EthercatError::Lost { missed: 0 })
            }
        }
    }

    /// Good process-data cycles so far.
    pub fn good_cycles(&self) -> u64 {
        self.shared.state.lock().map(|s| s.good_cycles).unwrap_or(0)
    }
}

impl Drop for EthercatBase {
    fn drop(&mut self) {
        if let Ok(mut st) = self.shared.state.lock() {
            st.stop = true;
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl BaseLink for EthercatBase {
    type Error = EthercatError;

    fn exchange(
        &mut self,
        commands: &[[u8; WHEEL_COMMAND_LEN]; WHEELS],
        statuses: &mut [[u8; STATUS_LEN]; WHEELS],
    ) -> Result<(), LinkError<EthercatError>> {
        let stale_after = self.settings.cycle() * self.settings.max_missed_cycles;
        let mut st = self
            .shared
            .state
            .lock()
            .map_err(|_| LinkError::Transport(EthercatError::Stopped))?;
        st.outputs = *commands;
        if st.ended {
            return Err(LinkError::Transport(EthercatError::Stopped));
        }
        if let Some(e) = st.error.clone() {
            return Err(link_error(e));
        }
        match st.last_good {
            Some(t) if t.elapsed() <= stale_after => {
                *statuses = st.inputs;
                Ok(())
            }
            _ => Err(LinkError::Transport(EthercatError::Lost {
                missed: st.missed,
            })),
        }
    }

    fn mailbox(
        &mut self,
        wheel: Wheel,
        request: &[u8; 8],
    ) -> Result<[u8; 8], LinkError<EthercatError>> {
        let deadline = Instant::now() + self.settings.mailbox_timeout() + self.settings.cycle();
        let poisoned = |_| LinkError::Transport(EthercatError::Stopped);
        let mut st = self.shared.state.lock().map_err(poisoned)?;
        st.seq += 1;
        let seq = st.seq;
        st.request = Some((seq, wheel, *request));
        st.reply = None;
        loop {
            if let Some((s, r)) = st.reply.take() {
                if s == seq {
                    return r.map_err(link_error);
                }
            }
            if st.ended {
                return Err(LinkError::Transport(EthercatError::Stopped));
            }
            let now = Instant::now();
            if now >= deadline {
                // The thread may still answer it; the answer is then dropped (wrong sequence).
                st.request = None;
                return Err(LinkError::MailboxTimeout);
            }
            st = self
                .shared
                .changed
                .wait_timeout(st, deadline - now)
                .map_err(|_| LinkError::Transport(EthercatError::Stopped))?
                .0;
        }
    }
}

/// The bus thread: transport and cycle loop on one single-threaded executor.
fn bus_thread(
    transport: Transport,
    settings: &EthercatSettings,
    shared: &Shared,
    up: std::sync::mpsc::Sender<Result<super::SegmentInfo, EthercatError>>,
) {
    let timeouts = match transport {
        Transport::Interface(_) => bus_timeouts(),
        Transport::InProcess(_) => in_process_timeouts(),
    };
    let (md, mut tx, mut rx) = match main_device(timeouts) {
        Ok(x) => x,
        Err(e) => {
            let _ = up.send(Err(e));
            return;
        }
    };
    let (cycle, mailbox_timeout) = (settings.cycle(), settings.mailbox_timeout());
    let run = async {
        let bus = match YoubotBus::bring_up(md, ethercrab::std::ethercat_now).await {
            Ok(b) => b,
            Err(e) => {
                let _ = up.send(Err(e));
                return;
            }
        };
        let _ = up.send(Ok(bus.info().clone()));
        cycle_loop(&bus, shared, cycle, mailbox_timeout).await;
        // Leave the wheels in SAFE-OP: they ignore outputs and stop.
        if let Err(e) = bus.shut_down().await {
            log::warn!("EtherCAT shut-down: {e}");
        }
    };
    match transport {
        Transport::Interface(iface) => {
            // Replies wait half the PDU timeout: a frame that is not back by then is lost, and
            // ethercrab's retry follows; a reply that comes later still is dropped by the wire.
            let mut wire = match RawWire::open(&iface, bus_timeouts().pdu / 2) {
                Ok(w) => w,
                Err(e) => {
                    let kind = match e {
                        RawSocketError::PermissionDenied(_) => std::io::ErrorKind::PermissionDenied,
                        RawSocketError::NoSuchInterface(_) | RawSocketError::BadName(_) => {
                            std::io::ErrorKind::NotFound
                        }
                        RawSocketError::Down(_) => std::io::ErrorKind::NetworkDown,
                        RawSocketError::Os { error, .. } => error.kind(),
                    };
                    let _ = up.send(Err(EthercatError::Interface { iface, kind }));
                    return;
                }
            };
            // The bus answers in microseconds; a stall of this thread is what would lose frames.
            if let Err(e) = run_before_ordinary_threads() {
                log::debug!("EtherCAT thread at normal priority (no SCHED_FIFO: {e})");
            }
            future::block_on(future::or(run, pump(&mut tx, &mut rx, &mut wire)));
        }
        Transport::InProcess(mut wire) => {
            future::block_on(future::or(run, pump(&mut tx, &mut rx, &mut wire)));
        }
    }
}

/// Cycles until asked to stop: setpoints out, statuses in, one pending TMCL request served per
/// cycle (as youbot_driver's thread does).
async fn cycle_loop(bus: &YoubotBus, shared: &Shared, cycle: Duration, mailbox_timeout: Duration) {
    let mut next = Instant::now();
    loop {
        let (outputs, request) = match shared.state.lock() {
            Ok(mut st) if !st.stop => (st.outputs, st.request.take()),
            _ => return,
        };
        let mut inputs = [[0u8; STATUS_LEN]; WHEELS];
        let result = bus.cycle(&outputs, &mut inputs).await;
        let reply = match request {
            Some((seq, wheel, req)) => Some((seq, bus.tmcl(wheel, &req, mailbox_timeout).await)),
            None => None,
        };
        if let Ok(mut st) = shared.state.lock() {
            match result {
                Ok(()) => {
                    st.inputs = inputs;
                    st.last_good = Some(Instant::now());
                    st.good_cycles += 1;
                    st.missed = 0;
                    st.error = None;
                }
                Err(e) => {
                    st.missed = st.missed.saturating_add(1);
                    // A timed-out frame is "lost": it shows through staleness; a frame that
                    // came back wrong shows at once.
                    st.error = match e {
                        EthercatError::WorkingCounter { .. }
                        | EthercatError::NotOperational { .. } => Some(e),
                        _ => None,
                    };
                }
            }
            if reply.is_some() {
                st.reply = reply;
            }
        }
        shared.changed.notify_all();
        next += cycle;
        let now = Instant::now();
        if next > now {
            async_io::Timer::at(next).await;
        } else {
            next = now;
        }
    }
}
