//! JSON with comments (`jsonc-parser`) and a schema walker that collects every problem with its
//! path (`robots[0].actuators[3].drive.current_to_bits.scale`).

use super::{arm::ArmType, FileError, FileKind, Issues};
use serde_json::{Map, Value};

/// Parses JSON that may hold `//` and `/* */` comments (as the dVRK's reader accepts). Trailing
/// commas, single quotes, hexadecimal numbers and unquoted keys are refused as JsonCpp refuses
/// them; `NaN`/`Infinity` parse (to `null`, which the walker reports at the field).
pub(crate) fn parse(text: &str, file: &str) -> Result<Value, FileError> {
    let opts = jsonc_parser::ParseOptions {
        allow_comments: true,
        allow_loose_object_property_names: false,
        allow_trailing_commas: false,
        allow_missing_commas: false,
        allow_single_quoted_strings: false,
        allow_hexadecimal_numbers: false,
        allow_unary_plus_numbers: false,
        allow_bare_decimal_point_numbers: false,
        allow_non_finite_numbers: true,
        allow_extended_string_escapes: false,
    };
    let text = text.trim_start_matches('\u{feff}');
    match jsonc_parser::parse_to_value(text, &opts) {
        Ok(None) => Err(FileError::Syntax {
            file: file.into(),
            format: "JSON",
            line: 1,
            column: 1,
            reason: "empty file".into(),
        }),
        Ok(Some(v)) => Ok(to_serde(v)),
        Err(e) => Err(FileError::Syntax {
            file: file.into(),
            format: "JSON",
            line: e.line_display(),
            column: e.column_display(),
            reason: e.kind().to_string(),
        }),
    }
}

/// The parser's value as a `serde_json` value; numbers keep their integer or f64 value, and the
/// non-finite `NaN`/`Infinity` become `null` (reported at their field by the walker). Depth is
/// bounded by the parser's nesting limit (512).
fn to_serde(v: jsonc_parser::JsonValue<'_>) -> Value {
    use jsonc_parser::JsonValue as J;
    match v {
        J::Null => Value::Null,
        J::Boolean(b) => Value::Bool(b),
        J::String(s) => Value::String(s.into_owned()),
        J::Number(n) => {
            if let Ok(i) = n.parse::<i64>() {
                Value::from(i)
            } else if let Ok(u) = n.parse::<u64>() {
                Value::from(u)
            } else {
                n.parse::<f64>()
                    .ok()
                    .and_then(serde_json::Number::from_f64)
                    .map_or(Value::Null, Value::Number)
            }
        }
        J::Array(a) => Value::Array(a.into_iter().map(to_serde).collect()),
        J::Object(o) => Value::Object(
            o.into_iter()
                .map(|(k, v)| (k.into_owned(), to_serde(v)))
                .collect(),
        ),
    }
}

/// The kind of dVRK file a parsed JSON value is.
pub(crate) fn kind_of(v: &Value) -> FileKind {
    let Some(o) = v.as_object() else {
        return FileKind::UnknownJson;
    };
    let version = o.get("$version").and_then(|v| {
        v.as_str()
            .and_then(|s| s.trim().parse().ok())
            .or(v.as_u64().map(|n| n as u32))
    });
    match o.get("$id").and_then(Value::as_str) {
        Some("saw-robot-io.schema.json") => return FileKind::IoJson(version),
        Some("dvrk-psm.schema.json") => return FileKind::Arm(ArmType::Psm),
        Some("dvrk-mtm.schema.json") => return FileKind::Arm(ArmType::Mtm),
        Some("dvrk-ecm.schema.json") => return FileKind::Arm(ArmType::Ecm),
        Some("dvrk-system.schema.json") => return FileKind::System,
        Some("saw-controllers-pid.schema.json") => return FileKind::Pid,
        _ => {}
    }
    let has = |k: &str| o.contains_key(k);
    // a tool file has a jaw, a tool tip or engage positions; an MTM's kinematic file has a
    // `coupling` too, so that alone does not make a tool
    if has("DH")
        && (has("tooltip_offset")
            || has("tooltip-offset")
            || has("jaw")
            || has("tool_engage_position")
            || has("tool-engage-position")
            || has("snake-like"))
    {
        FileKind::Tool
    } else if has("DH") {
        FileKind::Kinematic
    } else if has("instruments") {
        FileKind::ToolIndex
    } else if has("robots") {
        FileKind::IoJson(version)
    } else if has("lookup") && has("serial") {
        FileKind::PotLookupTable
    } else if has("pid") {
        FileKind::Pid
    } else if o.get("kinematic").is_some_and(Value::is_string) {
        // a dVRK 2.0–2.3 arm file (no `$id`): the kind from the kinematic file's name
        let k = o
            .get("kinematic")
            .and_then(Value::as_str)
            .unwrap_or("")
            .to_ascii_lowercase();
        FileKind::Arm(if k.contains("mtm") {
            ArmType::Mtm
        } else if k.contains("ecm") {
            ArmType::Ecm
        } else {
            ArmType::Psm
        })
    } else if has("GC_controller") || (has("ARM_NAME") && has("lse")) {
        FileKind::MtmGravity
    } else if has("Robots") || has("DigitalInputs") || has("DallasChips") {
        FileKind::IoXmlDump
    } else if o.get("arms").and_then(Value::as_array).is_some_and(|a| {
        a.iter().any(|arm| {
            ["measured_cp", "DH", "primary_offsets"]
                .iter()
                .any(|k| arm.get(k).is_some())
                && arm.get("io").is_none()
                && arm.get("serial").is_none()
        })
    }) {
        // the SUJ's own file: arms with their DH, pot calibration or fixed poses, no IO file
        FileKind::Suj
    } else if has("arms") || has("io") || has("psm-teleops") {
        // 2.3 console files have no `$id`; 2.4 system files always do
        if has("IOs") {
            FileKind::System
        } else {
            FileKind::Console
        }
    } else if has("IOs") {
        FileKind::System
    } else {
        FileKind::UnknownJson
    }
}

/// `base.key`, or `key` at the top.
pub(crate) fn join(base: &str, key: &str) -> String {
    if base.is_empty() {
        key.to_string()
    } else {
        format!("{base}.{key}")
    }
}

/// What a JSON value is, for messages.
pub(crate) fn type_name(v: &Value) -> &'static str {
    match v {
        Value::Null => "null (or NaN/Infinity)",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

/// An object being read: every key taken is marked, [`Obj::finish`] reports the others.
pub(crate) struct Obj<'v> {
    map: &'v Map<String, Value>,
    pub(crate) path: String,
    seen: Vec<&'v str>,
}

/// Reads `v` at `path` as an object.
pub(crate) fn obj<'v>(v: &'v Value, path: &str, is: &mut Issues) -> Option<Obj<'v>> {
    match v.as_object() {
        Some(map) => Some(Obj {
            map,
            path: path.to_string(),
            seen: Vec::new(),
        }),
        None => {
            is.push(path, format!("expected an object, found {}", type_name(v)));
            None
        }
    }
}

impl<'v> Obj<'v> {
    /// The value of `key` (marked as known), if present.
    pub(crate) fn get(&mut self, key: &str) -> Option<&'v Value> {
        let (k, v) = self.map.get_key_value(key)?;
        self.seen.push(k.as_str());
        Some(v)
    }
    /// Marks `keys` as known without reading them (values the driver does not use).
    pub(crate) fn ignore(&mut self, keys: &[&str]) {
        for k in keys {
            let _ = self.get(k);
        }
    }
    /// Path of `key` in this object.
    pub(crate) fn at(&self, key: &str) -> String {
        join(&self.path, key)
    }
    /// A required key read by `f`; a missing key is an issue.
    pub(crate) fn req<T>(
        &mut self,
        key: &str,
        is: &mut Issues,
        f: impl FnOnce(&'v Value, &str, &mut Issues) -> Option<T>,
    ) -> Option<T> {
        let path = self.at(key);
        match self.get(key) {
            Some(v) => f(v, &path, is),
            None => {
                is.push(path, "missing (required)");
                None
            }
        }
    }
    /// An optional key read by `f`: `Some(None)` when absent, `None` when present but bad.
    pub(crate) fn opt<T>(
        &mut self,
        key: &str,
        is: &mut Issues,
        f: impl FnOnce(&'v Value, &str, &mut Issues) -> Option<T>,
    ) -> Option<Option<T>> {
        let path = self.at(key);
        match self.get(key) {
            Some(v) => f(v, &path, is).map(Some),
            None => Some(None),
        }
    }
    /// Reports every key not read or ignored.
    pub(crate) fn finish(self, is: &mut Issues) {
        for k in self.map.keys() {
            if !self.seen.contains(&k.as_str()) {
                is.push(join(&self.path, k), "unknown key");
            }
        }
    }
}

/// Reads the object at `path` with `read` (which takes its keys with [`Obj::req`] and
/// [`Obj::opt`]), then reports every key `read` did not take: one block of a file.
pub(crate) fn object<'v, T>(
    v: &'v Value,
    path: &str,
    is: &mut Issues,
    read: impl FnOnce(&mut Obj<'v>, &mut Issues) -> Option<T>,
) -> Option<T> {
    let mut o = obj(v, path, is)?;
    let out = read(&mut o, is);
    o.finish(is);
    out
}

/// One of the names of `options` (exactly), returned as its value.
pub(crate) fn choice<T: Copy>(
    v: &Value,
    path: &str,
    is: &mut Issues,
    options: &[(&str, T)],
) -> Option<T> {
    let s = string(v, path, is)?;
    match options.iter().find(|(n, _)| *n == s) {
        Some((_, t)) => Some(*t),
        None => {
            let names: Vec<&str> = options.iter().map(|(n, _)| *n).collect();
            is.push(path, format!("{s:?} is not one of {}", names.join(", ")));
            None
        }
    }
}

/// A reader of an array whose items `f` reads (for [`Obj::req`] / [`Obj::opt`]).
pub(crate) fn list<'v, T>(
    f: impl FnMut(&'v Value, &str, &mut Issues) -> Option<T>,
) -> impl FnOnce(&'v Value, &str, &mut Issues) -> Option<Vec<T>> {
    move |v, p, is| array(v, p, is, f)
}

/// A finite number.
pub(crate) fn num(v: &Value, path: &str, is: &mut Issues) -> Option<f64> {
    match v.as_f64() {
        Some(x) if x.is_finite() => Some(x),
        _ => {
            is.push(
                path,
                format!("expected a finite number, found {}", type_name(v)),
            );
            None
        }
    }
}

/// An integer in `lo..=hi`.
pub(crate) fn int_in(
    v: &Value,
    path: &str,
    is: &mut Issues,
    lo: i64,
    hi: i64,
    what: &str,
) -> Option<i64> {
    let n = match v {
        Value::Number(n) => n.as_i64().or_else(|| {
            n.as_f64()
                .filter(|f| f.fract() == 0.0 && f.abs() < 1e15)
                .map(|f| f as i64)
        }),
        _ => None,
    };
    match n {
        Some(n) if (lo..=hi).contains(&n) => Some(n),
        Some(n) => {
            is.push(path, format!("{n} is not a valid {what} ({lo} to {hi})"));
            None
        }
        None => {
            is.push(path, format!("expected an integer, found {}", type_name(v)));
            None
        }
    }
}

/// A string.
pub(crate) fn string(v: &Value, path: &str, is: &mut Issues) -> Option<String> {
    match v.as_str() {
        Some(s) => Some(s.to_string()),
        None => {
            is.push(path, format!("expected a string, found {}", type_name(v)));
            None
        }
    }
}

/// A boolean.
pub(crate) fn boolean(v: &Value, path: &str, is: &mut Issues) -> Option<bool> {
    match v.as_bool() {
        Some(b) => Some(b),
        None => {
            is.push(
                path,
                format!("expected true or false, found {}", type_name(v)),
            );
            None
        }
    }
}

/// One of `names` (exactly), returned as its index.
pub(crate) fn one_of(v: &Value, path: &str, is: &mut Issues, names: &[&str]) -> Option<usize> {
    let s = string(v, path, is)?;
    match names.iter().position(|n| *n == s) {
        Some(i) => Some(i),
        None => {
            is.push(path, format!("{s:?} is not one of {}", names.join(", ")));
            None
        }
    }
}

/// An array whose items are read by `f` (`path[i]`); `None` if any item is bad.
pub(crate) fn array<'v, T>(
    v: &'v Value,
    path: &str,
    is: &mut Issues,
    mut f: impl FnMut(&'v Value, &str, &mut Issues) -> Option<T>,
) -> Option<Vec<T>> {
    let Some(items) = v.as_array() else {
        is.push(path, format!("expected an array, found {}", type_name(v)));
        return None;
    };
    let mut out = Vec::with_capacity(items.len());
    let mut ok = true;
    for (i, item) in items.iter().enumerate() {
        match f(item, &format!("{path}[{i}]"), is) {
            Some(x) => out.push(x),
            None => ok = false,
        }
    }
    ok.then_some(out)
}

/// An array of finite numbers.
pub(crate) fn numbers(v: &Value, path: &str, is: &mut Issues) -> Option<Vec<f64>> {
    array(v, path, is, num)
}

/// A matrix (array of rows of finite numbers, all rows of one length).
pub(crate) fn matrix(v: &Value, path: &str, is: &mut Issues) -> Option<Vec<Vec<f64>>> {
    let m = array(v, path, is, numbers)?;
    if m.iter().any(|r| r.len() != m[0].len()) {
        is.push(path, "rows of different lengths");
        return None;
    }
    Some(m)
}
