//! The SDO server of one node (CiA 301 §7.2.4): expedited and segmented download and upload,
//! client aborts, and the abort codes of [`Abort`]. Block transfer is not offered (a client
//! that asks gets abort 0x05040001 and falls back, as python `canopen` does). Pure: a request
//! in, at most one response out; the node behind [`SdoTarget`] decides what a write means.

use super::od::Abort;

/// What an upload reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Upload {
    /// Up to 4 bytes (little-endian value), this many valid.
    Bytes([u8; 4], usize),
    /// A string constant.
    Text(&'static str),
}

/// The dictionary as the SDO server sees it.
pub(crate) trait SdoTarget {
    /// Read `(index, sub)`.
    fn sdo_read(&self, index: u16, sub: u8) -> Result<Upload, Abort>;
    /// Write `data` to `(index, sub)` under the device's rules.
    fn sdo_write(&mut self, index: u16, sub: u8, data: &[u8]) -> Result<(), Abort>;
}

/// Longest segmented download accepted, bytes (every writable object is at most 4 bytes;
/// a client may still send one segmented).
const MAX_DOWNLOAD: usize = 16;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    Idle,
    Download {
        index: u16,
        sub: u8,
        size: usize,
        got: usize,
        buf: [u8; MAX_DOWNLOAD],
        toggle: u8,
    },
    Upload {
        index: u16,
        sub: u8,
        text: &'static str,
        sent: usize,
        toggle: u8,
    },
}

/// One server's transfer state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct SdoServer {
    state: State,
}

impl Default for SdoServer {
    fn default() -> Self {
        Self { state: State::Idle }
    }
}

/// What a request did (for the node's counters).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Served {
    /// Answered normally.
    Ok,
    /// Answered with this abort.
    Aborted(Abort),
    /// The client aborted; nothing is answered.
    ClientAbort,
}

fn abort(index: u16, sub: u8, code: Abort) -> [u8; 8] {
    let i = index.to_le_bytes();
    let c = (code as u32).to_le_bytes();
    [0x80, i[0], i[1], sub, c[0], c[1], c[2], c[3]]
}

impl SdoServer {
    /// Forget any transfer in progress (NMT reset).
    pub(crate) fn reset(&mut self) {
        self.state = State::Idle;
    }

    /// Serve one 8-byte request; the response (if any) goes to `out`.
    pub(crate) fn serve(
        &mut self,
        req: &[u8; 8],
        target: &mut impl SdoTarget,
        out: &mut Option<[u8; 8]>,
    ) -> Served {
        let ccs = req[0] >> 5;
        let index = u16::from_le_bytes([req[1], req[2]]);
        let sub = req[3];
        let r = match ccs {
            1 => self.initiate_download(req, index, sub, target),
            0 => self.download_segment(req, target),
            2 => self.initiate_upload(index, sub, target),
            3 => self.upload_segment(req),
            4 => {
                self.state = State::Idle;
                *out = None;
                return Served::ClientAbort;
            }
            _ => Err((index, sub, Abort::Command)),
        };
        match r {
            Ok(resp) => {
                *out = Some(resp);
                Served::Ok
            }
            Err((i, s, code)) => {
                self.state = State::Idle;
                *out = Some(abort(i, s, code));
                Served::Aborted(code)
            }
        }
    }

    fn initiate_download(
        &mut self,
        req: &[u8; 8],
        index: u16,
        sub: u8,
        target: &mut impl SdoTarget,
    ) -> Result<[u8; 8], (u16, u8, Abort)> {
        let (e, s) = (req[0] & 0x02 != 0, req[0] & 0x01 != 0);
        let ok = [0x60, req[1], req[2], sub, 0, 0, 0, 0];
        if e {
            let n = if s {
                ((req[0] >> 2) & 0x03) as usize
            } else {
                0
            };
            target
                .sdo_write(index, sub, &req[4..8 - n])
                .map_err(|a| (index, sub, a))?;
            self.state = State::Idle;
            return Ok(ok);
        }
        let size = if s {
            u32::from_le_bytes([req[4], req[5], req[6], req[7]]) as usize
        } else {
            MAX_DOWNLOAD
        };
        // Refuse at once what the write would refuse for its object (existence, access);
        // the length is judged when the data is complete.
        if let Err(a) = target.sdo_read(index, sub) {
            return Err((index, sub, a));
        }
        if size > MAX_DOWNLOAD {
            return Err((index, sub, Abort::Length));
        }
        self.state = State::Download {
            index,
            sub,
            size,
            got: 0,
            buf: [0; MAX_DOWNLOAD],
            toggle: 0,
        };
        Ok(ok)
    }

    fn download_segment(
        &mut self,
        req: &[u8; 8],
        target: &mut impl SdoTarget,
    ) -> Result<[u8; 8], (u16, u8, Abort)> {
        let State::Download {
            index,
            sub,
            size,
            mut got,
            mut buf,
            toggle,
        } = self.state
        else {
            return Err((0, 0, Abort::Command));
        };
        let t = (req[0] >> 4) & 1;
        if t != toggle {
            return Err((index, sub, Abort::Toggle));
        }
        let n = 7 - ((req[0] >> 1) & 0x07) as usize;
        let last = req[0] & 1 != 0;
        if got + n > size {
            return Err((index, sub, Abort::Length));
        }
        buf[got..got + n].copy_from_slice(&req[1..1 + n]);
        got += n;
        let resp = [0x20 | (t << 4), 0, 0, 0, 0, 0, 0, 0];
        if last {
            self.state = State::Idle;
            target
                .sdo_write(index, sub, &buf[..got])
                .map_err(|a| (index, sub, a))?;
        } else {
            self.state = State::Download {
                index,
                sub,
                size,
                got,
                buf,
                toggle: t ^ 1,
            };
        }
        Ok(resp)
    }

    fn initiate_upload(
        &mut self,
        index: u16,
        sub: u8,
        target: &impl SdoTarget,
    ) -> Result<[u8; 8], (u16, u8, Abort)> {
        let i = index.to_le_bytes();
        match target.sdo_read(index, sub).map_err(|a| (index, sub, a))? {
            Upload::Bytes(b, n) => {
                self.state = State::Idle;
                let cmd = 0x43 | (((4 - n) as u8) << 2);
                Ok([cmd, i[0], i[1], sub, b[0], b[1], b[2], b[3]])
            }
            Upload::Text(t) if t.len() <= 4 => {
                self.state = State::Idle;
                let mut b = [0u8; 4];
                b[..t.len()].copy_from_slice(t.as_bytes());
                let cmd = 0x43 | (((4 - t.len()) as u8) << 2);
                Ok([cmd, i[0], i[1], sub, b[0], b[1], b[2], b[3]])
            }
            Upload::Text(text) => {
                self.state = State::Upload {
                    index,
                    sub,
                    text,
                    sent: 0,
                    toggle: 0,
                };
                let l = (text.len() as u32).to_le_bytes();
                Ok([0x41, i[0], i[1], sub, l[0], l[1], l[2], l[3]])
            }
        }
    }

    fn upload_segment(&mut self, req: &[u8; 8]) -> Result<[u8; 8], (u16, u8, Abort)> {
        let State::Upload {
            index,
            sub,
            text,
            sent,
            toggle,
        } = self.state
        else {
            return Err((0, 0, Abort::Command));
        };
        let t = (req[0] >> 4) & 1;
        if t != toggle {
            return Err((index, sub, Abort::Toggle));
        }
        let rest = &text.as_bytes()[sent..];
        let n = rest.len().min(7);
        let last = n == rest.len();
        let mut resp = [0u8; 8];
        resp[0] = (t << 4) | (((7 - n) as u8) << 1) | last as u8;
        resp[1..1 + n].copy_from_slice(&rest[..n]);
        self.state = if last {
            State::Idle
        } else {
            State::Upload {
                index,
                sub,
                text,
                sent: sent + n,
                toggle: t ^ 1,
            }
        };
        Ok(resp)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct T {
        v: u32,
    }
    impl SdoTarget for T {
        fn sdo_read(&self, index: u16, sub: u8) -> Result<Upload, Abort> {
            match (index, sub) {
                (0x1008, 0) => Ok(Upload::Text("hoistsim drive")),
                (0x2000, 0) => Ok(Upload::Bytes(self.v.to_le_bytes(), 4)),
                (0x2000, _) => Err(Abort::NoSub),
                _ => Err(Abort::NoObject),
            }
        }
        fn sdo_write(&mut self, index: u16, sub: u8, data: &[u8]) -> Result<(), Abort> {
            self.sdo_read(index, sub)?;
            if index == 0x1008 {
                return Err(Abort::ReadOnly);
            }
            let b: [u8; 4] = data.try_into().map_err(|_| Abort::Length)?;
            self.v = u32::from_le_bytes(b);
            Ok(())
        }
    }

    fn serve(s: &mut SdoServer, t: &mut T, req: [u8; 8]) -> [u8; 8] {
        let mut out = None;
        s.serve(&req, t, &mut out);
        out.expect("a response")
    }

    #[test]
    fn a_long_string_uploads_in_toggled_segments() {
        let (mut s, mut t) = (SdoServer::default(), T { v: 0 });
        let r = serve(&mut s, &mut t, [0x40, 0x08, 0x10, 0, 0, 0, 0, 0]);
        assert_eq!(r[0], 0x41);
        assert_eq!(u32::from_le_bytes([r[4], r[5], r[6], r[7]]), 14);
        let a = serve(&mut s, &mut t, [0x60, 0, 0, 0, 0, 0, 0, 0]);
        assert_eq!((a[0], &a[1..8]), (0x00, &b"hoistsi"[..]));
        // The same toggle twice is refused.
        let again = serve(&mut s, &mut t, [0x60, 0, 0, 0, 0, 0, 0, 0]);
        assert_eq!(again[0], 0x80);
        assert_eq!(
            u32::from_le_bytes([again[4], again[5], again[6], again[7]]),
            0x0503_0000
        );
        // From the start: both segments, the second last.
        serve(&mut s, &mut t, [0x40, 0x08, 0x10, 0, 0, 0, 0, 0]);
        serve(&mut s, &mut t, [0x60, 0, 0, 0, 0, 0, 0, 0]);
        let b = serve(&mut s, &mut t, [0x70, 0, 0, 0, 0, 0, 0, 0]);
        assert_eq!(b[0], 0x10 | 1, "toggle 1, 7 bytes, last");
        assert_eq!(&b[1..8], b"m drive");
    }

    #[test]
    fn expedited_and_segmented_downloads_write_and_aborts_carry_the_code() {
        let (mut s, mut t) = (SdoServer::default(), T { v: 0 });
        let r = serve(&mut s, &mut t, [0x23, 0x00, 0x20, 0, 1, 2, 3, 4]);
        assert_eq!(r[0], 0x60);
        assert_eq!(t.v, 0x0403_0201);
        // Segmented: size 4, one segment of 4 bytes (n = 3 bytes unused), last.
        assert_eq!(
            serve(&mut s, &mut t, [0x21, 0x00, 0x20, 0, 4, 0, 0, 0])[0],
            0x60
        );
        assert_eq!(
            serve(&mut s, &mut t, [0x07, 9, 8, 7, 6, 0, 0, 0])[0],
            0x20,
            "segment acknowledged with its toggle"
        );
        assert_eq!(t.v, 0x0607_0809);
        let code = |r: [u8; 8]| u32::from_le_bytes([r[4], r[5], r[6], r[7]]);
        assert_eq!(
            code(serve(&mut s, &mut t, [0x23, 0x00, 0x30, 0, 0, 0, 0, 0])),
            0x0602_0000
        );
        assert_eq!(
            code(serve(&mut s, &mut t, [0x23, 0x00, 0x20, 7, 0, 0, 0, 0])),
            0x0609_0011
        );
        assert_eq!(
            code(serve(&mut s, &mut t, [0x2B, 0x00, 0x20, 0, 0, 0, 0, 0])),
            0x0607_0010
        );
        assert_eq!(
            code(serve(&mut s, &mut t, [0x2F, 0x08, 0x10, 0, 0, 0, 0, 0])),
            0x0601_0002
        );
        assert_eq!(
            code(serve(&mut s, &mut t, [0xC0, 0x00, 0x20, 0, 0, 0, 0, 0])),
            0x0504_0001
        );
        assert_eq!(
            code(serve(&mut s, &mut t, [0x00, 0, 0, 0, 0, 0, 0, 0])),
            0x0504_0001
        );
        let mut out = None;
        assert_eq!(
            s.serve(&[0x80, 0, 0x20, 0, 0, 0, 0, 0], &mut t, &mut out),
            Served::ClientAbort
        );
        assert_eq!(out, None, "a client's abort is not answered");
    }
}
