//! Real SocketCAN (`can0`, `vcan0`) through the `socketcan` crate, non-blocking. Linux only and
//! behind the `socketcan` cargo feature; elsewhere [`open`] reports that it is unavailable.

#[cfg(all(target_os = "linux", feature = "socketcan"))]
use super::bus::BusError;
#[cfg(all(target_os = "linux", feature = "socketcan"))]
use super::{bus::Bus, frame::Frame};
use thiserror::Error;

/// Why a SocketCAN interface could not be opened.
#[derive(Debug, Error)]
#[error("cannot open SocketCAN interface {iface}: {message}")]
pub struct OpenError {
    /// Interface name.
    pub iface: String,
    /// What went wrong, with a hint.
    pub(crate) message: String,
}

#[cfg(all(target_os = "linux", feature = "socketcan"))]
fn errno(e: &std::io::Error) -> i32 {
    e.raw_os_error().unwrap_or(0)
}

/// Classify an OS error the way the loop reacts to it.
#[cfg(all(target_os = "linux", feature = "socketcan"))]
pub(crate) fn classify(e: &std::io::Error) -> BusError {
    match errno(e) {
        libc::ENOBUFS | libc::EAGAIN => BusError::TxFull,
        libc::ENETDOWN | libc::ENODEV | libc::ENXIO | libc::ENETUNREACH => BusError::Down(errno(e)),
        n => BusError::Io(n),
    }
}

#[cfg(all(target_os = "linux", feature = "socketcan"))]
mod imp {
    use super::*;
    use socketcan::{
        CanFrame, CanRemoteFrame, CanSocket, EmbeddedFrame, ExtendedId, Frame as _, Id, Socket,
        StandardId,
    };

    /// A non-blocking raw CAN socket.
    #[derive(Debug)]
    pub struct SocketCanBus {
        sock: CanSocket,
        iface: String,
    }

    /// Open `iface` (e.g. `vcan0`) non-blocking.
    pub fn open(iface: &str) -> Result<SocketCanBus, OpenError> {
        let fail = |e: std::io::Error| OpenError {
            iface: iface.to_string(),
            message: if errno(&e) == libc::EAFNOSUPPORT {
                format!("{e}: this kernel has no CAN support (AF_CAN); use --bus socketcand:127.0.0.1:29536, or tools/vcan-vm")
            } else if errno(&e) == libc::ENODEV {
                format!("{e}: no such interface; for a virtual bus run tools/vcan-setup")
            } else {
                e.to_string()
            },
        };
        let sock = CanSocket::open(iface).map_err(fail)?;
        sock.set_nonblocking(true).map_err(fail)?;
        Ok(SocketCanBus {
            sock,
            iface: iface.to_string(),
        })
    }

    fn id_of(f: &Frame) -> Option<Id> {
        if f.extended {
            ExtendedId::new(f.id).map(Id::Extended)
        } else {
            StandardId::new(f.id as u16).map(Id::Standard)
        }
    }

    impl Bus for SocketCanBus {
        fn send(&mut self, f: &Frame) -> Result<(), BusError> {
            let id = id_of(f).ok_or(BusError::Io(libc::EINVAL))?;
            let frame = if f.rtr {
                CanRemoteFrame::new_remote(id, f.len.min(8) as usize).map(CanFrame::Remote)
            } else {
                CanFrame::new(id, &f.payload()[..(f.len as usize).min(8)])
            }
            .ok_or(BusError::Io(libc::EINVAL))?;
            self.sock.write_frame(&frame).map_err(|e| classify(&e))
        }
        fn recv(&mut self) -> Result<Option<Frame>, BusError> {
            match self.sock.read_frame() {
                Ok(cf) => {
                    let mut f = Frame::new(cf.raw_id(), cf.is_extended(), cf.data(), 0);
                    f.rtr = cf.is_remote_frame();
                    f.error = cf.is_error_frame();
                    if f.rtr {
                        f.len = cf.dlc() as u8;
                    }
                    Ok(Some(f))
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => Ok(None),
                Err(e) => Err(classify(&e)),
            }
        }
        fn describe(&self) -> String {
            format!("socketcan:{}", self.iface)
        }
    }
}

#[cfg(all(target_os = "linux", feature = "socketcan"))]
pub use imp::{open, SocketCanBus};

/// SocketCAN is not compiled in on this platform/feature set.
#[cfg(not(all(target_os = "linux", feature = "socketcan")))]
pub fn open(iface: &str) -> Result<NoSocketCan, OpenError> {
    Err(OpenError {
        iface: iface.to_string(),
        message: "SocketCAN support is not compiled in (Linux with the `socketcan` feature only)"
            .into(),
    })
}

/// Placeholder type where SocketCAN is not available.
#[cfg(not(all(target_os = "linux", feature = "socketcan")))]
#[derive(Debug)]
pub struct NoSocketCan;
