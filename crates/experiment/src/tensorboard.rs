//! TensorBoard event files beside `metrics.csv`, so that a run shows up where CleanRL's and
//! Stable-Baselines3's users look (`tensorboard --logdir runs`), with CleanRL's names.
//!
//! An event file is a sequence of records, each `u64` length, the masked CRC-32C of the
//! length, the bytes, and their masked CRC-32C (TensorFlow's `TFRecord`). Each record is one
//! protobuf `Event` (`tensorflow/core/util/event.proto`): wall time, step, and a `Summary` of
//! scalar values. The few fields used are written here by hand rather than through a protobuf
//! code generator.
//!
//! A resumed run opens a new file whose first event after the version is a `SessionLog` START
//! at the resumed step: TensorBoard then drops what the earlier file logged after that step,
//! as `torch.utils.tensorboard.SummaryWriter(purge_step=...)` does.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use crate::metrics::MetricsRow;

/// The scalars of a metrics row under CleanRL's names (`charts/SPS`, `charts/episodic_return`,
/// `losses/td_loss`, `losses/q_values`), and pigoal's evaluations and auxiliary losses beside
/// them. A training episode's return is 1 where it reached its goal and 0 otherwise, so the
/// mean episodic return of the last 100 episodes is their success rate.
pub fn row_scalars(row: &MetricsRow) -> Vec<(String, f64)> {
    let mut scalars = vec![
        ("charts/SPS".to_string(), row.sps),
        ("charts/episodic_return".to_string(), row.train_success_rate),
        ("charts/epsilon".to_string(), row.epsilon),
        ("losses/q_values".to_string(), row.q_mean),
    ];
    if let Some(rate) = row.eval_success_rate {
        scalars.push(("eval/success_rate".to_string(), rate));
    }
    if let Some(rate) = row.held_out_success_rate {
        scalars.push(("eval/held_out_success_rate".to_string(), rate));
    }
    for (name, value) in &row.losses {
        let tag = if *name == "td" { "losses/td_loss".to_string() } else { format!("losses/{name}") };
        if value.is_finite() {
            scalars.push((tag, *value));
        }
    }
    scalars
}

/// An open event file.
pub struct EventWriter {
    out: BufWriter<File>,
    path: PathBuf,
}

impl EventWriter {
    /// A new event file in `dir`; `start_step` > 0 (a resumed run) first purges what earlier
    /// files logged after that step.
    pub fn create(dir: &Path, start_step: usize) -> std::io::Result<Self> {
        let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default();
        let name = format!(
            "events.out.tfevents.{}.{}.{}.pigoal",
            wall_time() as u64,
            host.trim().replace(['/', ' '], "_"),
            std::process::id()
        );
        let path = dir.join(name);
        let mut writer = Self { out: BufWriter::new(File::create(&path)?), path };
        writer.record(&event(0, |e| string_field(e, 3, "brain.Event:2")))?;
        if start_step > 0 {
            // SessionLog { status: START (1) }, at the step the run resumes from.
            writer.record(&event(start_step, |e| message_field(e, 7, &[0x08, 0x01])))?;
        }
        writer.out.flush()?;
        Ok(writer)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// One event at `step` holding every scalar of `values`.
    pub fn scalars(&mut self, step: usize, values: &[(String, f64)]) -> std::io::Result<()> {
        let mut summary = Vec::new();
        for (tag, value) in values {
            let mut entry = Vec::new();
            string_field(&mut entry, 1, tag);
            entry.push(0x15); // simple_value = 2, fixed32
            entry.extend((*value as f32).to_le_bytes());
            message_field(&mut summary, 1, &entry);
        }
        self.record(&event(step, |e| message_field(e, 5, &summary)))?;
        self.out.flush()
    }

    fn record(&mut self, data: &[u8]) -> std::io::Result<()> {
        let length = (data.len() as u64).to_le_bytes();
        self.out.write_all(&length)?;
        self.out.write_all(&masked_crc(&length).to_le_bytes())?;
        self.out.write_all(data)?;
        self.out.write_all(&masked_crc(data).to_le_bytes())
    }
}

fn wall_time() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}

/// An `Event` with the wall time, `step`, and whatever `body` adds.
fn event(step: usize, body: impl FnOnce(&mut Vec<u8>)) -> Vec<u8> {
    let mut out = vec![0x09]; // wall_time = 1, fixed64
    out.extend(wall_time().to_le_bytes());
    out.push(0x10); // step = 2, varint
    varint(&mut out, step as u64);
    body(&mut out);
    out
}

fn varint(out: &mut Vec<u8>, mut value: u64) {
    while value >= 0x80 {
        out.push((value as u8) | 0x80);
        value >>= 7;
    }
    out.push(value as u8);
}

/// A length-delimited field (wire type 2).
fn message_field(out: &mut Vec<u8>, field: u8, bytes: &[u8]) {
    out.push(field << 3 | 2);
    varint(out, bytes.len() as u64);
    out.extend(bytes);
}

fn string_field(out: &mut Vec<u8>, field: u8, text: &str) {
    message_field(out, field, text.as_bytes());
}

/// TFRecord's masked CRC-32C.
fn masked_crc(bytes: &[u8]) -> u32 {
    let crc = crc32c::crc32c(bytes);
    crc.rotate_right(15).wrapping_add(0xa282_ead8)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The records of an event file, each checked against its two checksums.
    fn records(bytes: &[u8]) -> Vec<Vec<u8>> {
        let mut records = Vec::new();
        let mut rest = bytes;
        while !rest.is_empty() {
            let length = u64::from_le_bytes(rest[..8].try_into().unwrap()) as usize;
            assert_eq!(u32::from_le_bytes(rest[8..12].try_into().unwrap()), masked_crc(&rest[..8]));
            let data = &rest[12..12 + length];
            let crc = u32::from_le_bytes(rest[12 + length..16 + length].try_into().unwrap());
            assert_eq!(crc, masked_crc(data));
            records.push(data.to_vec());
            rest = &rest[16 + length..];
        }
        records
    }

    #[test]
    fn the_masked_crc_is_tfrecords() {
        // CRC-32C("123456789") = 0xE3069283 (the standard check value), then TFRecord's mask.
        assert_eq!(crc32c::crc32c(b"123456789"), 0xE306_9283);
        assert_eq!(masked_crc(b"123456789"), 0xE306_9283u32.rotate_right(15).wrapping_add(0xa282_ead8));
    }

    #[test]
    fn events_are_framed_records_of_version_purge_and_scalars() {
        let dir = tempfile::tempdir().unwrap();
        let mut writer = EventWriter::create(dir.path(), 300).unwrap();
        writer.scalars(400, &[("charts/SPS".into(), 12.5)]).unwrap();
        let name = writer.path().file_name().unwrap().to_string_lossy().into_owned();
        assert!(name.starts_with("events.out.tfevents."), "{name}");
        let records = records(&std::fs::read(writer.path()).unwrap());
        assert_eq!(records.len(), 3);
        // After wall_time (9 bytes): step 0, then file_version "brain.Event:2".
        assert_eq!(&records[0][9..13], &[0x10, 0x00, 0x1a, 13]);
        assert!(records[0].ends_with(b"brain.Event:2"));
        // step 300 = varint [0xAC, 0x02], then session_log { status: START }.
        assert_eq!(&records[1][9..], &[0x10, 0xAC, 0x02, 0x3a, 0x02, 0x08, 0x01]);
        // step 400, summary { value { tag "charts/SPS", simple_value 12.5 } }.
        let tag = b"charts/SPS";
        let mut value = vec![0x0a, tag.len() as u8];
        value.extend(tag);
        value.push(0x15);
        value.extend(12.5f32.to_le_bytes());
        let mut expected = vec![0x10, 0x90, 0x03, 0x2a, value.len() as u8 + 2, 0x0a, value.len() as u8];
        expected.extend(value);
        assert_eq!(&records[2][9..], &expected[..]);
    }

    #[test]
    fn a_row_gets_cleanrls_names() {
        let row = MetricsRow {
            env_steps: 1000,
            episodes: 40,
            train_success_rate: 0.25,
            eval_success_rate: Some(0.5),
            held_out_success_rate: None,
            epsilon: 0.1,
            losses: vec![("td", 0.01), ("goal_infomin", f64::NAN)],
            q_mean: 0.3,
            sps: 80.0,
        };
        let tags: Vec<String> = row_scalars(&row).into_iter().map(|(t, _)| t).collect();
        assert_eq!(
            tags,
            [
                "charts/SPS",
                "charts/episodic_return",
                "charts/epsilon",
                "losses/q_values",
                "eval/success_rate",
                "losses/td_loss"
            ]
        );
    }
}
