//! CAN: the DBC-generated codec (pure), the frame type, the command checks and the buses
//! behind one trait (SocketCAN, a socketcand-compatible TCP server, in-memory). The
//! transport never knows signals; the codec never knows sockets.

pub mod any;
pub(crate) mod bus;
pub mod candump;
pub mod canopen;
pub mod command;
pub mod crc;
pub mod dbc;
pub mod frame;
pub mod memory;
pub mod socketcan_bus;
pub mod socketcand;

pub use bus::{Bus, BusError};
pub use frame::Frame;
