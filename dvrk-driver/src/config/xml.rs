//! The sawRobotIO1394 XML IO files of dVRK 2.0–2.3 (`<Config Version="4">` and `"5"`), read into
//! the v6 model ([`IoConfig`]) with every value converted to SI by its `Unit=` attribute
//! (deg → rad, mm/cm → m; tolerances' `Distance` too).
//!
//! What the versions hold (as sawRobotIO1394 2.1 and 2.3 read them): Version 4 has no
//! `HardwareVersion` (QLA1 boards), no `Encoder/@VelocitySource` and no `PositionLimitsSoft`, and
//! may have an actuator→joint `<Coupling Value="1">` with `<ActuatorToJointPosition>` rows;
//! Version 5 adds `HardwareVersion` (`QLA1`, `DQLA`, `dRA1`), soft limits, velocity source,
//! `<Potentiometers LookupTable="…">` (digital pots) and `<AnalogBrake>`. Unknown elements and
//! attributes are errors naming their XPath and line.

use super::io::{
    Actuator, Brake, BrakeDrive, DallasChip, DigitalInput, DigitalOutput, Drive, Encoder,
    HardwareVersion, IoConfig, IoFormat, JointType, Limits, LinearMap, Potentiometer,
    Potentiometers, PotentiometersType, Robot, Tolerance, VelocitySource, MAX_AXES, MAX_BOARDS,
};
use super::{FileError, FileKind, Issues};
use roxmltree::{Document, Node};

const DEG: f64 = std::f64::consts::PI / 180.0;

/// An element being read: attributes and children taken are marked, the rest reported.
struct El<'a, 'i> {
    node: Node<'a, 'i>,
    doc: &'a Document<'i>,
    path: String,
    seen: Vec<&'a str>,
}

impl<'a, 'i> El<'a, 'i> {
    fn new(node: Node<'a, 'i>, doc: &'a Document<'i>, path: String) -> Self {
        Self {
            node,
            doc,
            path,
            seen: Vec::new(),
        }
    }
    fn line(&self) -> u32 {
        self.doc.text_pos_at(self.node.range().start).row
    }
    fn at(&self, attr: &str) -> String {
        format!("{}/@{} (line {})", self.path, attr, self.line())
    }
    fn here(&self) -> String {
        format!("{} (line {})", self.path, self.line())
    }
    fn raw(&mut self, name: &str) -> Option<&'a str> {
        let a = self.node.attributes().find(|a| a.name() == name)?;
        self.seen.push(a.name());
        Some(a.value())
    }
    fn req_str(&mut self, name: &str, is: &mut Issues) -> Option<String> {
        match self.raw(name) {
            Some(v) => Some(v.trim().to_string()),
            None => {
                is.push(self.at(name), "missing (required)");
                None
            }
        }
    }
    fn opt_str(&mut self, name: &str) -> Option<String> {
        self.raw(name).map(|v| v.trim().to_string())
    }
    fn parse_f64(&self, name: &str, v: &str, is: &mut Issues) -> Option<f64> {
        match v.trim().parse::<f64>() {
            Ok(x) if x.is_finite() => Some(x),
            Ok(_) => {
                is.push(self.at(name), format!("{v:?} is not finite"));
                None
            }
            Err(_) => {
                is.push(self.at(name), format!("{v:?} is not a number"));
                None
            }
        }
    }
    fn req_f64(&mut self, name: &str, is: &mut Issues) -> Option<f64> {
        let v = self.req_str(name, is)?;
        self.parse_f64(name, &v, is)
    }
    /// `Some(None)` when absent, `None` when present and bad.
    fn opt_f64(&mut self, name: &str, is: &mut Issues) -> Option<Option<f64>> {
        match self.opt_str(name) {
            Some(v) => self.parse_f64(name, &v, is).map(Some),
            None => Some(None),
        }
    }
    fn req_int(
        &mut self,
        name: &str,
        is: &mut Issues,
        lo: i64,
        hi: i64,
        what: &str,
    ) -> Option<i64> {
        let v = self.req_str(name, is)?;
        self.int(name, &v, is, lo, hi, what)
    }
    fn int(
        &self,
        name: &str,
        v: &str,
        is: &mut Issues,
        lo: i64,
        hi: i64,
        what: &str,
    ) -> Option<i64> {
        match v.trim().parse::<i64>() {
            Ok(n) if (lo..=hi).contains(&n) => Some(n),
            Ok(n) => {
                is.push(
                    self.at(name),
                    format!("{n} is not a valid {what} ({lo} to {hi})"),
                );
                None
            }
            Err(_) => {
                is.push(self.at(name), format!("{v:?} is not an integer"));
                None
            }
        }
    }
    /// Element children with tag `tag`, with their XPath (`tag[k]`, 1-based).
    fn children(&self, tag: &str) -> Vec<El<'a, 'i>> {
        self.node
            .children()
            .filter(|c| c.is_element() && c.tag_name().name() == tag)
            .enumerate()
            .map(|(k, c)| El::new(c, self.doc, format!("{}/{tag}[{}]", self.path, k + 1)))
            .collect()
    }
    /// The single child `tag` (an issue when given twice).
    fn child(&self, tag: &str, is: &mut Issues) -> Option<El<'a, 'i>> {
        let mut all = self
            .node
            .children()
            .filter(|c| c.is_element() && c.tag_name().name() == tag);
        let first = all.next()?;
        if let Some(second) = all.next() {
            let line = self.doc.text_pos_at(second.range().start).row;
            is.push(format!("{}/{tag} (line {line})", self.path), "given twice");
        }
        Some(El::new(first, self.doc, format!("{}/{tag}", self.path)))
    }
    fn req_child(&self, tag: &str, is: &mut Issues) -> Option<El<'a, 'i>> {
        let c = self.child(tag, is);
        if c.is_none() {
            is.push(format!("{}/{tag}", self.here()), "missing (required)");
        }
        c
    }
    /// Reports attributes not read and child elements not in `known`.
    fn finish(self, known: &[&str], is: &mut Issues) {
        for a in self.node.attributes() {
            if !self.seen.contains(&a.name()) {
                is.push(self.at(a.name()), "unknown attribute");
            }
        }
        for c in self.node.children().filter(|c| c.is_element()) {
            let tag = c.tag_name().name();
            if !known.contains(&tag) {
                let line = self.doc.text_pos_at(c.range().start).row;
                is.push(
                    format!("{}/{tag} (line {line})", self.path),
                    "unknown element",
                );
            }
        }
    }
}

/// A unit's factor to SI for a position of `kind` (`None` = any distance: tolerances).
fn unit_factor(
    el: &El<'_, '_>,
    attr: &str,
    unit: &str,
    kind: Option<JointType>,
    is: &mut Issues,
) -> Option<f64> {
    let f = match unit {
        "rad" => (1.0, Some(JointType::Revolute)),
        "deg" => (DEG, Some(JointType::Revolute)),
        "m" => (1.0, Some(JointType::Prismatic)),
        "cm" => (0.01, Some(JointType::Prismatic)),
        "mm" => (0.001, Some(JointType::Prismatic)),
        _ => {
            is.push(
                el.at(attr),
                format!("unit {unit:?} is not one of rad, deg, m, cm, mm"),
            );
            return None;
        }
    };
    if let (Some(k), Some(u)) = (kind, f.1) {
        if k != u {
            is.push(
                el.at(attr),
                format!(
                    "unit {unit:?} does not fit a {} actuator (must be {})",
                    if k == JointType::Revolute {
                        "revolute"
                    } else {
                        "prismatic"
                    },
                    if k == JointType::Revolute {
                        "rad or deg"
                    } else {
                        "m, cm or mm"
                    }
                ),
            );
            return None;
        }
    }
    Some(f.0)
}

fn linear(el: Option<El<'_, '_>>, need_offset: bool, is: &mut Issues) -> Option<LinearMap> {
    let mut el = el?;
    let scale = el.req_f64("Scale", is);
    let offset = if need_offset {
        el.req_f64("Offset", is).map(Some)
    } else {
        el.opt_f64("Offset", is)
    };
    el.finish(&[], is);
    Some(LinearMap {
        scale: scale?,
        offset: offset?.unwrap_or(0.0),
    })
}

/// `Value=` with a current/time `Unit=` (A or mA; s or ms).
fn value_with_unit(el: Option<El<'_, '_>>, units: &[(&str, f64)], is: &mut Issues) -> Option<f64> {
    let mut el = el?;
    let v = el.req_f64("Value", is);
    let f = match el.opt_str("Unit") {
        None => Some(1.0),
        Some(u) => match units.iter().find(|(n, _)| *n == u) {
            Some((_, f)) => Some(*f),
            None => {
                is.push(
                    el.at("Unit"),
                    format!(
                        "unit {u:?} is not one of {}",
                        units.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", ")
                    ),
                );
                None
            }
        },
    };
    el.finish(&[], is);
    Some(v? * f?)
}

const AMPS: &[(&str, f64)] = &[("A", 1.0), ("mA", 1e-3)];
const SECONDS: &[(&str, f64)] = &[("s", 1.0), ("ms", 1e-3)];

fn board(el: &mut El<'_, '_>, name: &str, is: &mut Issues) -> Option<u8> {
    el.req_int(name, is, 0, MAX_BOARDS as i64 - 1, "board id")
        .map(|n| n as u8)
}

fn axis(el: &mut El<'_, '_>, name: &str, is: &mut Issues) -> Option<u8> {
    el.req_int(name, is, 0, MAX_AXES as i64 - 1, "axis id")
        .map(|n| n as u8)
}

fn actuator(mut el: El<'_, '_>, index: usize, version: u32, is: &mut Issues) -> Option<Actuator> {
    let id = el.opt_str("ActuatorID");
    let id = match id {
        Some(v) => el
            .int("ActuatorID", &v, is, 0, 63, "actuator id")
            .map(|n| Some(n as u32)),
        None => Some(None),
    };
    if let Some(Some(i)) = id {
        if i as usize != index {
            is.push(
                el.at("ActuatorID"),
                format!("{i}, but it is actuator {index} of the robot"),
            );
        }
    }
    let board_id = board(&mut el, "BoardID", is);
    let axis_id = axis(&mut el, "AxisID", is);
    let jt = match el.opt_str("Type").as_deref() {
        Some("Revolute") | None => Some(JointType::Revolute),
        Some("Prismatic") => Some(JointType::Prismatic),
        Some(other) => {
            is.push(
                el.at("Type"),
                format!("{other:?} is not Revolute or Prismatic"),
            );
            None
        }
    };
    let kind = jt.unwrap_or(JointType::Revolute);
    // drive
    let drive = el.req_child("Drive", is).and_then(|d| {
        let c2b = linear(d.req_child("AmpsToBits", is), true, is);
        let b2c = linear(d.req_child("BitsToFeedbackAmps", is), true, is);
        let e2c = linear(d.req_child("NmToAmps", is), false, is);
        let max = value_with_unit(d.req_child("MaxCurrent", is), AMPS, is);
        d.finish(
            &["AmpsToBits", "BitsToFeedbackAmps", "NmToAmps", "MaxCurrent"],
            is,
        );
        Some(Drive {
            effort_to_current: e2c?,
            current_to_bits: c2b?,
            bits_to_current: b2c?,
            maximum_current: max?,
        })
    });
    // encoder
    let encoder = el.req_child("Encoder", is).and_then(|mut e| {
        let vs = match e.opt_str("VelocitySource").as_deref() {
            Some("FIRMWARE") => Some(Some(VelocitySource::Firmware)),
            Some("SOFTWARE") => Some(Some(VelocitySource::Software)),
            Some(other) => {
                is.push(
                    e.at("VelocitySource"),
                    format!("{other:?} is not FIRMWARE or SOFTWARE"),
                );
                None
            }
            None if version >= 5 => {
                is.push(
                    e.at("VelocitySource"),
                    "missing (required in Config Version 5)",
                );
                None
            }
            None => Some(None),
        };
        let b2p = e.req_child("BitsToPosSI", is).and_then(|mut b| {
            let s = b.req_f64("Scale", is);
            let o = b.opt_f64("Offset", is);
            let u = b.req_str("Unit", is);
            let f = u.and_then(|u| unit_factor(&b, "Unit", &u, Some(kind), is));
            b.finish(&[], is);
            Some(LinearMap {
                scale: s? * f?,
                offset: o?.unwrap_or(0.0) * f?,
            })
        });
        let lim = match e.child("PositionLimitsSoft", is) {
            Some(mut l) => {
                let lo = l.req_f64("Lower", is);
                let hi = l.req_f64("Upper", is);
                let u = l.req_str("Unit", is);
                let f = u.and_then(|u| unit_factor(&l, "Unit", &u, Some(kind), is));
                l.finish(&[], is);
                (|| {
                    Some(Some(Limits {
                        lower: lo? * f?,
                        upper: hi? * f?,
                    }))
                })()
            }
            None if version >= 5 => {
                is.push(
                    format!("{}/PositionLimitsSoft", e.here()),
                    "missing (required in Config Version 5)",
                );
                None
            }
            None => Some(None),
        };
        // velocity-estimation elements sawRobotIO1394 read until 2017 (1.x) and has ignored
        // since; Config Version 4 files converted from older ones still carry them
        e.finish(
            &[
                "BitsToPosSI",
                "PositionLimitsSoft",
                "BitsToDeltaPosSI",
                "BitsToDeltaT",
                "CountsPerTurn",
            ],
            is,
        );
        Some(Encoder {
            bits_to_position: b2p?,
            position_limits_soft: lim?,
            velocity_source: vs?,
        })
    });
    // analog pot
    let pot = match el.child("AnalogIn", is) {
        Some(a) => {
            let b2v = linear(a.req_child("BitsToVolts", is), true, is);
            let v2p = a.req_child("VoltsToPosSI", is).and_then(|mut v| {
                let s = v.req_f64("Scale", is);
                let o = v.req_f64("Offset", is);
                let u = v.req_str("Unit", is);
                let f = u.and_then(|u| unit_factor(&v, "Unit", &u, Some(kind), is));
                v.finish(&[], is);
                Some(LinearMap {
                    scale: s? * f?,
                    offset: o? * f?,
                })
            });
            a.finish(&["BitsToVolts", "VoltsToPosSI"], is);
            (|| {
                Some(Some(Potentiometer {
                    bits_to_voltage: b2v?,
                    voltage_to_position: v2p?,
                }))
            })()
        }
        None => Some(None),
    };
    // brake: read into the robot's list by the caller
    el.finish(&["Drive", "Encoder", "AnalogIn", "AnalogBrake"], is);
    Some(Actuator {
        actuator_id: id?,
        board_id: board_id?,
        axis_id: axis_id?,
        joint_type: jt?,
        drive: drive?,
        encoder: encoder?,
        potentiometer: pot?,
    })
}

fn brake(mut b: El<'_, '_>, is: &mut Issues) -> Option<Brake> {
    let board_id = board(&mut b, "BoardID", is);
    let axis_id = axis(&mut b, "AxisID", is);
    let c2b = linear(b.req_child("AmpsToBits", is), true, is);
    let b2c = linear(b.req_child("BitsToFeedbackAmps", is), true, is);
    let max = value_with_unit(b.req_child("MaxCurrent", is), AMPS, is);
    let rc = value_with_unit(b.req_child("ReleaseCurrent", is), AMPS, is);
    let rt = value_with_unit(b.req_child("ReleaseTime", is), SECONDS, is);
    let rdc = value_with_unit(b.req_child("ReleasedCurrent", is), AMPS, is);
    let ec = value_with_unit(b.req_child("EngagedCurrent", is), AMPS, is);
    b.finish(
        &[
            "AmpsToBits",
            "BitsToFeedbackAmps",
            "MaxCurrent",
            "ReleaseCurrent",
            "ReleaseTime",
            "ReleasedCurrent",
            "EngagedCurrent",
        ],
        is,
    );
    Some(Brake {
        board_id: board_id?,
        axis_id: axis_id?,
        drive: BrakeDrive {
            current_to_bits: c2b?,
            bits_to_current: b2c?,
            maximum_current: max?,
        },
        release_current: rc?,
        release_time: rt?,
        released_current: rdc?,
        engaged_current: ec?,
    })
}

/// Rows of `<X><Row Val="a b c"/>…</X>`.
fn matrix(m: El<'_, '_>, is: &mut Issues) -> Option<Vec<Vec<f64>>> {
    let mut rows = Vec::new();
    let mut ok = true;
    for mut r in m.children("Row") {
        let v = r.req_str("Val", is);
        let row: Option<Vec<f64>> = v.and_then(|v| {
            v.split_whitespace()
                .map(|x| r.parse_f64("Val", x, is))
                .collect()
        });
        r.finish(&[], is);
        match row {
            Some(row) => rows.push(row),
            None => ok = false,
        }
    }
    if ok && rows.iter().any(|r| r.len() != rows[0].len()) {
        is.push(m.here(), "rows of different lengths");
        ok = false;
    }
    m.finish(&["Row"], is);
    ok.then_some(rows)
}

fn robot(mut r: El<'_, '_>, version: u32, is: &mut Issues) -> Option<Robot> {
    let name = r.req_str("Name", is);
    let hw = match r.opt_str("HardwareVersion").as_deref() {
        Some("QLA1") => Some(HardwareVersion::Qla1),
        Some("DQLA") => Some(HardwareVersion::Dqla),
        Some("dRA1") => Some(HardwareVersion::Dra1),
        Some(other) => {
            is.push(
                r.at("HardwareVersion"),
                format!("{other:?} is not QLA1, DQLA or dRA1"),
            );
            None
        }
        // Config Version 4 predates DQLA and dRA1 boards
        None if version <= 4 => Some(HardwareVersion::Qla1),
        None => {
            is.push(
                r.at("HardwareVersion"),
                "missing (required in Config Version 5)",
            );
            None
        }
    };
    let n = r
        .req_int("NumOfActuator", is, 0, 64, "count")
        .map(|n| n as usize);
    let nj = r.opt_str("NumOfJoint");
    if let Some(v) = &nj {
        let _ = r.int("NumOfJoint", v, is, 0, 64, "count");
    }
    let sn = r.opt_str("SN");
    let only_io = match r.opt_str("Type").as_deref() {
        None | Some("robot") => Some(false),
        Some("io-only") => Some(true),
        Some(other) => {
            is.push(r.at("Type"), format!("{other:?} is not robot or io-only"));
            None
        }
    };
    let preload = match r.opt_str("HasEncoderPreload").as_deref() {
        None => Some(None),
        Some("True") => Some(Some(true)),
        Some("False") => Some(Some(false)),
        Some(other) => {
            is.push(
                r.at("HasEncoderPreload"),
                format!("{other:?} is not True or False"),
            );
            None
        }
    };
    let mut actuators = Vec::new();
    let mut brakes = Vec::new();
    let mut ok = true;
    let list = r.children("Actuator");
    for (i, a) in list.into_iter().enumerate() {
        for b in a.children("AnalogBrake") {
            match brake(b, is) {
                Some(b) => brakes.push(b),
                None => ok = false,
            }
        }
        match actuator(a, i, version, is) {
            Some(a) => actuators.push(a),
            None => ok = false,
        }
    }
    let pots = match r.child("Potentiometers", is) {
        Some(mut p) => {
            let position = p.opt_str("Position");
            if let Some(pos) = &position {
                if pos != "Actuators" && pos != "Joints" {
                    is.push(
                        p.at("Position"),
                        format!("{pos:?} is not Actuators or Joints"),
                    );
                }
            }
            let lut = p.opt_str("LookupTable");
            let mut tolerances = Vec::new();
            for mut t in p.children("Tolerance") {
                let ax = t.req_int("Axis", is, 0, 63, "axis").map(|n| n as u32);
                let d = t.req_f64("Distance", is);
                let l = t.req_f64("Latency", is);
                let u = t.req_str("Unit", is);
                let f = u.and_then(|u| unit_factor(&t, "Unit", &u, None, is));
                t.finish(&[], is);
                match (ax, d, l, f) {
                    (Some(axis_id), Some(d), Some(latency), Some(f)) => {
                        tolerances.push(Tolerance {
                            axis_id,
                            distance: d * f,
                            latency,
                        })
                    }
                    _ => ok = false,
                }
            }
            let coupling = match p.child("JointToActuatorPosition", is) {
                Some(m) => matrix(m, is).map(|m| {
                    let mut map = serde_json::Map::new();
                    map.insert("JointToActuatorPosition".into(), serde_json::json!(m));
                    Some(map)
                }),
                None => Some(None),
            };
            p.finish(&["Tolerance", "JointToActuatorPosition"], is);
            let analog = actuators
                .iter()
                .any(|a: &Actuator| a.potentiometer.is_some());
            coupling.map(|coupling| {
                Some(Potentiometers {
                    potentiometers_type: if lut.is_some() {
                        PotentiometersType::Digital
                    } else if analog {
                        PotentiometersType::Analog
                    } else {
                        PotentiometersType::None
                    },
                    tolerances,
                    coupling,
                    lookup_table_file: lut,
                })
            })
        }
        None => Some(None),
    };
    let a2j = match r.child("Coupling", is) {
        Some(mut c) => {
            let on = c.opt_str("Value");
            let on = match on.as_deref() {
                Some("1") => true,
                Some("0") | None => false,
                Some(other) => {
                    is.push(c.at("Value"), format!("{other:?} is not 0 or 1"));
                    false
                }
            };
            let m = match c.child("ActuatorToJointPosition", is) {
                Some(m) if on => matrix(m, is).map(Some),
                _ => Some(None),
            };
            c.finish(
                &[
                    "ActuatorToJointPosition",
                    "JointToActuatorPosition",
                    "ActuatorToJointTorque",
                    "JointToActuatorTorque",
                ],
                is,
            );
            m
        }
        None => Some(None),
    };
    if version >= 5 && a2j.as_ref().is_some_and(|m| m.is_some()) {
        is.push(
            format!("{}/Coupling", r.here()),
            "an actuator→joint Coupling belongs to Config Version 4 (in dVRK 2.x it is in the tool file)",
        );
    }
    r.finish(&["Actuator", "Potentiometers", "Coupling"], is);
    let actuators = ok.then_some(actuators);
    let n = n?;
    let actuators = actuators?;
    Some(Robot {
        name: name?,
        hardware_version: hw?,
        serial_number: sn,
        only_io: only_io?,
        has_encoder_preload: preload?,
        number_of_actuators: n,
        number_of_brakes: brakes.len(),
        actuators,
        brakes,
        potentiometers: pots?,
        actuator_to_joint_position: a2j?,
    })
}

fn digital_input(mut d: El<'_, '_>, is: &mut Issues) -> Option<DigitalInput> {
    let name = d.req_str("Name", is);
    let board_id = board(&mut d, "BoardID", is);
    let bit = d.req_int("BitID", is, 0, 63, "bit id").map(|n| n as u32);
    let pressed = match d.opt_str("Pressed").as_deref() {
        None | Some("0") => Some(false),
        Some("1") => Some(true),
        Some(other) => {
            is.push(d.at("Pressed"), format!("{other:?} is not 0 or 1"));
            None
        }
    };
    let trig = match d.opt_str("Trigger").as_deref() {
        Some("all") => Some((true, true)),
        Some("press") => Some((true, false)),
        Some("release") => Some((false, true)),
        Some("none") | None => Some((false, false)),
        Some(other) => {
            is.push(
                d.at("Trigger"),
                format!("{other:?} is not all, press, release or none"),
            );
            None
        }
    };
    let skip = match d.opt_str("SkipFirstRun").as_deref() {
        None | Some("0") => Some(false),
        Some("1") => Some(true),
        Some(other) => {
            is.push(d.at("SkipFirstRun"), format!("{other:?} is not 0 or 1"));
            None
        }
    };
    let db = d.opt_f64("Debounce", is);
    let dbc = d.opt_f64("DebounceClick", is);
    let db_at = d.at("Debounce");
    d.finish(&[], is);
    let db = db?.unwrap_or(0.0);
    if db < 0.0 {
        is.push(db_at, "must be ≥ 0");
    }
    let trig = trig?;
    Some(DigitalInput {
        name: name?,
        board_id: board_id?,
        bit_id: bit?,
        pressed_value: pressed?,
        trigger_when_pressed: trig.0,
        trigger_when_released: trig.1,
        skip_first_run: skip?,
        debounce_time: db,
        debounce_time_click: dbc?.unwrap_or(0.2 * db),
    })
}

fn digital_output(mut d: El<'_, '_>, is: &mut Issues) -> Option<DigitalOutput> {
    let name = d.req_str("Name", is);
    let board_id = board(&mut d, "BoardID", is);
    let bit = d.req_int("BitID", is, 0, 63, "bit id").map(|n| n as u32);
    let hd = d.opt_f64("HighDuration", is);
    let ld = d.opt_f64("LowDuration", is);
    let f = d.opt_f64("Frequency", is);
    d.finish(&[], is);
    let f = f?;
    Some(DigitalOutput {
        name: name?,
        board_id: board_id?,
        bit_id: bit?,
        high_duration: hd?,
        low_duration: ld?,
        is_pwm: f.is_some(),
        pwm_frequency: f,
    })
}

/// The v6 path of a check in [`IoConfig::check`] as an XPath in the XML file.
fn v6_to_xpath(p: &str) -> String {
    let mut out = String::from("Config");
    let idx = |seg: &str, name: &str| -> Option<String> {
        let rest = seg
            .strip_prefix(name)?
            .strip_prefix('[')?
            .strip_suffix(']')?;
        rest.parse::<usize>().ok().map(|i| (i + 1).to_string())
    };
    let mut in_tolerance = false;
    for seg in p.split('.') {
        let piece = if let Some(i) = idx(seg, "robots") {
            format!("Robot[{i}]")
        } else if let Some(i) = idx(seg, "actuators") {
            format!("Actuator[{i}]")
        } else if let Some(i) = idx(seg, "tolerances") {
            in_tolerance = true;
            format!("Tolerance[{i}]")
        } else {
            match seg {
                "potentiometers" => "Potentiometers",
                "drive" => "Drive",
                "current_to_bits" => "AmpsToBits",
                "bits_to_current" => "BitsToFeedbackAmps",
                "effort_to_current" => "NmToAmps",
                "maximum_current" => "MaxCurrent/@Value",
                "encoder" => "Encoder",
                "bits_to_position" => "BitsToPosSI",
                "position_limits_soft" => "PositionLimitsSoft",
                "potentiometer" => "AnalogIn",
                "bits_to_voltage" => "BitsToVolts",
                "voltage_to_position" => "VoltsToPosSI",
                "scale" => "@Scale",
                "offset" => "@Offset",
                "axis_id" if in_tolerance => "@Axis",
                "axis_id" => "@AxisID",
                "board_id" => "@BoardID",
                "actuator_id" => "@ActuatorID",
                "distance" => "@Distance",
                "latency" => "@Latency",
                "number_of_actuators" => "@NumOfActuator",
                "number_of_brakes" => "AnalogBrake",
                "lookup_table_file" => "@LookupTable",
                other => other,
            }
            .to_string()
        };
        out.push('/');
        out.push_str(&piece);
    }
    out
}

/// Reads a sawRobotIO1394 XML IO file (Config Version 4 or 5) into the v6 model, in SI.
///
/// # Errors
/// [`FileError::Syntax`] for malformed XML, [`FileError::WrongKind`] for JSON dVRK files,
/// [`FileError::Invalid`] with every missing, unknown or unusable element and attribute.
pub fn parse_io(text: &str, file: &str) -> Result<IoConfig, FileError> {
    let t = text.trim_start_matches('\u{feff}');
    if !t.trim_start().starts_with('<') {
        let found = super::detect(text);
        if found != FileKind::Unknown {
            return Err(FileError::WrongKind {
                file: file.into(),
                expected: FileKind::IoXml(None),
                found,
            });
        }
    }
    let doc = match Document::parse(t) {
        Ok(d) => d,
        Err(e) => {
            let pos = e.pos();
            return Err(FileError::Syntax {
                file: file.into(),
                format: "XML",
                line: pos.row as usize,
                column: pos.col as usize,
                reason: e.to_string(),
            });
        }
    };
    let root = doc.root_element();
    let mut is = Issues::new();
    if !root.has_tag_name("Config") {
        return Err(FileError::Unsupported {
            file: file.into(),
            reason: format!(
                "an XML file whose root is <{}>, not a sawRobotIO1394 <Config>",
                root.tag_name().name()
            ),
        });
    }
    let mut c = El::new(root, &doc, "Config".into());
    let version = match c.req_str("Version", &mut is) {
        Some(v) => match v.parse::<u32>() {
            Ok(v @ 4..=5) => Some(v),
            Ok(v) => {
                is.push(
                    c.at("Version"),
                    format!(
                        "Config Version {v}; this reader knows Versions 4 and 5 (dVRK 2.0–2.3)"
                    ),
                );
                None
            }
            Err(_) => {
                is.push(c.at("Version"), format!("{v:?} is not a version number"));
                None
            }
        },
        None => None,
    };
    let robot_ids: Vec<(String, bool)> = root
        .children()
        .filter(|n| n.has_tag_name("Robot"))
        .map(|r| {
            (
                r.attribute("Name").unwrap_or("").to_string(),
                r.attribute("Type") == Some("io-only"),
            )
        })
        .collect();
    let Some(version) = version else {
        return is.into_result(file, None);
    };
    let robots: Vec<Option<Robot>> = c
        .children("Robot")
        .into_iter()
        .map(|r| robot(r, version, &mut is))
        .collect();
    let dis: Vec<Option<DigitalInput>> = c
        .children("DigitalIn")
        .into_iter()
        .map(|d| digital_input(d, &mut is))
        .collect();
    let dos: Vec<Option<DigitalOutput>> = c
        .children("DigitalOut")
        .into_iter()
        .map(|d| digital_output(d, &mut is))
        .collect();
    let dcs: Vec<Option<DallasChip>> = c
        .children("DallasChip")
        .into_iter()
        .map(|mut d| {
            let name = d.req_str("Name", &mut is);
            let b = board(&mut d, "BoardID", &mut is);
            d.finish(&[], &mut is);
            Some(DallasChip {
                name: name?,
                board_id: b?,
            })
        })
        .collect();
    c.finish(&["Robot", "DigitalIn", "DigitalOut", "DallasChip"], &mut is);
    fn all<T>(v: Vec<Option<T>>) -> Option<Vec<T>> {
        v.into_iter().collect()
    }
    let cfg = (|| {
        Some(IoConfig {
            format: IoFormat::Xml(version),
            robots: all(robots)?,
            digital_inputs: all(dis)?,
            digital_outputs: all(dos)?,
            dallas_chips: all(dcs)?,
        })
    })();
    if let Some(cfg) = &cfg {
        cfg.check(&mut is, &v6_to_xpath);
        if cfg.robots.is_empty()
            && cfg.digital_inputs.is_empty()
            && cfg.digital_outputs.is_empty()
            && cfg.dallas_chips.is_empty()
        {
            is.push("Config", "no Robot, DigitalIn, DigitalOut or DallasChip");
        }
    }
    is.into_result(file, cfg)
        .map_err(|e| super::refuse_non_psm(e, &robot_ids))
}
