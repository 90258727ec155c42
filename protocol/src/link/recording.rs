//! Recordings: what crossed (or would cross) the link, in an MCAP file
//! (<https://mcap.dev/spec>), for offline replay and for any MCAP tool.
//!
//! - One channel per key, named by the key relative to `tauflow/<vehicle>/`
//!   ([`relative_key`]): `gcs/rx/telemetry`, `gcs/rx/camera/down`, `bench/truth/frame`.
//! - Every channel has a schema ([`Format`]): `json` messages with their JSON Schema
//!   (`jsonschema`), the binary frames of [`super::camera_frame`] as
//!   `tauflow.camera_frame`, and Foxglove's messages as `protobuf`.
//! - `log_time`: the simulation time the sample was delivered, ns; `publish_time`: the
//!   message's own stamp (`t_us`, a frame's capture time), ns; `sequence`: per channel, from 0.
//! - Chunked, zstd-compressed, with the summary and message indexes, so a reader can go
//!   through the samples in log-time order ([`RecordingReader`]).
//!
//! `protocol/README.md` (section 8) has the layout and a Python reader.

use std::collections::HashMap;
use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::Path;

use mcap::records::MessageHeader;
use mcap::sans_io::indexed_reader::{IndexedReadEvent, IndexedReader, IndexedReaderOptions};
use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};
use thiserror::Error;

use super::keys::ROOT;
use crate::time::SimTime;

/// `: <cause>` for each error under `error` (an I/O error under an MCAP one), so that the
/// message says why, e.g. "No space left on device".
fn caused_by(error: &dyn std::error::Error) -> String {
    let mut text = String::new();
    let mut source = error.source();
    while let Some(cause) = source {
        text.push_str(&format!(": {cause}"));
        source = cause.source();
    }
    text
}

/// A recording that cannot be written or read.
#[derive(Debug, Error)]
pub enum RecordingError {
    /// The file cannot be created, opened, read or written.
    #[error("{action} {path}: {source}")]
    File {
        /// What was being done: `creating`, `opening`, `reading`, `writing`.
        action: &'static str,
        /// The file.
        path: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The file's footer or summary cannot be read: not an MCAP file, or a truncated one.
    #[error("not a finished MCAP recording (truncated, or not MCAP at all): {0}")]
    Summary(#[source] mcap::McapError),
    /// The MCAP layer failed (a corrupt chunk, a failed write: with the OS's reason).
    #[error("MCAP: {}{}", .0, caused_by(.0))]
    Mcap(#[from] mcap::McapError),
    /// Seeking or reading the recording failed.
    #[error("reading the recording: {0}")]
    Io(#[from] std::io::Error),
    /// The file ends without its summary section (it was not finished).
    #[error("the recording has no summary section: it was not finished (truncated?)")]
    NoSummary,
    /// The `mcap` crate's reader panicked on a malformed record (an upstream bug, found by
    /// the `recording` fuzz target); caught and reported as this error.
    #[error("a malformed MCAP record made the mcap reader fail: {0}")]
    ReaderPanicked(String),
    /// A key that is not `tauflow/<vehicle>/<rest>`.
    #[error("`{0}` is not a tauflow key (tauflow/<vehicle>/<topic>)")]
    NotAKey(String),
    /// A channel added again with another format.
    #[error("channel `{key}` is already recorded as {existing}, not {requested}")]
    ChannelFormat {
        /// The channel's key.
        key: String,
        /// Its schema.
        existing: String,
        /// The one asked for.
        requested: String,
    },
    /// A message on a channel the summary does not list.
    #[error("a message refers to channel {0}, which the recording does not declare")]
    UnknownChannel(u16),
    /// A time too large for nanoseconds in 64 bits.
    #[error("simulation time {0} is too large to record in nanoseconds")]
    TimeOverflow(SimTime),
}

/// How a channel's messages are encoded (its MCAP `message_encoding`) and their schema.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Format {
    message_encoding: &'static str,
    schema_name: String,
    schema_encoding: &'static str,
    schema_data: Vec<u8>,
}

/// The schema of [`Format::camera_frame`]: the layout of protocol/README.md, section 4.
const CAMERA_FRAME_SCHEMA: &str = "tauflow camera frame, little-endian: magic 'TFCF' (4), \
version u8 = 1, camera u8 (0 front, 1 down), reserved u16, seq u32, capture_us u64, \
width u16, height u16, fx fy cx cy f32 (px), then width*height mono8 pixels, row-major. \
Python: struct.unpack_from('<4sBBHIQHHffff', data), pixels data[40:].";

impl Format {
    /// One JSON object per message (`json`), with `T`'s JSON Schema (`jsonschema`).
    pub fn json<T: schemars::JsonSchema>() -> Self {
        let schema = schemars::schema_for!(T);
        Self {
            message_encoding: "json",
            schema_name: T::schema_name().into_owned(),
            schema_encoding: "jsonschema",
            // A Schema is a JSON value: it always serialises.
            schema_data: serde_json::to_vec(&schema).unwrap_or_default(),
        }
    }

    /// A camera frame as on the link: the 40-byte `TFCF` header and the pixels
    /// (`tauflow.camera_frame`; the schema is the layout in words).
    pub fn camera_frame() -> Self {
        Self {
            message_encoding: "tauflow.camera_frame",
            schema_name: "tauflow.CameraFrame".into(),
            schema_encoding: "tauflow.camera_frame",
            schema_data: CAMERA_FRAME_SCHEMA.as_bytes().to_vec(),
        }
    }

    /// A Foxglove message (`protobuf`, its `FileDescriptorSet`).
    pub fn protobuf<T: foxglove::Encode>() -> Self {
        let schema = T::get_schema();
        Self {
            message_encoding: "protobuf",
            schema_name: schema.as_ref().map(|s| s.name.clone()).unwrap_or_default(),
            schema_encoding: "protobuf",
            schema_data: schema.map(|s| s.data.into_owned()).unwrap_or_default(),
        }
    }

    /// The MCAP `message_encoding` string.
    pub fn message_encoding(&self) -> &'static str {
        self.message_encoding
    }

    /// The schema's name, e.g. `Guidance` or `foxglove.RawImage`.
    pub fn schema_name(&self) -> &str {
        &self.schema_name
    }
}

/// The channel name of `key`: the key without its `tauflow/<vehicle>/` prefix, e.g.
/// `tauflow/uav1/gcs/rx/telemetry` → `gcs/rx/telemetry`.
pub fn relative_key(key: &str) -> Result<&str, RecordingError> {
    let mut parts = key.splitn(3, '/');
    match (parts.next(), parts.next(), parts.next()) {
        (Some(root), Some(vehicle), Some(rest))
            if root == ROOT && !vehicle.is_empty() && !rest.is_empty() =>
        {
            Ok(rest)
        }
        _ => Err(RecordingError::NotAKey(key.to_owned())),
    }
}

fn nanos(t: SimTime) -> Result<u64, RecordingError> {
    t.as_micros()
        .checked_mul(1000)
        .ok_or(RecordingError::TimeOverflow(t))
}

/// A channel of a [`RecordingWriter`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ChannelId(u16);

/// Writes a recording: add a channel per key, write samples, finish.
pub struct RecordingWriter<W: Write + Seek> {
    inner: mcap::Writer<W>,
    channels: HashMap<String, (ChannelId, Format)>,
    sequences: HashMap<ChannelId, u32>,
}

impl<W: Write + Seek> std::fmt::Debug for RecordingWriter<W> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordingWriter")
            .field("channels", &self.channels)
            .finish_non_exhaustive()
    }
}

impl RecordingWriter<BufWriter<File>> {
    /// Creates (or truncates) the file at `path`.
    pub fn create(path: &Path) -> Result<Self, RecordingError> {
        let file = File::create(path).map_err(|source| RecordingError::File {
            action: "creating",
            path: path.display().to_string(),
            source,
        })?;
        Self::new(BufWriter::new(file))
    }
}

impl<W: Write + Seek> RecordingWriter<W> {
    /// A recording written to `sink`.
    pub fn new(sink: W) -> Result<Self, RecordingError> {
        let options = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .library(concat!("tauflow-protocol/", env!("CARGO_PKG_VERSION")));
        Ok(Self {
            inner: options.create(sink)?,
            channels: HashMap::new(),
            sequences: HashMap::new(),
        })
    }

    /// The channel of `key` (relative, as [`relative_key`] gives it), added with its schema
    /// on first use; the same key in another format is an error.
    pub fn channel(&mut self, key: &str, format: &Format) -> Result<ChannelId, RecordingError> {
        if let Some((id, existing)) = self.channels.get(key) {
            return if existing == format {
                Ok(*id)
            } else {
                Err(RecordingError::ChannelFormat {
                    key: key.to_owned(),
                    existing: existing.schema_name.clone(),
                    requested: format.schema_name.clone(),
                })
            };
        }
        let schema = self.inner.add_schema(
            &format.schema_name,
            format.schema_encoding,
            &format.schema_data,
        )?;
        let id = ChannelId(self.inner.add_channel(
            schema,
            key,
            format.message_encoding,
            &Default::default(),
        )?);
        self.channels.insert(key.to_owned(), (id, format.clone()));
        Ok(id)
    }

    /// Attaches a file (a configuration the run used) at `log_time`.
    pub fn attach(
        &mut self,
        name: &str,
        media_type: &str,
        log_time: SimTime,
        data: &[u8],
    ) -> Result<(), RecordingError> {
        self.inner.attach(&mcap::Attachment {
            log_time: nanos(log_time)?,
            create_time: nanos(log_time)?,
            name: name.to_owned(),
            media_type: media_type.to_owned(),
            data: std::borrow::Cow::Borrowed(data),
        })?;
        Ok(())
    }

    /// Writes a metadata record `name` of key-value pairs.
    pub fn metadata(
        &mut self,
        name: &str,
        pairs: std::collections::BTreeMap<String, String>,
    ) -> Result<(), RecordingError> {
        self.inner.write_metadata(&mcap::records::Metadata {
            name: name.to_owned(),
            metadata: pairs,
        })?;
        Ok(())
    }

    /// Writes `data` on `channel`, delivered at `log_time`, stamped `publish_time`.
    pub fn write(
        &mut self,
        channel: ChannelId,
        log_time: SimTime,
        publish_time: SimTime,
        data: &[u8],
    ) -> Result<(), RecordingError> {
        let sequence = self.sequences.entry(channel).or_insert(0);
        let header = MessageHeader {
            channel_id: channel.0,
            sequence: *sequence,
            log_time: nanos(log_time)?,
            publish_time: nanos(publish_time)?,
        };
        *sequence = sequence.wrapping_add(1);
        self.inner.write_to_known_channel(&header, data)?;
        Ok(())
    }

    /// Writes the last chunk, the summary and the footer; gives back the sink, flushed.
    pub fn finish(mut self) -> Result<W, RecordingError> {
        self.inner.finish()?;
        let mut sink = self.inner.into_inner();
        sink.flush()?;
        Ok(sink)
    }
}

/// One recorded sample.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Sample {
    /// The channel's key, relative to `tauflow/<vehicle>/`.
    pub key: String,
    /// When it was delivered, ns of simulation time.
    pub log_time_ns: u64,
    /// Its own stamp, ns of simulation time.
    pub publish_time_ns: u64,
    /// The payload, as on the link.
    pub data: Vec<u8>,
}

impl Sample {
    /// When it was delivered (to the µs below).
    pub fn log_time(&self) -> SimTime {
        SimTime::from_micros(self.log_time_ns / 1000)
    }
}

/// The magic at both ends and the footer record: the shortest MCAP file, bytes.
const MIN_MCAP_LEN: u64 = 8 + (1 + 8 + 8 + 8 + 4) + 8;

/// The summary section of the MCAP file in `source`, if it has one.
fn read_summary<R: Read + Seek>(source: &mut R) -> Result<Option<mcap::Summary>, mcap::McapError> {
    let len = source.seek(SeekFrom::End(0))?;
    if len < MIN_MCAP_LEN {
        return Err(mcap::McapError::UnexpectedEof);
    }
    let options = SummaryReaderOptions::default().with_file_size(len);
    let mut reader = SummaryReader::new_with_options(options);
    while let Some(event) = reader.next_event() {
        match event? {
            SummaryReadEvent::ReadRequest(need) => {
                let read = source.read(reader.insert(need))?;
                reader.notify_read(read);
            }
            SummaryReadEvent::SeekRequest(to) => reader.notify_seeked(source.seek(to)?),
        }
    }
    Ok(reader.finish())
}

/// Runs `read` (a call into the `mcap` crate on bytes from outside) and turns a panic of the
/// crate's into an error: mcap 0.26 slices past the end of a malformed attachment record.
fn guarded<T>(read: impl FnOnce() -> T) -> Result<T, RecordingError> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(read)).map_err(|panic| {
        let message = panic
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| panic.downcast_ref::<&str>().map(|s| (*s).to_owned()))
            .unwrap_or_default();
        RecordingError::ReaderPanicked(message)
    })
}

/// The largest chunk the reader takes, compressed or not: far above what the writer makes
/// (768 KiB chunks), and a bound on what a hostile file's sizes can make it allocate (found
/// by the `recording` fuzz target).
const MAX_CHUNK_BYTES: usize = 256 << 20;

/// Reads a recording's samples in log-time order (file order among equal log times), one
/// chunk in memory at a time.
pub struct RecordingReader<R: Read + Seek> {
    source: R,
    channels: HashMap<u16, String>,
    reader: IndexedReader,
    buffer: Vec<u8>,
    failed: bool,
}

impl<R: Read + Seek> std::fmt::Debug for RecordingReader<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordingReader")
            .field("channels", &self.channels)
            .finish_non_exhaustive()
    }
}

impl RecordingReader<BufReader<File>> {
    /// Opens the recording at `path`.
    pub fn open(path: &Path) -> Result<Self, RecordingError> {
        let file = File::open(path).map_err(|source| RecordingError::File {
            action: "opening",
            path: path.display().to_string(),
            source,
        })?;
        Self::new(BufReader::new(file))
    }
}

impl<R: Read + Seek> RecordingReader<R> {
    /// Reads the summary of the recording in `source`.
    pub fn new(mut source: R) -> Result<Self, RecordingError> {
        let summary = guarded(|| read_summary(&mut source))?
            .map_err(RecordingError::Summary)?
            .ok_or(RecordingError::NoSummary)?;
        let channels = summary
            .channels
            .iter()
            .map(|(id, channel)| (*id, channel.topic.clone()))
            .collect();
        Ok(Self {
            reader: IndexedReader::new_with_options(
                &summary,
                IndexedReaderOptions::new().with_record_length_limit(MAX_CHUNK_BYTES),
            )?,
            source,
            channels,
            buffer: Vec::new(),
            failed: false,
        })
    }

    /// The recording's channels: their keys, sorted.
    pub fn keys(&self) -> Vec<&str> {
        let mut keys: Vec<&str> = self.channels.values().map(String::as_str).collect();
        keys.sort_unstable();
        keys
    }

    fn next_sample(&mut self) -> Result<Option<Sample>, RecordingError> {
        loop {
            match self.reader.next_event().transpose()? {
                None => return Ok(None),
                Some(IndexedReadEvent::ReadChunkRequest { offset, length }) => {
                    self.source.seek(SeekFrom::Start(offset))?;
                    self.buffer.resize(length, 0);
                    self.source.read_exact(&mut self.buffer)?;
                    self.reader.insert_chunk_record_data(offset, &self.buffer)?;
                }
                Some(IndexedReadEvent::Message { header, data }) => {
                    let key = self
                        .channels
                        .get(&header.channel_id)
                        .ok_or(RecordingError::UnknownChannel(header.channel_id))?;
                    return Ok(Some(Sample {
                        key: key.clone(),
                        log_time_ns: header.log_time,
                        publish_time_ns: header.publish_time,
                        data: data.to_vec(),
                    }));
                }
            }
        }
    }
}

impl<R: Read + Seek> Iterator for RecordingReader<R> {
    type Item = Result<Sample, RecordingError>;

    /// The next sample; after an error, nothing more.
    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        let next = guarded(|| self.next_sample()).and_then(|r| r).transpose();
        self.failed = matches!(next, Some(Err(_)));
        next
    }
}

#[cfg(test)]
mod tests {
    use std::io::Cursor;

    use super::*;

    fn us(t: u64) -> SimTime {
        SimTime::from_micros(t)
    }

    /// (key, log time in ns, data) of a sample written.
    type Written = (String, u64, Vec<u8>);

    /// A recording of telemetry at 50 Hz and big frames at 30 Hz over `seconds`, written
    /// out of log-time order (all the telemetry first) so that the reader must sort.
    fn recording(seconds: u64) -> (Vec<u8>, Vec<Written>) {
        let mut writer = RecordingWriter::new(Cursor::new(Vec::new())).unwrap();
        let json = Format::json::<crate::link::vehicle_to_gcs::Telemetry>();
        let telemetry = writer.channel("gcs/rx/telemetry", &json).unwrap();
        let frames = writer
            .channel("gcs/rx/camera/down", &Format::camera_frame())
            .unwrap();
        assert_eq!(
            writer.channel("gcs/rx/telemetry", &json).unwrap(),
            telemetry
        );
        let mut expected = Vec::new();
        for k in 0..seconds * 50 {
            let t = k * 20_000;
            let data = format!("{{\"t_us\":{t}}}").into_bytes();
            writer.write(telemetry, us(t + 100), us(t), &data).unwrap();
            expected.push(("gcs/rx/telemetry".to_owned(), (t + 100) * 1000, data));
        }
        for k in 0..seconds * 30 {
            let t = k * 33_333;
            // 100 kB of varied bytes: many chunks.
            let data: Vec<u8> = (0..100_000u64).map(|i| ((i * 7 + k) % 251) as u8).collect();
            writer.write(frames, us(t + 100), us(t), &data).unwrap();
            expected.push(("gcs/rx/camera/down".to_owned(), (t + 100) * 1000, data));
        }
        // Stable: telemetry before frames at equal times, as written.
        expected.sort_by_key(|e| e.1);
        (writer.finish().unwrap().into_inner(), expected)
    }

    #[test]
    fn samples_come_back_in_log_time_order() {
        let (bytes, expected) = recording(2);
        let reader = RecordingReader::new(Cursor::new(bytes.clone())).unwrap();
        assert_eq!(reader.keys(), ["gcs/rx/camera/down", "gcs/rx/telemetry"]);
        let samples: Vec<Sample> = reader.map(Result::unwrap).collect();
        assert_eq!(samples.len(), expected.len());
        for (sample, (key, log_ns, data)) in samples.iter().zip(&expected) {
            assert_eq!((&sample.key, sample.log_time_ns), (key, *log_ns));
            assert_eq!(&sample.data, data);
            assert_eq!(sample.publish_time_ns, log_ns - 100_000);
        }
        assert_eq!(samples[2].log_time(), us(20_100));
        // Compressed: the frames' bytes repeat with period 251.
        let raw: usize = expected.iter().map(|e| e.2.len()).sum();
        assert!(bytes.len() < raw / 10, "{} of {raw} bytes", bytes.len());
        // The MCAP channels: the key and the encoding.
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let mut channels: Vec<(String, String, String, String)> = summary
            .channels
            .values()
            .map(|c| {
                let schema = c.schema.as_ref().unwrap();
                (
                    c.topic.clone(),
                    c.message_encoding.clone(),
                    schema.name.clone(),
                    schema.encoding.clone(),
                )
            })
            .collect();
        channels.sort();
        let strings = |a: &str, b: &str, c: &str, d: &str| (a.into(), b.into(), c.into(), d.into());
        assert_eq!(
            channels,
            [
                strings(
                    "gcs/rx/camera/down",
                    "tauflow.camera_frame",
                    "tauflow.CameraFrame",
                    "tauflow.camera_frame"
                ),
                strings("gcs/rx/telemetry", "json", "Telemetry", "jsonschema"),
            ]
        );
        // The JSON Schema parses and describes the telemetry's fields.
        let telemetry = summary
            .channels
            .values()
            .find(|c| c.message_encoding == "json")
            .unwrap();
        let schema: serde_json::Value =
            serde_json::from_slice(&telemetry.schema.as_ref().unwrap().data).unwrap();
        assert!(schema["properties"]["t_us"].is_object(), "{schema}");
    }

    #[test]
    fn a_file_round_trips() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.mcap");
        let mut writer = RecordingWriter::create(&path).unwrap();
        let truth = writer
            .channel(
                "bench/truth/frame",
                &Format::json::<crate::link::bench::FrameTruth>(),
            )
            .unwrap();
        writer.write(truth, us(5), us(4), b"{}").unwrap();
        writer.finish().unwrap();
        let samples: Vec<Sample> = RecordingReader::open(&path)
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        assert_eq!(
            samples,
            [Sample {
                key: "bench/truth/frame".into(),
                log_time_ns: 5000,
                publish_time_ns: 4000,
                data: b"{}".to_vec(),
            }]
        );
    }

    #[test]
    fn bad_input_is_an_error() {
        let (bytes, _) = recording(1);
        // Truncated: no summary, or not even an MCAP.
        let cut = RecordingReader::new(Cursor::new(bytes[..bytes.len() / 2].to_vec()));
        assert!(cut.is_err());
        let junk = RecordingReader::new(Cursor::new(b"not an mcap file at all".to_vec()));
        assert!(junk.is_err());
        let missing = RecordingReader::open(Path::new("/nonexistent/r.mcap")).unwrap_err();
        assert!(
            missing.to_string().contains("/nonexistent/r.mcap"),
            "{missing}"
        );
        // A corrupt chunk: flip bytes in the compressed data of the second one.
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let start = summary.chunk_indexes[1].compressed_data_offset().unwrap() as usize;
        let mut corrupt = bytes.clone();
        for b in &mut corrupt[start + 16..start + 80] {
            *b ^= 0x5A;
        }
        let results: Vec<_> = RecordingReader::new(Cursor::new(corrupt))
            .unwrap()
            .collect();
        assert!(results.iter().any(Result::is_err));
        assert!(results.last().unwrap().is_err(), "nothing after an error");
        // A key reused with another format.
        let mut writer = RecordingWriter::new(Cursor::new(Vec::new())).unwrap();
        let json = Format::json::<crate::link::vehicle_to_gcs::Telemetry>();
        writer.channel("gcs/rx/telemetry", &json).unwrap();
        let err = writer
            .channel("gcs/rx/telemetry", &Format::camera_frame())
            .unwrap_err();
        assert!(err.to_string().contains("gcs/rx/telemetry"), "{err}");
        let channel = writer.channel("x", &json).unwrap();
        assert!(matches!(
            writer.write(channel, us(u64::MAX), us(0), b"{}"),
            Err(RecordingError::TimeOverflow(_))
        ));
    }

    #[test]
    fn keys_lose_their_vehicle_prefix() {
        let keys = crate::link::Keys::new("uav1").unwrap();
        let key = keys.rx(crate::link::LinkTopic::Telemetry);
        assert_eq!(relative_key(&key).unwrap(), "gcs/rx/telemetry");
        let truth = keys.bench(crate::link::BenchTopic::FrameTruth);
        assert_eq!(relative_key(&truth).unwrap(), "bench/truth/frame");
        for bad in [
            "",
            "tauflow",
            "tauflow/uav1",
            "tauflow/uav1/",
            "other/uav1/gcs/rx/x",
        ] {
            assert!(relative_key(bad).is_err(), "{bad}");
        }
    }
}
