//! Property tests of the SCIP 2.0 decoder: random and mutated frames never panic it, and it
//! never accepts corruption.
//!
//! The exact claims, for a valid scan frame F1 followed by a valid frame F2:
//! - any single byte of F1 *substituted* (new value != old) or *deleted*: F1 is rejected
//!   (the checksum changes unless the byte moved by a multiple of 64, which leaves the
//!   0x30..=0x6F alphabet; the echo and the line lengths are checked exactly), and F2 is still
//!   accepted unless the byte was one of F1's two terminating LFs (then F1 and F2 merge and both
//!   are dropped);
//! - any single byte *inserted* into F1: whatever is accepted is exactly F1's or F2's content
//!   (an extra LF after F1's terminator is harmless and F1 then passes unchanged);
//! - random bytes: no panic, and an accepted scan has the length its command asks for.
//! - A swap of two bytes within one data line is *not* detectable by the SCIP sum (it is
//!   order-blind): shown, not hidden, by `transposition_is_invisible_to_the_sum`.

use proptest::prelude::*;
use radae_nav::scip::codec::{self, LF};
use radae_nav::scip::decoder::{Decoder, Reply, ScanFrame};
use radae_nav::scip::{Command, ScanEncoding, ScanRange};

#[derive(Debug, Clone)]
struct Case {
    command: Command,
    frames: [ScanFrame; 2],
}

fn encoding() -> impl Strategy<Value = ScanEncoding> {
    prop_oneof![
        Just(ScanEncoding::Distance3),
        Just(ScanEncoding::Distance2),
        Just(ScanEncoding::DistanceIntensity3),
    ]
}

fn case() -> impl Strategy<Value = Case> {
    (encoding(), 0u16..200, 1u16..120, 0u8..6, any::<bool>())
        .prop_flat_map(|(enc, start, len, cluster, stream)| {
            let range = ScanRange {
                start,
                end: start + len - 1,
                cluster,
            };
            let n = range.value_count();
            let max = codec::max_value(enc.value_width());
            let values = prop::collection::vec(0..=max, n);
            let inten = if enc.has_intensity() {
                prop::collection::vec(0..=max, n).boxed()
            } else {
                Just(Vec::new()).boxed()
            };
            let command = if stream {
                Command::Stream {
                    encoding: enc,
                    range,
                    skip: 0,
                    count: 0,
                }
            } else {
                Command::Single {
                    encoding: enc,
                    range,
                }
            };
            (
                Just(command),
                values.clone(),
                inten.clone(),
                values,
                inten,
                0u32..(1 << 24),
            )
        })
        .prop_map(|(command, d1, i1, d2, i2, ts)| {
            let f = |distances, intensities, timestamp| ScanFrame {
                command: command.clone(),
                remaining: 0,
                timestamp,
                distances,
                intensities,
            };
            Case {
                frames: [f(d1, i1, ts), f(d2, i2, (ts + 25) % (1 << 24))],
                command,
            }
        })
}

/// The bytes a device sends for `f` (written here from the spec, independently of the
/// emulator): echo, status, timestamp, data block, blank line.
fn wire(f: &ScanFrame) -> Vec<u8> {
    let (enc, streamed) = match &f.command {
        Command::Stream { encoding, .. } => (*encoding, true),
        Command::Single { encoding, .. } => (*encoding, false),
        _ => unreachable!(),
    };
    let mut out = f.command.to_line().into_bytes();
    out.push(LF);
    codec::push_checked_line(if streamed { b"99" } else { b"00" }, &mut out);
    codec::push_checked_line(&codec::encode(f.timestamp, 4), &mut out);
    let mut data = Vec::new();
    for (i, &d) in f.distances.iter().enumerate() {
        codec::encode_into(d, enc.value_width(), &mut data);
        if enc.has_intensity() {
            codec::encode_into(f.intensities[i], enc.value_width(), &mut data);
        }
    }
    codec::push_data_block(&data, &mut out);
    out.push(LF);
    out
}

/// Decode `f1` then `f2` bytes after registering the case's command(s); the accepted scans.
fn run(case: &Case, f1: &[u8], f2: &[u8]) -> Vec<ScanFrame> {
    let mut d = Decoder::new();
    d.expect(&case.command);
    if matches!(case.command, Command::Single { .. }) {
        d.expect(&case.command); // one reply each
    }
    d.feed(f1);
    d.feed(f2);
    let mut out = Vec::new();
    while let Some(r) = d.next_frame() {
        if let Ok(Reply::Scan(f)) = r {
            out.push(f);
        }
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 600, ..ProptestConfig::default() })]

    #[test]
    fn canonical_frames_decode_exactly(c in case()) {
        let got = run(&c, &wire(&c.frames[0]), &wire(&c.frames[1]));
        prop_assert_eq!(got, c.frames.to_vec());
    }

    #[test]
    fn substituted_byte_is_always_rejected(c in case(), pos in any::<prop::sample::Index>(), b in any::<u8>()) {
        let mut f1 = wire(&c.frames[0]);
        let i = pos.index(f1.len());
        prop_assume!(f1[i] != b);
        f1[i] = b;
        let got = run(&c, &f1, &wire(&c.frames[1]));
        prop_assert!(!got.contains(&c.frames[0]), "mutated frame accepted");
        for g in &got {
            prop_assert_eq!(g, &c.frames[1]);
        }
        if i < f1.len() - 2 {
            prop_assert_eq!(got.len(), 1, "the next frame was lost");
        }
    }

    #[test]
    fn deleted_byte_is_always_rejected(c in case(), pos in any::<prop::sample::Index>()) {
        let mut f1 = wire(&c.frames[0]);
        let i = pos.index(f1.len());
        let n = f1.len();
        f1.remove(i);
        let got = run(&c, &f1, &wire(&c.frames[1]));
        prop_assert!(!got.contains(&c.frames[0]), "truncated frame accepted");
        for g in &got {
            prop_assert_eq!(g, &c.frames[1]);
        }
        if i < n - 2 {
            prop_assert_eq!(got.len(), 1, "the next frame was lost");
        }
    }

    #[test]
    fn inserted_byte_never_changes_content(c in case(), pos in any::<prop::sample::Index>(), b in any::<u8>()) {
        let mut f1 = wire(&c.frames[0]);
        let i = pos.index(f1.len() + 1);
        f1.insert(i, b);
        let got = run(&c, &f1, &wire(&c.frames[1]));
        for g in &got {
            prop_assert!(c.frames.contains(g), "accepted content that was never sent");
        }
    }

    #[test]
    fn random_bytes_never_panic(
        c in case(),
        noise in prop::collection::vec(
            prop_oneof![Just(b'\n'), 0x30u8..0x70, any::<u8>()], 0..3000),
        splice in any::<prop::sample::Index>(),
    ) {
        // Noise alone, and noise spliced into a valid frame.
        let f1 = wire(&c.frames[0]);
        let at = splice.index(f1.len());
        let mut mixed = f1[..at].to_vec();
        mixed.extend_from_slice(&noise);
        mixed.extend_from_slice(&f1[at..]);
        for bytes in [&noise, &mixed] {
            for g in run(&c, bytes, &wire(&c.frames[1])) {
                let range = g.range();
                prop_assert_eq!(g.distances.len(), range.value_count());
            }
        }
    }
}

#[test]
fn transposition_is_invisible_to_the_sum() {
    // The documented limit of SCIP's checksum: swapping two data bytes in a line keeps the sum.
    let range = ScanRange {
        start: 0,
        end: 1,
        cluster: 1,
    };
    let command = Command::Single {
        encoding: ScanEncoding::Distance3,
        range,
    };
    let f = ScanFrame {
        command: command.clone(),
        remaining: 0,
        timestamp: 0,
        distances: vec![1, 2],
        intensities: vec![],
    };
    let mut bytes = wire(&f);
    // The data line is "001002", its sum, LF, then the blank line's LF.
    let line_start = bytes.len() - 9;
    bytes.swap(line_start + 1, line_start + 2); // "001" -> "010"
    let mut d = Decoder::new();
    d.expect(&command);
    d.feed(&bytes);
    let Some(Ok(Reply::Scan(g))) = d.next_frame() else {
        panic!("a transposed frame passes the sum")
    };
    assert_eq!(g.distances, vec![64, 2]);
}
