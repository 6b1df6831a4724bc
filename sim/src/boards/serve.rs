//! Serving a [`Rig`] to hosts over real transports: UDP (per-board addresses, or the dVRK host
//! library's broadcast/multicast start-up as well), raw Ethernet on an interface (AF_PACKET),
//! the in-memory (or any `embedded-can`) CAN FD bus, and in-process.
//!
//! A served rig lives in a [`SharedSim`] (rig + clock behind a mutex) so tests can inspect it or
//! inject faults while hosts talk to it. Each server runs on its own threads until
//! [`ServerHandle::shutdown`] (or drop). While idle, servers advance the rig every few
//! milliseconds so the watchdog trips on the wall clock even when no packet arrives.
//!
//! On the wall clock the socket-serving threads ask for real-time scheduling (SCHED_FIFO,
//! priority 20) so that the boards answer within the host library's 20 ms receive timeout
//! however loaded the machine is: on a busy machine a normal thread can wait longer than that
//! to run, and its late answers then meet the host's next request ("Inconsistent source
//! node", "flushed N packets"). Where the OS refuses (no root), a note says so and the threads
//! run at normal priority. On the lockstep clock they keep the normal class (virtual time:
//! nothing to miss, and a SCHED_FIFO server only preempted the host at every datagram).

use super::clock::{ClockMode, RigClock};
use super::rig::{Arrival, Rig, Topology};
use super::sys::{
    poll_readable, recv_batch, set_realtime_priority, PacketSocket, PktInfoSocket, MAX_POLL,
    SERVE_PRIORITY,
};
use dvrk_driver::transport::can::{node_of_request, request_id, response_id, IsoTp};
use dvrk_driver::transport::mem::Responder;
use dvrk_driver::transport::{Dest, PeerAddr};
use dvrk_driver::wire::eth::{
    board_mac, Frame, FrameRepr, Mac, MULTICAST_IP, MULTICAST_MAC, UDP_PORT,
};
use dvrk_driver::wire::packet::BROADCAST_NODE;
use std::io;
use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4, UdpSocket};
use std::os::fd::AsRawFd;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::Duration;

/// Receive timeout of the serving threads (also the idle advance period).
pub const IDLE_TICK: Duration = Duration::from_millis(2);

/// A rig together with the clock that serves it.
#[derive(Debug)]
pub struct Sim {
    rig: Rig,
    clock: RigClock,
}

impl Sim {
    /// Wrap a rig with a clock of the given mode.
    pub fn new(rig: Rig, mode: ClockMode) -> Self {
        Self {
            rig,
            clock: RigClock::new(mode),
        }
    }
    /// Handle one request payload at the clock's current time (see [`Rig::handle`]); the
    /// lockstep clock then accounts for real-time writes.
    ///
    /// On the lockstep clock the rig (boards and plants) is advanced to the clock's time only
    /// by requests that sample it (reads, and the broadcast query of `bqrw`): other writes act
    /// at the time of the last sample. The writes of one host cycle then
    /// take effect together, whatever order they are handled in (one plant can span two
    /// boards), so a run does not depend on how the server threads are scheduled.
    pub fn handle(&mut self, arrival: Arrival, payload: &[u8]) -> Option<&[u8]> {
        self.handle_received(arrival, payload, Duration::ZERO)
    }

    /// [`Sim::handle`] for a request that arrived `age` ago (the socket's receive time): on the
    /// wall clock the boards take it at its arrival, as an FPGA does, so that the serving
    /// thread's own scheduling delay is not seen as the host's silence (by the watchdog) nor
    /// as a late command (by the plants). Never earlier than the rig's time (a request cannot
    /// act before what was already handled). The lockstep clock ignores `age`.
    pub fn handle_received(
        &mut self,
        arrival: Arrival,
        payload: &[u8],
        age: Duration,
    ) -> Option<&[u8]> {
        let now = match self.clock {
            RigClock::Lockstep(_) if !samples(payload) => self.rig.time(),
            RigClock::Lockstep(_) => self.clock.now(),
            RigClock::Wall(_) => self.clock.now().saturating_sub(age),
        };
        let n = self.rig.handle(arrival, payload, now).map(|r| r.len());
        self.clock
            .observe(self.rig.last_rt_writes(), self.rig.board_mask());
        n.map(|n| self.rig.response(n))
    }
    /// Advance the rig to the clock's current time (servers call it while idle so that the
    /// watchdog trips on the wall clock). A no-op on the lockstep clock, where only the host's
    /// reads move the rig (see [`Sim::handle`]).
    pub fn tick(&mut self) {
        if let RigClock::Wall(_) = self.clock {
            let now = self.clock.now();
            self.rig.advance(now);
        }
    }
    /// A host stall of `d` as the boards see it: on the lockstep clock `d` passes with no host
    /// traffic and the rig is advanced over it (the watchdogs trip, the plants coast); on the
    /// wall clock a no-op (the real time passes by itself). Returns the rig's time after it.
    pub fn host_stall(&mut self, d: Duration) -> Duration {
        if let RigClock::Lockstep(c) = &mut self.clock {
            c.skip(d);
            let now = c.now();
            self.rig.advance(now);
        }
        self.rig.time()
    }
    /// The rig.
    pub fn rig(&self) -> &Rig {
        &self.rig
    }
    /// The rig, mutably (fault injection).
    pub fn rig_mut(&mut self) -> &mut Rig {
        &mut self.rig
    }
    /// The clock.
    pub fn clock(&self) -> &RigClock {
        &self.clock
    }
}

/// A [`Sim`] shared between serving threads and the caller.
pub type SharedSim = Arc<Mutex<Sim>>;

/// Wrap a rig and clock for serving.
pub fn shared(rig: Rig, mode: ClockMode) -> SharedSim {
    Arc::new(Mutex::new(Sim::new(rig, mode)))
}

/// Lock a shared sim, ignoring poisoning (a panicked server thread leaves a usable state).
pub fn lock(sim: &SharedSim) -> MutexGuard<'_, Sim> {
    sim.lock().unwrap_or_else(|e| e.into_inner())
}

/// How the UDP server listens.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UdpMode {
    /// One socket per board at `base + id` (Ethernet-only) or one for the hub at `base`
    /// (bridge): unicast only; any number of rigs on different base addresses can coexist.
    PerBoard,
    /// One socket at `0.0.0.0:port` with IP_PKTINFO: boards are told apart by destination
    /// address, subnet broadcasts and multicast 224.0.0.100 reach the hub, replies come from the
    /// board's own address. What the dVRK host library needs (`dvrk-protocol.md` §1.7).
    LibraryCompatible,
}

/// UDP serving configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UdpConfig {
    /// Address of board 0 (board *b* is at base + b in its last octet), e.g. 127.0.0.100.
    pub base: Ipv4Addr,
    /// UDP port (1394 for real boards; tests may use others).
    pub port: u16,
    /// Listening mode.
    pub mode: UdpMode,
}

impl UdpConfig {
    /// Per-board sockets at `base + id`, port 1394.
    pub fn per_board(base: Ipv4Addr) -> Self {
        Self {
            base,
            port: UDP_PORT,
            mode: UdpMode::PerBoard,
        }
    }
    /// Library-compatible wildcard socket on port 1394.
    pub fn library(base: Ipv4Addr) -> Self {
        Self {
            base,
            port: UDP_PORT,
            mode: UdpMode::LibraryCompatible,
        }
    }
}

/// Address of board `id` given the base address (id added to the last octet).
pub fn board_ip(base: Ipv4Addr, id: u8) -> Ipv4Addr {
    let o = base.octets();
    Ipv4Addr::new(o[0], o[1], o[2], o[3].wrapping_add(id))
}

/// A running server. Stops its threads on [`ServerHandle::shutdown`] or drop.
#[derive(Debug)]
pub struct ServerHandle {
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
    endpoints: Vec<(u8, String)>,
    notes: Vec<String>,
}

impl ServerHandle {
    /// A handle with no threads yet whose threads stop when `stop` is set.
    fn stopped_by(stop: &Arc<AtomicBool>) -> Self {
        Self {
            stop: stop.clone(),
            threads: Vec::new(),
            endpoints: Vec::new(),
            notes: Vec::new(),
        }
    }
    /// What is served: (board id, endpoint) pairs, e.g. `(1, "udp 127.0.0.101:1394")`.
    pub fn endpoints(&self) -> &[(u8, String)] {
        &self.endpoints
    }
    /// One-line notes about facilities that were not available (e.g. no multicast route).
    pub fn notes(&self) -> &[String] {
        &self.notes
    }
    /// Real-time HIL: ask for the real-time scheduling class (SCHED_FIFO `priority`) for the
    /// serving threads, as a board's FPGA is never descheduled: a starved server thread would
    /// trip the simulated watchdog with the host's writes waiting in its socket. Returns what
    /// the system refused (`None`: every thread got it).
    pub fn set_realtime_priority(&self, priority: i32) -> Option<String> {
        use std::os::unix::thread::JoinHandleExt;
        let refused: Vec<String> = self
            .threads
            .iter()
            .filter_map(|t| {
                dvrk_driver::arm::psm::set_thread_fifo(t.as_pthread_t(), priority)
                    .err()
                    .map(|e| e.to_string())
            })
            .collect();
        refused
            .first()
            .map(|e| format!("board server SCHED_FIFO {priority}: {e}"))
    }
    /// Stop and join the serving threads.
    pub fn shutdown(mut self) {
        self.stop_join();
    }
    fn stop_join(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

impl Drop for ServerHandle {
    fn drop(&mut self) {
        self.stop_join();
    }
}

/// Spawns a serving thread that first asks for real-time scheduling when `sim` runs on the wall
/// clock; records in `h` a note when the OS refuses.
///
/// On the lockstep clock the thread keeps the normal class: the boards' time is virtual, so
/// nothing waits on the wall clock but the host's 1 s read timeout, and a SCHED_FIFO server
/// only slowed the run down — it preempted the host at each datagram of a cycle (four reads
/// sent back to back became four wake-ups and answers instead of one batch when both threads
/// shared a CPU). `lockstep_speed` of `hil-tests/tests/arm_bench.rs`: see BENCHMARKS.md.
fn spawn_serving(
    h: &mut ServerHandle,
    sim: &SharedSim,
    what: &str,
    f: impl FnOnce() + Send + 'static,
) {
    let wall = matches!(lock(sim).clock(), RigClock::Wall(_));
    let (tx, rx) = std::sync::mpsc::channel();
    h.threads.push(std::thread::spawn(move || {
        let _ = tx.send(if wall {
            set_realtime_priority(SERVE_PRIORITY)
        } else {
            Ok(())
        });
        f()
    }));
    if let Ok(Err(e)) = rx.recv() {
        h.notes.push(format!(
            "{what}: real-time scheduling refused ({e}); answers may miss the host's 20 ms \
             timeout on a loaded machine (run as root)"
        ));
    }
}

fn is_timeout(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut | io::ErrorKind::Interrupted
    )
}

/// Serve `sim` over UDP.
///
/// # Errors
/// Binding a socket fails (address not local, port in use, ...).
pub fn serve_udp(sim: &SharedSim, cfg: UdpConfig) -> io::Result<ServerHandle> {
    let (ids, hub, topology) = {
        let g = lock(sim);
        (
            g.rig().boards().iter().map(|b| b.id()).collect::<Vec<_>>(),
            g.rig().hub_id(),
            g.rig().topology(),
        )
    };
    let stop = Arc::new(AtomicBool::new(false));
    let mut h = ServerHandle::stopped_by(&stop);
    match cfg.mode {
        UdpMode::PerBoard => {
            let served: Vec<u8> = match topology {
                Topology::EthernetOnly => ids.clone(),
                Topology::Bridge => vec![hub],
            };
            let mut socks = Vec::new();
            for id in served {
                // Bridge: the hub answers at the base address the host was given.
                let ip = if topology == Topology::Bridge {
                    cfg.base
                } else {
                    board_ip(cfg.base, id)
                };
                let addr = SocketAddrV4::new(ip, cfg.port);
                let sock = UdpSocket::bind(addr)?;
                sock.set_nonblocking(true)?;
                let local = sock.local_addr()?;
                h.endpoints.push((id, format!("udp {local}")));
                socks.push(BoardQueue::new(id, sock));
            }
            let (sim2, stop) = (sim.clone(), stop.clone());
            spawn_serving(&mut h, sim, "udp", move || {
                udp_boards_loop(socks, sim2, stop)
            });
            if topology == Topology::Bridge {
                for &id in ids.iter().filter(|&&i| i != hub) {
                    h.endpoints
                        .push((id, format!("via hub {} over FireWire", hub)));
                }
            }
        }
        UdpMode::LibraryCompatible => {
            let sock = PktInfoSocket::bind(cfg.port, IDLE_TICK)?;
            let port = sock.local_port()?;
            if let Err(e) = sock.join_multicast(MULTICAST_IP) {
                h.notes.push(format!(
                    "multicast {MULTICAST_IP} not joined ({e}); add a route, e.g. `ip route add 224.0.0.0/4 dev lo`"
                ));
            }
            let addrs: Vec<(u8, Ipv4Addr)> = match topology {
                Topology::EthernetOnly => ids.iter().map(|&i| (i, board_ip(cfg.base, i))).collect(),
                Topology::Bridge => vec![(hub, cfg.base)],
            };
            for &(id, ip) in &addrs {
                h.endpoints.push((
                    id,
                    format!("udp {ip}:{port} (wildcard socket, broadcast + multicast)"),
                ));
            }
            if topology == Topology::Bridge {
                for &id in ids.iter().filter(|&&i| i != hub) {
                    h.endpoints
                        .push((id, format!("via hub {} over FireWire", hub)));
                }
            }
            let hub_ip = addrs
                .iter()
                .find(|(i, _)| *i == hub)
                .map(|(_, ip)| *ip)
                .unwrap_or(cfg.base);
            let (sim2, stop) = (sim.clone(), stop.clone());
            spawn_serving(&mut h, sim, "udp", move || {
                udp_library_loop(sock, addrs, hub_ip, sim2, stop)
            });
        }
    }
    Ok(h)
}

/// Datagrams queued per board socket before they are handled.
const QUEUE: usize = 16;
/// Largest datagram kept (the 1394 block limit plus headers).
const DATAGRAM: usize = 4096;

/// One per-board socket and the datagrams taken from it but not handled yet (FIFO).
struct BoardQueue {
    id: u8,
    sock: UdpSocket,
    bufs: Vec<[u8; DATAGRAM]>,
    meta: [(usize, SocketAddr); QUEUE],
    head: usize,
    len: usize,
}

impl BoardQueue {
    fn new(id: u8, sock: UdpSocket) -> Self {
        let none = SocketAddr::V4(SocketAddrV4::new(Ipv4Addr::UNSPECIFIED, 0));
        Self {
            id,
            sock,
            bufs: vec![[0; DATAGRAM]; QUEUE],
            meta: [(0, none); QUEUE],
            head: 0,
            len: 0,
        }
    }
    /// Takes what the socket holds (non-blocking, one `recvmmsg` per contiguous run of free
    /// slots) until the queue is full.
    fn fill(&mut self) {
        while self.len < QUEUE {
            let tail = (self.head + self.len) % QUEUE;
            let run = (QUEUE - self.len).min(QUEUE - tail);
            let got = recv_batch(
                &self.sock,
                &mut self.bufs[tail..tail + run],
                &mut self.meta[tail..tail + run],
            )
            .unwrap_or(0);
            self.len += got;
            if got < run {
                return;
            }
        }
    }
    /// Whether the head datagram is a read request (it gets an answer).
    fn head_is_read(&self) -> Option<bool> {
        (self.len > 0).then(|| {
            let (n, _) = self.meta[self.head];
            is_read_request(&self.bufs[self.head][..n])
        })
    }
    /// Handles the head datagram.
    fn handle_head(&mut self, sim: &mut Sim) {
        let (n, peer) = self.meta[self.head];
        let payload = &self.bufs[self.head][..n];
        if let Some(r) = sim.handle(Arrival::Board(self.id), payload) {
            let _ = self.sock.send_to(r, peer);
        }
        self.head = (self.head + 1) % QUEUE;
        self.len -= 1;
    }
}

/// Whether a host→board payload samples the boards: a read, or the broadcast-read query (a
/// quadlet write to 0x1800; firmware Rev 9 decodes the low 16 bits of the offset only).
fn samples(payload: &[u8]) -> bool {
    if is_read_request(payload) {
        return true;
    }
    let (Some(t), Some(lo)) = (payload.get(5), payload.get(12..14)) else {
        return false;
    };
    t >> 4 == 0 && u16::from_be_bytes([lo[0], lo[1]]) == 0x1800
}

/// Whether a host→board payload (control word + 1394 request) is a quadlet or block read.
fn is_read_request(payload: &[u8]) -> bool {
    payload.get(5).is_some_and(|b| matches!(b >> 4, 4 | 5))
}

/// All per-board sockets of a rig, served by one thread so that the order in which requests
/// to different boards are handled does not depend on thread scheduling: each round takes
/// every datagram the sockets hold, then handles, keeping each socket's order, the writes
/// (which get no answer) before the reads. A host waits for the answer of a read before it
/// sends anything else, so everything it sent before a read is handled before that read,
/// whatever board it was for, as on a real rig (the lockstep clock then gives the same results
/// on every run).
fn udp_boards_loop(mut queues: Vec<BoardQueue>, sim: SharedSim, stop: Arc<AtomicBool>) {
    let fds: Vec<_> = queues.iter().map(|q| q.sock.as_raw_fd()).collect();
    while !stop.load(Ordering::Relaxed) {
        // one poll tells which sockets hold datagrams (a round used to try every socket)
        let ready = match poll_readable(&fds, IDLE_TICK) {
            Ok(0) => {
                lock(&sim).tick();
                continue;
            }
            Ok(m) => m,
            Err(_) => {
                std::thread::sleep(IDLE_TICK);
                continue;
            }
        };
        for (i, q) in queues.iter_mut().enumerate() {
            if i >= MAX_POLL || ready & (1 << i) != 0 {
                q.fill();
            }
        }
        if queues.iter().all(|q| q.len == 0) {
            continue;
        }
        let mut g = lock(&sim);
        loop {
            let pick = queues
                .iter()
                .position(|q| q.head_is_read() == Some(false))
                .or_else(|| queues.iter().position(|q| q.len > 0));
            match pick {
                Some(i) => queues[i].handle_head(&mut g),
                None => break,
            }
        }
    }
}

/// Wall clock: after a request, how long the serving thread polls its socket for the next one
/// without sleeping (the host's reads and writes of one cycle come microseconds apart: each
/// sleep and wake-up is a chance, on a loaded machine or a kernel without preemption, to be run
/// milliseconds late).
const SERVE_SPIN: Duration = Duration::from_micros(150);

fn udp_library_loop(
    sock: PktInfoSocket,
    addrs: Vec<(u8, Ipv4Addr)>,
    hub_ip: Ipv4Addr,
    sim: SharedSim,
    stop: Arc<AtomicBool>,
) {
    let mut buf = [0u8; 4096];
    let wall = matches!(lock(&sim).clock(), RigClock::Wall(_));
    let mut spin_until: Option<std::time::Instant> = None;
    while !stop.load(Ordering::Relaxed) {
        let got = match spin_until {
            Some(t) => match sock.try_recv(&mut buf) {
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                    if std::time::Instant::now() >= t {
                        spin_until = None;
                    } else {
                        std::hint::spin_loop();
                    }
                    continue;
                }
                other => other,
            },
            None => sock.recv(&mut buf),
        };
        match got {
            Ok(info) => {
                let (arrival, src) =
                    if let Some(&(id, ip)) = addrs.iter().find(|(_, ip)| *ip == info.dst) {
                        (Arrival::Board(id), ip)
                    } else if info.dst.is_multicast()
                        || info.dst.is_broadcast()
                        || info.dst.octets()[3] == 255
                    {
                        (Arrival::Broadcast, hub_ip)
                    } else {
                        continue;
                    };
                let mut g = lock(&sim);
                if let Some(r) = g.handle_received(arrival, &buf[..info.len], info.age) {
                    let _ = sock.send_from(r, info.peer, src);
                }
                drop(g);
                if wall {
                    spin_until = Some(std::time::Instant::now() + SERVE_SPIN);
                }
            }
            // idle: let the boards' time pass (watchdog), unless a request came meanwhile (it
            // must be taken at its arrival, before the boards' time moves past it)
            Err(e) if is_timeout(&e) => {
                if !sock.ready() {
                    lock(&sim).tick();
                }
            }
            Err(_) => std::thread::sleep(IDLE_TICK),
        }
    }
}

/// Serve `sim` as raw Ethernet frames (dst MAC, src MAC, 16-bit length) on interface `iface`
/// (e.g. one end of a veth pair). Boards answer at FA:61:0E:13:94:id; frames to
/// FB:61:0E:13:94:FF or ff:ff:ff:ff:ff:ff are broadcasts. In bridge topology only the hub's MAC
/// is served. Needs CAP_NET_RAW.
///
/// # Errors
/// The interface does not exist or the raw socket cannot be opened.
pub fn serve_raw(sim: &SharedSim, iface: &str) -> io::Result<ServerHandle> {
    let (ids, hub, topology) = {
        let g = lock(sim);
        (
            g.rig().boards().iter().map(|b| b.id()).collect::<Vec<_>>(),
            g.rig().hub_id(),
            g.rig().topology(),
        )
    };
    let sock = PacketSocket::open(iface, IDLE_TICK)?;
    let served: Vec<u8> = match topology {
        Topology::EthernetOnly => ids.clone(),
        Topology::Bridge => vec![hub],
    };
    let stop = Arc::new(AtomicBool::new(false));
    let mut h = ServerHandle::stopped_by(&stop);
    for &id in &served {
        let m = board_mac(id);
        h.endpoints.push((
            id,
            format!(
                "eth {iface} {:02x}:{:02x}:{:02x}:{:02x}:{:02x}:{:02x}",
                m[0], m[1], m[2], m[3], m[4], m[5]
            ),
        ));
    }
    let sim2 = sim.clone();
    spawn_serving(&mut h, sim, "raw", move || {
        raw_loop(sock, served, hub, sim2, stop)
    });
    Ok(h)
}

fn raw_loop(sock: PacketSocket, served: Vec<u8>, hub: u8, sim: SharedSim, stop: Arc<AtomicBool>) {
    let mut buf = [0u8; 2048];
    let mut out = [0u8; 2048];
    while !stop.load(Ordering::Relaxed) {
        match sock.recv(&mut buf) {
            Ok(n) => {
                let Ok(frame) = Frame::new_checked(&buf[..n]) else {
                    continue;
                };
                let dst = frame.dst();
                let (arrival, me): (Arrival, Mac) =
                    if let Some(&id) = served.iter().find(|&&id| board_mac(id) == dst) {
                        (Arrival::Board(id), dst)
                    } else if dst == MULTICAST_MAC || dst == [0xFF; 6] {
                        (Arrival::Broadcast, board_mac(hub))
                    } else {
                        continue;
                    };
                let peer = frame.src();
                let mut g = lock(&sim);
                if let Some(r) = g.handle(arrival, frame.payload()) {
                    let repr = FrameRepr {
                        dst: peer,
                        src: me,
                        length: r.len() as u16,
                    };
                    let total = repr.buffer_len().max(60);
                    if total <= out.len() && repr.emit(&mut out[..total]).is_ok() {
                        out[14..14 + r.len()].copy_from_slice(r);
                        out[14 + r.len()..total].fill(0);
                        drop(g);
                        let _ = sock.send(&out[..total]);
                    }
                }
            }
            Err(e) if is_timeout(&e) => lock(&sim).tick(),
            Err(_) => std::thread::sleep(IDLE_TICK),
        }
    }
}

/// An in-process link to a shared sim: requests go straight to [`Sim::handle`], no sockets.
#[derive(Debug, Clone)]
pub struct InProcess {
    sim: SharedSim,
    arrival: Arrival,
}

impl InProcess {
    /// A link whose requests arrive at `arrival` (a board's address, or broadcast).
    pub fn new(sim: &SharedSim, arrival: Arrival) -> Self {
        Self {
            sim: sim.clone(),
            arrival,
        }
    }
    /// The same sim seen at another address.
    pub fn at(&self, arrival: Arrival) -> Self {
        Self {
            sim: self.sim.clone(),
            arrival,
        }
    }
    /// Send one request payload; copies the response (if any) into `out` and returns its length.
    /// Returns `None` when the boards stay silent or `out` is too short.
    pub fn exchange(&self, payload: &[u8], out: &mut [u8]) -> Option<usize> {
        let mut g = lock(&self.sim);
        let r = g.handle(self.arrival, payload)?;
        let dst = out.get_mut(..r.len())?;
        dst.copy_from_slice(r);
        Some(r.len())
    }
    /// The shared sim.
    pub fn sim(&self) -> &SharedSim {
        &self.sim
    }
}

impl Responder for InProcess {
    /// Board side of `dvrk_driver::transport::mem::MemTransport`: `Dest::Node(n)` arrives at
    /// board *n*'s address (bridge: at the hub, which forwards by node id), broadcast and
    /// multicast at the broadcast address; replies come from `PeerAddr::Node(n)` (broadcast:
    /// the hub's node).
    fn handle(&mut self, dest: Dest, payload: &[u8], reply: &mut dyn FnMut(PeerAddr, &[u8])) {
        let mut g = lock(&self.sim);
        let hub = g.rig().hub_id();
        let hub_node = g.rig().board(hub).map(|b| b.node_id()).unwrap_or(0);
        let (arrival, peer) = match (dest, g.rig().topology()) {
            (Dest::Node(n), Topology::EthernetOnly) if n != BROADCAST_NODE => {
                (Arrival::Board(n), n)
            }
            (Dest::Node(n), Topology::Bridge) if n != BROADCAST_NODE => (Arrival::Board(hub), n),
            _ => (Arrival::Broadcast, hub_node),
        };
        if let Some(r) = g.handle(arrival, payload) {
            reply(PeerAddr::Node(peer), r);
        }
    }
}

/// Serve `sim` on a CAN FD bus through the driver's ISO 15765-2-style segmentation
/// (`dvrk_driver::transport::can`): requests on 0x600 + node (0x63F broadcast), responses on
/// 0x700 + node (node-63 reads are answered by the hub). `can` is any `embedded-can`
/// non-blocking interface: a `MemCanNode` of an in-memory bus, or a SocketCAN socket.
pub fn serve_can<C>(sim: &SharedSim, can: C, name: &str) -> ServerHandle
where
    C: embedded_can::nb::Can + Send + 'static,
{
    let stop = Arc::new(AtomicBool::new(false));
    let mut h = ServerHandle::stopped_by(&stop);
    {
        let g = lock(sim);
        for b in g.rig().boards() {
            h.endpoints.push((
                b.id(),
                format!(
                    "can {name} ids {:#05x}/{:#05x}",
                    0x600 + b.node_id() as u16,
                    0x700 + b.node_id() as u16
                ),
            ));
        }
    }
    let sim = sim.clone();
    h.threads.push(std::thread::spawn(move || {
        can_loop(IsoTp::new(can), sim, stop)
    }));
    h
}

fn can_loop<C: embedded_can::nb::Can>(mut tp: IsoTp<C>, sim: SharedSim, stop: Arc<AtomicBool>) {
    let mut buf = [0u8; 4096];
    let mut out = [0u8; 4096];
    while !stop.load(Ordering::Relaxed) {
        let got = tp.recv(&mut buf, IDLE_TICK, |id| {
            node_of_request(id).map(|n| (n != BROADCAST_NODE).then(|| response_id(n)))
        });
        let (n, id) = match got {
            Ok(v) => v,
            Err(_) => {
                lock(&sim).tick();
                continue;
            }
        };
        let node = node_of_request(id).unwrap_or(BROADCAST_NODE);
        let reply = {
            let mut g = lock(&sim);
            let hub = g.rig().hub_id();
            let hub_node = g.rig().board(hub).map(|b| b.node_id()).unwrap_or(0);
            let (arrival, responder) = if node == BROADCAST_NODE {
                (Arrival::Broadcast, hub_node)
            } else if g.rig().topology() == Topology::Bridge {
                (Arrival::Board(hub), node)
            } else {
                (Arrival::Board(node), node)
            };
            match g.handle(arrival, &buf[..n]) {
                Some(r) if r.len() <= out.len() => {
                    out[..r.len()].copy_from_slice(r);
                    Some((r.len(), responder))
                }
                _ => None,
            }
        };
        if let Some((len, responder)) = reply {
            let _ = tp.send(
                response_id(responder),
                Some(request_id(responder)),
                &out[..len],
                Duration::from_millis(20),
            );
        }
    }
}

/// Socket address of board `id` in per-board UDP serving.
pub fn board_socket_addr(cfg: &UdpConfig, id: u8) -> SocketAddr {
    SocketAddr::V4(SocketAddrV4::new(board_ip(cfg.base, id), cfg.port))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::boards::{BoardConfig, BoardKind, RigConfig};

    /// The dVRK library's first read: register 4 of node 63, broadcast (dvrk-protocol.md §1.7).
    const READ_REG4: [u8; 18] = [
        0x01, 0x00, 0xff, 0xff, 0x08, 0x40, 0xff, 0xd0, 0, 0, 0, 0, 0, 4, 0x58, 0xff, 0xb1, 0x82,
    ];

    #[test]
    fn on_the_wall_clock_a_request_acts_when_it_arrived() {
        let rig = Rig::new(RigConfig::ethernet_only(vec![BoardConfig::new(
            0,
            BoardKind::Qla,
        )]))
        .unwrap();
        let mut sim = Sim::new(rig, ClockMode::Wall);
        std::thread::sleep(Duration::from_millis(30));
        // a request that waited 20 ms in the socket is taken 20 ms ago
        assert!(sim
            .handle_received(Arrival::Broadcast, &READ_REG4, Duration::from_millis(20))
            .is_some());
        let t1 = sim.rig().time();
        assert!(t1 >= Duration::from_millis(9), "{t1:?}");
        assert!(
            t1 + Duration::from_millis(20) <= sim.clock().now(),
            "{t1:?} vs {:?}",
            sim.clock().now()
        );
        // one taken at once is taken now
        sim.handle_received(Arrival::Broadcast, &READ_REG4, Duration::ZERO);
        let t2 = sim.rig().time();
        assert!(t2 >= t1 + Duration::from_millis(19), "{t2:?}");
        // never before what was handled already
        sim.handle_received(Arrival::Broadcast, &READ_REG4, Duration::from_secs(1));
        assert_eq!(sim.rig().time(), t2);
    }

    #[test]
    fn the_lockstep_clock_ignores_the_arrival() {
        let rig = Rig::new(RigConfig::ethernet_only(vec![BoardConfig::new(
            0,
            BoardKind::Qla,
        )]))
        .unwrap();
        let period = Duration::from_micros(667);
        let mut a = Sim::new(rig, ClockMode::Lockstep { period });
        a.handle_received(Arrival::Broadcast, &READ_REG4, Duration::from_millis(5));
        assert_eq!(a.rig().time(), Duration::ZERO);
    }
}
