//! Adding an attachment to a finished `run.mcap`. The `mcap` crate (0.26)
//! has no append mode, so the file is rewritten: every record of its data
//! section copied in order (schemas and channels with their ids, each chunk's
//! messages, metadata, attachments), the new attachment after them, then a
//! fresh summary section; into a temporary file beside it, renamed over it.
//! For a finished run only (the launcher's `summary.json`), never during one.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::Record;
use mcap::{Attachment, WriteOptions, Writer};

use super::{ReadError, CHUNK_SIZE};

/// Rewrites the MCAP at `path` with the attachment `name` added (replacing
/// one of that name), logged at the last message's time.
pub fn add_attachment(
    path: &Path,
    name: &str,
    media_type: &str,
    data: &[u8],
) -> Result<(), ReadError> {
    let bytes = super::read_bytes(path)?;
    let bad = |source| ReadError::Mcap {
        path: path.to_path_buf(),
        source,
    };
    // The copy stops at the data section's end: the rest (summary, footer,
    // magic) is checked here, so a truncated file is an error, not a copy.
    mcap::Summary::read(&bytes).map_err(bad)?;
    replace(path, |tmp| {
        let wrote = |source| ReadError::McapWrite {
            path: tmp.to_path_buf(),
            source,
        };
        let mut writer: Option<Out> = None;
        let mut last_time = 0;
        for record in mcap::read::LinearReader::new(&bytes).map_err(bad)? {
            let record = record.map_err(bad)?;
            // The header comes first: it gives the profile.
            if let Record::Header(h) = &record {
                if writer.is_none() {
                    writer = Some(create(tmp, &h.profile)?);
                }
                continue;
            }
            let Some(w) = writer.as_mut() else {
                return Err(bad(mcap::McapError::UnexpectedEof));
            };
            match record {
                Record::Chunk { header, data } => {
                    for inner in mcap::read::ChunkReader::new(header, &data).map_err(bad)? {
                        copy(w, inner.map_err(bad)?, Some(name), &mut last_time).map_err(wrote)?;
                    }
                }
                Record::DataEnd(_) => break,
                other => copy(w, other, Some(name), &mut last_time).map_err(wrote)?,
            }
        }
        let Some(mut w) = writer else {
            return Err(bad(mcap::McapError::UnexpectedEof));
        };
        w.attach(&Attachment {
            log_time: last_time,
            create_time: last_time,
            name: name.to_string(),
            media_type: media_type.to_string(),
            data: data.into(),
        })
        .map_err(wrote)?;
        finish(tmp, w)
    })
}

/// The writer of a rewritten recording.
pub(super) type Out = Writer<BufWriter<File>>;

/// Writes the new recording with `write` into a temporary file beside `path`
/// (given to it), then renames it over `path`; the temporary file is removed
/// when anything fails.
pub(super) fn replace(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<(), ReadError>,
) -> Result<(), ReadError> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let done = write(&tmp).and_then(|()| {
        std::fs::rename(&tmp, path).map_err(|source| ReadError::Write {
            path: path.to_path_buf(),
            source,
        })
    });
    if done.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    done
}

/// Creates `tmp` and its MCAP writer (the logger's options) with `profile`.
pub(super) fn create(tmp: &Path, profile: &str) -> Result<Out, ReadError> {
    let file = File::create(tmp).map_err(|source| ReadError::Write {
        path: tmp.to_path_buf(),
        source,
    })?;
    WriteOptions::new()
        .profile(profile)
        .compression(Some(mcap::Compression::Lz4))
        .chunk_size(Some(CHUNK_SIZE))
        .create(BufWriter::with_capacity(1 << 16, file))
        .map_err(|source| ReadError::McapWrite {
            path: tmp.to_path_buf(),
            source,
        })
}

/// Ends the recording written to `tmp` (summary, footer) and syncs it.
pub(super) fn finish(tmp: &Path, mut w: Out) -> Result<(), ReadError> {
    w.finish().map_err(|source| ReadError::McapWrite {
        path: tmp.to_path_buf(),
        source,
    })?;
    let file = w.into_inner().into_inner().map_err(|e| ReadError::Write {
        path: tmp.to_path_buf(),
        source: e.into_error(),
    })?;
    file.sync_all().map_err(|source| ReadError::Write {
        path: tmp.to_path_buf(),
        source,
    })
}

/// Copies one record of the data section (an attachment called `skip`
/// left out: it is being replaced); the indexes are the writer's own.
pub(super) fn copy(
    w: &mut Out,
    record: Record,
    skip: Option<&str>,
    last_time: &mut u64,
) -> Result<(), mcap::McapError> {
    match record {
        Record::Schema { header, data } => {
            w.add_schema_with_id(header.id, &header.name, &header.encoding, &data)?;
        }
        Record::Channel(c) => {
            w.add_channel_with_id(
                c.id,
                c.schema_id,
                &c.topic,
                &c.message_encoding,
                &c.metadata,
            )?;
        }
        Record::Message { header, data } => {
            *last_time = (*last_time).max(header.log_time);
            w.write_to_known_channel(&header, &data)?;
        }
        Record::Attachment { header, data, .. } if Some(header.name.as_str()) != skip => {
            w.attach(&Attachment {
                log_time: header.log_time,
                create_time: header.create_time,
                name: header.name,
                media_type: header.media_type,
                data,
            })?;
        }
        Record::Metadata(m) => w.write_metadata(&m)?,
        // Indexes, statistics and the like: the writer writes its own.
        _ => {}
    }
    Ok(())
}
