//! Fuzzing of the checkpoint loader ([`read_checkpoint`]): truncation at every length,
//! random bit flips, wrong versions and kinds, huge length fields, trailing bytes,
//! arbitrary payloads behind a valid header and checksum, and random bytes.
//!
//! What it proves: a damaged or foreign file is refused with a typed
//! [`DriverError::Checkpoint`] saying why — never a panic, never a half-loaded state —
//! and no length field, however large, makes the loader reserve memory beyond the file's
//! bytes (the process's peak virtual size is measured around loads that claim up to 2⁶⁴
//! bytes or elements); a valid checkpoint round-trips bit for bit.
//!
//! Case counts are sized so the file runs in a few seconds in release mode;
//! `POREDEM_FUZZ_CASES=<n>` runs `n` cases per property instead.

mod common;

use std::path::Path;

use common::fuzz_config;
use poredem::DriverError;
use poredem::checkpoint::{FORMAT_VERSION, read_checkpoint, write_checkpoint};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use serde::{Deserialize, Serialize};

/// The process's peak virtual memory size [bytes] (Linux; `None` elsewhere). Every
/// allocation, touched or not, counts, so an attempt to reserve gigabytes shows here even
/// where the kernel overcommits.
fn peak_virtual_memory() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmPeak:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

// ---------------------------------------------------------------------------------------

/// A state with the shapes a run checkpoints: counters, float arrays (every bit pattern,
/// NaN payloads and signed zeros included), strings, nested options and vectors.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct State {
    step: u64,
    values: Vec<f64>,
    label: String,
    flags: Vec<bool>,
    pores: Vec<(u32, Option<i64>, Vec<f64>)>,
}

fn state() -> impl Strategy<Value = State> {
    (
        any::<u64>(),
        prop::collection::vec(any::<u64>().prop_map(f64::from_bits), 0..64),
        "\\PC{0,16}",
        prop::collection::vec(any::<bool>(), 0..8),
        prop::collection::vec(
            (
                any::<u32>(),
                any::<Option<i64>>(),
                prop::collection::vec(any::<f64>(), 0..4),
            ),
            0..6,
        ),
    )
        .prop_map(|(step, values, label, flags, pores)| State {
            step,
            values,
            label,
            flags,
            pores,
        })
}

/// Bitwise equality (f64 by bits, so NaN payloads and −0 count).
fn same_bits(a: &State, b: &State) -> bool {
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    a.step == b.step
        && bits(&a.values) == bits(&b.values)
        && a.label == b.label
        && a.flags == b.flags
        && a.pores.len() == b.pores.len()
        && a.pores
            .iter()
            .zip(&b.pores)
            .all(|(x, y)| x.0 == y.0 && x.1 == y.1 && bits(&x.2) == bits(&y.2))
}

const MAGIC_LEN: usize = b"POREDEM-CKPT\n".len();
const KIND: &str = "undrained";

/// Offsets of the header fields of a checkpoint of kind `KIND`.
const VERSION_AT: usize = MAGIC_LEN;
const KIND_LEN_AT: usize = VERSION_AT + 4;
const LENGTH_AT: usize = KIND_LEN_AT + 4 + KIND.len();
const CRC_AT: usize = LENGTH_AT + 8;
const PAYLOAD_AT: usize = CRC_AT + 4;

fn encoded(dir: &Path, s: &State) -> Vec<u8> {
    let path = dir.join("good.ckpt");
    write_checkpoint(&path, KIND, s).unwrap();
    std::fs::read(&path).unwrap()
}

/// Read `bytes` as a checkpoint of `kind` through a file, as a resume does.
fn load(dir: &Path, bytes: &[u8], kind: &str) -> Result<Result<State, DriverError>, TestCaseError> {
    let path = dir.join("fuzzed.ckpt");
    std::fs::write(&path, bytes).unwrap();
    Ok(read_checkpoint::<State>(&path, kind))
}

/// The refusal's reason (and a check that it is the typed checkpoint error on this path).
fn reason(result: Result<State, DriverError>) -> Result<String, TestCaseError> {
    match result {
        Ok(s) => Err(TestCaseError::fail(format!("accepted: {s:?}"))),
        Err(DriverError::Checkpoint { path, reason }) => {
            prop_assert!(path.ends_with("fuzzed.ckpt"));
            Ok(reason)
        }
        Err(other) => Err(TestCaseError::fail(format!("wrong error: {other:?}"))),
    }
}

/// A temporary directory, in memory where the system has one (the properties write and
/// read thousands of small files).
fn scratch_dir() -> tempfile::TempDir {
    let shm = Path::new("/dev/shm");
    if shm.is_dir()
        && let Ok(dir) = tempfile::tempdir_in(shm)
    {
        return dir;
    }
    tempfile::tempdir().unwrap()
}

fn crc_of(payload: &[u8]) -> [u8; 4] {
    crc32fast::hash(payload).to_le_bytes()
}

proptest! {
    #![proptest_config(fuzz_config(400))]

    /// Write then read: the state comes back bit for bit, and writing it again gives the
    /// same bytes.
    #[test]
    fn a_valid_checkpoint_round_trips_bit_for_bit(s in state()) {
        let dir = scratch_dir();
        let bytes = encoded(dir.path(), &s);
        let back = load(dir.path(), &bytes, KIND)?.expect("a valid checkpoint loads");
        prop_assert!(same_bits(&s, &back), "{s:?} != {back:?}");
        prop_assert_eq!(encoded(dir.path(), &back), bytes);
    }

    /// One to three flipped bits anywhere are always detected (magic, version, kind,
    /// lengths or CRC-32, which catches every error of up to three bits).
    #[test]
    fn flipped_bits_anywhere_are_refused(
        s in state(),
        flips in prop::collection::vec((any::<prop::sample::Index>(), 0u8..8), 1..4),
    ) {
        let dir = scratch_dir();
        let mut bytes = encoded(dir.path(), &s);
        let mut seen = std::collections::HashSet::new();
        for (at, bit) in &flips {
            let at = at.index(bytes.len());
            if seen.insert((at, *bit)) {
                bytes[at] ^= 1 << bit;
            }
        }
        let why = reason(load(dir.path(), &bytes, KIND)?)?;
        let known = ["not a poredem checkpoint", "format version", "corrupt", "holds a", "truncated"];
        prop_assert!(known.iter().any(|k| why.contains(k)), "{why}");
    }

    /// Another format version is refused naming both versions; another kind naming both
    /// kinds (whatever bytes the kind field holds).
    #[test]
    fn another_version_or_kind_is_refused_by_name(
        s in state(),
        version in any::<u32>().prop_filter("not this version", |v| *v != FORMAT_VERSION),
        kind in prop_oneof!["[a-z-]{0,20}", "\\PC{0,12}"],
    ) {
        let dir = scratch_dir();
        let bytes = encoded(dir.path(), &s);
        let mut other = bytes.clone();
        other[VERSION_AT..VERSION_AT + 4].copy_from_slice(&version.to_le_bytes());
        let why = reason(load(dir.path(), &other, KIND)?)?;
        prop_assert!(why.contains(&format!("format version {version}")), "{why}");
        prop_assert!(why.contains(&format!("reads version {FORMAT_VERSION}")), "{why}");
        if kind != KIND {
            let why = reason(load(dir.path(), &bytes, &kind)?)?;
            prop_assert_eq!(why, format!("holds a `{KIND}` state, expected `{kind}`"));
        }
    }

    /// Length fields up to 2⁶⁴ − 1 (kind or payload) are refused from the file's size,
    /// without allocating anything like the claimed length.
    #[test]
    fn huge_length_fields_are_refused_without_allocating_them(
        s in state(),
        kind_len in prop_oneof![Just(u32::MAX), 257u32..u32::MAX, 10u32..257],
        length in prop_oneof![Just(u64::MAX), Just(1u64 << 40), any::<u64>()],
    ) {
        let dir = scratch_dir();
        let bytes = encoded(dir.path(), &s);
        let mut long_kind = bytes.clone();
        long_kind[KIND_LEN_AT..KIND_LEN_AT + 4].copy_from_slice(&kind_len.to_le_bytes());
        let why = reason(load(dir.path(), &long_kind, KIND)?)?;
        prop_assert!(why.contains("corrupt header") || why.contains("truncated") || why.contains("holds a"), "{why}");
        let payload_len = (bytes.len() - PAYLOAD_AT) as u64;
        if length != payload_len {
            let mut long = bytes.clone();
            long[LENGTH_AT..LENGTH_AT + 8].copy_from_slice(&length.to_le_bytes());
            let why = reason(load(dir.path(), &long, KIND)?)?;
            prop_assert!(why.contains("truncated") || why.contains("corrupt"), "{why}");
        }
    }

    /// Bytes after the payload mean the file is not what was written: refused.
    #[test]
    fn trailing_bytes_after_the_payload_are_refused(
        s in state(),
        tail in prop::collection::vec(any::<u8>(), 1..64),
    ) {
        let dir = scratch_dir();
        let mut bytes = encoded(dir.path(), &s);
        bytes.extend_from_slice(&tail);
        let why = reason(load(dir.path(), &bytes, KIND)?)?;
        prop_assert!(why.contains("after the payload"), "{why}");
    }
}

proptest! {
    // Each case writes and reads one file per byte of a checkpoint.
    #![proptest_config(fuzz_config(64))]

    /// Every proper prefix of a valid file is refused, as not a checkpoint (inside the
    /// magic) or as truncated, naming the field the file ends in.
    #[test]
    fn a_checkpoint_cut_at_any_length_is_refused_as_truncated(s in state()) {
        let dir = scratch_dir();
        let bytes = encoded(dir.path(), &s);
        for cut in 0..bytes.len() {
            let why = reason(load(dir.path(), &bytes[..cut], KIND)?)?;
            if cut < MAGIC_LEN {
                prop_assert!(why.contains("not a poredem checkpoint"), "cut {cut}: {why}");
            } else {
                prop_assert!(why.starts_with("truncated: file ends inside the "), "cut {cut}: {why}");
            }
        }
    }
}

proptest! {
    #![proptest_config(fuzz_config(3000))]

    /// Random bytes, with or without a valid magic and header in front, are refused.
    #[test]
    fn random_bytes_are_refused(
        body in prop::collection::vec(any::<u8>(), 0..300),
        header in 0usize..4,
    ) {
        let dir = scratch_dir();
        let mut bytes = Vec::new();
        let prefix = [
            b"POREDEM-CKPT\n".to_vec(),
            [b"POREDEM-CKPT\n".as_slice(), &FORMAT_VERSION.to_le_bytes()].concat(),
            [b"POREDEM-CKPT\n".as_slice(), &FORMAT_VERSION.to_le_bytes(), &(KIND.len() as u32).to_le_bytes(), KIND.as_bytes()].concat(),
        ];
        if header > 0 {
            bytes.extend_from_slice(&prefix[header - 1]);
        }
        bytes.extend_from_slice(&body);
        let why = reason(load(dir.path(), &bytes, KIND)?)?;
        prop_assert!(!why.is_empty());
    }

    /// An arbitrary payload behind a valid header and a matching checksum (the case a
    /// checksum cannot catch: a state of another shape, or a writer's bug) decodes to a
    /// state or is refused as undecodable — never a panic, never a huge allocation, even
    /// when it claims vectors of 2⁶⁴ elements.
    #[test]
    fn arbitrary_payloads_with_a_valid_checksum_decode_or_are_refused(
        payload in prop_oneof![
            prop::collection::vec(any::<u8>(), 0..200),
            // A huge varint element count up front.
            prop::collection::vec(any::<u8>(), 0..64).prop_map(|mut v| {
                let mut huge = vec![0u8; 8];
                huge.extend([0xff; 9]);
                huge.push(0x01);
                huge.append(&mut v);
                huge
            }),
        ],
    ) {
        let dir = scratch_dir();
        let bytes = with_header(&payload, payload.len() as u64);
        assert_eq!(bytes.len(), PAYLOAD_AT + payload.len());
        match load(dir.path(), &bytes, KIND)? {
            Ok(s) => {
                // Then it is exactly the encoding of that state.
                prop_assert_eq!(encoded(dir.path(), &s), bytes);
            }
            Err(e) => {
                let why = reason(Err(e))?;
                prop_assert!(why.starts_with("payload does not decode"), "{why}");
            }
        }
    }
}

/// The header of a checkpoint of kind `KIND` whose payload is `payload`, with a matching
/// checksum and the given payload length field.
fn with_header(payload: &[u8], length: u64) -> Vec<u8> {
    let mut bytes = b"POREDEM-CKPT\n".to_vec();
    bytes.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    bytes.extend_from_slice(&(KIND.len() as u32).to_le_bytes());
    bytes.extend_from_slice(KIND.as_bytes());
    bytes.extend_from_slice(&length.to_le_bytes());
    bytes.extend_from_slice(&crc_of(payload));
    bytes.extend_from_slice(payload);
    bytes
}

/// A postcard varint of `n`.
fn varint(mut n: u64) -> Vec<u8> {
    let mut out = Vec::new();
    loop {
        let byte = (n & 0x7f) as u8;
        n >>= 7;
        if n == 0 {
            out.push(byte);
            return out;
        }
        out.push(byte | 0x80);
    }
}

#[test]
fn length_fields_up_to_two_to_the_64_are_refused_without_reserving_memory() {
    let dir = scratch_dir();
    let s = State {
        step: 7,
        values: vec![1.0; 3],
        label: String::new(),
        flags: vec![],
        pores: vec![],
    };
    let good = encoded(dir.path(), &s);
    let path = dir.path().join("fuzzed.ckpt");
    let before = peak_virtual_memory();
    for shift in [20u32, 27, 30, 33, 40, 50, 63] {
        let claim = (1u64 << shift) | ((1u64 << shift) - 1);
        // The payload length field.
        let mut bytes = good.clone();
        bytes[LENGTH_AT..LENGTH_AT + 8].copy_from_slice(&claim.to_le_bytes());
        std::fs::write(&path, &bytes).unwrap();
        let message = read_checkpoint::<State>(&path, KIND)
            .unwrap_err()
            .to_string();
        assert!(
            message.contains("truncated: file ends inside the payload"),
            "{message}"
        );
        // Element counts inside a payload with a valid checksum: `values` (f64),
        // `label` (bytes) and `pores` (tuples of a vector) each claiming `claim` items.
        for field in 0..3 {
            let mut payload = varint(7);
            if field > 0 {
                payload.extend(varint(0)); // values: empty
            }
            if field > 1 {
                payload.extend(varint(0)); // label: empty
                payload.extend(varint(0)); // flags: empty
            }
            payload.extend(varint(claim));
            payload.extend([0x3f; 16]);
            std::fs::write(&path, with_header(&payload, payload.len() as u64)).unwrap();
            let message = read_checkpoint::<State>(&path, KIND)
                .unwrap_err()
                .to_string();
            assert!(message.contains("payload does not decode"), "{message}");
        }
    }
    if let (Some(before), Some(after)) = (before, peak_virtual_memory()) {
        let grown = after.saturating_sub(before);
        assert!(
            grown < 1 << 30,
            "peak virtual memory grew by {grown} bytes while loading files of a few bytes"
        );
    }
}
