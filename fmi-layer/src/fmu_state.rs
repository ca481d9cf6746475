//! FMU states: in-memory snapshots and their versioned serialized form.
//!
//! Unlike a memory image, the serialized form is explicit and portable: a header, the
//! instantiation token of the FMU it belongs to, the fields of [`Core`] encoded with postcard
//! (fixed little-endian floats, so values restore bit for bit in another process), and a
//! checksum. Layout, all integers little-endian:
//!
//! | bytes | content |
//! |---|---|
//! | 8 | magic `RFMI2STA` |
//! | 4 | format version (2) |
//! | 4 + n | length and bytes of the GUID |
//! | 8 + m | length and bytes of the postcard payload |
//! | 8 | FNV-1a 64 of everything before |

use crate::instance::Core;
use crate::model::Model;

const MAGIC: &[u8; 8] = b"RFMI2STA";
/// 2: the core gained the FMI 3.0 sample clock's state (clock_active, ticks).
const VERSION: u32 = 2;
pub(crate) const SNAPSHOT_MAGIC: u64 = 0x4652_4d32_5354_4154; // "FRM2STAT"

/// What an `fmi2FMUstate` points to.
#[repr(C)]
pub struct Snapshot<M: Model> {
    pub(crate) magic: u64,
    pub core: Core<M>,
}

fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The serialized form of `core`, for the FMU whose instantiation token (FMI 2.0 GUID) is `token`.
pub fn encode<M: Model>(core: &Core<M>, token: &str) -> Result<Vec<u8>, String> {
    let payload =
        postcard::to_stdvec(core).map_err(|e| format!("cannot encode the FMU state: {e}"))?;
    let guid = token.as_bytes();
    let mut out = Vec::with_capacity(payload.len() + guid.len() + 40);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&(guid.len() as u32).to_le_bytes());
    out.extend_from_slice(guid);
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&payload);
    let sum = fnv1a(&out);
    out.extend_from_slice(&sum.to_le_bytes());
    Ok(out)
}

/// A cursor that refuses to read past the end.
struct Reader<'a>(&'a [u8]);

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        if self.0.len() < n {
            return Err("the serialized FMU state is truncated".into());
        }
        let (head, rest) = self.0.split_at(n);
        self.0 = rest;
        Ok(head)
    }

    fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().unwrap()))
    }

    fn u64(&mut self) -> Result<u64, String> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
}

/// The state `bytes` encode, if they were made by the FMU whose token is `token`.
pub fn decode<M: Model>(bytes: &[u8], token: &str) -> Result<Core<M>, String> {
    let mut r = Reader(bytes);
    if r.take(8)? != MAGIC {
        return Err("the data is not a serialized FMU state of this layer".into());
    }
    let version = r.u32()?;
    if version != VERSION {
        return Err(format!(
            "serialized FMU state format version {version} is not supported (this FMU reads {VERSION})"
        ));
    }
    let guid_len = r.u32()? as usize;
    let guid = r.take(guid_len)?;
    if guid != token.as_bytes() {
        return Err(format!(
            "the serialized FMU state belongs to another FMU (token {}), not {} ({token})",
            String::from_utf8_lossy(guid),
            M::INFO.model_identifier,
        ));
    }
    let payload_len = usize::try_from(r.u64()?).map_err(|_| "payload length overflows")?;
    let payload = r.take(payload_len)?;
    let checked = bytes.len() - r.0.len();
    let sum = r.u64()?;
    if !r.0.is_empty() {
        return Err(format!(
            "{} unexpected bytes after the serialized FMU state",
            r.0.len()
        ));
    }
    if sum != fnv1a(&bytes[..checked]) {
        return Err("the serialized FMU state is corrupted (checksum mismatch)".into());
    }
    postcard::from_bytes(payload).map_err(|e| format!("the serialized FMU state is corrupted: {e}"))
}
