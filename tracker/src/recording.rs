//! A recorded folder of stereo pairs: its naming, its time stamps, and the list of pairs in it.
//! Read by [`crate::camera::FolderCamera`] and by the `needle-track` CLI.
//!
//! **Naming** (`ext` is `png`, `jpg` or `jpeg`, any case):
//! - `DIR/<name>_left.<ext>` with `DIR/<name>_right.<ext>`, or
//! - `DIR/left/<name>.<ext>` with `DIR/right/<name>.<ext>` (used when both sub-folders exist).
//!
//! Pairs are taken in the byte order of `<name>` (zero-pad frame numbers: `000123`); a left image
//! without its right is skipped. **Time stamps**: `DIR/timestamps.txt`, one `<name> <seconds>` a
//! line (blank lines and lines starting with `#` ignored); pairs it does not list have none
//! (the reader then uses the pair's index over a frame rate).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Why a recorded folder could not be read.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum RecordingError {
    /// The folder (or a sub-folder) cannot be listed.
    #[error("{path}: cannot list the folder: {message}")]
    Unlistable {
        /// The folder.
        path: String,
        /// The operating system's message.
        message: String,
    },
    /// No complete pair in the folder.
    #[error("{path}: no stereo pairs (<name>_left.png + <name>_right.png, or left/<name>.png + right/<name>.png)")]
    NoPairs {
        /// The folder.
        path: String,
    },
    /// A line of `timestamps.txt` that is not `<name> <seconds>`.
    #[error("{path}:{line}: `{text}` is not `<name> <seconds>`")]
    BadTimestamp {
        /// The file.
        path: String,
        /// 1-based line number.
        line: usize,
        /// The line.
        text: String,
    },
}

/// One stereo pair of a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedPair {
    /// The pair's `<name>`.
    pub name: String,
    /// Left image file.
    pub left: PathBuf,
    /// Right image file.
    pub right: PathBuf,
    /// Exposure time from `timestamps.txt`, s, if listed there.
    pub timestamp: Option<f64>,
}

/// The pairs of a recorded folder, in order.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// The folder.
    pub dir: PathBuf,
    /// Its pairs, sorted by name.
    pub pairs: Vec<RecordedPair>,
}

fn is_image(p: &Path) -> bool {
    p.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg"))
}

fn list_images(d: &Path) -> Result<Vec<PathBuf>, RecordingError> {
    let rd = std::fs::read_dir(d).map_err(|e| RecordingError::Unlistable {
        path: d.display().to_string(),
        message: e.to_string(),
    })?;
    Ok(rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && is_image(p))
        .collect())
}

fn stem(p: &Path) -> Option<String> {
    p.file_stem().and_then(|s| s.to_str()).map(str::to_owned)
}

/// `timestamps.txt` of `dir` as `name → seconds` (empty if the file does not exist).
///
/// # Errors
/// [`RecordingError::BadTimestamp`] for a line that is not `<name> <seconds>`.
pub fn read_timestamps(dir: &Path) -> Result<BTreeMap<String, f64>, RecordingError> {
    let p = dir.join("timestamps.txt");
    let Ok(text) = std::fs::read_to_string(&p) else {
        return Ok(BTreeMap::new());
    };
    let mut m = BTreeMap::new();
    for (i, line) in text.lines().enumerate() {
        let t = line.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let mut it = t.split_whitespace();
        let parsed = match (it.next(), it.next().map(str::parse::<f64>), it.next()) {
            (Some(n), Some(Ok(s)), None) if s.is_finite() => Some((n.to_owned(), s)),
            _ => None,
        };
        let (n, s) = parsed.ok_or_else(|| RecordingError::BadTimestamp {
            path: p.display().to_string(),
            line: i + 1,
            text: line.to_owned(),
        })?;
        m.insert(n, s);
    }
    Ok(m)
}

impl Recording {
    /// Lists the pairs of `dir` (see the module docs for the naming) with their time stamps.
    ///
    /// # Errors
    /// [`RecordingError::Unlistable`], [`RecordingError::NoPairs`],
    /// [`RecordingError::BadTimestamp`].
    pub fn open(dir: &Path) -> Result<Self, RecordingError> {
        let mut found: BTreeMap<String, (PathBuf, PathBuf)> = BTreeMap::new();
        if dir.join("left").is_dir() && dir.join("right").is_dir() {
            let rights: BTreeMap<String, PathBuf> = list_images(&dir.join("right"))?
                .into_iter()
                .filter_map(|p| Some((stem(&p)?, p)))
                .collect();
            for l in list_images(&dir.join("left"))? {
                if let Some(s) = stem(&l) {
                    if let Some(r) = rights.get(&s) {
                        found.insert(s, (l, r.clone()));
                    }
                }
            }
        } else {
            let files = list_images(dir)?;
            let rights: BTreeMap<String, PathBuf> = files
                .iter()
                .filter_map(|p| Some((stem(p)?.strip_suffix("_right")?.to_owned(), p.clone())))
                .collect();
            for l in &files {
                let Some(name) = stem(l).and_then(|s| s.strip_suffix("_left").map(str::to_owned))
                else {
                    continue;
                };
                if let Some(r) = rights.get(&name) {
                    found.insert(name, (l.clone(), r.clone()));
                }
            }
        }
        if found.is_empty() {
            return Err(RecordingError::NoPairs {
                path: dir.display().to_string(),
            });
        }
        let stamps = read_timestamps(dir)?;
        Ok(Self {
            dir: dir.to_owned(),
            pairs: found
                .into_iter()
                .map(|(name, (left, right))| RecordedPair {
                    timestamp: stamps.get(&name).copied(),
                    name,
                    left,
                    right,
                })
                .collect(),
        })
    }

    /// The time of pair `index`: its `timestamps.txt` entry, else `index / fps` (s).
    pub fn timestamp(&self, index: usize, fps: f64) -> f64 {
        self.pairs
            .get(index)
            .and_then(|p| p.timestamp)
            .unwrap_or(index as f64 / fps.max(1e-9))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("mts-recording-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn suffix_naming_pairs_in_name_order_with_timestamps() {
        let d = temp("suffix");
        for f in [
            "002_left.png",
            "002_right.png",
            "001_left.jpg",
            "001_right.JPG",
            "003_left.png",
            "notes.txt",
        ] {
            std::fs::write(d.join(f), b"x").unwrap();
        }
        std::fs::write(d.join("timestamps.txt"), "# name seconds\n001 0.5\n\n").unwrap();
        let r = Recording::open(&d).unwrap();
        let names: Vec<&str> = r.pairs.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names, ["001", "002"], "003 has no right image");
        assert_eq!(r.timestamp(0, 10.0), 0.5);
        assert_eq!(r.timestamp(1, 10.0), 0.1, "002 is not listed: index / fps");
    }

    #[test]
    fn sub_folder_naming() {
        let d = temp("sub");
        std::fs::create_dir_all(d.join("left")).unwrap();
        std::fs::create_dir_all(d.join("right")).unwrap();
        for f in ["left/a.png", "right/a.png", "left/b.png"] {
            std::fs::write(d.join(f), b"x").unwrap();
        }
        let r = Recording::open(&d).unwrap();
        assert_eq!(r.pairs.len(), 1);
        assert_eq!(r.pairs[0].name, "a");
        assert!(r.pairs[0].right.ends_with("right/a.png"));
    }

    #[test]
    fn empty_folders_and_bad_timestamps_are_typed_errors() {
        let d = temp("bad");
        assert!(matches!(
            Recording::open(&d),
            Err(RecordingError::NoPairs { .. })
        ));
        assert!(matches!(
            Recording::open(&d.join("missing")),
            Err(RecordingError::Unlistable { .. })
        ));
        std::fs::write(d.join("a_left.png"), b"x").unwrap();
        std::fs::write(d.join("a_right.png"), b"x").unwrap();
        std::fs::write(d.join("timestamps.txt"), "a 0.1\nb soon\n").unwrap();
        match Recording::open(&d) {
            Err(RecordingError::BadTimestamp { line, .. }) => assert_eq!(line, 2),
            other => panic!("{other:?}"),
        }
    }
}
