//! The integrity trailer of every blob pearl writes (policy, model, checkpoint): a CRC-32 of
//! all the bytes before it.
//!
//! The checksum is CRC-32/ISO-HDLC (the CRC-32 of zlib, PNG and Ethernet: polynomial
//! `0x04C11DB7`, reflected, initial value and final XOR `0xFFFFFFFF`; `crc32(b"123456789")` is
//! `0xCBF43926`), computed bit by bit without a lookup table (the `crc` crate's `NoTable`: no
//! 1 KiB table in a Cortex-M0's flash; a 7 KB policy costs about 60 000 shift-and-XOR steps,
//! once, when it is read). It is stored as the blob's last [`CRC_BYTES`] bytes, little-endian.
//!
//! A CRC-32 detects every error burst of up to 32 bits (so every single flipped bit and every
//! damaged byte); other damage passes with probability about 2⁻³². It protects against
//! corruption (flash wear, a truncated copy, a bad transfer), not against a crafted file: a
//! hostile writer recomputes it, which is why every reader still validates every byte after the
//! checksum matched.

/// Bytes of the trailer.
pub const CRC_BYTES: usize = 4;

const CRC32: crc::Crc<u32, crc::NoTable> =
    crc::Crc::<u32, crc::NoTable>::new(&crc::CRC_32_ISO_HDLC);

/// CRC-32/ISO-HDLC of `bytes`.
#[inline]
pub fn crc32(bytes: &[u8]) -> u32 {
    CRC32.checksum(bytes)
}

/// [`crc32`] computed piece by piece, for a blob written as a stream (a device writing a file
/// over semihosting, say): `update` with every byte of the body in order, then `finish`.
#[derive(Clone)]
pub struct Crc32Stream(crc::Digest<'static, u32, crc::NoTable>);

static CRC32_STREAM: crc::Crc<u32, crc::NoTable> = CRC32;

impl Crc32Stream {
    /// Nothing hashed yet.
    pub fn new() -> Self {
        Crc32Stream(CRC32_STREAM.digest())
    }

    /// Hashes the next `bytes`.
    pub fn update(&mut self, bytes: &[u8]) {
        self.0.update(bytes);
    }

    /// The [`crc32`] of every byte given to [`Crc32Stream::update`].
    pub fn finish(self) -> u32 {
        self.0.finalize()
    }
}

impl Default for Crc32Stream {
    fn default() -> Self {
        Crc32Stream::new()
    }
}

/// The trailer to append to `body`: its [`crc32`], little-endian.
#[inline]
pub fn trailer(body: &[u8]) -> [u8; CRC_BYTES] {
    crc32(body).to_le_bytes()
}

/// Why a blob's trailer does not verify (see [`verify`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum TrailerError {
    /// The blob is shorter than a trailer.
    Missing,
    /// The stored checksum is not the one the bytes give.
    Mismatch {
        /// The checksum stored in the blob's trailer.
        stored: u32,
        /// The checksum of the blob's bytes before the trailer.
        computed: u32,
    },
}

/// Checks the trailer of `blob` and returns the bytes before it.
///
/// # Errors
/// [`TrailerError::Missing`] for a blob shorter than [`CRC_BYTES`],
/// [`TrailerError::Mismatch`] when the trailer is not the [`crc32`] of the rest.
pub fn verify(blob: &[u8]) -> Result<&[u8], TrailerError> {
    let split = blob
        .len()
        .checked_sub(CRC_BYTES)
        .ok_or(TrailerError::Missing)?;
    let (body, tail) = blob.split_at(split);
    let stored = match tail {
        &[a, b, c, d] => u32::from_le_bytes([a, b, c, d]),
        _ => return Err(TrailerError::Missing),
    };
    let computed = crc32(body);
    if stored == computed {
        Ok(body)
    } else {
        Err(TrailerError::Mismatch { stored, computed })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_value_of_the_catalogue() {
        // CRC-32/ISO-HDLC's check value (the CRC of the ASCII digits 1..9).
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
    }

    #[test]
    fn the_stream_gives_the_crc_of_the_whole_in_any_pieces() {
        let bytes = b"123456789 and some more bytes of a streamed blob";
        for cut in 0..=bytes.len() {
            let mut s = Crc32Stream::new();
            s.update(&bytes[..cut]);
            s.update(&bytes[cut..]);
            assert_eq!(s.finish(), crc32(bytes), "cut at {cut}");
        }
        assert_eq!(Crc32Stream::default().finish(), 0);
    }

    #[test]
    fn trailer_round_trip_and_every_flip_refused() {
        let body = *b"pearl: a blob with a trailer";
        let mut blob = [0u8; 32];
        blob[..28].copy_from_slice(&body);
        blob[28..].copy_from_slice(&trailer(&body));
        assert_eq!(verify(&blob), Ok(&body[..]));
        for bit in 0..blob.len() * 8 {
            let mut b = blob;
            b[bit / 8] ^= 1 << (bit % 8);
            assert!(
                matches!(verify(&b), Err(TrailerError::Mismatch { .. })),
                "bit {bit}"
            );
        }
        assert_eq!(verify(&blob[..3]), Err(TrailerError::Missing));
        assert!(matches!(
            verify(&blob[..31]),
            Err(TrailerError::Mismatch { .. })
        ));
    }
}
