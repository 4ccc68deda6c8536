//! The wire format: every frame round-trips bit for bit, every malformed case is refused with
//! its own error (never a panic), and a reader fed any split of a stream of frames gets the
//! same frames; the constant-time comparison.

use std::io::Read;
use std::time::Duration;

use super::frames::*;
use super::io::{FrameReader, ReadError, ReadOutcome, TimedRead};
use super::protocol::*;
use super::session::constant_time_eq;

fn hello() -> Hello {
    Hello {
        version: VERSION,
        role: Role::Control,
        sampling_period_s: 1e-3,
        token: b"tok".to_vec(),
        sensors: vec![
            SensorDecl {
                name: "torque-meter-I".into(),
                unit: "N m".into(),
            },
            SensorDecl {
                name: "speed".into(),
                unit: "rad/s".into(),
            },
        ],
        dampers: vec!["damper-1".into(), "damper-2".into()],
    }
}

fn body(buf: &[u8], n: usize) -> &[u8] {
    assert_eq!(
        u32::from_le_bytes(buf[..4].try_into().unwrap()) as usize,
        n - 4
    );
    &buf[4..n]
}

#[test]
fn hello_and_accept_round_trip() {
    let mut buf = vec![0u8; 9000];
    let h = hello();
    let n = h.encode(&mut buf).unwrap();
    assert_eq!(Hello::decode(body(&buf, n)).unwrap(), h);
    let a = Accept {
        version: VERSION,
        strategy: "clipped-optimal".into(),
        sampling_period_s: 1e-4,
        sensors: h.sensors.clone(),
        dampers: h.dampers.clone(),
        diagnostics: vec!["energy".into()],
        initial_setpoints_a: vec![0.75, 0.0],
    };
    let n = a.encode(&mut buf).unwrap();
    assert_eq!(Accept::decode(body(&buf, n)).unwrap(), a);
    // A version-1 peer gets the accept it knows: no initial set-points, 16 bytes shorter.
    let old = a.for_version(1);
    let m = old.encode(&mut buf).unwrap();
    assert_eq!(m + 16, n);
    let back = Accept::decode(body(&buf, m)).unwrap();
    assert_eq!((back.version, back.initial_setpoints_a.len()), (1, 0));
    // A version-1 hello is still served; a version-2 accept without one set-point per
    // damper cannot be written.
    let mut h1 = h.clone();
    h1.version = 1;
    let k = h1.encode(&mut buf).unwrap();
    assert_eq!(Hello::decode(body(&buf, k)).unwrap().version, 1);
    let short = Accept {
        initial_setpoints_a: vec![0.75],
        ..a.clone()
    };
    assert!(short.encode(&mut buf).is_err());
    let n = encode_text(
        &mut buf,
        FrameType::Refuse,
        RefuseCode::Busy as u16,
        "busy ü",
    )
    .unwrap();
    assert_eq!(
        decode_text(body(&buf, n)).unwrap(),
        (FrameType::Refuse, 5, "busy ü")
    );
}

#[test]
fn measurement_setpoint_and_monitor_round_trip_bit_for_bit() {
    let mut buf = [0u8; 2048];
    // Awkward values: subnormal, negative zero, NaN with a payload, infinity.
    let values = [
        f64::MIN_POSITIVE / 3.0,
        -0.0,
        f64::from_bits(0x7ff8_0000_dead_beef),
        f64::INFINITY,
    ];
    let valid = [true, false, true, true];
    let coil = [0.25, 1.0 / 3.0];
    let head = MeasurementHead {
        seq: u64::MAX - 1,
        time_s: 0.1 + 0.2,
    };
    let n = encode_measurement(&mut buf, head, &values, &valid, &coil).unwrap();
    assert_eq!(
        n,
        4 + 1 + 8 + 8 + 2 + 4 * 8 + 4 + 2 * 8,
        "docs/protocol.md's layout"
    );
    let (mut v, mut ok, mut c) = ([0.0; 4], [false; 4], [0.0; 2]);
    let got = decode_measurement(body(&buf, n), &mut v, &mut ok, &mut c).unwrap();
    assert_eq!(got, head);
    assert_eq!(v.map(f64::to_bits), values.map(f64::to_bits));
    assert_eq!((ok, c), (valid, coil));

    let (sp, dg) = ([0.5, 1.75], [f64::NAN, -3.0]);
    let n = encode_setpoint(&mut buf, 42, Status::SafeInvalidMeasurement, &sp, &dg).unwrap();
    let (mut s2, mut d2) = ([0.0; 2], [0.0; 2]);
    let (seq, st) = decode_setpoint(body(&buf, n), &mut s2, &mut d2).unwrap();
    assert_eq!((seq, st, s2), (42, Status::SafeInvalidMeasurement, sp));
    assert_eq!(d2.map(f64::to_bits), dg.map(f64::to_bits));

    let x = Exchange {
        seq: 7,
        time_s: 1.5,
        status: Status::Ok,
        service_ns: 12345,
        values: &values,
        coil_a: &coil,
        setpoints_a: &sp,
    };
    let n = encode_monitor(&mut buf, &x).unwrap();
    let (mut v, mut c, mut s) = ([0.0; 4], [0.0; 2], [0.0; 2]);
    let (seq, t, st, ns) = decode_monitor(body(&buf, n), &mut v, &mut c, &mut s).unwrap();
    assert_eq!(
        (seq, t, st, ns, c, s),
        (7, 1.5, Status::Ok, 12345, coil, sp)
    );
}

#[test]
fn every_malformed_case_is_refused_with_its_reason() {
    let mut buf = vec![0u8; 9000];
    let n = hello().encode(&mut buf).unwrap();
    let good = buf[4..n].to_vec();
    // Length prefix: 0 and above the limit.
    assert!(matches!(
        frame_length(0u32.to_le_bytes()),
        Err(ProtocolError::Malformed(_))
    ));
    assert_eq!(
        frame_length(((MAX_FRAME_BYTES + 1) as u32).to_le_bytes()),
        Err(ProtocolError::Oversized(MAX_FRAME_BYTES + 1))
    );
    assert_eq!(
        frame_length(u32::MAX.to_le_bytes()),
        Err(ProtocolError::Oversized(u32::MAX as usize))
    );
    assert_eq!(
        frame_length((MAX_FRAME_BYTES as u32).to_le_bytes()),
        Ok(MAX_FRAME_BYTES)
    );
    // Unknown frame type.
    assert!(matches!(frame_type(&[0]), Err(ProtocolError::Malformed(_))));
    assert!(matches!(frame_type(&[8]), Err(ProtocolError::Malformed(_))));
    assert_eq!(frame_type(&[]), Err(ProtocolError::Truncated));
    // Every truncation of a good hello.
    for cut in 0..good.len() {
        let e = Hello::decode(&good[..cut]).unwrap_err();
        assert_eq!(e, ProtocolError::Truncated, "cut at {cut}");
    }
    // Trailing bytes.
    let mut long = good.clone();
    long.push(0);
    assert!(matches!(
        Hello::decode(&long),
        Err(ProtocolError::Malformed(_))
    ));
    // Wrong magic, wrong version (checked before everything after it), unknown role.
    let mut bad = good.clone();
    bad[1] = b'X';
    assert!(matches!(
        Hello::decode(&bad),
        Err(ProtocolError::Malformed(_))
    ));
    let mut bad = good.clone();
    bad[5..7].copy_from_slice(&(VERSION + 1).to_le_bytes());
    assert_eq!(
        Hello::decode(&bad),
        Err(ProtocolError::Version { found: VERSION + 1 })
    );
    let mut bad = good.clone();
    bad[7] = 9;
    assert!(matches!(
        Hello::decode(&bad),
        Err(ProtocolError::Malformed(_))
    ));
    // Non-finite and negative sampling periods.
    for p in [f64::NAN, f64::INFINITY, -1e-3, 0.0] {
        let mut bad = good.clone();
        bad[8..16].copy_from_slice(&p.to_le_bytes());
        assert!(
            matches!(Hello::decode(&bad), Err(ProtocolError::Malformed(_))),
            "{p}"
        );
    }
    // Too many sensors.
    let mut bad = good.clone();
    bad[16] = (MAX_SENSORS + 1) as u8;
    assert!(Hello::decode(&bad).is_err());
    // A name that is not UTF-8 (the first sensor name's first byte).
    let at = 16 + 3 + 3 + 1;
    let mut bad = good.clone();
    bad[at] = 0xff;
    assert!(matches!(
        Hello::decode(&bad),
        Err(ProtocolError::Malformed(_))
    ));
    // A measurement frame where a hello is due.
    let n = encode_measurement(
        &mut buf,
        MeasurementHead {
            seq: 0,
            time_s: 0.0,
        },
        &[1.0],
        &[true],
        &[0.0],
    )
    .unwrap();
    let m = buf[4..n].to_vec();
    assert_eq!(
        Hello::decode(&m),
        Err(ProtocolError::Unexpected(FrameType::Measurement))
    );
    // Measurements: counts differ from the hello's, a valid flag of 2, a NaN time, a NaN coil
    // current; every truncation.
    let (mut v, mut ok, mut c) = ([0.0; 2], [true; 2], [0.0; 1]);
    assert!(matches!(
        decode_measurement(&m, &mut v, &mut ok, &mut c),
        Err(ProtocolError::Malformed(_))
    ));
    let (mut v, mut ok) = ([0.0; 1], [true; 1]);
    let mut bad = m.clone();
    bad[1 + 8 + 8 + 2 + 8] = 2;
    assert!(matches!(
        decode_measurement(&bad, &mut v, &mut ok, &mut c),
        Err(ProtocolError::Malformed(_))
    ));
    let mut bad = m.clone();
    bad[9..17].copy_from_slice(&f64::NAN.to_le_bytes());
    assert!(matches!(
        decode_measurement(&bad, &mut v, &mut ok, &mut c),
        Err(ProtocolError::Malformed(_))
    ));
    let mut bad = m.clone();
    let k = bad.len() - 8;
    bad[k..].copy_from_slice(&f64::NAN.to_le_bytes());
    assert!(matches!(
        decode_measurement(&bad, &mut v, &mut ok, &mut c),
        Err(ProtocolError::Malformed(_))
    ));
    for cut in 0..m.len() {
        assert_eq!(
            decode_measurement(&m[..cut], &mut v, &mut ok, &mut c),
            Err(ProtocolError::Truncated),
            "cut {cut}"
        );
    }
    assert!(decode_measurement(&m, &mut v, &mut ok, &mut c).is_ok());
    // A set-point that is not finite; an unknown status.
    let n = encode_setpoint(&mut buf, 1, Status::Ok, &[f64::NAN], &[]).unwrap();
    let mut sp = [0.0];
    assert!(matches!(
        decode_setpoint(&buf[4..n], &mut sp, &mut []),
        Err(ProtocolError::Malformed(_))
    ));
    let n = encode_setpoint(&mut buf, 1, Status::Ok, &[0.5], &[]).unwrap();
    buf[4 + 9] = 17;
    assert!(matches!(
        decode_setpoint(&buf[4..n], &mut sp, &mut []),
        Err(ProtocolError::Malformed(_))
    ));
    // Encoding past the frame limit is refused, not written out of bounds.
    let mut small = [0u8; 16];
    assert!(matches!(
        hello().encode(&mut small),
        Err(ProtocolError::Oversized(_))
    ));
    let long_name = Hello {
        dampers: vec!["x".repeat(300)],
        ..hello()
    };
    assert!(long_name.encode(&mut buf).is_err());
}

/// An in-memory stream that hands out its bytes in the given chunk sizes.
struct Chunks {
    bytes: Vec<u8>,
    at: usize,
    sizes: Vec<usize>,
    k: usize,
}

impl Read for Chunks {
    fn read(&mut self, out: &mut [u8]) -> std::io::Result<usize> {
        let size = self.sizes[self.k % self.sizes.len()].max(1);
        self.k += 1;
        let n = size.min(out.len()).min(self.bytes.len() - self.at);
        out[..n].copy_from_slice(&self.bytes[self.at..self.at + n]);
        self.at += n;
        Ok(n)
    }
}

impl TimedRead for Chunks {
    fn set_timeout(&mut self, _: Option<Duration>) -> std::io::Result<()> {
        Ok(())
    }
}

#[test]
fn a_stream_split_anywhere_gives_the_same_frames() {
    let mut stream = Vec::new();
    let mut buf = [0u8; 2048];
    for seq in 0..50u64 {
        let v = [seq as f64, -(seq as f64)];
        let n = encode_measurement(
            &mut buf,
            MeasurementHead {
                seq,
                time_s: seq as f64 * 1e-3,
            },
            &v,
            &[true, true],
            &[0.1],
        )
        .unwrap();
        stream.extend_from_slice(&buf[..n]);
    }
    for sizes in [vec![1], vec![3, 7], vec![4096], vec![5, 1, 64]] {
        let mut src = Chunks {
            bytes: stream.clone(),
            at: 0,
            sizes,
            k: 0,
        };
        let mut r = FrameReader::new(Duration::from_secs(1));
        for seq in 0..50u64 {
            assert_eq!(r.read(&mut src, None).unwrap(), ReadOutcome::Frame);
            let (mut v, mut ok, mut c) = ([0.0; 2], [false; 2], [0.0]);
            let h = decode_measurement(r.frame(), &mut v, &mut ok, &mut c).unwrap();
            assert_eq!((h.seq, v), (seq, [seq as f64, -(seq as f64)]));
        }
        assert_eq!(r.read(&mut src, None).unwrap(), ReadOutcome::Closed);
    }
    // A stream that ends inside a frame is truncated; a huge prefix is refused before its
    // body is read.
    let mut src = Chunks {
        bytes: stream[..30].to_vec(),
        at: 0,
        sizes: vec![8],
        k: 0,
    };
    let mut r = FrameReader::new(Duration::from_secs(1));
    assert!(matches!(
        r.read(&mut src, None),
        Err(ReadError::Truncated(_))
    ));
    let mut src = Chunks {
        bytes: u32::MAX.to_le_bytes().to_vec(),
        at: 0,
        sizes: vec![4],
        k: 0,
    };
    let mut r = FrameReader::new(Duration::from_secs(1));
    assert!(matches!(
        r.read(&mut src, None),
        Err(ReadError::Protocol(ProtocolError::Oversized(_)))
    ));
}

#[test]
fn constant_time_comparison_is_equality() {
    assert!(constant_time_eq(b"secret", b"secret"));
    assert!(constant_time_eq(b"", b""));
    for other in [&b"secreT"[..], b"secret!", b"secre", b"", b"Secret"] {
        assert!(!constant_time_eq(b"secret", other), "{other:?}");
    }
}

#[test]
fn the_log_records_every_signal_columns_unit_before_the_first_frame() {
    let accept = Accept {
        version: VERSION,
        strategy: "clipped-optimal".into(),
        sampling_period_s: 1e-3,
        sensors: vec![
            SensorDecl {
                name: "torque-meter-I".into(),
                unit: "N m".into(),
            },
            SensorDecl {
                name: "speed-1".into(),
                unit: "rad/s".into(),
            },
        ],
        dampers: vec!["MR-damper-1".into()],
        diagnostics: vec![
            "MR-damper-1: estimated slip, rad/s".into(),
            "estimated_frequency_hz".into(),
            "locked".into(),
        ],
        initial_setpoints_a: vec![0.0],
    };
    let path = std::env::temp_dir().join(format!("tordyn-units-{}.csv", std::process::id()));
    let log = super::log::FrameLog::create(&path, &accept).unwrap();
    drop(log);
    // No exchange yet: the units are there all the same.
    let bytes = std::fs::read(&path).unwrap();
    let _ = std::fs::remove_file(&path);
    let back = super::log::read_log(&bytes).unwrap();
    assert!(back.exchanges.is_empty());
    for (column, unit) in [
        ("measured.torque-meter-I", Some("N m")),
        ("measured.speed-1", Some("rad/s")),
        ("coil_a.MR-damper-1", Some("A")),
        ("setpoint_a.MR-damper-1", Some("A")),
        // The header's column name: the comma of the diagnostic's name replaced.
        (
            "diagnostic.MR-damper-1: estimated slip; rad/s",
            Some("rad/s"),
        ),
        ("diagnostic.estimated_frequency_hz", Some("Hz")),
        ("diagnostic.locked", None),
        ("service_us", Some("us")),
        ("time_s", Some("s")),
        ("valid.speed-1", None),
    ] {
        assert_eq!(back.unit(column), unit, "{column}");
    }
    // Every column with a unit is a column of the header: 9 of its 17.
    let text = std::str::from_utf8(&bytes).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    assert_eq!(header.len(), 17);
    assert_eq!(back.units.len(), 9);
    assert!(back.units.keys().all(|c| header.contains(&c.as_str())));
}

/// A sink that takes `room` bytes, then fails as a full disk does (writing what fits first),
/// until `room` is raised again.
struct FullDisk {
    bytes: std::sync::Arc<std::sync::Mutex<(Vec<u8>, usize)>>,
}

impl super::log::LogSink for FullDisk {
    fn write_all(&mut self, data: &[u8]) -> std::io::Result<()> {
        let mut g = self.bytes.lock().unwrap();
        let (buf, room) = &mut *g;
        let fits = room.saturating_sub(buf.len()).min(data.len());
        buf.extend_from_slice(&data[..fits]);
        if fits < data.len() {
            return Err(std::io::Error::new(
                std::io::ErrorKind::StorageFull,
                "No space left on device",
            ));
        }
        Ok(())
    }
    fn truncate(&mut self, len: u64) -> std::io::Result<()> {
        self.bytes.lock().unwrap().0.truncate(len as usize);
        Ok(())
    }
}

/// A log on a disk that fills up and then has room again: no torn or glued row, every row
/// read back, the loss counted and said in the log once writing resumes.
#[test]
fn a_full_disk_loses_whole_rows_only_and_says_how_many() {
    use super::log::{read_log, ExchangeRow, FrameLog};
    let accept = Accept {
        version: VERSION,
        strategy: "on-off".into(),
        sampling_period_s: 1e-3,
        sensors: hello().sensors,
        dampers: hello().dampers,
        diagnostics: vec!["slip, rad/s".into()],
        initial_setpoints_a: Vec::new(),
    };
    let bytes = std::sync::Arc::new(std::sync::Mutex::new((Vec::new(), 4000usize)));
    let log = FrameLog::with_sink(
        Box::new(FullDisk {
            bytes: bytes.clone(),
        }),
        &accept,
    )
    .unwrap();
    let row = |seq: u64| ExchangeRow {
        connection: 1,
        seq,
        time_s: seq as f64 * 1e-3,
        status: Status::Ok,
        service_ns: 1500,
        values: &[1.25, -3.5],
        valid: &[true, true],
        coil_a: &[0.5, 0.5],
        setpoints_a: &[1.0, 0.0],
        diagnostics: &[0.125],
    };
    for seq in 0..200 {
        if seq == 120 {
            bytes.lock().unwrap().1 = usize::MAX; // room again
        }
        log.exchange(&row(seq));
    }
    let health = log.health();
    let written = bytes.lock().unwrap().0.clone();
    let contents = read_log(&written).expect("every row whole");
    assert_eq!((contents.torn_tail_bytes, contents.skipped_rows), (0, 0));
    let seqs: Vec<u64> = contents.exchanges.iter().map(|x| x.seq).collect();
    let lost = 200 - seqs.len() as u64;
    assert!(lost > 50, "the disk filled: {lost} lost");
    assert_eq!(health.lost_rows, lost);
    // The rows kept are a prefix and the rows after the disk had room: none glued.
    assert!(seqs.windows(2).all(|w| w[1] > w[0]));
    assert_eq!(*seqs.last().unwrap(), 199);
    let said: Vec<&str> = contents
        .events
        .iter()
        .filter(|e| e.event == "log-lost")
        .map(|e| e.detail.as_str())
        .collect();
    assert_eq!(said.len(), 1, "{said:?}");
    assert!(said[0].starts_with(&format!("{lost} rows")), "{}", said[0]);
    assert!(health.last_error.unwrap().contains("No space"));
}

/// At its size cap the log is renamed to the next free FILE.N and a new file begun with its
/// own header: every file reads on its own, no row is lost, an existing FILE.1 is left alone.
#[test]
fn a_log_rotates_at_its_cap_without_touching_other_files() {
    use super::log::{read_log, ExchangeRow, FrameLog};
    let dir = std::env::temp_dir().join(format!("tordyn-log-rotate-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("rig.csv");
    std::fs::write(dir.join("rig.csv.1"), b"a user's file").unwrap();
    let accept = Accept {
        version: VERSION,
        strategy: "on-off".into(),
        sampling_period_s: 1e-3,
        sensors: hello().sensors,
        dampers: hello().dampers,
        diagnostics: vec![],
        initial_setpoints_a: Vec::new(),
    };
    let log = FrameLog::create_capped(&path, &accept, 20_000).unwrap();
    for seq in 0..1000 {
        log.exchange(&ExchangeRow {
            connection: 1,
            seq,
            time_s: seq as f64 * 1e-3,
            status: Status::Ok,
            service_ns: 1500,
            values: &[1.25, -3.5],
            valid: &[true, true],
            coil_a: &[0.5, 0.5],
            setpoints_a: &[1.0, 0.0],
            diagnostics: &[],
        });
    }
    let rotations = log.health().rotations;
    drop(log);
    assert!(rotations >= 3, "{rotations}");
    assert_eq!(
        std::fs::read(dir.join("rig.csv.1")).unwrap(),
        b"a user's file"
    );
    let mut seqs = Vec::new();
    let mut files = vec![path.clone()];
    files.extend((2..=rotations + 1).map(|k| dir.join(format!("rig.csv.{k}"))));
    for f in &files {
        let bytes = std::fs::read(f).unwrap();
        assert!(bytes.len() as u64 <= 20_000, "{}", f.display());
        let c = read_log(&bytes).unwrap();
        assert!(
            c.unit("measured.torque-meter-I").is_some(),
            "{}",
            f.display()
        );
        seqs.extend(c.exchanges.iter().map(|x| x.seq));
    }
    seqs.sort();
    assert_eq!(seqs, (0..1000).collect::<Vec<u64>>());
    let _ = std::fs::remove_dir_all(&dir);
}
