//! The UR Real-Time Data Exchange protocol (port 30004), version 2: framing,
//! typed values, the guide's field names and types, recipes, and a blocking client
//! on `std::net`.
//!
//! Every package is `uint16 size` (big-endian, header included) + `uint8 type` +
//! payload. Types: V (86) request protocol version (uint16; reply uint8 accepted),
//! v (118) controller version (4 x uint32), M (77) text message (protocol 2: length +
//! message, length + source, level), O (79) setup outputs (double frequency +
//! comma-separated names; reply: uint8 recipe id + comma-separated types), I (73)
//! setup inputs (names; reply: recipe id + types), S (83) start, P (80) pause (reply
//! uint8 accepted), U (85) data package (recipe id + big-endian values in recipe
//! order). A name the controller does not know comes back as `NOT_FOUND`, an input
//! another client (or a fieldbus adapter) holds as `IN_USE`; either makes the whole
//! recipe invalid. Valid recipes get ids from 1. Written from UR's public RTDE guide;
//! the controller side lives in [`crate::loopback`].

use std::io::{self, Read, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::time::Duration;

pub const PROTOCOL_VERSION: u16 = 2;
pub const DEFAULT_PORT: u16 = 30004;

pub const REQUEST_PROTOCOL_VERSION: u8 = b'V';
pub const GET_URCONTROL_VERSION: u8 = b'v';
pub const TEXT_MESSAGE: u8 = b'M';
pub const DATA_PACKAGE: u8 = b'U';
pub const SETUP_OUTPUTS: u8 = b'O';
pub const SETUP_INPUTS: u8 = b'I';
pub const START: u8 = b'S';
pub const PAUSE: u8 = b'P';

/// Value types of RTDE fields.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RtdeType {
    Bool,
    Uint8,
    Uint32,
    Uint64,
    Int32,
    Double,
    Vector3d,
    Vector6d,
    Vector6Int32,
    Vector6Uint32,
}

impl RtdeType {
    pub fn name(self) -> &'static str {
        match self {
            RtdeType::Bool => "BOOL",
            RtdeType::Uint8 => "UINT8",
            RtdeType::Uint32 => "UINT32",
            RtdeType::Uint64 => "UINT64",
            RtdeType::Int32 => "INT32",
            RtdeType::Double => "DOUBLE",
            RtdeType::Vector3d => "VECTOR3D",
            RtdeType::Vector6d => "VECTOR6D",
            RtdeType::Vector6Int32 => "VECTOR6INT32",
            RtdeType::Vector6Uint32 => "VECTOR6UINT32",
        }
    }
    pub fn parse(s: &str) -> Option<RtdeType> {
        Some(match s {
            "BOOL" => RtdeType::Bool,
            "UINT8" => RtdeType::Uint8,
            "UINT32" => RtdeType::Uint32,
            "UINT64" => RtdeType::Uint64,
            "INT32" => RtdeType::Int32,
            "DOUBLE" => RtdeType::Double,
            "VECTOR3D" => RtdeType::Vector3d,
            "VECTOR6D" => RtdeType::Vector6d,
            "VECTOR6INT32" => RtdeType::Vector6Int32,
            "VECTOR6UINT32" => RtdeType::Vector6Uint32,
            _ => return None,
        })
    }
    pub fn size(self) -> usize {
        match self {
            RtdeType::Bool | RtdeType::Uint8 => 1,
            RtdeType::Uint32 | RtdeType::Int32 => 4,
            RtdeType::Uint64 | RtdeType::Double => 8,
            RtdeType::Vector3d => 24,
            RtdeType::Vector6d => 48,
            RtdeType::Vector6Int32 | RtdeType::Vector6Uint32 => 24,
        }
    }
}

use RtdeType as T;

/// The controller outputs of the RTDE guide with fixed names (e-Series, software
/// 5.x), with their types. Indexed families are in [`output_field_type`].
pub const OUTPUT_FIELDS: &[(&str, RtdeType)] = &[
    ("timestamp", T::Double),
    ("target_q", T::Vector6d),
    ("target_qd", T::Vector6d),
    ("target_qdd", T::Vector6d),
    ("target_current", T::Vector6d),
    ("target_moment", T::Vector6d),
    ("actual_q", T::Vector6d),
    ("actual_qd", T::Vector6d),
    ("actual_current", T::Vector6d),
    ("actual_current_window", T::Vector6d),
    ("joint_control_output", T::Vector6d),
    ("actual_TCP_pose", T::Vector6d),
    ("actual_TCP_speed", T::Vector6d),
    ("actual_TCP_force", T::Vector6d),
    ("target_TCP_pose", T::Vector6d),
    ("target_TCP_speed", T::Vector6d),
    ("actual_digital_input_bits", T::Uint64),
    ("joint_temperatures", T::Vector6d),
    ("actual_execution_time", T::Double),
    ("robot_mode", T::Int32),
    ("joint_mode", T::Vector6Int32),
    ("safety_mode", T::Int32),
    ("safety_status", T::Int32),
    ("actual_tool_accelerometer", T::Vector3d),
    ("speed_scaling", T::Double),
    ("target_speed_fraction", T::Double),
    ("actual_momentum", T::Double),
    ("actual_main_voltage", T::Double),
    ("actual_robot_voltage", T::Double),
    ("actual_robot_current", T::Double),
    ("actual_joint_voltage", T::Vector6d),
    ("actual_digital_output_bits", T::Uint64),
    ("runtime_state", T::Uint32),
    ("elbow_position", T::Vector3d),
    ("elbow_velocity", T::Vector3d),
    ("robot_status_bits", T::Uint32),
    ("safety_status_bits", T::Uint32),
    ("analog_io_types", T::Uint32),
    ("standard_analog_input0", T::Double),
    ("standard_analog_input1", T::Double),
    ("standard_analog_output0", T::Double),
    ("standard_analog_output1", T::Double),
    ("io_current", T::Double),
    ("euromap67_input_bits", T::Uint32),
    ("euromap67_output_bits", T::Uint32),
    ("euromap67_24V_voltage", T::Double),
    ("euromap67_24V_current", T::Double),
    ("tool_mode", T::Uint32),
    ("tool_analog_input_types", T::Uint32),
    ("tool_analog_input0", T::Double),
    ("tool_analog_input1", T::Double),
    ("tool_output_voltage", T::Int32),
    ("tool_output_current", T::Double),
    ("tool_temperature", T::Double),
    ("tcp_force_scalar", T::Double),
    ("output_bit_registers0_to_31", T::Uint32),
    ("output_bit_registers32_to_63", T::Uint32),
    ("input_bit_registers0_to_31", T::Uint32),
    ("input_bit_registers32_to_63", T::Uint32),
    ("tool_output_mode", T::Uint8),
    ("tool_digital_output0_mode", T::Uint8),
    ("tool_digital_output1_mode", T::Uint8),
    ("payload", T::Double),
    ("payload_cog", T::Vector3d),
    ("payload_inertia", T::Vector6d),
    ("script_control_line", T::Uint32),
    ("ft_raw_wrench", T::Vector6d),
    ("joint_position_deviation_ratio", T::Double),
    ("collision_detection_ratio", T::Double),
];

/// The controller inputs of the RTDE guide with fixed names, with their types.
pub const INPUT_FIELDS: &[(&str, RtdeType)] = &[
    ("speed_slider_mask", T::Uint32),
    ("speed_slider_fraction", T::Double),
    ("standard_digital_output_mask", T::Uint8),
    ("standard_digital_output", T::Uint8),
    ("configurable_digital_output_mask", T::Uint8),
    ("configurable_digital_output", T::Uint8),
    ("tool_digital_output_mask", T::Uint8),
    ("tool_digital_output", T::Uint8),
    ("standard_analog_output_mask", T::Uint8),
    ("standard_analog_output_type", T::Uint8),
    ("standard_analog_output_0", T::Double),
    ("standard_analog_output_1", T::Double),
    ("input_bit_registers0_to_31", T::Uint32),
    ("input_bit_registers32_to_63", T::Uint32),
    ("external_force_torque", T::Vector6d),
];

/// Number of general-purpose integer and double registers (0-23 for fieldbus
/// adapters, 24-47 for RTDE clients, by convention).
pub const REGISTERS: usize = 48;

/// `N` of `{prefix}N` if N is a plain decimal index (no sign, no leading zeros).
pub fn register_index(name: &str, prefix: &str) -> Option<usize> {
    let n = name.strip_prefix(prefix)?;
    let plain =
        !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()) && (n == "0" || !n.starts_with('0'));
    if plain { n.parse().ok() } else { None }
}

/// The indexed register families both directions share: integer and double
/// registers 0-47, single bit registers 64-127 (bits 0-63 come as 32-bit words).
fn register_type(name: &str, dir: &str) -> Option<RtdeType> {
    let (int, dbl, bit) = match dir {
        "input" => (
            "input_int_register_",
            "input_double_register_",
            "input_bit_register_",
        ),
        _ => (
            "output_int_register_",
            "output_double_register_",
            "output_bit_register_",
        ),
    };
    if register_index(name, int).is_some_and(|i| i < REGISTERS) {
        Some(T::Int32)
    } else if register_index(name, dbl).is_some_and(|i| i < REGISTERS) {
        Some(T::Double)
    } else if register_index(name, bit).is_some_and(|i| (64..128).contains(&i)) {
        Some(T::Bool)
    } else {
        None
    }
}

/// The type of an output field (controller to client), `None` for `NOT_FOUND`.
/// Outputs include every input register (a client can read what it writes).
pub fn output_field_type(name: &str) -> Option<RtdeType> {
    OUTPUT_FIELDS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, t)| *t)
        .or_else(|| register_type(name, "output"))
        .or_else(|| register_type(name, "input"))
}

/// The type of an input field (client to controller), `None` for `NOT_FOUND`.
pub fn input_field_type(name: &str) -> Option<RtdeType> {
    INPUT_FIELDS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, t)| *t)
        .or_else(|| register_type(name, "input"))
}

/// The guide's limit on the comma-separated names of one setup request.
pub const MAX_RECIPE_NAMES_BYTES: usize = 2048;
/// Input recipes per connection (the id is a uint8, 0 is no recipe).
pub const MAX_INPUT_RECIPES: usize = 255;

/// Highest output frequency: the real-time loop, 500 Hz on e-Series (major
/// version 5 and later), 125 Hz on CB3.
pub fn max_frequency(controller_major: u32) -> f64 {
    if controller_major >= 5 { 500.0 } else { 125.0 }
}

/// A typed RTDE value.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Bool(bool),
    Uint8(u8),
    Uint32(u32),
    Uint64(u64),
    Int32(i32),
    Double(f64),
    Vector3d([f64; 3]),
    Vector6d([f64; 6]),
    Vector6Int32([i32; 6]),
    Vector6Uint32([u32; 6]),
}

impl Value {
    pub fn kind(&self) -> RtdeType {
        match self {
            Value::Bool(_) => RtdeType::Bool,
            Value::Uint8(_) => RtdeType::Uint8,
            Value::Uint32(_) => RtdeType::Uint32,
            Value::Uint64(_) => RtdeType::Uint64,
            Value::Int32(_) => RtdeType::Int32,
            Value::Double(_) => RtdeType::Double,
            Value::Vector3d(_) => RtdeType::Vector3d,
            Value::Vector6d(_) => RtdeType::Vector6d,
            Value::Vector6Int32(_) => RtdeType::Vector6Int32,
            Value::Vector6Uint32(_) => RtdeType::Vector6Uint32,
        }
    }

    pub fn encode(&self, out: &mut Vec<u8>) {
        match self {
            Value::Bool(b) => out.push(*b as u8),
            Value::Uint8(v) => out.push(*v),
            Value::Uint32(v) => out.extend_from_slice(&v.to_be_bytes()),
            Value::Uint64(v) => out.extend_from_slice(&v.to_be_bytes()),
            Value::Int32(v) => out.extend_from_slice(&v.to_be_bytes()),
            Value::Double(v) => out.extend_from_slice(&v.to_be_bytes()),
            Value::Vector3d(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_be_bytes())),
            Value::Vector6d(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_be_bytes())),
            Value::Vector6Int32(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_be_bytes())),
            Value::Vector6Uint32(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_be_bytes())),
        }
    }

    /// Decodes one value of type `t` from the front of `b`; `None` if `b` is too short.
    pub fn decode(t: RtdeType, b: &[u8]) -> Option<Value> {
        let b = b.get(..t.size())?;
        let w8 = |i: usize| -> [u8; 8] { std::array::from_fn(|k| b[i * 8 + k]) };
        let w4 = |i: usize| -> [u8; 4] { std::array::from_fn(|k| b[i * 4 + k]) };
        let f = |i: usize| f64::from_be_bytes(w8(i));
        let i4 = |i: usize| i32::from_be_bytes(w4(i));
        let u4 = |i: usize| u32::from_be_bytes(w4(i));
        Some(match t {
            RtdeType::Bool => Value::Bool(b[0] != 0),
            RtdeType::Uint8 => Value::Uint8(b[0]),
            RtdeType::Uint32 => Value::Uint32(u4(0)),
            RtdeType::Uint64 => Value::Uint64(u64::from_be_bytes(w8(0))),
            RtdeType::Int32 => Value::Int32(i4(0)),
            RtdeType::Double => Value::Double(f(0)),
            RtdeType::Vector3d => Value::Vector3d(std::array::from_fn(f)),
            RtdeType::Vector6d => Value::Vector6d(std::array::from_fn(f)),
            RtdeType::Vector6Int32 => Value::Vector6Int32(std::array::from_fn(i4)),
            RtdeType::Vector6Uint32 => Value::Vector6Uint32(std::array::from_fn(u4)),
        })
    }

    /// The zero of type `t`.
    pub fn zero(t: RtdeType) -> Value {
        match t {
            RtdeType::Bool => Value::Bool(false),
            RtdeType::Uint8 => Value::Uint8(0),
            RtdeType::Uint32 => Value::Uint32(0),
            RtdeType::Uint64 => Value::Uint64(0),
            RtdeType::Int32 => Value::Int32(0),
            RtdeType::Double => Value::Double(0.0),
            RtdeType::Vector3d => Value::Vector3d([0.0; 3]),
            RtdeType::Vector6d => Value::Vector6d([0.0; 6]),
            RtdeType::Vector6Int32 => Value::Vector6Int32([0; 6]),
            RtdeType::Vector6Uint32 => Value::Vector6Uint32([0; 6]),
        }
    }

    pub fn as_f64(&self) -> Option<f64> {
        match *self {
            Value::Double(v) => Some(v),
            Value::Int32(v) => Some(v as f64),
            Value::Uint32(v) => Some(v as f64),
            Value::Uint64(v) => Some(v as f64),
            Value::Uint8(v) => Some(v as f64),
            Value::Bool(v) => Some(v as u8 as f64),
            _ => None,
        }
    }
}

/// One framed package.
#[derive(Clone, Debug, PartialEq)]
pub struct Package {
    pub kind: u8,
    pub payload: Vec<u8>,
}

/// Frames `payload` as a package of `kind`.
pub fn frame(kind: u8, payload: &[u8]) -> io::Result<Vec<u8>> {
    let size = payload.len() + 3;
    if size > u16::MAX as usize {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            "RTDE package too large",
        ));
    }
    let mut out = Vec::with_capacity(size);
    out.extend_from_slice(&(size as u16).to_be_bytes());
    out.push(kind);
    out.extend_from_slice(payload);
    Ok(out)
}

pub fn write_package(w: &mut impl Write, kind: u8, payload: &[u8]) -> io::Result<()> {
    w.write_all(&frame(kind, payload)?)?;
    w.flush()
}

/// Reassembles packages from a byte stream that may deliver them in pieces (reads
/// with a timeout can stop in the middle of a package).
#[derive(Default)]
pub struct Deframer {
    buf: Vec<u8>,
}

impl Deframer {
    pub fn new() -> Deframer {
        Deframer::default()
    }
    pub fn push(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }
    /// The next complete package, if the buffer holds one.
    pub fn next_package(&mut self) -> io::Result<Option<Package>> {
        if self.buf.len() < 3 {
            return Ok(None);
        }
        let size = u16::from_be_bytes([self.buf[0], self.buf[1]]) as usize;
        if size < 3 {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                format!("RTDE package size {size} < 3"),
            ));
        }
        if self.buf.len() < size {
            return Ok(None);
        }
        let kind = self.buf[2];
        let payload = self.buf[3..size].to_vec();
        self.buf.drain(..size);
        Ok(Some(Package { kind, payload }))
    }
    /// Reads from `r` until a package is complete. A read timeout returns
    /// `Ok(None)`; end of stream is `UnexpectedEof`.
    pub fn read_from(&mut self, r: &mut impl Read) -> io::Result<Option<Package>> {
        loop {
            if let Some(p) = self.next_package()? {
                return Ok(Some(p));
            }
            let mut chunk = [0u8; 4096];
            match r.read(&mut chunk) {
                Ok(0) => {
                    return Err(io::Error::new(
                        io::ErrorKind::UnexpectedEof,
                        "connection closed",
                    ));
                }
                Ok(n) => self.push(&chunk[..n]),
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                    ) =>
                {
                    return Ok(None);
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(e),
            }
        }
    }
}

/// A recipe: its id, field names and types.
#[derive(Clone, Debug, PartialEq)]
pub struct Recipe {
    pub id: u8,
    pub names: Vec<String>,
    pub types: Vec<RtdeType>,
}

impl Recipe {
    pub fn payload_size(&self) -> usize {
        1 + self.types.iter().map(|t| t.size()).sum::<usize>()
    }
    /// Decodes a data package's payload (recipe id first).
    pub fn decode(&self, payload: &[u8]) -> Result<Vec<Value>, PackageError> {
        if payload.first() != Some(&self.id) {
            return Err(PackageError::WrongRecipe {
                got: payload.first().copied(),
                expected: self.id,
            });
        }
        if payload.len() != self.payload_size() {
            return Err(PackageError::WrongSize {
                got: payload.len(),
                needs: self.payload_size(),
            });
        }
        let mut at = 1;
        let mut out = Vec::with_capacity(self.types.len());
        for &t in &self.types {
            let v = payload
                .get(at..)
                .and_then(|b| Value::decode(t, b))
                .ok_or(PackageError::TooShort)?;
            at += t.size();
            out.push(v);
        }
        Ok(out)
    }
    pub fn encode(&self, values: &[Value]) -> Result<Vec<u8>, PackageError> {
        if values.len() != self.types.len() {
            return Err(PackageError::ValueCount {
                got: values.len(),
                needs: self.types.len(),
            });
        }
        let mut out = vec![self.id];
        for (v, t) in values.iter().zip(&self.types) {
            if v.kind() != *t {
                return Err(PackageError::WrongType {
                    got: v.kind().name(),
                    field: t.name(),
                });
            }
            v.encode(&mut out);
        }
        Ok(out)
    }
}

/// A text message (protocol 2): message, source, warning level.
#[derive(Clone, Debug, PartialEq)]
pub struct TextMessage {
    pub message: String,
    pub source: String,
    pub level: u8,
}

pub const LEVEL_EXCEPTION: u8 = 0;
pub const LEVEL_ERROR: u8 = 1;
pub const LEVEL_WARNING: u8 = 2;
pub const LEVEL_INFO: u8 = 3;

impl TextMessage {
    pub fn encode(&self) -> Vec<u8> {
        let m = &self.message.as_bytes()[..self.message.len().min(255)];
        let s = &self.source.as_bytes()[..self.source.len().min(255)];
        let mut out = vec![m.len() as u8];
        out.extend_from_slice(m);
        out.push(s.len() as u8);
        out.extend_from_slice(s);
        out.push(self.level);
        out
    }
    pub fn decode(p: &[u8]) -> Result<TextMessage, PackageError> {
        let bad = PackageError::MalformedText;
        let ml = *p.first().ok_or(bad)? as usize;
        let m = p.get(1..1 + ml).ok_or(bad)?;
        let sl = *p.get(1 + ml).ok_or(bad)? as usize;
        let s = p.get(2 + ml..2 + ml + sl).ok_or(bad)?;
        let level = *p.get(2 + ml + sl).ok_or(bad)?;
        Ok(TextMessage {
            message: String::from_utf8_lossy(m).into_owned(),
            source: String::from_utf8_lossy(s).into_owned(),
            level,
        })
    }
}

/// Robot modes (field `robot_mode`).
pub fn robot_mode_name(m: i32) -> &'static str {
    match m {
        -1 => "NO_CONTROLLER",
        0 => "DISCONNECTED",
        1 => "CONFIRM_SAFETY",
        2 => "BOOTING",
        3 => "POWER_OFF",
        4 => "POWER_ON",
        5 => "IDLE",
        6 => "BACKDRIVE",
        7 => "RUNNING",
        8 => "UPDATING_FIRMWARE",
        _ => "UNKNOWN",
    }
}
pub const ROBOT_MODE_POWER_OFF: i32 = 3;
pub const ROBOT_MODE_RUNNING: i32 = 7;

/// Safety modes (field `safety_mode`).
pub fn safety_mode_name(m: i32) -> &'static str {
    match m {
        1 => "NORMAL",
        2 => "REDUCED",
        3 => "PROTECTIVE_STOP",
        4 => "RECOVERY",
        5 => "SAFEGUARD_STOP",
        6 => "SYSTEM_EMERGENCY_STOP",
        7 => "ROBOT_EMERGENCY_STOP",
        8 => "VIOLATION",
        9 => "FAULT",
        10 => "VALIDATE_JOINT_ID",
        11 => "UNDEFINED_SAFETY_MODE",
        12 => "AUTOMATIC_MODE_SAFEGUARD_STOP",
        13 => "SYSTEM_THREE_POSITION_ENABLING_STOP",
        _ => "UNKNOWN",
    }
}
pub const SAFETY_NORMAL: i32 = 1;
pub const SAFETY_REDUCED: i32 = 2;
pub const SAFETY_PROTECTIVE_STOP: i32 = 3;
pub const SAFETY_ROBOT_EMERGENCY_STOP: i32 = 7;

/// Runtime states (field `runtime_state`).
pub fn runtime_state_name(s: u32) -> &'static str {
    match s {
        0 => "STOPPING",
        1 => "STOPPED",
        2 => "PLAYING",
        3 => "PAUSING",
        4 => "PAUSED",
        5 => "RESUMING",
        _ => "UNKNOWN",
    }
}
pub const RUNTIME_STOPPED: u32 = 1;
pub const RUNTIME_PLAYING: u32 = 2;

/// The output fields the driver follows, with their types.
pub const FOLLOW_OUTPUTS: &[(&str, RtdeType)] = &[
    ("timestamp", RtdeType::Double),
    ("actual_q", RtdeType::Vector6d),
    ("actual_TCP_pose", RtdeType::Vector6d),
    ("actual_TCP_force", RtdeType::Vector6d),
    ("robot_mode", RtdeType::Int32),
    ("safety_mode", RtdeType::Int32),
    ("runtime_state", RtdeType::Uint32),
    ("actual_digital_output_bits", RtdeType::Uint64),
    ("output_int_register_24", RtdeType::Int32),
    ("output_int_register_25", RtdeType::Int32),
];

/// The robot as one data package shows it.
#[derive(Clone, Debug, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotState {
    pub timestamp: f64,
    /// Joint angles (rad).
    pub actual_q: [f64; 6],
    /// TCP pose in the base frame (m, rotation vector).
    pub actual_tcp_pose: [f64; 6],
    /// TCP force/torque (N, Nm).
    pub actual_tcp_force: [f64; 6],
    pub robot_mode: i32,
    pub safety_mode: i32,
    pub runtime_state: u32,
    pub digital_outputs: u64,
    /// bloxnet's step and status registers (see [`blox_robot::urscript`]).
    pub step: i32,
    pub status: i32,
}

impl RobotState {
    /// Fills the fields named in `recipe` from `values`; other fields are kept.
    pub fn update(&mut self, recipe: &Recipe, values: &[Value]) {
        for (name, v) in recipe.names.iter().zip(values) {
            match (name.as_str(), v) {
                ("timestamp", Value::Double(t)) => self.timestamp = *t,
                ("actual_q", Value::Vector6d(q)) => self.actual_q = *q,
                ("actual_TCP_pose", Value::Vector6d(p)) => self.actual_tcp_pose = *p,
                ("actual_TCP_force", Value::Vector6d(f)) => self.actual_tcp_force = *f,
                ("robot_mode", Value::Int32(m)) => self.robot_mode = *m,
                ("safety_mode", Value::Int32(m)) => self.safety_mode = *m,
                ("runtime_state", Value::Uint32(s)) => self.runtime_state = *s,
                ("actual_digital_output_bits", Value::Uint64(b)) => self.digital_outputs = *b,
                ("output_int_register_24", Value::Int32(s)) => self.step = *s,
                ("output_int_register_25", Value::Int32(s)) => self.status = *s,
                _ => {}
            }
        }
    }

    /// A one-line description.
    pub fn describe(&self) -> String {
        let q: Vec<String> = self
            .actual_q
            .iter()
            .map(|a| format!("{:.1}", a.to_degrees()))
            .collect();
        let p = self.actual_tcp_pose;
        let f = self.actual_tcp_force;
        format!(
            "robot {}, safety {}, program {}, step register {}, status register {}; joints [{}] deg; TCP ({:.1}, {:.1}, {:.1}) mm; force {:.1} N",
            robot_mode_name(self.robot_mode),
            safety_mode_name(self.safety_mode),
            runtime_state_name(self.runtime_state),
            self.step,
            self.status,
            q.join(", "),
            p[0] * 1e3,
            p[1] * 1e3,
            p[2] * 1e3,
            (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt()
        )
    }
}

/// Why a controller did not accept a recipe.
#[derive(Clone, Debug, PartialEq)]
pub struct RecipeRefusal {
    /// "output" or "input".
    pub direction: &'static str,
    /// The names asked for, in order.
    pub names: Vec<String>,
    /// Names the controller does not know (`NOT_FOUND`).
    pub not_found: Vec<String>,
    /// Inputs another RTDE client or a fieldbus adapter holds (`IN_USE`).
    pub in_use: Vec<String>,
    /// Anything else (no recipe id, the controller's text messages).
    pub detail: Option<String>,
}

impl std::fmt::Display for RecipeRefusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the controller refused the {} recipe [{}]",
            self.direction,
            self.names.join(", ")
        )?;
        if !self.not_found.is_empty() {
            write!(
                f,
                "; NOT_FOUND (no such field in this controller's software version, see the RTDE guide): {}",
                self.not_found.join(", ")
            )?;
        }
        if !self.in_use.is_empty() {
            write!(
                f,
                "; IN_USE (written by another RTDE client, or by an EtherNet/IP, PROFINET or MODBUS adapter): {}",
                self.in_use.join(", ")
            )?;
        }
        if let Some(d) = &self.detail {
            write!(f, "; {d}")?;
        }
        Ok(())
    }
}

/// RTDE failures.
#[derive(Debug, thiserror::Error)]
pub enum RtdeError {
    #[error("RTDE connection: {0}")]
    Io(#[from] io::Error),
    /// The controller said no (protocol version, start).
    #[error("RTDE: the controller refused: {0}")]
    Refused(String),
    /// The controller did not accept a recipe, with the names it refused.
    #[error("RTDE: {0}")]
    Recipe(RecipeRefusal),
    /// A request this client will not send (bad names, bad frequency).
    #[error("RTDE: invalid request: {0}")]
    Invalid(String),
    /// The controller sent something that does not fit the protocol.
    #[error("RTDE protocol error: {0}")]
    Protocol(String),
    /// A data package or text message that does not fit its recipe or layout.
    #[error("RTDE protocol error: {0}")]
    Package(#[from] PackageError),
    /// No package within the timeout.
    #[error("RTDE: no data within the timeout")]
    Timeout,
}

/// Why a data package or text message payload cannot be encoded or decoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum PackageError {
    /// The payload's recipe id (none when the payload is empty) is not the recipe's.
    #[error("data package for recipe {got:?}, expected {expected}")]
    WrongRecipe { got: Option<u8>, expected: u8 },
    #[error("data package of {got} bytes, the recipe needs {needs}")]
    WrongSize { got: usize, needs: usize },
    #[error("data package too short")]
    TooShort,
    #[error("{got} values for a recipe of {needs}")]
    ValueCount { got: usize, needs: usize },
    /// A value of type `got` (RTDE type name) for a field of type `field`.
    #[error("a {got} value for a {field} field")]
    WrongType {
        got: &'static str,
        field: &'static str,
    },
    /// A text message whose lengths run past its end.
    #[error("malformed text message")]
    MalformedText,
}

/// What the client received.
#[derive(Clone, Debug, PartialEq)]
pub enum Incoming {
    Data(Vec<Value>),
    Text(TextMessage),
}

/// A blocking RTDE client.
pub struct RtdeClient {
    stream: TcpStream,
    deframer: Deframer,
    pub output: Option<Recipe>,
    pub input: Option<Recipe>,
    /// Text messages received while waiting for replies.
    pub messages: Vec<TextMessage>,
    /// The controller's version, once asked.
    pub version: Option<[u32; 4]>,
    timeout: Duration,
}

impl RtdeClient {
    /// Connects with `timeout` for the connection and for every later read.
    pub fn connect(addr: impl ToSocketAddrs, timeout: Duration) -> Result<RtdeClient, RtdeError> {
        let addr = addr
            .to_socket_addrs()?
            .next()
            .ok_or_else(|| RtdeError::Protocol("no address".into()))?;
        let stream = TcpStream::connect_timeout(&addr, timeout)?;
        stream.set_read_timeout(Some(timeout))?;
        stream.set_write_timeout(Some(timeout))?;
        stream.set_nodelay(true)?;
        Ok(RtdeClient {
            stream,
            deframer: Deframer::new(),
            output: None,
            input: None,
            messages: Vec::new(),
            version: None,
            timeout,
        })
    }

    pub fn set_timeout(&mut self, t: Duration) -> Result<(), RtdeError> {
        self.timeout = t;
        self.stream.set_read_timeout(Some(t))?;
        Ok(())
    }

    fn send(&mut self, kind: u8, payload: &[u8]) -> Result<(), RtdeError> {
        write_package(&mut self.stream, kind, payload)?;
        Ok(())
    }

    fn read(&mut self) -> Result<Package, RtdeError> {
        match self.deframer.read_from(&mut self.stream)? {
            Some(p) => Ok(p),
            None => Err(RtdeError::Timeout),
        }
    }

    /// Waits for the reply of `kind`, keeping text messages and skipping data.
    fn reply(&mut self, kind: u8) -> Result<Vec<u8>, RtdeError> {
        let deadline = std::time::Instant::now() + self.timeout;
        loop {
            let p = self.read()?;
            if p.kind == kind {
                return Ok(p.payload);
            }
            if p.kind == TEXT_MESSAGE
                && let Ok(m) = TextMessage::decode(&p.payload)
            {
                self.messages.push(m);
            }
            if std::time::Instant::now() > deadline {
                return Err(RtdeError::Timeout);
            }
        }
    }

    /// Asks for protocol `version`; `Ok(false)` if the controller does not speak it.
    pub fn negotiate(&mut self, version: u16) -> Result<bool, RtdeError> {
        self.send(REQUEST_PROTOCOL_VERSION, &version.to_be_bytes())?;
        let r = self.reply(REQUEST_PROTOCOL_VERSION)?;
        match r.as_slice() {
            [a] => Ok(*a == 1),
            _ => Err(RtdeError::Protocol(format!(
                "protocol version reply of {} bytes, expected 1",
                r.len()
            ))),
        }
    }

    /// Controller version (major, minor, bugfix, build).
    pub fn controller_version(&mut self) -> Result<[u32; 4], RtdeError> {
        self.send(GET_URCONTROL_VERSION, &[])?;
        let r = self.reply(GET_URCONTROL_VERSION)?;
        if r.len() != 16 {
            return Err(RtdeError::Protocol(format!(
                "controller version reply of {} bytes, expected 16",
                r.len()
            )));
        }
        let v: [u32; 4] =
            std::array::from_fn(|i| u32::from_be_bytes(std::array::from_fn(|k| r[i * 4 + k])));
        self.version = Some(v);
        Ok(v)
    }

    /// Sets up the output recipe at `frequency` Hz (at most [`max_frequency`] of the
    /// controller's version, when it has been asked).
    pub fn setup_outputs(&mut self, names: &[&str], frequency: f64) -> Result<Recipe, RtdeError> {
        let joined = check_names(names)?;
        let max = self.version.map(|v| max_frequency(v[0])).unwrap_or(500.0);
        if !(frequency.is_finite() && (1.0..=max).contains(&frequency)) {
            return Err(RtdeError::Invalid(format!(
                "output frequency {frequency} Hz (allowed: 1 to {max} Hz)"
            )));
        }
        let mut p = frequency.to_be_bytes().to_vec();
        p.extend_from_slice(joined.as_bytes());
        let seen = self.messages.len();
        self.send(SETUP_OUTPUTS, &p)?;
        let r = self.reply(SETUP_OUTPUTS)?;
        let recipe = parse_setup_reply("output", &r, names, &self.messages[seen..])?;
        self.output = Some(recipe.clone());
        Ok(recipe)
    }

    /// Sets up an input recipe.
    pub fn setup_inputs(&mut self, names: &[&str]) -> Result<Recipe, RtdeError> {
        let joined = check_names(names)?;
        let seen = self.messages.len();
        self.send(SETUP_INPUTS, joined.as_bytes())?;
        let r = self.reply(SETUP_INPUTS)?;
        let recipe = parse_setup_reply("input", &r, names, &self.messages[seen..])?;
        self.input = Some(recipe.clone());
        Ok(recipe)
    }

    pub fn start(&mut self) -> Result<(), RtdeError> {
        let seen = self.messages.len();
        self.send(START, &[])?;
        let r = self.reply(START)?;
        if r.first() != Some(&1) {
            let said: Vec<&str> = self.messages[seen..]
                .iter()
                .map(|m| m.message.as_str())
                .collect();
            return Err(RtdeError::Refused(if said.is_empty() {
                "start of the synchronisation".into()
            } else {
                format!("start of the synchronisation ({})", said.join(" / "))
            }));
        }
        Ok(())
    }

    pub fn pause(&mut self) -> Result<(), RtdeError> {
        self.send(PAUSE, &[])?;
        let r = self.reply(PAUSE)?;
        if r.first() != Some(&1) {
            return Err(RtdeError::Refused("pause".into()));
        }
        Ok(())
    }

    /// Writes the input recipe's fields.
    pub fn send_inputs(&mut self, values: &[Value]) -> Result<(), RtdeError> {
        let recipe = self
            .input
            .as_ref()
            .ok_or_else(|| RtdeError::Protocol("no input recipe".into()))?;
        let p = recipe.encode(values)?;
        self.send(DATA_PACKAGE, &p)
    }

    /// The next data package or text message (within the read timeout).
    pub fn receive(&mut self) -> Result<Incoming, RtdeError> {
        loop {
            let p = self.read()?;
            match p.kind {
                DATA_PACKAGE => {
                    let recipe = self.output.as_ref().ok_or_else(|| {
                        RtdeError::Protocol("data before an output recipe".into())
                    })?;
                    return recipe
                        .decode(&p.payload)
                        .map(Incoming::Data)
                        .map_err(RtdeError::from);
                }
                TEXT_MESSAGE => {
                    let m = TextMessage::decode(&p.payload)?;
                    return Ok(Incoming::Text(m));
                }
                // Late replies (e.g. to pause) are not data.
                _ => continue,
            }
        }
    }
}

/// The names as one setup payload: no empty names, no commas, within the guide's
/// 2048 bytes.
fn check_names(names: &[&str]) -> Result<String, RtdeError> {
    if names.is_empty() {
        return Err(RtdeError::Invalid("an empty recipe".into()));
    }
    if let Some(n) = names
        .iter()
        .find(|n| n.is_empty() || n.contains(',') || n.trim() != **n)
    {
        return Err(RtdeError::Invalid(format!("field name {n:?}")));
    }
    let joined = names.join(",");
    if joined.len() > MAX_RECIPE_NAMES_BYTES {
        return Err(RtdeError::Invalid(format!(
            "the names take {} bytes, the controller takes at most {MAX_RECIPE_NAMES_BYTES}",
            joined.len()
        )));
    }
    Ok(joined)
}

/// Reads a setup reply: one type per name, `NOT_FOUND` / `IN_USE` refuse the recipe;
/// a recipe with every type known but no id (0) is refused too. The verdict comes
/// from the types, never from an assumed id. Fields the driver interprets must have
/// the guide's types.
fn parse_setup_reply(
    direction: &'static str,
    r: &[u8],
    names: &[&str],
    messages: &[TextMessage],
) -> Result<Recipe, RtdeError> {
    let id = *r
        .first()
        .ok_or_else(|| RtdeError::Protocol(format!("empty reply to the {direction} setup")))?;
    let text = String::from_utf8_lossy(&r[1..]).into_owned();
    let types_s: Vec<&str> = if text.is_empty() {
        Vec::new()
    } else {
        text.split(',').map(str::trim).collect()
    };
    let mut refusal = RecipeRefusal {
        direction,
        names: names.iter().map(|s| s.to_string()).collect(),
        not_found: Vec::new(),
        in_use: Vec::new(),
        detail: None,
    };
    let said: Vec<String> = messages.iter().map(|m| m.message.clone()).collect();
    if types_s.len() != names.len() {
        refusal.detail = Some(format!(
            "{} types for {} names (reply {:?}, recipe id {id}){}",
            types_s.len(),
            names.len(),
            text,
            if said.is_empty() {
                String::new()
            } else {
                format!("; the controller said: {}", said.join(" / "))
            }
        ));
        return Err(RtdeError::Recipe(refusal));
    }
    let mut types = Vec::new();
    let mut unknown = Vec::new();
    for (n, t) in names.iter().zip(&types_s) {
        match (*t, RtdeType::parse(t)) {
            ("NOT_FOUND", _) => refusal.not_found.push(n.to_string()),
            ("IN_USE", _) => refusal.in_use.push(n.to_string()),
            (_, Some(t)) => types.push(t),
            (t, None) => unknown.push(format!("{n}: {t:?}")),
        }
    }
    if !unknown.is_empty() {
        return Err(RtdeError::Protocol(format!(
            "unknown types in the {direction} setup reply: {}",
            unknown.join("; ")
        )));
    }
    if refusal.not_found.is_empty() && refusal.in_use.is_empty() && id != 0 {
        let expected = if direction == "output" {
            FOLLOW_OUTPUTS
        } else {
            &[]
        };
        for (n, t) in names.iter().zip(&types) {
            if let Some((_, want)) = expected.iter().find(|(e, _)| e == n)
                && want != t
            {
                return Err(RtdeError::Protocol(format!(
                    "the controller gives {n} as {}, the RTDE guide as {}",
                    t.name(),
                    want.name()
                )));
            }
        }
        return Ok(Recipe {
            id,
            names: refusal.names,
            types,
        });
    }
    if refusal.not_found.is_empty() && refusal.in_use.is_empty() {
        refusal.detail = Some("every field was found but the recipe got no id".into());
    }
    if !said.is_empty() {
        let d = format!("the controller said: {}", said.join(" / "));
        refusal.detail = Some(match refusal.detail.take() {
            Some(x) => format!("{x}; {d}"),
            None => d,
        });
    }
    Err(RtdeError::Recipe(refusal))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn framing_round_trip_in_pieces() {
        let a = frame(TEXT_MESSAGE, b"hello").unwrap();
        assert_eq!(&a[..3], &[0, 8, b'M']);
        let b = frame(START, &[]).unwrap();
        let all: Vec<u8> = a.iter().chain(b.iter()).copied().collect();
        let mut d = Deframer::new();
        for chunk in all.chunks(2) {
            d.push(chunk);
        }
        assert_eq!(d.next_package().unwrap().unwrap().payload, b"hello");
        assert_eq!(d.next_package().unwrap().unwrap().kind, START);
        assert!(d.next_package().unwrap().is_none());
    }

    #[test]
    fn recipes_encode_and_decode_big_endian() {
        let r = Recipe {
            id: 3,
            names: vec!["a".into(), "b".into(), "c".into()],
            types: vec![RtdeType::Vector6d, RtdeType::Int32, RtdeType::Uint32],
        };
        let v = vec![
            Value::Vector6d([1.0, -2.0, 3.5, 0.0, 0.25, 6.0]),
            Value::Int32(-7),
            Value::Uint32(9),
        ];
        let p = r.encode(&v).unwrap();
        assert_eq!(p.len(), r.payload_size());
        assert_eq!(p[0], 3);
        assert_eq!(&p[1..9], &1.0f64.to_be_bytes());
        assert_eq!(r.decode(&p).unwrap(), v);
        assert!(r.decode(&p[..10]).is_err());
        let t = TextMessage {
            message: "m".into(),
            source: "src".into(),
            level: LEVEL_WARNING,
        };
        assert_eq!(TextMessage::decode(&t.encode()).unwrap(), t);
    }

    #[test]
    fn setup_replies_are_judged_by_their_types_not_an_assumed_id() {
        let reply = |id: u8, t: &str| {
            let mut r = vec![id];
            r.extend_from_slice(t.as_bytes());
            r
        };
        let names = ["timestamp", "actual_q"];
        // Any id the controller gives is the recipe's.
        let r = parse_setup_reply("output", &reply(7, "DOUBLE,VECTOR6D"), &names, &[]).unwrap();
        assert_eq!((r.id, r.types.len()), (7, 2));
        // Known types but no id: refused, with what the controller said.
        let said = [TextMessage {
            message: "output frequency 900 Hz".into(),
            source: "RTDE".into(),
            level: LEVEL_ERROR,
        }];
        let e = parse_setup_reply("output", &reply(0, "DOUBLE,VECTOR6D"), &names, &said)
            .unwrap_err()
            .to_string();
        assert!(e.contains("no id") && e.contains("900 Hz"), "{e}");
        // One type per name, or it is not this recipe's answer.
        let e = parse_setup_reply(
            "output",
            &reply(1, "DOUBLE,VECTOR6D,NOT_FOUND"),
            &names,
            &[],
        );
        assert!(
            matches!(e, Err(RtdeError::Recipe(r)) if r.detail.as_deref().unwrap_or("").contains("3 types for 2"))
        );
        let e = parse_setup_reply("input", &reply(0, "IN_USE,NOT_FOUND"), &names, &[]);
        match e {
            Err(RtdeError::Recipe(r)) => {
                assert_eq!(
                    (r.in_use, r.not_found),
                    (vec!["timestamp".into()], vec!["actual_q".into()])
                )
            }
            e => panic!("{e:?}"),
        }
        // A field the driver reads must have the guide's type.
        let e = parse_setup_reply("output", &reply(1, "UINT32"), &["robot_mode"], &[]);
        assert!(matches!(e, Err(RtdeError::Protocol(m)) if m.contains("robot_mode")));
        assert!(matches!(
            parse_setup_reply("output", &reply(1, "FLOAT"), &["x"], &[]),
            Err(RtdeError::Protocol(_))
        ));
        assert!(parse_setup_reply("output", &[], &names, &[]).is_err());
    }

    #[test]
    fn field_names_follow_the_guide() {
        assert_eq!(
            output_field_type("actual_TCP_pose"),
            Some(RtdeType::Vector6d)
        );
        assert_eq!(
            output_field_type("output_int_register_47"),
            Some(RtdeType::Int32)
        );
        assert_eq!(
            output_field_type("input_double_register_0"),
            Some(RtdeType::Double)
        );
        assert_eq!(
            output_field_type("output_bit_register_64"),
            Some(RtdeType::Bool)
        );
        for bad in [
            "output_int_register_48",
            "output_int_register_024",
            "output_int_register_+1",
            "output_int_register_",
            "output_bit_register_63",
            "actual_tcp_pose",
            "",
        ] {
            assert_eq!(output_field_type(bad), None, "{bad}");
        }
        assert_eq!(
            input_field_type("input_int_register_24"),
            Some(RtdeType::Int32)
        );
        assert_eq!(
            input_field_type("standard_digital_output"),
            Some(RtdeType::Uint8)
        );
        assert_eq!(input_field_type("actual_q"), None);
        assert_eq!(input_field_type("output_int_register_24"), None);
        for (n, t) in FOLLOW_OUTPUTS {
            assert_eq!(output_field_type(n), Some(*t), "{n}");
        }
        assert!(Value::decode(RtdeType::Vector6d, &[0; 47]).is_none());
    }
}
