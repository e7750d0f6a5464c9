//! A CAN frame as every bus carries it (classic CAN; up to 64 data bytes so CAN FD input
//! can be represented and rejected rather than truncated), with the receiving side's
//! metadata: when it arrived and from which client.

/// Largest payload carried.
pub const MAX_DATA: usize = 64;

/// One frame with its timestamp (simulation time for frames the plant sends or receives).
///
/// Equality compares the frame as it is on the bus (id, flags, payload, `t_us`), not the
/// reception metadata (`rx_ns`, `client`), which only says when and where a receiver saw it.
#[derive(Debug, Clone, Copy)]
pub struct Frame {
    /// Identifier (11 or 29 bits, without flag bits).
    pub id: u32,
    /// 29-bit identifier.
    pub extended: bool,
    /// Remote transmission request.
    pub rtr: bool,
    /// Error frame.
    pub error: bool,
    /// Payload length, bytes.
    pub len: u8,
    /// Payload (first `len` bytes valid).
    pub(crate) data: [u8; MAX_DATA],
    /// Timestamp, microseconds.
    pub t_us: u64,
    /// When the receiving transport took it off the wire, CLOCK_MONOTONIC ns
    /// ([`monotonic_ns`]); 0 = not stamped (the loop then takes it as arriving when read).
    pub rx_ns: u64,
    /// Which client of a multi-client transport sent it (socketcand: slot + 1); 0 = not known
    /// or a single-peer bus.
    pub client: u16,
    /// The serial of the connection that sent it (never reused by a transport, unlike the
    /// client number); 0 = not known or a single-peer bus.
    pub(crate) conn: u32,
}

impl PartialEq for Frame {
    fn eq(&self, o: &Self) -> bool {
        self.id == o.id
            && self.extended == o.extended
            && self.rtr == o.rtr
            && self.error == o.error
            && self.len == o.len
            && self.data == o.data
            && self.t_us == o.t_us
    }
}
impl Eq for Frame {}

impl Default for Frame {
    fn default() -> Self {
        Self {
            id: 0,
            extended: false,
            rtr: false,
            error: false,
            len: 0,
            data: [0; MAX_DATA],
            t_us: 0,
            rx_ns: 0,
            client: 0,
            conn: 0,
        }
    }
}

impl Frame {
    /// A data frame with a standard or extended id; payload longer than [`MAX_DATA`] is cut
    /// (callers check lengths first).
    pub fn new(id: u32, extended: bool, payload: &[u8], t_us: u64) -> Self {
        let n = payload.len().min(MAX_DATA);
        let mut data = [0; MAX_DATA];
        data[..n].copy_from_slice(&payload[..n]);
        Self {
            id,
            extended,
            len: n as u8,
            data,
            t_us,
            ..Default::default()
        }
    }

    /// The valid payload.
    pub fn payload(&self) -> &[u8] {
        &self.data[..self.len as usize]
    }
}

/// CLOCK_MONOTONIC now, ns: the clock of [`Frame::rx_ns`] and of the loop's deadlines.
#[cfg(target_os = "linux")]
#[inline]
pub(crate) fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: valid pointer to a timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// A monotonic clock, ns since the first call (elsewhere than Linux: the FMU's targets,
/// which never run the real-time loop).
#[cfg(not(target_os = "linux"))]
pub(crate) fn monotonic_ns() -> u64 {
    static BASE: std::sync::OnceLock<std::time::Instant> = std::sync::OnceLock::new();
    let base = *BASE.get_or_init(std::time::Instant::now);
    base.elapsed().as_nanos() as u64
}
