//! CRC-8/SAE-J1850 (poly 0x1D, init 0xFF, not reflected, xorout 0xFF; check("123456789")
//! = 0x4B), the checksum of the drive command frame (bytes 0 to 6).

const fn table() -> [u8; 256] {
    let mut t = [0u8; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u8;
        let mut b = 0;
        while b < 8 {
            c = if c & 0x80 != 0 {
                (c << 1) ^ 0x1D
            } else {
                c << 1
            };
            b += 1;
        }
        t[i] = c;
        i += 1;
    }
    t
}

static TABLE: [u8; 256] = table();

/// CRC-8/SAE-J1850 of `bytes`.
pub(crate) fn crc8_sae_j1850(bytes: &[u8]) -> u8 {
    let mut c = 0xFFu8;
    for &b in bytes {
        c = TABLE[(c ^ b) as usize];
    }
    c ^ 0xFF
}

#[cfg(test)]
mod tests {
    #[test]
    fn check_value() {
        assert_eq!(super::crc8_sae_j1850(b"123456789"), 0x4B);
        assert_eq!(super::crc8_sae_j1850(&[]), 0x00);
    }
}
