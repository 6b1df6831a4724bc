//! The dVRK's own configuration files, read as a lab has them.
//!
//! | module | file | dVRK |
//! |---|---|---|
//! | [`io`] | `sawRobotIO1394-<ARM>-<serial>.json` (JSON v6) | 2.4 |
//! | [`xml`] | `sawRobotIO1394-<ARM>-<serial>.xml` (XML Config Version 4 / 5, degrees and mm by `Unit=`) | 2.0–2.3 |
//! | [`arm`] | `PSM1-28007.json` (arm file), `share/kinematic/*.json` (DH), `share/tool/*.json` + `index.json`, `share/pid/sawControllersPID-*.json` | 2.x |
//! | [`system`] | `system-*.json` (2.4) and `console-*.json` (≤ 2.3), locating an arm's files by name and serial | 2.x |
//!
//! Both IO formats are read into one model, [`io::IoConfig`], whose field names are the v6
//! keys and whose values are SI (rad, m, A, V, s), whatever the input format; the XML reader
//! converts by the files' `Unit=` attributes. [`crate::arm::ArmConfig::from_dvrk`] builds the
//! driver's arm configuration from that model and the arm, kinematic, tool and PID files.
//!
//! JSON files may hold `//` and `/* */` comments, as the dVRK's own reader allows; they are read
//! with the `jsonc-parser` crate, XML with `roxmltree`. Errors name the path in the user's file
//! (`robots[0].actuators[3].drive`, or XPath with a line for XML), say which kind of file it is
//! when it is another kind, and list every problem found at once ([`FileError::Invalid`]).
//! Unknown keys are errors; a missing required block is an error, never a silent default.
//!
//! ```
//! use dvrk_driver::config::{detect, FileKind};
//! let kind = detect(r#"{ "$id": "dvrk-psm.schema.json", "$version": "1" } // comment"#);
//! assert_eq!(kind, FileKind::Arm(dvrk_driver::config::arm::ArmType::Psm));
//! ```

pub mod arm;
pub mod build;
pub mod io;
pub(crate) mod json;
pub mod report;
pub mod system;
pub mod xml;

use std::fmt;
use std::path::Path;

/// One problem found in a file, at a path in that file.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Issue {
    /// Where: `robots[0].actuators[3].drive` (JSON) or `Config/Robot[1]/Actuator[4]/Drive`
    /// with `(line N)` (XML).
    pub path: String,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for Issue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.path.is_empty() {
            write!(f, "{}", self.message)
        } else {
            write!(f, "{}: {}", self.path, self.message)
        }
    }
}

/// The problems found in one file, shown one per line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Issues(pub Vec<Issue>);

impl fmt::Display for Issues {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, issue) in self.0.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "  {issue}")?;
        }
        Ok(())
    }
}

impl Issues {
    pub(crate) fn new() -> Self {
        Self(Vec::new())
    }
    pub(crate) fn push(&mut self, path: impl Into<String>, message: impl Into<String>) {
        self.0.push(Issue {
            path: path.into(),
            message: message.into(),
        });
    }
    pub(crate) fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
    /// `Ok(v)` when nothing was found, else [`FileError::Invalid`] with every issue.
    pub(crate) fn into_result<T>(self, file: &str, v: Option<T>) -> Result<T, FileError> {
        match v {
            Some(v) if self.is_empty() => Ok(v),
            _ => Err(FileError::Invalid {
                file: file.into(),
                issues: if self.is_empty() {
                    Issues(vec![Issue {
                        path: String::new(),
                        message: "unreadable".into(),
                    }])
                } else {
                    self
                },
            }),
        }
    }
}

/// Why a configuration file could not be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FileError {
    /// The file could not be read.
    #[error("{file}: cannot read: {reason}")]
    Read {
        /// File name.
        file: String,
        /// OS error text.
        reason: String,
    },
    /// Not well-formed JSON (with comments) or XML.
    #[error("{file}:{line}:{column}: not valid {format}: {reason}")]
    Syntax {
        /// File name.
        file: String,
        /// `"JSON"` or `"XML"`.
        format: &'static str,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What the parser said.
        reason: String,
    },
    /// The file is another kind of dVRK file than the one expected.
    #[error("{file}: this is {found}, not {expected}")]
    WrongKind {
        /// File name.
        file: String,
        /// What the caller wanted.
        expected: FileKind,
        /// What the file is.
        found: FileKind,
    },
    /// Keys or values that are missing, unknown or unusable (all of them, one per line).
    #[error("{file}: {} problem{}:\n{issues}", issues.0.len(), if issues.0.len() == 1 { "" } else { "s" })]
    Invalid {
        /// File name.
        file: String,
        /// Every problem found.
        issues: Issues,
    },
    /// A valid file describing something this driver does not drive.
    #[error("{file}: not supported: {reason}")]
    Unsupported {
        /// File name.
        file: String,
        /// Why (e.g. "an MTM, not a PSM").
        reason: String,
    },
    /// A file named by another one (or by the dVRK's naming rule) was not found.
    #[error("{file}: cannot find {what} {name:?} (looked in: {})", looked.join(", "))]
    NotFound {
        /// The file that names it.
        file: String,
        /// What kind of file.
        what: &'static str,
        /// The name looked for.
        name: String,
        /// Where it was looked for.
        looked: Vec<String>,
    },
}

impl FileError {
    /// The issues of an [`FileError::Invalid`] (empty for the other kinds).
    pub fn issues(&self) -> &[Issue] {
        match self {
            FileError::Invalid { issues, .. } => &issues.0,
            _ => &[],
        }
    }
}

/// What kind of dVRK file a text is ([`detect`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileKind {
    /// sawRobotIO1394 JSON (`$id` `saw-robot-io.schema.json`), with its `$version`.
    IoJson(Option<u32>),
    /// sawRobotIO1394 XML (`<Config Version="…">`).
    IoXml(Option<u32>),
    /// An arm file (`dvrk-psm/mtm/ecm.schema.json`).
    Arm(arm::ArmType),
    /// A kinematic (DH) file.
    Kinematic,
    /// A tool file (DH of the tool joints, jaw, tool-tip offset, coupling).
    Tool,
    /// The tool index (`share/tool/index.json`).
    ToolIndex,
    /// A sawControllersPID file.
    Pid,
    /// A dVRK 2.4 system file.
    System,
    /// A dVRK ≤ 2.3 console file.
    Console,
    /// A potentiometer lookup table of a da Vinci Si arm.
    PotLookupTable,
    /// A sawControllersPID XML file (`<controller type="PID">`, dVRK ≤ 2.1).
    PidXml,
    /// The setup joints' file (`suj-*.json`: the SUJ arms' DH, pot calibration or fixed poses).
    Suj,
    /// An MTM gravity-compensation file (`gc-MTML-*.json`, written by the dVRK's GC tool).
    MtmGravity,
    /// The CamelCase JSON dump of an XML IO file that sawRobotIO1394 2.3's `xml-to-json` writes
    /// on the way to v6 (`Robots`, `DigitalInputs`, …; no dVRK reads it).
    IoXmlDump,
    /// An Intuitive Surgical calibration file (`.cal`, `%` comments): the input of the dVRK's
    /// configuration generator.
    CalFile,
    /// JSON, but none of the above.
    UnknownJson,
    /// Neither JSON nor XML.
    Unknown,
}

impl fmt::Display for FileKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let v = |v: &Option<u32>| v.map(|v| format!(" {v}")).unwrap_or_default();
        match self {
            FileKind::IoJson(ver) => write!(f, "a sawRobotIO1394 JSON IO file (version{})", v(ver)),
            FileKind::IoXml(ver) => write!(f, "an XML IO file (Config Version{})", v(ver)),
            FileKind::Arm(t) => write!(f, "{} arm file", t.article()),
            FileKind::Kinematic => write!(f, "a kinematic (DH) file"),
            FileKind::Tool => write!(f, "a tool file"),
            FileKind::ToolIndex => write!(f, "the tool index"),
            FileKind::Pid => write!(f, "a PID file"),
            FileKind::System => write!(f, "a dVRK 2.4 system file"),
            FileKind::Console => write!(f, "a dVRK 2.3 console file"),
            FileKind::PotLookupTable => write!(f, "a potentiometer lookup table"),
            FileKind::PidXml => write!(f, "a sawControllersPID XML file (dVRK 2.1 and older)"),
            FileKind::Suj => write!(f, "a setup-joints (SUJ) file"),
            FileKind::MtmGravity => write!(f, "an MTM gravity-compensation file (gc-*.json)"),
            FileKind::IoXmlDump => write!(
                f,
                "the CamelCase JSON dump of an XML IO file written by sawRobotIO1394 2.3's \
                 xml-to-json (no dVRK reads it; its XML, or the dVRK 2.4 v6 file, is the IO file)"
            ),
            FileKind::CalFile => write!(
                f,
                "an Intuitive Surgical calibration (.cal) file, the input of the dVRK's \
                 configuration generator, not a configuration file"
            ),
            FileKind::UnknownJson => write!(f, "a JSON file of no dVRK kind known here"),
            FileKind::Unknown => write!(f, "neither JSON nor XML"),
        }
    }
}

/// What kind of dVRK file `text` is, from its `$id`, root element or keys (never fails).
pub fn detect(text: &str) -> FileKind {
    let t = text.trim_start_matches('\u{feff}').trim_start();
    if t.starts_with('<') {
        return match roxmltree::Document::parse(t) {
            Ok(doc) if doc.root_element().has_tag_name("Config") => FileKind::IoXml(
                doc.root_element()
                    .attribute("Version")
                    .and_then(|v| v.trim().parse().ok()),
            ),
            Ok(doc)
                if doc.root_element().has_tag_name("controller")
                    && doc.root_element().attribute("type") == Some("PID") =>
            {
                FileKind::PidXml
            }
            _ => FileKind::Unknown,
        };
    }
    if t.starts_with('%') {
        return FileKind::CalFile;
    }
    match json::parse(t, "") {
        Ok(v) => json::kind_of(&v),
        Err(_) => FileKind::Unknown,
    }
}

/// Reads a file to text.
pub(crate) fn read_text(path: &Path) -> Result<(String, String), FileError> {
    let file = path.display().to_string();
    match std::fs::read(path) {
        Ok(bytes) => match String::from_utf8(bytes) {
            Ok(t) => Ok((t, file)),
            Err(e) => Err(FileError::Read {
                file,
                reason: format!("not UTF-8 text: {e}"),
            }),
        },
        Err(e) => Err(FileError::Read {
            file,
            reason: e.to_string(),
        }),
    }
}

/// Any dVRK file, read by its kind ([`load`]).
#[derive(Debug, Clone, PartialEq)]
pub enum Loaded {
    /// An IO file (JSON v6 or XML v4/v5), in the v6 model.
    Io(io::IoConfig),
    /// An arm file.
    Arm(arm::ArmFile),
    /// A kinematic file.
    Kinematic(arm::KinematicFile),
    /// A tool file.
    Tool(arm::ToolFile),
    /// The tool index.
    ToolIndex(arm::ToolIndex),
    /// A PID file.
    Pid(arm::PidFile),
    /// A system file.
    System(system::SystemFile),
    /// A console file.
    Console(system::ConsoleFile),
}

/// Reads `text` (named `file` in errors) as whatever kind of dVRK file it is.
///
/// # Errors
/// [`FileError`] naming the file and every problem found.
pub fn load_str(text: &str, file: &str) -> Result<Loaded, FileError> {
    let kind = detect(text);
    Ok(match kind {
        FileKind::IoXml(_) => Loaded::Io(xml::parse_io(text, file)?),
        FileKind::Unknown => {
            // report the syntax error of the format it looks like
            return Err(if text.trim_start().starts_with('<') {
                xml::parse_io(text, file)
                    .err()
                    .unwrap_or(FileError::Unsupported {
                        file: file.into(),
                        reason: "an XML file that is not a sawRobotIO1394 <Config>".into(),
                    })
            } else {
                json::parse(text, file)
                    .err()
                    .unwrap_or(FileError::Unsupported {
                        file: file.into(),
                        reason: format!("{kind}"),
                    })
            });
        }
        FileKind::IoJson(_) => Loaded::Io(io::IoConfig::from_json_str(text, file)?),
        FileKind::Arm(_) => Loaded::Arm(arm::ArmFile::from_str(text, file)?),
        FileKind::Kinematic => Loaded::Kinematic(arm::KinematicFile::from_str(text, file)?),
        FileKind::Tool => Loaded::Tool(arm::ToolFile::from_str(text, file)?),
        FileKind::ToolIndex => Loaded::ToolIndex(arm::ToolIndex::from_str(text, file)?),
        FileKind::Pid => Loaded::Pid(arm::PidFile::from_str(text, file)?),
        FileKind::System => Loaded::System(system::SystemFile::from_str(text, file)?),
        FileKind::Console => Loaded::Console(system::ConsoleFile::from_str(text, file)?),
        FileKind::PotLookupTable => {
            return Err(FileError::Unsupported {
                file: file.into(),
                reason: "a potentiometer lookup table of a da Vinci Si arm (digital \
                         potentiometers): Si arms are not supported by this driver"
                    .into(),
            })
        }
        FileKind::PidXml
        | FileKind::Suj
        | FileKind::MtmGravity
        | FileKind::IoXmlDump
        | FileKind::CalFile => {
            return Err(FileError::Unsupported {
                file: file.into(),
                reason: format!("{kind}: not read by this driver"),
            })
        }
        FileKind::UnknownJson => {
            return Err(FileError::Unsupported {
                file: file.into(),
                reason: "JSON of no dVRK file kind known here (no `$id` of the sawRobotIO1394, \
                         dvrk-psm/mtm/ecm, dvrk-system or sawControllersPID schemas; no DH, \
                         tool, tool index or console keys)"
                    .into(),
            })
        }
    })
}

/// Reads the file at `path` as whatever kind of dVRK file it is.
///
/// # Errors
/// As [`load_str`], and [`FileError::Read`].
pub fn load(path: impl AsRef<Path>) -> Result<Loaded, FileError> {
    let (text, file) = read_text(path.as_ref())?;
    load_str(&text, &file)
}

/// An IO file with problems none of whose robots could be a PSM (by name, or made IO-only) is
/// refused for what its robots are, first; its problems follow in the reason, since a driver that
/// would not drive those robots has no use for them. `robots` are `(name, io_only)` as the file
/// gives them. Other errors, and files with a possible PSM, are returned as they are.
pub(crate) fn refuse_non_psm(err: FileError, robots: &[(String, bool)]) -> FileError {
    let FileError::Invalid { file, issues } = &err else {
        return err;
    };
    if robots.is_empty() {
        return err;
    }
    let reasons: Option<Vec<String>> = robots
        .iter()
        .map(|(n, io)| build::not_a_psm(n, *io).map(|r| format!("{n}: {r}")))
        .collect();
    let Some(reasons) = reasons else {
        return err;
    };
    let n = issues.0.len();
    FileError::Unsupported {
        file: file.clone(),
        reason: format!(
            "{} (this reader also found {n} problem{} in it: {})",
            reasons.join("; "),
            if n == 1 { "" } else { "s" },
            issues
                .0
                .iter()
                .map(Issue::to_string)
                .collect::<Vec<_>>()
                .join("; ")
        ),
    }
}

/// Checks that `text` is of kind `expected` (by [`detect`]); `same` says when two kinds match.
pub(crate) fn expect_kind(
    text: &str,
    file: &str,
    expected: FileKind,
    same: impl Fn(FileKind) -> bool,
) -> Result<(), FileError> {
    let found = detect(text);
    if same(found) || matches!(found, FileKind::Unknown | FileKind::UnknownJson) {
        // unknown: let the reader report the syntax error or the unknown keys
        return Ok(());
    }
    Err(FileError::WrongKind {
        file: file.into(),
        expected,
        found,
    })
}
