//! A CAN frame as every bus carries it (classic CAN; up to 64 data bytes so CAN FD input
//! can be represented and rejected rather than truncated).

/// Largest payload carried.
pub const MAX_DATA: usize = 64;

/// One frame with its timestamp (simulation time for frames the plant sends or receives).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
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
    pub data: [u8; MAX_DATA],
    /// Timestamp, microseconds.
    pub t_us: u64,
}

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
