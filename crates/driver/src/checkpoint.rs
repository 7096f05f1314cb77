//! Checkpoint files: a versioned, checksummed container around the serialized run state.
//!
//! Layout (little endian): the magic `POREDEM-CKPT\n`, the format version (u32), the
//! length and bytes of the state kind (e.g. `undrained`), the payload length (u64), the
//! CRC-32 of the payload (u32), then the payload (`postcard`, which stores every `f64`
//! bit for bit — the basis of bitwise-exact resume).
//!
//! Invariants: a checkpoint on disk is complete (written atomically); one from another
//! format version, of another kind, truncated or corrupted is refused with a message
//! saying which, never half-loaded.

use std::io::Write;
use std::path::Path;

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::DriverError;
use crate::output::atomic::write_atomic_with;

const MAGIC: &[u8] = b"POREDEM-CKPT\n";

/// Longest state kind the header holds [bytes]; a longer length field is corruption.
const MAX_KIND_LEN: usize = 256;

/// Version of the checkpoint format this build writes and reads. Bump it whenever a
/// checkpointed type changes shape (2: the shearing state and prepared samples with the
/// void ratio before consolidation; 3: the pore fluid with its Cholesky elimination order,
/// the global damping's frame and the pore network's nesting-check scratch; 4: the pore
/// fluid with the matrix values its stale Cholesky factor was computed from; 5: the
/// coupling without its copy of the exposed arcs, which the load plan now rebuilds every
/// step, and the sample config with the moist-tamping recompaction keys; 6: the sample
/// config's recompaction phase in wave-crossing times instead of steps; 7: the servo
/// settings with their anti-wind-up rule; 8: the DEM's contact slots without the
/// geometry's copy of the normal and without the first body's torque, the pore network
/// without its copies of the previous step's poses and crossing points, and the coupling
/// without its emptied field for a copy of the particles; 9: the pore network without its
/// per-half-edge copy of the crossing points, which its face pool holds; 10: the DEM's
/// contact slots with their two flags in an array of their own; 11: the pore network's
/// group scratch without its merge tally).
pub const FORMAT_VERSION: u32 = 11;

/// Write `state` of kind `kind` to `path` atomically.
///
/// # Errors
/// [`DriverError::Checkpoint`] if `kind` is longer than 256 bytes or the state cannot be
/// serialized, [`DriverError::Io`] on
/// write failure (the previous checkpoint, if any, is then kept).
pub fn write_checkpoint<T: Serialize>(
    path: &Path,
    kind: &str,
    state: &T,
) -> Result<(), DriverError> {
    if kind.len() > MAX_KIND_LEN {
        return Err(DriverError::Checkpoint {
            path: path.to_path_buf(),
            reason: format!(
                "state kind `{kind}` is {} bytes long; at most {MAX_KIND_LEN} are allowed",
                kind.len()
            ),
        });
    }
    // Two passes over the state instead of one copy of it in memory: the header needs the
    // payload's length and checksum, so the first pass only counts and checksums the
    // bytes, and the second streams them to the file behind the header. A 10,000-disc
    // coupled state is about 10 MB; holding it (and a second copy with the header) made
    // a checkpoint the peak of a run's memory.
    let (length, checksum) = postcard::serialize_with_flavor(state, CountingChecksum::default())
        .map_err(|e| DriverError::Checkpoint {
            path: path.to_path_buf(),
            reason: format!("cannot serialize the state: {e}"),
        })?;
    write_atomic_with(path, |writer| {
        writer.write_all(&header(kind, length, checksum))?;
        // The second pass is checked against the first, so a state that serialized
        // differently twice fails here (and the previous checkpoint stays) instead of
        // leaving a file its own checksum refuses.
        let mut checked = CheckedWriter {
            inner: writer,
            length: 0,
            crc: crc32fast::Hasher::new(),
        };
        postcard::to_io(state, &mut checked).map_err(std::io::Error::other)?;
        if (checked.length, checked.crc.finalize()) != (length, checksum) {
            return Err(std::io::Error::other(
                "the state serialized differently on the second pass",
            ));
        }
        Ok(())
    })
    .map_err(|e| DriverError::io(path, e))
}

/// A writer that passes bytes on and counts and checksums them.
struct CheckedWriter<W> {
    inner: W,
    length: u64,
    crc: crc32fast::Hasher,
}

impl<W: Write> Write for CheckedWriter<W> {
    fn write(&mut self, data: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(data)?;
        self.length += n as u64;
        self.crc.update(&data[..n]);
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// The header of a checkpoint of kind `kind` whose payload has `length` bytes with CRC-32
/// `checksum`.
fn header(kind: &str, length: u64, checksum: u32) -> Vec<u8> {
    let mut bytes = Vec::with_capacity(MAGIC.len() + 20 + kind.len());
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    bytes.extend_from_slice(&(kind.len() as u32).to_le_bytes());
    bytes.extend_from_slice(kind.as_bytes());
    bytes.extend_from_slice(&length.to_le_bytes());
    bytes.extend_from_slice(&checksum.to_le_bytes());
    bytes
}

/// A `postcard` output that keeps no bytes: it counts them and folds them into a CRC-32,
/// through a small buffer so the checksum runs on blocks.
struct CountingChecksum {
    length: u64,
    crc: crc32fast::Hasher,
    buffer: Vec<u8>,
}

/// Bytes gathered before they are folded into the checksum.
const CHECKSUM_BLOCK: usize = 1 << 16;

impl Default for CountingChecksum {
    fn default() -> Self {
        Self {
            length: 0,
            crc: crc32fast::Hasher::new(),
            buffer: Vec::with_capacity(CHECKSUM_BLOCK),
        }
    }
}

impl CountingChecksum {
    fn fold(&mut self) {
        self.crc.update(&self.buffer);
        self.buffer.clear();
    }
}

impl postcard::ser_flavors::Flavor for CountingChecksum {
    /// The payload's length and CRC-32.
    type Output = (u64, u32);

    fn try_push(&mut self, data: u8) -> postcard::Result<()> {
        self.length += 1;
        self.buffer.push(data);
        if self.buffer.len() >= CHECKSUM_BLOCK {
            self.fold();
        }
        Ok(())
    }

    fn try_extend(&mut self, data: &[u8]) -> postcard::Result<()> {
        self.length += data.len() as u64;
        if self.buffer.len() + data.len() > CHECKSUM_BLOCK {
            self.fold();
            self.crc.update(data);
        } else {
            self.buffer.extend_from_slice(data);
        }
        Ok(())
    }

    fn finalize(mut self) -> postcard::Result<Self::Output> {
        self.fold();
        Ok((self.length, self.crc.finalize()))
    }
}

/// Read a state of kind `kind` from `path`.
///
/// # Errors
/// [`DriverError::Checkpoint`] naming the reason: not a checkpoint, another format version,
/// another kind, truncated, bytes after the payload, checksum mismatch, or a payload that
/// does not decode (or leaves bytes over). Nothing is allocated beyond the file's bytes:
/// length fields are checked against what the file holds.
pub fn read_checkpoint<T: DeserializeOwned>(path: &Path, kind: &str) -> Result<T, DriverError> {
    let bytes = std::fs::read(path).map_err(|e| DriverError::io(path, e))?;
    decode(&bytes, kind).map_err(|reason| DriverError::Checkpoint {
        path: path.to_path_buf(),
        reason,
    })
}

fn decode<T: DeserializeOwned>(bytes: &[u8], kind: &str) -> Result<T, String> {
    let mut rest = bytes
        .strip_prefix(MAGIC)
        .ok_or_else(|| "not a poredem checkpoint (wrong magic bytes)".to_string())?;
    let mut take = |n: usize, what: &str| -> Result<&[u8], String> {
        if rest.len() < n {
            return Err(format!("truncated: file ends inside the {what}"));
        }
        let (head, tail) = rest.split_at(n);
        rest = tail;
        Ok(head)
    };
    let version = u32::from_le_bytes(take(4, "format version")?.try_into().unwrap());
    if version != FORMAT_VERSION {
        return Err(format!(
            "format version {version}, but this build reads version {FORMAT_VERSION}; \
             resume it with the poredem version that wrote it"
        ));
    }
    let kind_len = u32::from_le_bytes(take(4, "kind length")?.try_into().unwrap()) as usize;
    if kind_len > MAX_KIND_LEN {
        return Err(format!("corrupt header (kind length {kind_len})"));
    }
    let found = String::from_utf8_lossy(take(kind_len, "kind")?).into_owned();
    if found != kind {
        return Err(format!("holds a `{found}` state, expected `{kind}`"));
    }
    let length = u64::from_le_bytes(take(8, "payload length")?.try_into().unwrap());
    let checksum = u32::from_le_bytes(take(4, "checksum")?.try_into().unwrap());
    let payload = take(
        usize::try_from(length).map_err(|_| "corrupt header (payload length)".to_string())?,
        "payload",
    )?;
    if !rest.is_empty() {
        return Err(format!(
            "corrupt: {} bytes after the payload (the header says {length})",
            rest.len()
        ));
    }
    if crc32fast::hash(payload) != checksum {
        return Err("corrupt: payload checksum does not match".to_string());
    }
    let (state, unread) =
        postcard::take_from_bytes(payload).map_err(|e| format!("payload does not decode: {e}"))?;
    if !unread.is_empty() {
        return Err(format!(
            "payload does not decode: {} bytes left over (a state of another shape)",
            unread.len()
        ));
    }
    Ok(state)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Serialize, serde::Deserialize, PartialEq, Debug)]
    struct State {
        step: u64,
        values: Vec<f64>,
    }

    fn state() -> State {
        State {
            step: 42,
            values: vec![0.1 + 0.2, f64::MIN_POSITIVE, -0.0, 1.0 / 3.0],
        }
    }

    /// The file layout of the module docs, built in memory at once.
    fn layout_in_memory<T: Serialize>(kind: &str, state: &T) -> Vec<u8> {
        let payload = postcard::to_stdvec(state).unwrap();
        let mut bytes = MAGIC.to_vec();
        bytes.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        bytes.extend_from_slice(&(kind.len() as u32).to_le_bytes());
        bytes.extend_from_slice(kind.as_bytes());
        bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        bytes.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
        bytes.extend_from_slice(&payload);
        bytes
    }

    #[test]
    fn a_streamed_checkpoint_has_the_bytes_of_the_layout_built_in_memory() {
        // A payload of several checksum blocks, and one below a block.
        let large = State {
            step: 7,
            values: (0..40_000).map(|i| (i as f64).sqrt() - 3.5).collect(),
        };
        let dir = tempfile::tempdir().unwrap();
        for (kind, state) in [("undrained", &large), ("prepared-sample", &state())] {
            let path = dir.path().join(format!("{kind}.ckpt"));
            write_checkpoint(&path, kind, state).unwrap();
            assert_eq!(
                std::fs::read(&path).unwrap(),
                layout_in_memory(kind, state),
                "{kind}"
            );
            let back: State = read_checkpoint(&path, kind).unwrap();
            assert_eq!(&back, state);
        }
    }

    /// A state that serializes to other bytes every time.
    struct Drifting(std::cell::Cell<u64>);

    impl Serialize for Drifting {
        fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
            let n = self.0.get();
            self.0.set(n + 1);
            serializer.serialize_u64(n)
        }
    }

    #[test]
    fn a_state_that_serializes_differently_twice_fails_and_keeps_the_previous_checkpoint() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("state.ckpt");
        write_checkpoint(&path, "undrained", &state()).unwrap();
        let err = write_checkpoint(&path, "undrained", &Drifting(Default::default())).unwrap_err();
        assert!(err.to_string().contains("serialized differently"), "{err}");
        let back: State = read_checkpoint(&path, "undrained").unwrap();
        assert_eq!(back, state());
        // Nothing half-written is left beside it.
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn a_state_round_trips_bit_for_bit() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("state.ckpt");
        write_checkpoint(&path, "undrained", &state()).unwrap();
        let back: State = read_checkpoint(&path, "undrained").unwrap();
        for (a, b) in back.values.iter().zip(state().values) {
            assert_eq!(a.to_bits(), b.to_bits());
        }
        assert_eq!(back.step, 42);
    }

    #[test]
    fn bytes_after_the_payload_or_left_over_by_decoding_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("state.ckpt");
        write_checkpoint(&path, "undrained", &state()).unwrap();
        let mut bytes = std::fs::read(&path).unwrap();
        bytes.push(0);
        std::fs::write(&path, &bytes).unwrap();
        let message = read_checkpoint::<State>(&path, "undrained")
            .unwrap_err()
            .to_string();
        assert!(message.contains("1 bytes after the payload"), "{message}");
        // A state that is a prefix of the written one (same kind, another shape).
        write_checkpoint(&path, "undrained", &state()).unwrap();
        let message = read_checkpoint::<u64>(&path, "undrained")
            .unwrap_err()
            .to_string();
        assert!(message.contains("bytes left over"), "{message}");
    }

    #[test]
    fn a_kind_too_long_for_the_reader_is_refused_at_write() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("state.ckpt");
        let kind = "k".repeat(MAX_KIND_LEN + 1);
        let message = write_checkpoint(&path, &kind, &state())
            .unwrap_err()
            .to_string();
        assert!(message.contains("at most 256"), "{message}");
        assert!(!path.exists());
        let kind = "k".repeat(MAX_KIND_LEN);
        write_checkpoint(&path, &kind, &state()).unwrap();
        assert_eq!(read_checkpoint::<State>(&path, &kind).unwrap(), state());
    }

    #[test]
    fn wrong_kind_version_truncation_and_corruption_are_refused_by_name() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("state.ckpt");
        write_checkpoint(&path, "undrained", &state()).unwrap();
        let good = std::fs::read(&path).unwrap();
        let message = |bytes: &[u8]| {
            std::fs::write(&path, bytes).unwrap();
            read_checkpoint::<State>(&path, "undrained")
                .unwrap_err()
                .to_string()
        };
        assert!(message(b"hello").contains("not a poredem checkpoint"));
        let mut version = good.clone();
        version[MAGIC.len()] = 9;
        assert!(message(&version).contains("format version 9"));
        assert!(message(&good[..good.len() - 3]).contains("truncated"));
        let mut flipped = good.clone();
        let last = flipped.len() - 1;
        flipped[last] ^= 0x40;
        assert!(message(&flipped).contains("checksum"));
        std::fs::write(&path, &good).unwrap();
        let other = read_checkpoint::<State>(&path, "drained")
            .unwrap_err()
            .to_string();
        assert!(
            other.contains("`undrained` state, expected `drained`"),
            "{other}"
        );
    }
}
