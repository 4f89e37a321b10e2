//! Files that arrive from outside the UI loop: bytes a browser page hands over (its file picker,
//! its bundled sample) and dropped files whose bytes are read asynchronously in the browser.
//! They wait here until the viewer's next frame opens them, in arrival order.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex, PoisonError};

/// Why the bytes of a file could not be had (what the browser or the drop handler said).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct ReadError(pub String);

/// One file waiting to be opened: its name and its bytes, or why they could not be read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IncomingFile {
    /// Name shown in errors and as the episode's source.
    pub name: String,
    /// The file's bytes, or the read error.
    pub bytes: Result<Vec<u8>, ReadError>,
}

/// A queue of [`IncomingFile`]s shared between the viewer and whoever feeds it (cheap to clone).
///
/// ```
/// use umr_app::viewer::inbox::FileInbox;
/// let inbox = FileInbox::default();
/// inbox.push("a.npz", Ok(vec![1, 2, 3]));
/// let files = inbox.drain();
/// assert_eq!(files.len(), 1);
/// assert!(inbox.drain().is_empty());
/// ```
#[derive(Debug, Clone, Default)]
pub struct FileInbox(Arc<Mutex<VecDeque<IncomingFile>>>);

impl FileInbox {
    /// Queue a file.
    pub fn push(&self, name: &str, bytes: Result<Vec<u8>, ReadError>) {
        self.0
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .push_back(IncomingFile {
                name: name.to_string(),
                bytes,
            });
    }

    /// Take every queued file, oldest first.
    #[must_use]
    pub fn drain(&self) -> Vec<IncomingFile> {
        self.0
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .drain(..)
            .collect()
    }
}
