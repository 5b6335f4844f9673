//! A log cut short by a kill was readable only by a linear reader (the summary and the index are written at the end); `omr_sim::recover` rewrites its readable prefix as a complete, indexed file. Checked against the uncut log's own chunk index: the recovered file holds every message of every chunk that ends before the cut, and what it holds is exactly a prefix of the uncut log's messages.

use crate::common;

use std::io::Cursor;

use mcap::records::Record;
use omr_sim::recover::{RecoverError, recover};
use omr_sim::{LogOptions, McapLogger, RunOptions, Scenario, run_observed};

/// (channel topic, log time, sequence, data) of a message.
type Key = (String, u64, u32, Vec<u8>);

fn key(m: &mcap::Message<'_>) -> Key {
    (m.channel.topic.clone(), m.log_time, m.sequence, m.data.to_vec())
}

/// The messages of a file read through its summary and chunk index only (the way an
/// indexed reader does it), in file order.
fn indexed(buf: &[u8]) -> Vec<Key> {
    let summary = mcap::Summary::read(buf).expect("summary reads").expect("a summary");
    let mut chunks = summary.chunk_indexes.clone();
    chunks.sort_by_key(|c| c.chunk_start_offset);
    let mut out = Vec::new();
    for c in &chunks {
        for m in summary.stream_chunk(buf, c).expect("the chunk index points at a chunk") {
            out.push(key(&m.expect("message")));
        }
    }
    out
}

fn metadata(buf: &[u8]) -> Vec<String> {
    mcap::read::LinearReader::new(buf)
        .unwrap()
        .filter_map(|r| match r.unwrap() {
            Record::Metadata(m) => Some(m.name),
            _ => None,
        })
        .collect()
}

#[test]
fn a_cut_log_recovers_every_message_of_its_complete_chunks() {
    let dir = common::scratch("recover");
    let path = dir.join("run.mcap");
    let sc = Scenario::builtin("paper-fig4").unwrap();
    let mut log = McapLogger::create(&path, &LogOptions::default()).unwrap();
    run_observed(&sc, "pd", &RunOptions { duration: Some(5.5), ..RunOptions::default() }, &mut log).unwrap();
    drop(log);
    let whole = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&whole).unwrap().unwrap();
    let mut chunks = summary.chunk_indexes.clone();
    chunks.sort_by_key(|c| c.chunk_start_offset);
    assert!(chunks.len() >= 5, "{} chunks: one per simulated second", chunks.len());
    // The messages of each chunk of the uncut file, from its index.
    let per_chunk: Vec<Vec<Key>> =
        chunks.iter().map(|c| summary.stream_chunk(&whole, c).unwrap().map(|m| key(&m.unwrap())).collect()).collect();
    let all: Vec<Key> = per_chunk.concat();
    assert_eq!(indexed(&whole), all);
    let data_end = chunks.last().map(|c| c.chunk_start_offset + c.chunk_length).unwrap() as usize;
    // The data section ends with the Data End record, just before the summary.
    let summary_start = mcap::read::footer(&whole).unwrap().summary_start as usize;
    assert!(summary_start > data_end);

    // Cuts: inside the header records, right after a chunk starts, in the middle of a
    // chunk (mid-message: the bytes of its messages are inside), one byte short of a
    // chunk's end, exactly at a chunk's end, and in the summary (after the data end).
    let c2 = &chunks[2];
    let (s2, e2) = (c2.chunk_start_offset as usize, (c2.chunk_start_offset + c2.chunk_length) as usize);
    let cuts = [12, s2 + 1, (s2 + e2) / 2, e2 - 1, e2, data_end + 3, whole.len() - 1];
    for cut in cuts {
        let part = &whole[..cut];
        // The indexed reader cannot open the cut file (no summary, or a broken one)...
        assert!(!matches!(mcap::Summary::read(part), Ok(Some(_))), "cut at {cut}: a summary was found");
        let mut out = Cursor::new(Vec::new());
        let done = recover(part, &mut out).unwrap_or_else(|e| panic!("cut at {cut}: {e}"));
        let fixed = out.into_inner();
        // ...the recovered one opens with it and holds the messages of every chunk that
        // ends at or before the cut, in order, byte for byte.
        let expect: Vec<Key> = chunks
            .iter()
            .zip(&per_chunk)
            .filter(|(c, _)| (c.chunk_start_offset + c.chunk_length) as usize <= cut)
            .flat_map(|(_, m)| m.clone())
            .collect();
        // What a cut chunk yields on top (its compressed data decoded as far as it goes)
        // must be the uncut file's next messages, nothing else: the recovered messages are
        // a prefix of the uncut file's.
        let got = indexed(&fixed);
        assert!(got.len() >= expect.len(), "cut at {cut} of {}: {} < {}", whole.len(), got.len(), expect.len());
        assert_eq!(got[..], all[..got.len()], "cut at {cut}: not a prefix of the uncut log");
        let next_chunk_end = chunks
            .iter()
            .map(|c| (c.chunk_start_offset + c.chunk_length) as usize)
            .find(|&e| e > cut)
            .unwrap_or(usize::MAX);
        let upto_next: usize = chunks
            .iter()
            .zip(&per_chunk)
            .filter(|(c, _)| (c.chunk_start_offset + c.chunk_length) as usize <= next_chunk_end)
            .map(|(_, m)| m.len())
            .sum();
        assert!(got.len() <= upto_next, "cut at {cut}: more than the chunk being cut holds");
        assert_eq!(done.messages as usize, got.len());
        // The strict reader (both magics, summary) reads it too.
        assert_eq!(mcap::MessageStream::new(&fixed).unwrap().count(), got.len());
        assert_eq!(done.truncated, cut < summary_start, "cut at {cut}");
        // Every /controller/state sample from t = 0 to the last complete chunk, 10 ms apart.
        let states: Vec<u64> = got.iter().filter(|k| k.0 == "/controller/state").map(|k| k.1).collect();
        for (k, t) in states.iter().enumerate() {
            assert_eq!(*t, k as u64 * 10_000_000, "cut at {cut}: sample {k}");
        }
        if cut >= e2 {
            assert!(!states.is_empty(), "cut at {cut}");
            assert_eq!(metadata(&fixed), metadata(&whole), "the run's metadata is kept");
        }
    }
    // The uncut file recovers to itself, message for message.
    let mut out = Cursor::new(Vec::new());
    let done = recover(&whole, &mut out).unwrap();
    assert!(!done.truncated);
    assert_eq!(indexed(&out.into_inner()), all);
}

#[test]
fn what_is_not_mcap_is_refused() {
    for bad in [&b""[..], b"\x89MCA", b"hello world, not a log"] {
        let e = recover(bad, Cursor::new(Vec::new())).unwrap_err();
        assert!(matches!(e, RecoverError::NotMcap(_)), "{e}");
        assert!(e.to_string().contains("`IN`"), "{e}");
    }
}
