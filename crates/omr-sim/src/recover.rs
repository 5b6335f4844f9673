//! `omr-sim recover IN OUT`: a log cut short (a killed run, a full disk) rewritten into a
//! complete MCAP file, with its summary and index, so an indexed reader (Foxglove, the
//! `mcap` Python package's `make_reader(...).iter_messages()`) opens it.
//!
//! A linear reader ([`mcap::read::ChunkFlattener`], end magic not required) reads the
//! file from the start and stops at the first record that does not read; what it read
//! (schemas, channels, messages with their times and sequence numbers, metadata,
//! attachments) is written again with [`mcap::Writer`], which adds the message indexes,
//! the summary and the footer. A run's log is flushed in whole chunks (at least every
//! simulated second, [`crate::LogOptions::flush_every`]), so the recovered file holds every
//! message of every complete chunk: every sample up to the last flush before the cut. Of a
//! chunk cut in the middle it keeps what its compressed data decodes to before the cut
//! (often nothing: zstd may need the whole block), so the messages written are always a
//! prefix, in order, of the uncut log's (tested against the uncut log's index). A chunk's
//! CRC cannot be checked when it is cut: recover is for a file cut short, not one whose
//! bytes were altered.

use std::io::{Seek, Write};

use mcap::records::Record;
use mcap::{Attachment, Compression, WriteOptions};

/// What [`recover`] kept.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
#[non_exhaustive]
pub struct Recovered {
    /// Messages written.
    pub messages: u64,
    /// Channels written.
    pub channels: usize,
    /// Metadata records written.
    pub metadata: usize,
    /// Attachments written.
    pub attachments: usize,
    /// Log time of the last message, ns (`None`: no message).
    pub last_log_time: Option<u64>,
    /// The input ended in a record that did not read (it was cut); `false` for a file that
    /// was complete (its data section read to its end).
    pub truncated: bool,
}

/// Why [`recover`] could not.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecoverError {
    /// `IN` does not start like an MCAP file.
    #[error("`IN` is not an MCAP file: {0}")]
    NotMcap(String),
    /// The output could not be written.
    #[error("cannot write `OUT`: {0}")]
    Write(String),
}

/// Reads the readable prefix of the MCAP bytes `input` and writes it, indexed, to `out`.
pub fn recover<W: Write + Seek>(input: &[u8], out: W) -> Result<Recovered, RecoverError> {
    if input.len() < mcap::MAGIC.len() || &input[..mcap::MAGIC.len()] != mcap::MAGIC {
        return Err(RecoverError::NotMcap("it does not start with the MCAP magic".into()));
    }
    let reader = mcap::read::ChunkFlattener::new_with_options(input, mcap::read::Options::IgnoreEndMagic.into())
        .map_err(|e| RecoverError::NotMcap(e.to_string()))?;
    let w = |e: mcap::McapError| RecoverError::Write(e.to_string());
    let mut records = reader.peekable();
    // The header comes first; keep its profile and library.
    let (profile, library) = match records.peek() {
        Some(Ok(Record::Header(h))) => (h.profile.clone(), h.library.clone()),
        _ => (String::new(), String::new()),
    };
    let library = if library.is_empty() {
        concat!("omr-sim recover ", env!("CARGO_PKG_VERSION")).to_string()
    } else {
        format!("{library}; omr-sim recover {}", env!("CARGO_PKG_VERSION"))
    };
    let mut writer = WriteOptions::new()
        .profile(profile)
        .library(library)
        .compression(Some(Compression::Zstd))
        .compression_threads(0)
        .create(out)
        .map_err(w)?;
    let mut done = Recovered::default();
    let mut channels = std::collections::BTreeSet::new();
    let mut ended = false;
    for rec in records {
        let Ok(rec) = rec else { break };
        match rec {
            Record::Schema { header, data } => {
                writer.add_schema_with_id(header.id, &header.name, &header.encoding, &data).map_err(w)?;
            }
            Record::Channel(c) => {
                writer.add_channel_with_id(c.id, c.schema_id, &c.topic, &c.message_encoding, &c.metadata).map_err(w)?;
                channels.insert(c.id);
                done.channels = channels.len();
            }
            Record::Message { header, data } => {
                writer.write_to_known_channel(&header, &data).map_err(w)?;
                done.messages += 1;
                done.last_log_time = Some(done.last_log_time.map_or(header.log_time, |t| t.max(header.log_time)));
            }
            Record::Metadata(m) => {
                writer.write_metadata(&m).map_err(w)?;
                done.metadata += 1;
            }
            Record::Attachment { header, data, .. } => {
                let a = Attachment {
                    log_time: header.log_time,
                    create_time: header.create_time,
                    name: header.name,
                    media_type: header.media_type,
                    data,
                };
                writer.attach(&a).map_err(w)?;
                done.attachments += 1;
            }
            // The end of the data section: what follows is the old summary.
            Record::DataEnd(_) | Record::Footer(_) => {
                ended = true;
                break;
            }
            // The header (read above), indexes and summary records are written anew.
            _ => {}
        }
    }
    done.truncated = !ended;
    writer.finish().map_err(w)?;
    Ok(done)
}
