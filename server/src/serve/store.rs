//! Designs as files: one `<id>.json` per design in one folder, each with a revision (a hash
//! of its bytes, exposed as the HTTP ETag), saved atomically and durably, with the previous
//! revision kept in a history folder.
//!
//! Durability: a save writes a temporary file in the same folder, syncs it, renames it over
//! the design and syncs the folder, so a crash at any instant leaves either the old or the new
//! file, never a torn one. Saves of one design are serialised by a per-design lock taken on
//! the blocking thread that does the I/O, so an HTTP request that is dropped half-way cannot
//! let two writes interleave.
//!
//! History: before a design is overwritten or deleted, its current bytes are kept (same
//! atomic write) as `DIR/.history/<id>/<revision>.json`. A folder of plain files was chosen
//! over an embedded database because every revision then stays readable, diffable and
//! restorable by hand (`cp`), with no new binary format or dependency, and a hidden folder
//! whose name is not a valid id can never be served or overwritten through the API.
//!
//! Hand edits: [`Store::poll`] compares each file's size and modification time with what the
//! store last saw and publishes a [`Change`] for every file whose revision changed.

use std::collections::HashMap;
use std::fs::{self, OpenOptions};
use std::io::{self, Read as _};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, PoisonError, RwLock};
use std::time::SystemTime;

use serde::Serialize;
use sha2::{Digest, Sha256};
use tokio::sync::broadcast;

use crate::atomic::{self, WriteError};

/// Name of the history folder inside the designs folder.
pub const HISTORY_DIR: &str = ".history";
/// Longest design id (characters).
pub const MAX_ID_LEN: usize = 64;
/// Changes buffered per subscriber before it is told it lagged.
const CHANGE_BUFFER: usize = 256;

/// A design id: `[a-z0-9][a-z0-9-]{0,63}`, so it names a file inside the folder and nothing
/// else (no separators, no dots, no leading dash).
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct DesignId(String);

/// A string that is not a valid design id.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "invalid design id {0:?}: ids are 1-{MAX_ID_LEN} characters of a-z, 0-9 and '-', starting with a letter or digit"
)]
pub struct InvalidId(pub String);

impl DesignId {
    /// Checks an id.
    pub fn parse(s: &str) -> Result<DesignId, InvalidId> {
        let mut chars = s.chars();
        let first_ok = chars
            .next()
            .is_some_and(|c| c.is_ascii_lowercase() || c.is_ascii_digit());
        let rest_ok = chars.all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-');
        if first_ok && rest_ok && s.len() <= MAX_ID_LEN {
            Ok(DesignId(s.to_owned()))
        } else {
            Err(InvalidId(s.to_owned()))
        }
    }

    /// The id as text.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The id of a design file name (`<id>.json`), if it is one.
    fn from_file_name(name: &str) -> Option<DesignId> {
        name.strip_suffix(".json")
            .and_then(|id| DesignId::parse(id).ok())
    }

    fn file_name(&self) -> String {
        format!("{}.json", self.0)
    }
}

impl std::fmt::Display for DesignId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// The revision of a file's bytes: the first 128 bits of their SHA-256, in hex.
pub fn revision_of(bytes: &[u8]) -> String {
    let digest = Sha256::digest(bytes);
    digest.iter().take(16).map(|b| format!("{b:02x}")).collect()
}

/// The revisions an `If-Match` header accepts: a list of entity tags, or `*` for any.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IfMatch(Vec<String>);

impl IfMatch {
    /// Parses a header value: `"rev"`, comma-separated lists, or `*`. A weak tag (`W/"rev"`)
    /// is dropped: `If-Match` compares strongly (RFC 9110 §13.1.1), so it never matches, and
    /// a header of weak tags only is a stale precondition (412), never a match.
    pub fn parse(header: &str) -> IfMatch {
        IfMatch(
            header
                .split(',')
                .map(str::trim)
                .filter(|t| !t.starts_with("W/"))
                .map(|t| t.trim_matches('"').to_owned())
                .filter(|t| !t.is_empty())
                .collect(),
        )
    }

    /// Accepts exactly one revision.
    pub fn revision(revision: &str) -> IfMatch {
        IfMatch(vec![revision.to_owned()])
    }

    /// Whether the current revision satisfies the condition.
    pub fn matches(&self, current: &str) -> bool {
        self.0.iter().any(|t| t == "*" || t == current)
    }
}

/// A design file changed (saved, deleted, or edited by hand).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Change {
    /// The design.
    pub id: DesignId,
    /// Its new revision, or `None` if the file is gone.
    pub revision: Option<String>,
}

/// A design file's content and revision.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Stored {
    /// Revision of `text`.
    pub revision: String,
    /// The file's content.
    pub text: String,
}

/// One entry of the design listing.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Summary {
    /// Design id.
    pub id: String,
    /// The design's `name`, if the file has one.
    pub name: Option<String>,
    /// Current revision.
    pub revision: String,
}

/// What a designs folder holds (see [`Store::census`]).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Census {
    /// Design files (`<id>.json`) read.
    pub designs: usize,
    /// One sentence per file that is not a usable design, naming it.
    pub problems: Vec<String>,
}

/// The result of a save.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Saved {
    /// The new revision.
    pub revision: String,
    /// True if the design did not exist before.
    pub created: bool,
}

/// Why a store operation failed.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// No such design.
    #[error("no design \"{0}\"")]
    NotFound(DesignId),
    /// The design exists and the request did not say which revision it replaces.
    #[error(
        "design \"{id}\" exists: send If-Match: \"{current}\" (its current revision) to replace it"
    )]
    MissingIfMatch {
        /// The design.
        id: DesignId,
        /// Its current revision.
        current: String,
    },
    /// The revision in If-Match is not the current one.
    #[error("design \"{id}\" is at revision {current}, not the one in If-Match: reload and retry")]
    Stale {
        /// The design.
        id: DesignId,
        /// Its current revision (`none` if it does not exist).
        current: String,
    },
    /// A design's name in the folder is not a regular file (a link, a folder, a FIFO, a
    /// device): the store never follows or opens it.
    #[error(
        "{0}.json is {1}: the server reads and writes regular files only, never links, folders or devices; replace it with a regular file"
    )]
    NotRegular(DesignId, &'static str),
    /// A design file is larger than the store reads.
    #[error(
        "{id}.json is {bytes} bytes, more than the {limit} bytes the server reads; split or shrink it"
    )]
    TooLarge {
        /// The design.
        id: DesignId,
        /// Its size.
        bytes: u64,
        /// The limit (the request body limit).
        limit: u64,
    },
    /// A file is not UTF-8 text.
    #[error("design \"{0}\" is not UTF-8 text")]
    NotText(DesignId),
    /// The server is shutting down and takes no more saves.
    #[error("the server is shutting down")]
    Closed,
    /// A file system error.
    #[error("{what}: {source}")]
    Io {
        /// What was being done.
        what: String,
        /// The error.
        source: io::Error,
    },
}

impl From<WriteError> for StoreError {
    fn from(e: WriteError) -> StoreError {
        StoreError::Io {
            what: format!("{}: cannot write", e.path.display()),
            source: e.source,
        }
    }
}

fn io_err(what: impl Into<String>) -> impl FnOnce(io::Error) -> StoreError {
    let what = what.into();
    move |source| StoreError::Io { what, source }
}

/// What the store last saw of a file, to detect hand edits cheaply.
#[derive(Debug, Clone, PartialEq)]
struct Seen {
    len: u64,
    modified: Option<SystemTime>,
    revision: String,
}

/// The designs folder.
#[derive(Debug)]
pub struct Store {
    dir: PathBuf,
    /// One lock per design id, taken by the blocking thread doing the I/O.
    locks: Mutex<HashMap<DesignId, Arc<Mutex<()>>>>,
    /// What was last seen of each file.
    seen: Mutex<HashMap<DesignId, Seen>>,
    changes: broadcast::Sender<Change>,
    /// Saves hold it shared; closing takes it exclusively (waiting for saves in flight) and
    /// sets it to true.
    closed: RwLock<bool>,
    /// Largest design file read (bytes); a larger one is refused, never read.
    max_file_bytes: u64,
}

impl Store {
    /// Opens (creating if needed) a designs folder, removing temporary files left by a crash,
    /// and reads every design in it once: what it holds is the returned [`Census`], `check`
    /// giving the reason a design's text is not usable. Design files larger than
    /// `max_file_bytes` are refused, not read.
    pub fn open(
        dir: &Path,
        max_file_bytes: u64,
        check: impl Fn(&str) -> Result<(), String>,
    ) -> Result<(Store, Census), StoreError> {
        fs::create_dir_all(dir.join(HISTORY_DIR)).map_err(io_err(format!(
            "{}: cannot create the folder",
            dir.display()
        )))?;
        remove_temporaries(dir);
        let store = Store {
            dir: dir.to_owned(),
            locks: Mutex::default(),
            seen: Mutex::default(),
            changes: broadcast::channel(CHANGE_BUFFER).0,
            closed: RwLock::new(false),
            max_file_bytes,
        };
        let census = store.census(check)?;
        Ok((store, census))
    }

    /// The first look at the folder: remembers every design as it is (so that [`Store::poll`]
    /// reports only later hand edits), and counts them, with a sentence for every file that
    /// looks like one but is not: a `.json` file whose name is not a design id, a file that
    /// cannot be read as text, or a text that `check` refuses. Cost: reads every design once.
    fn census(&self, check: impl Fn(&str) -> Result<(), String>) -> Result<Census, StoreError> {
        let entries = fs::read_dir(&self.dir)
            .map_err(io_err(format!("{}: cannot list", self.dir.display())))?;
        let mut names: Vec<String> = entries
            .filter_map(Result::ok)
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".json") && !n.starts_with('.'))
            .collect();
        names.sort();
        let mut census = Census::default();
        for name in names {
            let Some(id) = DesignId::from_file_name(&name) else {
                census.problems.push(format!(
                    "{name}: not a design id ([a-z0-9][a-z0-9-]{{0,63}}.json)"
                ));
                continue;
            };
            match self.locked(&id, || self.read(&id)) {
                Ok(Some(stored)) => {
                    self.remember(&id, &stored.revision);
                    census.designs += 1;
                    if let Err(reason) = check(&stored.text) {
                        census.problems.push(format!("{name}: {reason}"));
                    }
                }
                Ok(None) => {}
                Err(e) => census.problems.push(e.to_string()),
            }
        }
        Ok(census)
    }

    /// Receives every change from now on.
    pub fn subscribe(&self) -> broadcast::Receiver<Change> {
        self.changes.subscribe()
    }

    /// Reads a design.
    pub async fn get(self: &Arc<Self>, id: &DesignId) -> Result<Stored, StoreError> {
        let (me, id) = (self.clone(), id.clone());
        // No lock: a save replaces the file by a rename, so a read sees the whole old text or
        // the whole new one, and the revision is computed from what was read. Readers never
        // wait for a save in progress (its fsyncs).
        blocking(move || me.read(&id)?.ok_or(StoreError::NotFound(id))).await
    }

    /// Lists every design, sorted by id.
    pub async fn list(self: &Arc<Self>) -> Result<Vec<Summary>, StoreError> {
        let me = self.clone();
        blocking(move || {
            let mut out = Vec::new();
            for id in me.ids()? {
                if let Ok(Some(s)) = me.read(&id) {
                    let name = serde_json::from_str::<serde_json::Value>(&s.text)
                        .ok()
                        .and_then(|v| v.get("name")?.as_str().map(str::to_owned));
                    out.push(Summary {
                        id: id.to_string(),
                        name,
                        revision: s.revision,
                    });
                }
            }
            Ok(out)
        })
        .await
    }

    /// Saves `text` as design `id`: creates it when it does not exist and `if_match` is
    /// `None`; replaces it only when `if_match` accepts its current revision. Keeps the
    /// replaced revision in the history folder.
    pub async fn save(
        self: &Arc<Self>,
        id: &DesignId,
        text: String,
        if_match: Option<IfMatch>,
    ) -> Result<Saved, StoreError> {
        let (me, id) = (self.clone(), id.clone());
        blocking(move || {
            let open = me.closed.read().unwrap_or_else(PoisonError::into_inner);
            if *open {
                return Err(StoreError::Closed);
            }
            me.locked(&id, || me.save_locked(&id, &text, if_match.as_ref()))
        })
        .await
    }

    fn save_locked(
        &self,
        id: &DesignId,
        text: &str,
        if_match: Option<&IfMatch>,
    ) -> Result<Saved, StoreError> {
        let current = self.read(id)?;
        check_precondition(id, current.as_ref(), if_match)?;
        let revision = revision_of(text.as_bytes());
        if current.as_ref().is_some_and(|c| c.revision == revision) {
            return Ok(Saved {
                revision,
                created: false,
            });
        }
        if let Some(old) = &current {
            self.keep_history(id, old)?;
        }
        atomic::write(&self.dir.join(id.file_name()), text.as_bytes())?;
        self.remember(id, &revision);
        tracing::info!(id = %id, revision = %revision, bytes = text.len(), created = current.is_none(), "saved");
        let _ = self.changes.send(Change {
            id: id.clone(),
            revision: Some(revision.clone()),
        });
        Ok(Saved {
            revision,
            created: current.is_none(),
        })
    }

    /// Deletes design `id` if `if_match` accepts its current revision, keeping that revision
    /// in the history folder.
    pub async fn delete(
        self: &Arc<Self>,
        id: &DesignId,
        if_match: Option<IfMatch>,
    ) -> Result<(), StoreError> {
        let (me, id) = (self.clone(), id.clone());
        blocking(move || {
            let open = me.closed.read().unwrap_or_else(PoisonError::into_inner);
            if *open {
                return Err(StoreError::Closed);
            }
            me.locked(&id, || me.delete_locked(&id, if_match.as_ref()))
        })
        .await
    }

    fn delete_locked(&self, id: &DesignId, if_match: Option<&IfMatch>) -> Result<(), StoreError> {
        let current = self
            .read(id)?
            .ok_or_else(|| StoreError::NotFound(id.clone()))?;
        check_precondition(id, Some(&current), if_match)?;
        self.keep_history(id, &current)?;
        let path = self.dir.join(id.file_name());
        fs::remove_file(&path).map_err(io_err(format!("{}: cannot delete", path.display())))?;
        atomic::sync_folder(&self.dir)?;
        self.seen
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .remove(id);
        tracing::info!(id = %id, revision = %current.revision, "deleted");
        let _ = self.changes.send(Change {
            id: id.clone(),
            revision: None,
        });
        Ok(())
    }

    /// Looks for files changed by hand since the last look and publishes their changes.
    pub async fn poll(self: &Arc<Self>) -> Result<(), StoreError> {
        let me = self.clone();
        blocking(move || me.scan()).await
    }

    /// Refuses further saves and waits for the saves in flight to finish.
    pub async fn close(self: &Arc<Self>) {
        let me = self.clone();
        let _ = tokio::task::spawn_blocking(move || {
            *me.closed.write().unwrap_or_else(PoisonError::into_inner) = true;
        })
        .await;
    }

    /// Runs `f` holding design `id`'s lock.
    fn locked<T>(&self, id: &DesignId, f: impl FnOnce() -> T) -> T {
        let lock = self
            .locks
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .entry(id.clone())
            .or_default()
            .clone();
        let _held = lock.lock().unwrap_or_else(PoisonError::into_inner);
        f()
    }

    /// Reads design `id`: only a regular file, opened without following a link (and without
    /// blocking on a FIFO swapped in), and at most [`Store::max_file_bytes`] of it.
    fn read(&self, id: &DesignId) -> Result<Option<Stored>, StoreError> {
        let path = self.dir.join(id.file_name());
        let cannot = || io_err(format!("{}: cannot read", id.file_name()));
        let meta = match fs::symlink_metadata(&path) {
            Ok(m) => m,
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(cannot()(e)),
        };
        let regular = |m: &fs::Metadata| {
            if m.file_type().is_file() {
                Ok(())
            } else {
                Err(StoreError::NotRegular(id.clone(), kind_of(&m.file_type())))
            }
        };
        regular(&meta)?;
        let mut options = OpenOptions::new();
        options.read(true);
        #[cfg(unix)]
        {
            use std::os::unix::fs::OpenOptionsExt as _;
            options.custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK);
        }
        let file = match options.open(&path) {
            Ok(f) => f,
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(cannot()(e)),
        };
        // What was opened is what was looked at: a regular file, within the limit.
        let opened = file.metadata().map_err(cannot())?;
        regular(&opened)?;
        let too_large = |bytes: u64| StoreError::TooLarge {
            id: id.clone(),
            bytes,
            limit: self.max_file_bytes,
        };
        if opened.len() > self.max_file_bytes {
            return Err(too_large(opened.len()));
        }
        let mut bytes = Vec::new();
        file.take(self.max_file_bytes + 1)
            .read_to_end(&mut bytes)
            .map_err(cannot())?;
        if bytes.len() as u64 > self.max_file_bytes {
            return Err(too_large(bytes.len() as u64));
        }
        let revision = revision_of(&bytes);
        let text = String::from_utf8(bytes).map_err(|_| StoreError::NotText(id.clone()))?;
        Ok(Some(Stored { revision, text }))
    }

    /// Every design id in the folder, sorted.
    fn ids(&self) -> Result<Vec<DesignId>, StoreError> {
        let entries = fs::read_dir(&self.dir)
            .map_err(io_err(format!("{}: cannot list", self.dir.display())))?;
        let mut ids: Vec<DesignId> = entries
            .filter_map(Result::ok)
            .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
            .filter_map(|e| DesignId::from_file_name(&e.file_name().to_string_lossy()))
            .collect();
        ids.sort();
        Ok(ids)
    }

    /// Records what a file looks like now, after this store wrote it.
    fn remember(&self, id: &DesignId, revision: &str) {
        let meta = fs::metadata(self.dir.join(id.file_name())).ok();
        self.seen
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .insert(
                id.clone(),
                Seen {
                    len: meta.as_ref().map_or(0, |m| m.len()),
                    modified: meta.and_then(|m| m.modified().ok()),
                    revision: revision.to_owned(),
                },
            );
    }

    /// Compares the folder with what was last seen and publishes every change.
    fn scan(&self) -> Result<(), StoreError> {
        let ids = self.ids()?;
        let mut changes = Vec::new();
        for id in &ids {
            let Ok(meta) = fs::metadata(self.dir.join(id.file_name())) else {
                continue;
            };
            let (len, modified) = (meta.len(), meta.modified().ok());
            let seen = self
                .seen
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .get(id)
                .cloned();
            if seen
                .as_ref()
                .is_some_and(|s| s.len == len && s.modified == modified)
            {
                continue;
            }
            let Ok(Some(now)) = self.locked(id, || self.read(id)) else {
                continue;
            };
            self.remember(id, &now.revision);
            if seen.is_none_or(|s| s.revision != now.revision) {
                tracing::info!(id = %id, revision = %now.revision, "changed on disk");
                changes.push(Change {
                    id: id.clone(),
                    revision: Some(now.revision),
                });
            }
        }
        let gone: Vec<DesignId> = {
            let mut seen = self.seen.lock().unwrap_or_else(PoisonError::into_inner);
            let gone: Vec<DesignId> = seen
                .keys()
                .filter(|k| ids.binary_search(k).is_err())
                .cloned()
                .collect();
            for id in &gone {
                seen.remove(id);
            }
            gone
        };
        for id in gone {
            tracing::info!(id = %id, "removed on disk");
            changes.push(Change { id, revision: None });
        }
        for c in changes {
            let _ = self.changes.send(c);
        }
        Ok(())
    }

    fn keep_history(&self, id: &DesignId, old: &Stored) -> Result<(), StoreError> {
        let dir = self.dir.join(HISTORY_DIR).join(id.as_str());
        let name = format!("{}.json", old.revision);
        if dir.join(&name).exists() {
            return Ok(());
        }
        fs::create_dir_all(&dir).map_err(io_err(format!("{}: cannot create", dir.display())))?;
        // Never write through a link: `.history` and `.history/<id>` must be real folders.
        for d in [self.dir.join(HISTORY_DIR), dir.clone()] {
            let t = fs::symlink_metadata(&d)
                .map_err(io_err(format!("{}: cannot inspect", d.display())))?
                .file_type();
            if !t.is_dir() {
                return Err(StoreError::Io {
                    what: format!("{HISTORY_DIR}/{id}: the history folder is {}", kind_of(&t)),
                    source: io::Error::other("refusing to write through it"),
                });
            }
        }
        Ok(atomic::write(&dir.join(&name), old.text.as_bytes())?)
    }
}

fn check_precondition(
    id: &DesignId,
    current: Option<&Stored>,
    if_match: Option<&IfMatch>,
) -> Result<(), StoreError> {
    match (current, if_match) {
        (None, None) => Ok(()),
        (Some(c), None) => Err(StoreError::MissingIfMatch {
            id: id.clone(),
            current: c.revision.clone(),
        }),
        (Some(c), Some(m)) if m.matches(&c.revision) => Ok(()),
        (c, Some(_)) => Err(StoreError::Stale {
            id: id.clone(),
            current: c.map_or_else(|| "none".to_owned(), |c| c.revision.clone()),
        }),
    }
}

/// What a file type is, in words, for [`StoreError::NotRegular`].
fn kind_of(t: &fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt as _;
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_socket() {
            return "a socket";
        }
        if t.is_block_device() || t.is_char_device() {
            return "a device";
        }
    }
    if t.is_symlink() {
        "a symbolic link"
    } else if t.is_dir() {
        "a folder"
    } else {
        "not a regular file"
    }
}

/// Removes `.<name>.tmp-*` files that a killed process left behind.
fn remove_temporaries(dir: &Path) {
    let history = dir.join(HISTORY_DIR);
    let mut dirs = vec![dir.to_owned()];
    if let Ok(entries) = fs::read_dir(&history) {
        dirs.extend(entries.filter_map(Result::ok).map(|e| e.path()));
    }
    for d in dirs {
        let Ok(entries) = fs::read_dir(&d) else {
            continue;
        };
        for e in entries.filter_map(Result::ok) {
            let name = e.file_name().to_string_lossy().into_owned();
            if atomic::is_temporary(&name) {
                let _ = fs::remove_file(e.path());
            }
        }
    }
}

/// Runs blocking file I/O off the async workers.
async fn blocking<T: Send + 'static>(
    f: impl FnOnce() -> Result<T, StoreError> + Send + 'static,
) -> Result<T, StoreError> {
    tokio::task::spawn_blocking(f)
        .await
        .map_err(|e| StoreError::Io {
            what: "a file operation was interrupted".into(),
            source: io::Error::other(e.to_string()),
        })?
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_are_checked() {
        for ok in ["a", "munter-hitch", "0", &"a".repeat(64)] {
            assert!(DesignId::parse(ok).is_ok(), "{ok}");
        }
        for bad in [
            "",
            "-a",
            "A",
            "a.json",
            "../x",
            "a/b",
            ".history",
            "a b",
            &"a".repeat(65),
            "é",
        ] {
            assert!(DesignId::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn if_match_parses_tags() {
        let m = IfMatch::parse("W/\"abc\", \"def\"");
        // A weak tag never matches (strong comparison); the strong one in the list does.
        assert!(!m.matches("abc") && m.matches("def") && !m.matches("x"));
        assert!(!IfMatch::parse("W/\"abc\"").matches("abc"));
        assert!(IfMatch::parse("*").matches("anything"));
        assert!(!IfMatch::parse("").matches(""));
    }
}
