//! The MCAP recording reader (`protocol::link::recording`): any bytes are a recording or an
//! error, and reading one gives samples until its end or its first error. The samples read
//! (those whose times are whole microseconds, as the writer takes them) written to a new
//! recording read back the same.
//!
//! The reader catches the `mcap` crate's own panics on malformed records and returns an
//! error (`RecordingError::ReaderPanicked`); libFuzzer's panic hook would abort on them
//! before they are caught, so this target puts the default hook back: a panic that escapes
//! the reader still unwinds to libfuzzer-sys, which aborts on it, and is a crash.

#![no_main]

use std::io::Cursor;

use libfuzzer_sys::fuzz_target;
use protocol::SimTime;
use protocol::link::gcs_to_vehicle::Heartbeat;
use protocol::link::recording::{Format, RecordingReader, RecordingWriter, Sample};

/// Samples read at most: a bound on the time one input takes.
const MAX_SAMPLES: usize = 10_000;

fn write(samples: &[Sample]) -> Vec<u8> {
    let mut writer = RecordingWriter::new(Cursor::new(Vec::new())).unwrap();
    for sample in samples {
        let format = if sample.key.contains("camera") {
            Format::camera_frame()
        } else {
            Format::json::<Heartbeat>()
        };
        let channel = writer.channel(&sample.key, &format).unwrap();
        let us = |ns: u64| SimTime::from_micros(ns / 1000);
        writer
            .write(
                channel,
                us(sample.log_time_ns),
                us(sample.publish_time_ns),
                &sample.data,
            )
            .unwrap();
    }
    writer.finish().unwrap().into_inner()
}

fn seeds() -> Vec<Vec<u8>> {
    let sample = |key: &str, t_us: u64, data: &[u8]| Sample {
        key: key.into(),
        log_time_ns: t_us * 1000,
        publish_time_ns: t_us * 1000,
        data: data.to_vec(),
    };
    vec![
        write(&[]),
        write(&[
            sample("gcs/tx/heartbeat", 0, br#"{"t_us":0,"seq":0}"#),
            sample("gcs/rx/camera/down", 10, b"TFCF"),
            sample("gcs/tx/heartbeat", 5, br#"{"t_us":5,"seq":1}"#),
        ]),
    ]
}

fuzz_target!(
    init: {
        tauflow_fuzz::write_seeds(seeds);
        let _ = std::panic::take_hook();
    },
    |data: &[u8]| {
        let Ok(reader) = RecordingReader::new(Cursor::new(data)) else {
            return;
        };
        let _ = reader.keys();
        let samples: Vec<Sample> = reader
            .take(MAX_SAMPLES)
            .map_while(Result::ok)
            .filter(|s| s.log_time_ns % 1000 == 0 && s.publish_time_ns % 1000 == 0)
            .collect();
        let written = write(&samples);
        let again: Vec<Sample> = RecordingReader::new(Cursor::new(&written))
            .expect("a recording written reads")
            .collect::<Result<_, _>>()
            .expect("every sample written reads");
        assert_eq!(again, samples);
    }
);
