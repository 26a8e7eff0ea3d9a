//! A zip written on the blocking pool and streamed to the response as it is made: the archive
//! is never held whole, and a client that goes away stops the writing.

use std::io::{self, Write};

use axum::body::{Body, Bytes};
use flyknot::output::export;
use tokio::sync::mpsc;

use super::compute::{Outcome, Planned};

/// Chunks the archive is sent in (bytes), and chunks queued before the writer waits.
const CHUNK: usize = 64 << 10;
const QUEUED: usize = 8;

/// The zip of every vehicle's file of the planned design `outcome` with `options`, one file at
/// a time, as a response body. Call [`export::check`] first: an error while writing can only
/// cut the body short (it is logged).
pub fn export_zip(outcome: Outcome, options: export::Options) -> Body {
    let (tx, rx) = mpsc::channel::<io::Result<Bytes>>(QUEUED);
    tokio::task::spawn_blocking(move || {
        let error = tx.clone();
        let written = match &*outcome {
            Ok(planned) => write_zip(
                planned,
                &options,
                Channel {
                    tx,
                    buf: Vec::new(),
                },
            ),
            Err(_) => Err(io::Error::other("the design does not validate")),
        };
        if let Err(e) = written {
            tracing::warn!(error = %e, "export stopped");
            let _ = error.blocking_send(Err(e));
        }
    });
    Body::from_stream(futures_util::stream::unfold(rx, |mut rx| async move {
        rx.recv().await.map(|chunk| (chunk, rx))
    }))
}

fn write_zip(planned: &Planned, options: &export::Options, out: Channel) -> io::Result<()> {
    let zip_options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    let mut zip = zip::ZipWriter::new_stream(out);
    for v in &planned.plan.vehicles {
        for f in export::vehicle_files(&planned.plan, v, options).map_err(io::Error::other)? {
            zip.start_file(f.name.as_str(), zip_options)
                .map_err(io::Error::other)?;
            zip.write_all(f.text.as_bytes())?;
        }
    }
    let mut out = zip.finish().map_err(io::Error::other)?.into_inner();
    out.flush()
}

/// Sends what is written, in chunks of [`CHUNK`], to the response; fails (broken pipe) once
/// the client is gone.
struct Channel {
    tx: mpsc::Sender<io::Result<Bytes>>,
    buf: Vec<u8>,
}

impl Channel {
    fn send(&mut self) -> io::Result<()> {
        if self.buf.is_empty() {
            return Ok(());
        }
        let chunk = Bytes::from(std::mem::take(&mut self.buf));
        self.tx
            .blocking_send(Ok(chunk))
            .map_err(|_| io::Error::new(io::ErrorKind::BrokenPipe, "the client went away"))
    }
}

impl Write for Channel {
    fn write(&mut self, data: &[u8]) -> io::Result<usize> {
        self.buf.extend_from_slice(data);
        if self.buf.len() >= CHUNK {
            self.send()?;
        }
        Ok(data.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        self.send()
    }
}
