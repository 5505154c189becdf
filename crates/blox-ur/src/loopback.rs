//! A loopback UR controller on 127.0.0.1 for tests, rehearsals and independent
//! clients (SDU's ur_rtde is checked against it by scripts/ur-rtde-test.sh): it
//! serves RTDE protocol 2 as the RTDE guide describes it (recipes with ids from 1,
//! `NOT_FOUND` / `IN_USE`, the frequency limit, every output field of the guide
//! with plausible values from a simulated UR5e), takes URScript on a
//! secondary-interface port (checking it is well-formed and recording it), answers
//! dashboard commands, and "runs" a received bloxnet program at a configurable
//! speed-up: moves interpolate the joints (straight moves through the crate's IK),
//! guarded descents feel contact, vacuum switches digital output bits, step and
//! status registers are written, captures wait for the host's acknowledgement in an
//! input register. Faults can be injected ([`Fault`]): a protective stop, an
//! emergency stop, a dropped RTDE connection, a stalled RTDE stream or a failed
//! secondary interface when a given step begins, every script refused, or a
//! dashboard that will not `play`. Ports are free ones unless
//! [`LoopbackConfig::ports`] fixes them.

use crate::dashboard;
use crate::rtde::{
    self, DATA_PACKAGE, Deframer, GET_URCONTROL_VERSION, LEVEL_ERROR, LEVEL_WARNING, PAUSE,
    Package, PackageError, REGISTERS, REQUEST_PROTOCOL_VERSION, Recipe, RtdeType, SETUP_INPUTS,
    SETUP_OUTPUTS, START, TEXT_MESSAGE, TextMessage, Value, register_index,
};
use blox_robot::kinematics::{Joints, Ur};
use blox_robot::math::{Pose, rotvec_from_mat};
use blox_robot::script_check::{strip_comment, validate_script};
use blox_robot::urscript::{REG_ACK, REG_STATUS, STATUS_CAPTURE, STATUS_RUNNING};
use glam::DVec3;
use std::collections::HashMap;
use std::io::{self, BufRead, BufReader, Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// What goes wrong on purpose. "At step N" faults strike once, when a program
/// first writes N into the step register, i.e. as step N begins (steps before it
/// are complete); a program run after it (a resume) passes step N unharmed.
#[derive(Clone, Debug, PartialEq)]
pub enum Fault {
    /// Safety mode PROTECTIVE_STOP (program paused, robot mode RUNNING) as soon as
    /// this step begins. `unlock protective stop` on the dashboard clears it.
    ProtectiveStopAtStep(i32),
    /// The robot's emergency stop is pressed as this step begins: safety mode
    /// ROBOT_EMERGENCY_STOP, robot mode POWER_OFF (the arm's power is cut), the
    /// program aborted (runtime STOPPED), a controller message.
    EmergencyStopAtStep(i32),
    /// Every RTDE connection is closed (and new ones refused) when this step begins.
    DropRtdeAtStep(i32),
    /// The RTDE stream stalls when this step begins: the connections stay open and
    /// answer requests, but no data package (nor text message) is sent any more;
    /// the program keeps running.
    StallRtdeAtStep(i32),
    /// The secondary interface fails when this step begins: the program it runs is
    /// aborted (runtime STOPPED, a controller message), and from then on port 30002
    /// closes every connection before reading a byte (scripts sent are lost).
    DropSecondaryAtStep(i32),
    /// Scripts are refused with this message.
    RejectScripts(String),
    /// Received programs are loaded but not started, and the dashboard answers
    /// `play` with `Failed to execute: play` (as a controller that cannot start a
    /// program does).
    RefusePlay,
}

/// Ports to bind on 127.0.0.1; 0 is a free one (the default, for parallel tests).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Ports {
    pub secondary: u16,
    pub rtde: u16,
    pub dashboard: u16,
}

#[derive(Clone, Debug, PartialEq)]
pub struct LoopbackConfig {
    pub controller_version: [u32; 4],
    pub fault: Option<Fault>,
    /// Simulated seconds per wall-clock second.
    pub speedup: f64,
    /// Simulated seconds each move takes.
    pub move_time_s: f64,
    pub remote_control: bool,
    pub start_joints: Joints,
    pub ports: Ports,
    /// Print every RTDE setup request, its reply and every dashboard command to
    /// stderr (to see what an unfamiliar client asks for).
    pub log_requests: bool,
}

impl Default for LoopbackConfig {
    fn default() -> Self {
        LoopbackConfig {
            controller_version: [5, 15, 0, 0],
            fault: None,
            speedup: 20.0,
            move_time_s: 0.4,
            remote_control: true,
            start_joints: blox_robot::workcell::Workcell::default().home(),
            ports: Ports::default(),
            log_requests: false,
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
enum Stmt {
    SetOutReg(u32, i32),
    SetTcp([f64; 6]),
    SetPayload(f64),
    MoveJ(Joints),
    MoveL([f64; 6]),
    Guarded { dir: [f64; 3], max: f64 },
    Vacuum(bool),
    Capture(i32),
    Sleep(f64),
}

struct Program {
    stmts: Vec<Stmt>,
    pc: usize,
    /// Simulated time spent in the current statement.
    elapsed: f64,
    from_q: Joints,
    from_tcp: Pose,
}

/// UR5e link masses (kg, UR's published dynamics), for the gravity torques behind
/// the current and moment outputs.
const LINK_MASS_KG: [f64; 6] = [3.761, 8.058, 2.846, 1.37, 1.3, 0.365];
/// Torque per ampere at each joint (gear included), roughly a UR5e's.
const NM_PER_A: [f64; 6] = [11.0, 11.0, 11.0, 8.0, 8.0, 8.0];
/// JOINT_RUNNING_MODE of the guide's joint modes.
const JOINT_RUNNING: i32 = 253;

struct Sim {
    cfg: LoopbackConfig,
    ur: Ur,
    tcp_offset: Pose,
    q: Joints,
    qd: Joints,
    qdd: Joints,
    /// TCP velocity: linear (m/s), then angular (rad/s), base frame.
    tcp_speed: [f64; 6],
    elbow_velocity: [f64; 3],
    force: [f64; 6],
    payload_kg: f64,
    robot_mode: i32,
    safety_mode: i32,
    runtime: u32,
    out_regs: [i32; REGISTERS],
    out_double: [f64; REGISTERS],
    /// Output bit registers 0-127.
    out_bits: u128,
    in_regs: [i32; REGISTERS],
    in_double: [f64; REGISTERS],
    /// Input bit registers 0-127.
    in_bits: u128,
    /// Digital outputs: bits 0-7 standard, 8-15 configurable, 16-17 tool.
    dout: u64,
    speed_fraction: f64,
    analog_out: [f64; 2],
    program: Option<Program>,
    paused: bool,
    time: f64,
    scripts: Vec<String>,
    rejected: Vec<String>,
    dashboard: Vec<String>,
    messages: Vec<TextMessage>,
    /// Text messages the RTDE clients sent.
    client_messages: Vec<TextMessage>,
    /// RTDE setup requests and replies, in order.
    rtde_log: Vec<String>,
    /// Which connection holds each input field (an input has one writer).
    input_owners: HashMap<String, u64>,
    connections: u64,
    drop_rtde: bool,
    /// [`Fault::StallRtdeAtStep`] struck: no data packages.
    rtde_stalled: bool,
    /// [`Fault::DropSecondaryAtStep`] struck: port 30002 hangs up at once.
    secondary_down: bool,
    /// An "at step" fault struck (it strikes once).
    fault_struck: bool,
    steps_seen: Vec<i32>,
}

/// The simulation, also after a thread panicked while holding it (its state is
/// still the last one written; a test's panic must not cascade into the servers).
fn lock(sim: &Mutex<Sim>) -> MutexGuard<'_, Sim> {
    sim.lock().unwrap_or_else(|e| e.into_inner())
}

impl Sim {
    fn tcp(&self) -> Pose {
        self.ur.fk(&self.q) * self.tcp_offset
    }

    fn elbow(&self) -> DVec3 {
        self.ur.fk_frames(&self.q)[2].pos
    }

    /// Joint torques holding the arm and payload against gravity (Nm).
    fn gravity_torques(&self) -> [f64; 6] {
        let f = self.ur.fk_frames(&self.q);
        let mut masses: Vec<(DVec3, f64)> = (0..6)
            .map(|i| ((f[i].pos + f[i + 1].pos) * 0.5, LINK_MASS_KG[i]))
            .collect();
        masses.push((self.tcp().pos, self.payload_kg));
        let g = DVec3::new(0.0, 0.0, -9.81);
        std::array::from_fn(|j| {
            let (axis, o) = (f[j].z_axis(), f[j].pos);
            // Link j and everything after it turn with joint j.
            -masses[j..]
                .iter()
                .map(|(p, m)| (*p - o).cross(g * *m).dot(axis))
                .sum::<f64>()
        })
    }

    fn currents(&self) -> [f64; 6] {
        let t = self.gravity_torques();
        std::array::from_fn(|i| t[i] / NM_PER_A[i])
    }

    fn safety_status_bits(&self) -> u32 {
        // Bits of the guide: 0 normal, 1 reduced, 2 protective stop, 3 recovery,
        // 4 safeguard stop, 5 system e-stop, 6 robot e-stop, 7 e-stop, 8 violation,
        // 9 fault, 10 stopped due to safety.
        let stopped = 1 << 10;
        match self.safety_mode {
            1 => 1,
            2 => 1 << 1,
            3 => 1 << 2 | stopped,
            4 => 1 << 3,
            5 => 1 << 4 | stopped,
            6 => 1 << 5 | 1 << 7 | stopped,
            7 => 1 << 6 | 1 << 7 | stopped,
            8 => 1 << 8 | stopped,
            9 => 1 << 9 | stopped,
            _ => 0,
        }
    }

    /// The value of any output field of the guide (`None` for a name it lacks).
    fn value(&self, name: &str) -> Option<Value> {
        use Value::*;
        let t = rtde::output_field_type(name)?;
        let reg = |prefix: &str| register_index(name, prefix);
        let bit = |bits: u128, i: usize| Bool(i < 128 && (bits >> i) & 1 == 1);
        if let Some(i) = reg("output_int_register_") {
            return self.out_regs.get(i).map(|v| Int32(*v));
        }
        if let Some(i) = reg("output_double_register_") {
            return self.out_double.get(i).map(|v| Double(*v));
        }
        if let Some(i) = reg("output_bit_register_") {
            return Some(bit(self.out_bits, i));
        }
        if let Some(i) = reg("input_int_register_") {
            return self.in_regs.get(i).map(|v| Int32(*v));
        }
        if let Some(i) = reg("input_double_register_") {
            return self.in_double.get(i).map(|v| Double(*v));
        }
        if let Some(i) = reg("input_bit_register_") {
            return Some(bit(self.in_bits, i));
        }
        let tcp = self.tcp();
        let f = self.force;
        let v = match name {
            "timestamp" => Double(self.time),
            "actual_q" | "target_q" => Vector6d(self.q),
            "actual_qd" | "target_qd" => Vector6d(self.qd),
            "target_qdd" => Vector6d(self.qdd),
            "target_current" | "actual_current" | "joint_control_output" => {
                Vector6d(self.currents())
            }
            "actual_current_window" => Vector6d([0.3; 6]),
            "target_moment" => Vector6d(self.gravity_torques()),
            "actual_TCP_pose" | "target_TCP_pose" => Vector6d(tcp.to_ur()),
            "actual_TCP_speed" | "target_TCP_speed" => Vector6d(self.tcp_speed),
            "actual_TCP_force" | "ft_raw_wrench" => Vector6d(f),
            "tcp_force_scalar" => Double((f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt()),
            "actual_digital_input_bits" => Uint64(0),
            "actual_digital_output_bits" => Uint64(self.dout),
            "joint_temperatures" => Vector6d([31.5, 32.8, 33.1, 35.0, 35.4, 36.0]),
            "actual_execution_time" => Double(0.35),
            "robot_mode" => Int32(self.robot_mode),
            "joint_mode" => Vector6Int32([JOINT_RUNNING; 6]),
            "safety_mode" | "safety_status" => Int32(self.safety_mode),
            "safety_status_bits" => Uint32(self.safety_status_bits()),
            "runtime_state" => Uint32(self.runtime),
            "robot_status_bits" => {
                // Bit 0 power on, bit 1 program running.
                let running = self.runtime == rtde::RUNTIME_PLAYING;
                Uint32(1 | (running as u32) << 1)
            }
            // At rest the accelerometer feels the table pushing up, in tool axes.
            "actual_tool_accelerometer" => {
                let a = tcp.rot.transpose() * DVec3::new(0.0, 0.0, 9.81);
                Vector3d(a.to_array())
            }
            "speed_scaling" => Double(1.0),
            "target_speed_fraction" => Double(self.speed_fraction),
            "actual_momentum" => {
                let v = DVec3::new(self.tcp_speed[0], self.tcp_speed[1], self.tcp_speed[2]);
                Double(v.length() * (LINK_MASS_KG.iter().sum::<f64>() * 0.5 + self.payload_kg))
            }
            "actual_main_voltage" => Double(48.1),
            "actual_robot_voltage" => Double(47.9),
            "actual_robot_current" => {
                Double(0.6 + self.currents().iter().map(|c| c.abs()).sum::<f64>() * 0.1)
            }
            "actual_joint_voltage" => Vector6d([47.8; 6]),
            "elbow_position" => Vector3d(self.elbow().to_array()),
            "elbow_velocity" => Vector3d(self.elbow_velocity),
            "standard_analog_output0" => Double(self.analog_out[0]),
            "standard_analog_output1" => Double(self.analog_out[1]),
            "io_current" => Double(0.05),
            "tool_mode" => Uint32(JOINT_RUNNING as u32),
            "tool_output_voltage" => Int32(24),
            "tool_temperature" => Double(34.5),
            "output_bit_registers0_to_31" => Uint32(self.out_bits as u32),
            "output_bit_registers32_to_63" => Uint32((self.out_bits >> 32) as u32),
            "input_bit_registers0_to_31" => Uint32(self.in_bits as u32),
            "input_bit_registers32_to_63" => Uint32((self.in_bits >> 32) as u32),
            "payload" => Double(self.payload_kg),
            "script_control_line" => {
                Uint32(self.program.as_ref().map(|p| p.pc as u32 + 1).unwrap_or(0))
            }
            // Zero on an idle cell: analog inputs, euromap, tool analog, ratios, the
            // payload's centre of gravity and inertia (not set by bloxnet programs).
            _ => Value::zero(t),
        };
        Some(v)
    }

    /// Applies one input data package (masks first: a masked output changes only
    /// where its mask has a bit).
    fn apply_inputs(&mut self, names: &[String], vals: &[Value]) {
        let get = |n: &str| names.iter().position(|x| x == n).map(|i| &vals[i]);
        let u8_of = |n: &str| match get(n) {
            Some(Value::Uint8(b)) => Some(*b),
            _ => None,
        };
        for (mask, value, shift) in [
            ("standard_digital_output_mask", "standard_digital_output", 0),
            (
                "configurable_digital_output_mask",
                "configurable_digital_output",
                8,
            ),
            ("tool_digital_output_mask", "tool_digital_output", 16),
        ] {
            if let (Some(m), Some(v)) = (u8_of(mask), u8_of(value)) {
                let (m, v) = ((m as u64) << shift, (v as u64) << shift);
                self.dout = (self.dout & !m) | (v & m);
            }
        }
        if let (Some(Value::Uint32(m)), Some(Value::Double(f))) =
            (get("speed_slider_mask"), get("speed_slider_fraction"))
            && m & 1 == 1
        {
            self.speed_fraction = f.clamp(0.0, 1.0);
        }
        if let Some(m) = u8_of("standard_analog_output_mask") {
            for (i, n) in ["standard_analog_output_0", "standard_analog_output_1"]
                .iter()
                .enumerate()
            {
                if let Some(Value::Double(x)) = get(n)
                    && m >> i & 1 == 1
                {
                    self.analog_out[i] = *x;
                }
            }
        }
        for (n, v) in names.iter().zip(vals) {
            match (n.as_str(), v) {
                ("input_bit_registers0_to_31", Value::Uint32(w)) => {
                    self.in_bits = (self.in_bits & !0xffff_ffff) | *w as u128
                }
                ("input_bit_registers32_to_63", Value::Uint32(w)) => {
                    self.in_bits = (self.in_bits & !(0xffff_ffffu128 << 32)) | (*w as u128) << 32
                }
                // Used by a real controller only after a script's
                // ft_rtde_input_enable, which bloxnet programs never call.
                ("external_force_torque", _) => {}
                (_, Value::Int32(x)) => {
                    if let Some(r) = register_index(n, "input_int_register_")
                        .and_then(|i| self.in_regs.get_mut(i))
                    {
                        *r = *x;
                    }
                }
                (_, Value::Double(x)) => {
                    if let Some(r) = register_index(n, "input_double_register_")
                        .and_then(|i| self.in_double.get_mut(i))
                    {
                        *r = *x;
                    }
                }
                (_, Value::Bool(b)) => {
                    if let Some(i) = register_index(n, "input_bit_register_").filter(|i| *i < 128) {
                        self.in_bits = (self.in_bits & !(1u128 << i)) | (*b as u128) << i;
                    }
                }
                _ => {}
            }
        }
    }

    fn load(&mut self, text: &str) {
        self.scripts.push(text.to_owned());
        if let Some(Fault::RejectScripts(m)) = &self.cfg.fault {
            let m = m.clone();
            self.rejected.push(m.clone());
            self.message(&m, rtde::LEVEL_ERROR);
            return;
        }
        match validate_script(text) {
            Err(e) => {
                self.rejected.push(e.to_string());
                self.message(
                    &format!("syntax error in the received script: {e}"),
                    rtde::LEVEL_ERROR,
                );
            }
            Ok(_) => {
                let stmts = parse_top_level(text);
                self.program = Some(Program {
                    stmts,
                    pc: 0,
                    elapsed: 0.0,
                    from_q: self.q,
                    from_tcp: self.tcp(),
                });
                if self.cfg.fault == Some(Fault::RefusePlay) {
                    // Loaded, not started: it waits for a `play` that is refused.
                    self.paused = true;
                    self.runtime = rtde::RUNTIME_STOPPED;
                    self.message(
                        "the program was loaded but not started (loopback fault: play refused)",
                        rtde::LEVEL_WARNING,
                    );
                } else {
                    self.paused = false;
                    self.runtime = rtde::RUNTIME_PLAYING;
                }
            }
        }
    }

    /// Injects the configured fault if it strikes as step `n` begins.
    fn fault_at_step(&mut self, n: i32) {
        let at = match self.cfg.fault {
            Some(
                Fault::ProtectiveStopAtStep(s)
                | Fault::EmergencyStopAtStep(s)
                | Fault::DropRtdeAtStep(s)
                | Fault::StallRtdeAtStep(s)
                | Fault::DropSecondaryAtStep(s),
            ) => s,
            _ => return,
        };
        if self.fault_struck || at != n {
            return;
        }
        self.fault_struck = true;
        match self.cfg.fault {
            Some(Fault::ProtectiveStopAtStep(_)) => {
                self.safety_mode = rtde::SAFETY_PROTECTIVE_STOP;
                self.runtime = 4; // PAUSED
                self.paused = true;
                self.message(
                    "C153A0: protective stop (loopback fault)",
                    rtde::LEVEL_ERROR,
                );
            }
            Some(Fault::EmergencyStopAtStep(_)) => {
                self.safety_mode = rtde::SAFETY_ROBOT_EMERGENCY_STOP;
                self.robot_mode = rtde::ROBOT_MODE_POWER_OFF;
                self.abort("robot emergency stop pressed (loopback fault)");
            }
            Some(Fault::DropRtdeAtStep(_)) => self.drop_rtde = true,
            Some(Fault::StallRtdeAtStep(_)) => self.rtde_stalled = true,
            Some(Fault::DropSecondaryAtStep(_)) => {
                self.secondary_down = true;
                self.abort("secondary interface failed: the program was aborted (loopback fault)");
            }
            _ => {}
        }
    }

    /// Ends the running program at once (a stop the controller makes itself).
    fn abort(&mut self, why: &str) {
        self.program = None;
        self.paused = false;
        self.runtime = rtde::RUNTIME_STOPPED;
        self.qd = [0.0; 6];
        self.message(why, rtde::LEVEL_ERROR);
    }

    fn message(&mut self, m: &str, level: u8) {
        self.messages.push(TextMessage {
            message: m.to_owned(),
            source: "loopback".into(),
            level,
        });
    }

    /// Advances `dt` simulated seconds and updates the velocities the outputs show.
    fn tick(&mut self, dt: f64) {
        let (q0, qd0, tcp0, elbow0) = (self.q, self.qd, self.tcp(), self.elbow());
        self.advance(dt);
        if dt > 0.0 {
            let qd: Joints = std::array::from_fn(|i| (self.q[i] - q0[i]) / dt);
            self.qdd = std::array::from_fn(|i| (qd[i] - qd0[i]) / dt);
            self.qd = qd;
            let tcp = self.tcp();
            let v = (tcp.pos - tcp0.pos) / dt;
            let w = rotvec_from_mat(&(tcp.rot * tcp0.rot.transpose())) / dt;
            self.tcp_speed = [v.x, v.y, v.z, w.x, w.y, w.z];
            self.elbow_velocity = ((self.elbow() - elbow0) / dt).to_array();
        }
    }

    /// Advances the program by `dt` simulated seconds.
    fn advance(&mut self, dt: f64) {
        self.time += dt;
        // The contact force decays after a guarded descent.
        for f in &mut self.force {
            *f *= 0.5;
        }
        if self.paused || self.safety_mode != rtde::SAFETY_NORMAL {
            return;
        }
        let Some(mut p) = self.program.take() else {
            return;
        };
        let mut budget = dt;
        while budget > 0.0 && p.pc < p.stmts.len() {
            let stmt = p.stmts[p.pc].clone();
            let move_t = self.cfg.move_time_s;
            let done = match stmt {
                Stmt::SetOutReg(r, v) => {
                    if let Some(x) = self.out_regs.get_mut(r as usize) {
                        *x = v;
                    }
                    // 0 is the program's reset of the register, not a step.
                    if r == blox_robot::urscript::REG_STEP && v >= 1 {
                        self.steps_seen.push(v);
                        self.fault_at_step(v);
                    }
                    true
                }
                Stmt::SetTcp(t) => {
                    self.tcp_offset = Pose::from_ur(t);
                    true
                }
                Stmt::SetPayload(m) => {
                    self.payload_kg = m;
                    true
                }
                Stmt::Vacuum(on) => {
                    // Digital output 0 is the vacuum in the default workcell.
                    if on {
                        self.dout |= 1;
                    } else {
                        self.dout &= !1;
                    }
                    true
                }
                Stmt::Sleep(t) => {
                    let used = budget.min(t - p.elapsed);
                    p.elapsed += used;
                    budget -= used;
                    p.elapsed >= t - 1e-12
                }
                Stmt::MoveJ(q) => {
                    let used = budget.min(move_t - p.elapsed);
                    p.elapsed += used;
                    budget -= used;
                    let t = (p.elapsed / move_t).min(1.0);
                    self.q = std::array::from_fn(|i| p.from_q[i] + (q[i] - p.from_q[i]) * t);
                    t >= 1.0
                }
                Stmt::MoveL(target) => {
                    let used = budget.min(move_t - p.elapsed);
                    p.elapsed += used;
                    budget -= used;
                    let t = (p.elapsed / move_t).min(1.0);
                    let pose = p.from_tcp.lerp(&Pose::from_ur(target), t);
                    self.follow(&pose);
                    t >= 1.0
                }
                Stmt::Guarded { dir, max } => {
                    let used = budget.min(move_t - p.elapsed);
                    p.elapsed += used;
                    budget -= used;
                    let t = (p.elapsed / move_t).min(1.0);
                    // Contact halfway: the planner's guarded moves are pre-contact
                    // distance plus an equal overshoot.
                    let d = glam::DVec3::from_array(dir) * (max / 2.0 * t);
                    let mut pose = p.from_tcp;
                    pose.pos += d;
                    self.follow(&pose);
                    if t >= 1.0 {
                        self.force = [0.0, 0.0, 15.0, 0.0, 0.0, 0.0];
                    }
                    t >= 1.0
                }
                Stmt::Capture(step) => {
                    self.out_regs[REG_STATUS as usize] = STATUS_CAPTURE;
                    if self.in_regs[REG_ACK as usize] == step {
                        self.out_regs[REG_STATUS as usize] = STATUS_RUNNING;
                        true
                    } else {
                        budget = 0.0;
                        false
                    }
                }
            };
            if done {
                p.pc += 1;
                p.elapsed = 0.0;
                p.from_q = self.q;
                p.from_tcp = self.tcp();
            }
            if self.paused || self.runtime == rtde::RUNTIME_STOPPED {
                break;
            }
        }
        if self.runtime == rtde::RUNTIME_STOPPED && p.pc < p.stmts.len() {
            // Aborted by a fault while running: the program is gone.
            return;
        }
        if p.pc >= p.stmts.len() {
            self.runtime = rtde::RUNTIME_STOPPED;
        } else {
            self.program = Some(p);
        }
    }

    fn follow(&mut self, tcp: &Pose) {
        let flange = *tcp * self.tcp_offset.inverse();
        if let Ok(q) = self.ur.ik_nearest(&flange, &self.q) {
            self.q = q;
        }
    }
}

/// Numbers in the first `open`...`]` group of `s` (e.g. `p[` or `[`).
fn numbers_after(s: &str, open: &str) -> Option<Vec<f64>> {
    let i = s.find(open)? + open.len();
    let j = s[i..].find(']')? + i;
    s[i..j]
        .split(',')
        .map(|x| x.trim().parse::<f64>().ok())
        .collect()
}

fn call_args(s: &str, name: &str) -> Option<Vec<String>> {
    let i = s.find(&format!("{name}("))? + name.len() + 1;
    let j = s.rfind(')')?;
    Some(s[i..j].split(',').map(|x| x.trim().to_owned()).collect())
}

/// The main program's top-level statements the loopback acts on.
fn parse_top_level(text: &str) -> Vec<Stmt> {
    let mut out = Vec::new();
    let mut depth = 0usize;
    for raw in text.lines() {
        let line = strip_comment(raw).trim();
        if line.is_empty() {
            continue;
        }
        let word = line
            .split(|c: char| !c.is_alphanumeric() && c != '_')
            .next()
            .unwrap_or("");
        let top = depth == 1;
        if top {
            if line.starts_with("write_output_integer_register(") {
                if let Some(a) = call_args(line, "write_output_integer_register")
                    && let (Some(r), Some(v)) = (
                        a.first().and_then(|x| x.parse().ok()),
                        a.get(1).and_then(|x| x.parse().ok()),
                    )
                {
                    out.push(Stmt::SetOutReg(r, v));
                }
            } else if line.starts_with("set_tcp(") {
                if let Some(v) = numbers_after(line, "p[")
                    && v.len() == 6
                {
                    out.push(Stmt::SetTcp(std::array::from_fn(|i| v[i])));
                }
            } else if line.starts_with("set_payload(") {
                if let Some(a) = call_args(line, "set_payload")
                    && let Some(m) = a.first().and_then(|x| x.parse::<f64>().ok())
                {
                    out.push(Stmt::SetPayload(m));
                }
            } else if line.starts_with("movej(") {
                if let Some(v) = numbers_after(line, "[")
                    && v.len() == 6
                {
                    out.push(Stmt::MoveJ(std::array::from_fn(|i| v[i])));
                }
            } else if line.starts_with("movel(") {
                if let Some(v) = numbers_after(line, "p[")
                    && v.len() == 6
                {
                    out.push(Stmt::MoveL(std::array::from_fn(|i| v[i])));
                }
            } else if line.starts_with("if not bx_guarded(") {
                let dir = numbers_after(line, "[");
                let rest = &line[line.find(']').unwrap_or(0) + 1..];
                let max = rest
                    .split(',')
                    .nth(1)
                    .and_then(|x| x.trim().parse::<f64>().ok());
                if let (Some(d), Some(m)) = (dir, max)
                    && d.len() == 3
                {
                    out.push(Stmt::Guarded {
                        dir: [d[0], d[1], d[2]],
                        max: m,
                    });
                }
            } else if line.starts_with("bx_vacuum_on(") {
                out.push(Stmt::Vacuum(true));
            } else if line.starts_with("bx_vacuum_off(") {
                out.push(Stmt::Vacuum(false));
            } else if line.starts_with("bx_capture(") {
                if let Some(a) = call_args(line, "bx_capture")
                    && let Some(s) = a.first().and_then(|x| x.parse().ok())
                {
                    out.push(Stmt::Capture(s));
                }
            } else if line.starts_with("sleep(")
                && let Some(a) = call_args(line, "sleep")
                && let Some(t) = a.first().and_then(|x| x.parse().ok())
            {
                out.push(Stmt::Sleep(t));
            }
        }
        match word {
            "def" | "while" | "if" | "for" | "thread" => depth += 1,
            "end" => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    out
}

/// A running loopback controller; dropped, it shuts down.
pub struct Loopback {
    pub secondary: SocketAddr,
    pub rtde: SocketAddr,
    pub dashboard: SocketAddr,
    sim: Arc<Mutex<Sim>>,
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
}

fn listener(port: u16) -> io::Result<TcpListener> {
    let l = TcpListener::bind(("127.0.0.1", port))
        .map_err(|e| io::Error::new(e.kind(), format!("binding 127.0.0.1:{port}: {e}")))?;
    l.set_nonblocking(true)?;
    Ok(l)
}

fn accept_loop(
    l: TcpListener,
    stop: Arc<AtomicBool>,
    sim: Arc<Mutex<Sim>>,
    handle: fn(TcpStream, Arc<Mutex<Sim>>, Arc<AtomicBool>),
) -> JoinHandle<()> {
    std::thread::spawn(move || {
        let mut conns: Vec<JoinHandle<()>> = Vec::new();
        while !stop.load(Ordering::Relaxed) {
            match l.accept() {
                Ok((s, _)) => {
                    let _ = s.set_nonblocking(false);
                    let (sim, stop) = (sim.clone(), stop.clone());
                    conns.push(std::thread::spawn(move || handle(s, sim, stop)));
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                    std::thread::sleep(Duration::from_millis(1))
                }
                Err(_) => std::thread::sleep(Duration::from_millis(1)),
            }
        }
        for c in conns {
            let _ = c.join();
        }
    })
}

fn handle_secondary(mut s: TcpStream, sim: Arc<Mutex<Sim>>, stop: Arc<AtomicBool>) {
    if lock(&sim).secondary_down {
        // Hung up before reading: the sender's bytes are lost (or it sees a reset).
        let _ = s.shutdown(Shutdown::Both);
        return;
    }
    let _ = s.set_read_timeout(Some(Duration::from_millis(5)));
    let mut text = Vec::new();
    let mut buf = [0u8; 8192];
    let t0 = Instant::now();
    loop {
        if stop.load(Ordering::Relaxed) || t0.elapsed() > Duration::from_secs(10) {
            return;
        }
        match s.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => text.extend_from_slice(&buf[..n]),
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                ) => {}
            Err(_) => return,
        }
    }
    let text = String::from_utf8_lossy(&text).into_owned();
    lock(&sim).load(&text);
}

/// The reply a UR dashboard server gives to `cmd`.
fn dashboard_reply(sim: &mut Sim, cmd: &str) -> String {
    let v = sim.cfg.controller_version;
    match cmd {
        "robotmode" => format!("Robotmode: {}", rtde::robot_mode_name(sim.robot_mode)),
        "safetystatus" => format!("Safetystatus: {}", rtde::safety_mode_name(sim.safety_mode)),
        "safetymode" => format!("Safetymode: {}", rtde::safety_mode_name(sim.safety_mode)),
        "programState" => match &sim.program {
            Some(_) if sim.runtime == rtde::RUNTIME_STOPPED => "STOPPED bloxnet_program".into(),
            Some(_) if sim.paused => "PAUSED bloxnet_program".into(),
            Some(_) => "PLAYING bloxnet_program".into(),
            None => "STOPPED <unnamed>".into(),
        },
        "running" => format!("Program running: {}", sim.program.is_some() && !sim.paused),
        "is in remote control" => sim.cfg.remote_control.to_string(),
        "PolyscopeVersion" => format!(
            "URSoftware {}.{}.{}.{} (bloxnet loopback)",
            v[0], v[1], v[2], v[3]
        ),
        "get robot model" => "UR5".into(),
        "get serial number" => "20235500001".into(),
        "get loaded program" => "No program loaded".into(),
        "stop" => {
            if sim.program.take().is_some() {
                sim.runtime = rtde::RUNTIME_STOPPED;
                sim.paused = false;
                "Stopped".into()
            } else {
                "Failed to execute: stop".into()
            }
        }
        "play" => {
            if sim.cfg.fault == Some(Fault::RefusePlay) {
                "Failed to execute: play".into()
            } else if sim.program.is_some() && sim.safety_mode == rtde::SAFETY_NORMAL {
                sim.paused = false;
                sim.runtime = rtde::RUNTIME_PLAYING;
                "Starting program".into()
            } else {
                "Failed to execute: play".into()
            }
        }
        "pause" => {
            sim.paused = true;
            "Pausing program".into()
        }
        "unlock protective stop" => {
            sim.safety_mode = rtde::SAFETY_NORMAL;
            "Protective stop releasing".into()
        }
        "close safety popup" => "closing safety popup".into(),
        "quit" => "Disconnected".into(),
        other => format!("could not understand: '{other}'"),
    }
}

fn handle_dashboard(s: TcpStream, sim: Arc<Mutex<Sim>>, stop: Arc<AtomicBool>) {
    let _ = s.set_read_timeout(Some(Duration::from_millis(5)));
    let mut w = match s.try_clone() {
        Ok(w) => w,
        Err(_) => return,
    };
    if w.write_all(b"Connected: Universal Robots Dashboard Server\n")
        .is_err()
    {
        return;
    }
    let mut r = BufReader::new(s);
    let mut line = Vec::new();
    while !stop.load(Ordering::Relaxed) {
        match r.read_until(b'\n', &mut line) {
            Ok(0) => return,
            Ok(_) => {}
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                ) =>
            {
                continue;
            }
            Err(_) => return,
        }
        if !line.ends_with(b"\n") {
            continue;
        }
        // Bytes, not UTF-8: a stray byte must not end the session.
        let cmd = String::from_utf8_lossy(&line).trim().to_owned();
        line.clear();
        let reply = {
            let mut sim = lock(&sim);
            sim.dashboard.push(cmd.clone());
            if sim.cfg.log_requests {
                eprintln!("loopback dashboard: {cmd:?}");
            }
            dashboard_reply(&mut sim, &cmd)
        };
        if w.write_all(format!("{reply}\n").as_bytes()).is_err() || cmd == "quit" {
            return;
        }
    }
}

/// Frees the inputs a connection held when it ends, however it ends.
struct InputClaims {
    sim: Arc<Mutex<Sim>>,
    conn: u64,
}

impl Drop for InputClaims {
    fn drop(&mut self) {
        lock(&self.sim).input_owners.retain(|_, c| *c != self.conn);
    }
}

/// One RTDE connection, as the controller keeps it.
struct RtdeSession {
    conn: u64,
    /// Protocol 2 agreed (the loopback speaks only 2).
    negotiated: bool,
    output: Option<Recipe>,
    period: Duration,
    inputs: Vec<Recipe>,
    streaming: bool,
    next: Instant,
    /// Controller messages already sent (a new connection gets only new ones).
    sent_messages: usize,
}

type Replies = Vec<(u8, Vec<u8>)>;

fn text(level: u8, message: &str) -> (u8, Vec<u8>) {
    let m = TextMessage {
        message: message.to_owned(),
        source: "RTDE".into(),
        level,
    };
    (TEXT_MESSAGE, m.encode())
}

/// Recipe names as the controller reads them: split at commas; the empty piece
/// after a trailing comma is dropped (ur_rtde always sends one, and real
/// controllers accept it), any other empty name is NOT_FOUND.
fn split_names(b: &[u8]) -> Vec<String> {
    let mut v: Vec<String> = String::from_utf8_lossy(b)
        .split(',')
        .map(str::to_owned)
        .collect();
    if v.last().is_some_and(|n| n.is_empty()) {
        v.pop();
    }
    v
}

/// A setup reply: recipe id (0: no recipe) and the types.
fn setup_reply(kind: u8, id: u8, types: &str) -> (u8, Vec<u8>) {
    let mut r = vec![id];
    r.extend_from_slice(types.as_bytes());
    (kind, r)
}

fn describe_request(p: &Package) -> Option<String> {
    let names = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
    Some(match p.kind {
        REQUEST_PROTOCOL_VERSION => format!("V {:?}", p.payload),
        GET_URCONTROL_VERSION => "v".into(),
        SETUP_OUTPUTS if p.payload.len() >= 8 => {
            let f = f64::from_be_bytes(std::array::from_fn(|i| p.payload[i]));
            format!("O {f} Hz {}", names(&p.payload[8..]))
        }
        SETUP_OUTPUTS => format!("O (short) {:?}", p.payload),
        SETUP_INPUTS => format!("I {}", names(&p.payload)),
        START => "S".into(),
        PAUSE => "P".into(),
        TEXT_MESSAGE => format!("M {}", names(&p.payload)),
        DATA_PACKAGE => return None,
        k => format!("unknown package type {k}"),
    })
}

impl RtdeSession {
    /// The replies (text messages first, then the answer) to one client package.
    fn handle(&mut self, sim: &Mutex<Sim>, p: &Package) -> Replies {
        match p.kind {
            REQUEST_PROTOCOL_VERSION => {
                let ok = p.payload.len() == 2
                    && u16::from_be_bytes([p.payload[0], p.payload[1]]) == rtde::PROTOCOL_VERSION;
                if ok {
                    self.negotiated = true;
                }
                vec![(REQUEST_PROTOCOL_VERSION, vec![ok as u8])]
            }
            GET_URCONTROL_VERSION => {
                let v = lock(sim).cfg.controller_version;
                vec![(
                    GET_URCONTROL_VERSION,
                    v.iter().flat_map(|x| x.to_be_bytes()).collect(),
                )]
            }
            SETUP_OUTPUTS => self.setup_outputs(sim, &p.payload),
            SETUP_INPUTS => self.setup_inputs(sim, &p.payload),
            START => {
                if self.negotiated && self.output.is_some() {
                    self.streaming = true;
                    self.next = Instant::now();
                    vec![(START, vec![1])]
                } else {
                    vec![
                        text(LEVEL_ERROR, "start refused: no valid output recipe"),
                        (START, vec![0]),
                    ]
                }
            }
            PAUSE => {
                self.streaming = false;
                vec![(PAUSE, vec![1])]
            }
            DATA_PACKAGE => self.inputs_package(sim, &p.payload),
            TEXT_MESSAGE => match TextMessage::decode(&p.payload) {
                Ok(m) => {
                    lock(sim).client_messages.push(m);
                    Vec::new()
                }
                Err(e) => vec![text(LEVEL_ERROR, &e.to_string())],
            },
            k => vec![text(LEVEL_ERROR, &format!("unknown package type {k}"))],
        }
    }

    /// Why a setup cannot be taken now, whatever its names.
    fn setup_blocked(&self, names_len: usize) -> Option<String> {
        if !self.negotiated {
            Some("request protocol version 2 first (this controller speaks only 2)".into())
        } else if self.streaming {
            Some("setup while the synchronization runs: pause first".into())
        } else if names_len > rtde::MAX_RECIPE_NAMES_BYTES {
            Some(format!(
                "the names take {names_len} bytes, at most {} are allowed",
                rtde::MAX_RECIPE_NAMES_BYTES
            ))
        } else {
            None
        }
    }

    fn setup_outputs(&mut self, sim: &Mutex<Sim>, payload: &[u8]) -> Replies {
        let refuse = |why: &str, types: &str| {
            vec![
                text(LEVEL_ERROR, &format!("output setup refused: {why}")),
                setup_reply(SETUP_OUTPUTS, 0, types),
            ]
        };
        if payload.len() < 8 {
            return refuse("the payload must begin with the frequency (a double)", "");
        }
        let f = f64::from_be_bytes(std::array::from_fn(|i| payload[i]));
        let raw = &payload[8..];
        if let Some(why) = self.setup_blocked(raw.len()) {
            return refuse(&why, "");
        }
        let names = split_names(raw);
        if names.is_empty() {
            return refuse("no field names", "");
        }
        let types: Vec<Option<RtdeType>> =
            names.iter().map(|n| rtde::output_field_type(n)).collect();
        let text_types = types
            .iter()
            .map(|t| t.map(|t| t.name()).unwrap_or("NOT_FOUND"))
            .collect::<Vec<_>>()
            .join(",");
        let Some(types) = types.into_iter().collect::<Option<Vec<_>>>() else {
            return vec![setup_reply(SETUP_OUTPUTS, 0, &text_types)];
        };
        let max = rtde::max_frequency(lock(sim).cfg.controller_version[0]);
        if !(f.is_finite() && (1.0..=max).contains(&f)) {
            return refuse(
                &format!("output frequency {f} Hz (allowed: 1 to {max} Hz)"),
                &text_types,
            );
        }
        // One output recipe per connection: a new setup replaces it.
        self.output = Some(Recipe {
            id: 1,
            names,
            types,
        });
        self.period = Duration::from_secs_f64(1.0 / f);
        vec![setup_reply(SETUP_OUTPUTS, 1, &text_types)]
    }

    fn setup_inputs(&mut self, sim: &Mutex<Sim>, payload: &[u8]) -> Replies {
        let refuse = |why: &str, types: &str| {
            vec![
                text(LEVEL_ERROR, &format!("input setup refused: {why}")),
                setup_reply(SETUP_INPUTS, 0, types),
            ]
        };
        if let Some(why) = self.setup_blocked(payload.len()) {
            return refuse(&why, "");
        }
        let names = split_names(payload);
        if names.is_empty() {
            return refuse("no field names", "");
        }
        let mut sim = lock(sim);
        // An input has one writer: fields another connection's recipe holds are
        // IN_USE; this connection's own recipes may share fields (ur_rtde's control
        // interface shares its command register across recipes).
        let answers: Vec<Result<RtdeType, &str>> = names
            .iter()
            .map(|n| match rtde::input_field_type(n) {
                None => Err("NOT_FOUND"),
                Some(_) if sim.input_owners.get(n).is_some_and(|c| *c != self.conn) => {
                    Err("IN_USE")
                }
                Some(t) => Ok(t),
            })
            .collect();
        let text_types = answers
            .iter()
            .map(|a| match a {
                Ok(t) => t.name(),
                Err(e) => e,
            })
            .collect::<Vec<_>>()
            .join(",");
        let Ok(types) = answers.into_iter().collect::<Result<Vec<_>, _>>() else {
            return vec![setup_reply(SETUP_INPUTS, 0, &text_types)];
        };
        if self.inputs.len() >= rtde::MAX_INPUT_RECIPES {
            drop(sim);
            return refuse(
                &format!("at most {} input recipes", rtde::MAX_INPUT_RECIPES),
                &text_types,
            );
        }
        for n in &names {
            sim.input_owners.insert(n.clone(), self.conn);
        }
        let id = self.inputs.len() as u8 + 1;
        self.inputs.push(Recipe { id, names, types });
        vec![setup_reply(SETUP_INPUTS, id, &text_types)]
    }

    fn inputs_package(&mut self, sim: &Mutex<Sim>, payload: &[u8]) -> Replies {
        let Some(&id) = payload.first() else {
            return vec![text(LEVEL_ERROR, "an empty data package")];
        };
        let Some(rec) = self.inputs.iter().find(|r| r.id == id) else {
            return vec![text(
                LEVEL_ERROR,
                &format!(
                    "data package for input recipe {id}, which this connection has not set up"
                ),
            )];
        };
        if !self.streaming {
            return vec![text(
                LEVEL_WARNING,
                "input data package while the synchronization is paused: ignored",
            )];
        }
        match rec.decode(payload) {
            Ok(vals) => {
                lock(sim).apply_inputs(&rec.names, &vals);
                Vec::new()
            }
            Err(e) => vec![text(LEVEL_ERROR, &format!("input recipe {id}: {e}"))],
        }
    }

    /// The data package (and new controller messages) due now, if streaming.
    fn due(&mut self, sim: &Mutex<Sim>) -> Result<Replies, PackageError> {
        let now = Instant::now();
        let Some(rec) = self
            .output
            .as_ref()
            .filter(|_| self.streaming && now >= self.next)
        else {
            return Ok(Vec::new());
        };
        if lock(sim).rtde_stalled {
            // Stalled: the connection stays open, nothing more comes.
            return Ok(Vec::new());
        }
        self.next += self.period;
        // Behind by more than a period: skip packages, as a busy controller does.
        if self.next < now {
            self.next = now + self.period;
        }
        let sim = lock(sim);
        let vals: Vec<Value> = rec
            .names
            .iter()
            .zip(&rec.types)
            .map(|(n, t)| {
                sim.value(n)
                    .filter(|v| v.kind() == *t)
                    .unwrap_or_else(|| Value::zero(*t))
            })
            .collect();
        let mut out: Replies = sim.messages[self.sent_messages.min(sim.messages.len())..]
            .iter()
            .map(|m| (TEXT_MESSAGE, m.encode()))
            .collect();
        self.sent_messages = sim.messages.len();
        out.push((DATA_PACKAGE, rec.encode(&vals)?));
        Ok(out)
    }
}

fn handle_rtde(s: TcpStream, sim: Arc<Mutex<Sim>>, stop: Arc<AtomicBool>) {
    let (conn, sent_messages, log) = {
        let mut g = lock(&sim);
        if g.drop_rtde {
            return;
        }
        g.connections += 1;
        (g.connections, g.messages.len(), g.cfg.log_requests)
    };
    let _claims = InputClaims {
        sim: sim.clone(),
        conn,
    };
    let _ = s.set_read_timeout(Some(Duration::from_millis(1)));
    let _ = s.set_nodelay(true);
    let mut w = match s.try_clone() {
        Ok(w) => w,
        Err(_) => return,
    };
    let mut r = s;
    let mut de = Deframer::new();
    let mut sess = RtdeSession {
        conn,
        negotiated: false,
        output: None,
        period: Duration::from_millis(8),
        inputs: Vec::new(),
        streaming: false,
        next: Instant::now(),
        sent_messages,
    };
    let send_all = |w: &mut TcpStream, out: Replies| {
        out.iter()
            .all(|(k, p)| rtde::write_package(w, *k, p).is_ok())
    };
    while !stop.load(Ordering::Relaxed) {
        if lock(&sim).drop_rtde {
            let _ = w.shutdown(Shutdown::Both);
            return;
        }
        match de.read_from(&mut r) {
            // A closed connection, or a package size under 3 (garbage): hang up.
            Err(_) => return,
            Ok(None) => {}
            Ok(Some(p)) => {
                let request = describe_request(&p);
                let out = sess.handle(&sim, &p);
                if let Some(req) = request {
                    let answer = out
                        .iter()
                        .filter(|(k, _)| *k == p.kind)
                        .map(|(_, b)| match p.kind {
                            SETUP_OUTPUTS | SETUP_INPUTS if !b.is_empty() => {
                                format!("id {} {}", b[0], String::from_utf8_lossy(&b[1..]))
                            }
                            _ => format!("{b:?}"),
                        })
                        .collect::<Vec<_>>()
                        .join(" ");
                    let line = format!("#{conn} {req} -> {answer}");
                    if log {
                        eprintln!("loopback rtde {line}");
                    }
                    lock(&sim).rtde_log.push(line);
                }
                if !send_all(&mut w, out) {
                    return;
                }
            }
        }
        match sess.due(&sim) {
            Ok(out) => {
                if !send_all(&mut w, out) {
                    return;
                }
            }
            Err(e) => {
                let _ = send_all(&mut w, vec![text(LEVEL_ERROR, &format!("loopback: {e}"))]);
                return;
            }
        }
    }
}

impl Loopback {
    pub fn start(cfg: LoopbackConfig) -> io::Result<Loopback> {
        let ports = cfg.ports;
        let (ls, lr, ld) = (
            listener(ports.secondary)?,
            listener(ports.rtde)?,
            listener(ports.dashboard)?,
        );
        let ur = Ur::ur5e();
        let sim = Sim {
            q: cfg.start_joints,
            cfg,
            ur,
            tcp_offset: Pose::IDENTITY,
            qd: [0.0; 6],
            qdd: [0.0; 6],
            tcp_speed: [0.0; 6],
            elbow_velocity: [0.0; 3],
            force: [0.0; 6],
            payload_kg: 0.0,
            robot_mode: rtde::ROBOT_MODE_RUNNING,
            safety_mode: rtde::SAFETY_NORMAL,
            runtime: rtde::RUNTIME_STOPPED,
            out_regs: [0; REGISTERS],
            out_double: [0.0; REGISTERS],
            out_bits: 0,
            in_regs: [0; REGISTERS],
            in_double: [0.0; REGISTERS],
            in_bits: 0,
            dout: 0,
            speed_fraction: 1.0,
            analog_out: [0.0; 2],
            program: None,
            paused: false,
            time: 0.0,
            scripts: Vec::new(),
            rejected: Vec::new(),
            dashboard: Vec::new(),
            messages: Vec::new(),
            client_messages: Vec::new(),
            rtde_log: Vec::new(),
            input_owners: HashMap::new(),
            connections: 0,
            drop_rtde: false,
            rtde_stalled: false,
            secondary_down: false,
            fault_struck: false,
            steps_seen: Vec::new(),
        };
        let sim = Arc::new(Mutex::new(sim));
        let stop = Arc::new(AtomicBool::new(false));
        let (secondary, rtde_addr, dash) = (ls.local_addr()?, lr.local_addr()?, ld.local_addr()?);
        let mut threads = vec![
            accept_loop(ls, stop.clone(), sim.clone(), handle_secondary),
            accept_loop(lr, stop.clone(), sim.clone(), handle_rtde),
            accept_loop(ld, stop.clone(), sim.clone(), handle_dashboard),
        ];
        let (s2, st2) = (sim.clone(), stop.clone());
        threads.push(std::thread::spawn(move || {
            let mut last = Instant::now();
            while !st2.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(1));
                let now = Instant::now();
                let dt = (now - last).as_secs_f64();
                last = now;
                let mut sim = lock(&s2);
                let k = sim.cfg.speedup;
                sim.tick(dt * k);
            }
        }));
        Ok(Loopback {
            secondary,
            rtde: rtde_addr,
            dashboard: dash,
            sim,
            stop,
            threads,
        })
    }

    /// Every script received, valid or not.
    pub fn scripts(&self) -> Vec<String> {
        lock(&self.sim).scripts.clone()
    }
    /// Why scripts were refused.
    pub fn rejected(&self) -> Vec<String> {
        lock(&self.sim).rejected.clone()
    }
    pub fn dashboard_commands(&self) -> Vec<String> {
        lock(&self.sim).dashboard.clone()
    }
    /// RTDE requests other than data packages, each with its reply:
    /// `#CONN REQUEST -> REPLY`, e.g. `#1 O 500 Hz timestamp,actual_q, -> id 1 DOUBLE,VECTOR6D`.
    pub fn rtde_requests(&self) -> Vec<String> {
        lock(&self.sim).rtde_log.clone()
    }
    /// Text messages RTDE clients sent to the controller.
    pub fn client_messages(&self) -> Vec<TextMessage> {
        lock(&self.sim).client_messages.clone()
    }
    /// Step numbers the programs announced, in order.
    pub fn steps_seen(&self) -> Vec<i32> {
        lock(&self.sim).steps_seen.clone()
    }
    pub fn joints(&self) -> Joints {
        lock(&self.sim).q
    }
    /// The TCP pose (base frame) as `actual_TCP_pose` reports it.
    pub fn tcp_pose(&self) -> [f64; 6] {
        lock(&self.sim).tcp().to_ur()
    }
    /// Input integer registers as the clients wrote them.
    pub fn input_int_registers(&self) -> [i32; REGISTERS] {
        lock(&self.sim).in_regs
    }
    /// Digital output bits (standard 0-7, configurable 8-15, tool 16-17).
    pub fn digital_outputs(&self) -> u64 {
        lock(&self.sim).dout
    }
    pub fn running(&self) -> bool {
        lock(&self.sim).program.is_some()
    }
    /// Sends a URScript to the loopback's secondary port (as the driver does).
    pub fn send(&self, script: &str) -> io::Result<()> {
        dashboard::send_script(self.secondary, script, Duration::from_secs(1))
    }
}

impl Drop for Loopback {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn top_level_statements_are_parsed() {
        let s = "def bloxnet_program():\n  set_tcp(p[0.0, 0.0, 0.15, 0.0, 0.0, 0.0])\n  set_payload(0.25)\n  def bx_vacuum_on():\n    set_standard_digital_out(0, True)\n    sleep(0.3)\n  end\n  write_output_integer_register(24, 3)\n  movej([0.1, 0.2, 0.3, 0.4, 0.5, 0.6], a=1.0, v=1.0)  # x\n  if not bx_guarded([0.0, 0.0, -1.0], 0.03, 0.02, 10.0):  # d\n    bx_no_contact(3)\n  end\n  bx_vacuum_on()\n  bx_capture(4)\nend\n";
        let st = parse_top_level(s);
        assert_eq!(
            st,
            vec![
                Stmt::SetTcp([0.0, 0.0, 0.15, 0.0, 0.0, 0.0]),
                Stmt::SetPayload(0.25),
                Stmt::SetOutReg(24, 3),
                Stmt::MoveJ([0.1, 0.2, 0.3, 0.4, 0.5, 0.6]),
                Stmt::Guarded {
                    dir: [0.0, 0.0, -1.0],
                    max: 0.03
                },
                Stmt::Vacuum(true),
                Stmt::Capture(4),
            ]
        );
    }

    #[test]
    fn names_split_as_a_controller_reads_them() {
        assert_eq!(
            split_names(b"timestamp,actual_q,"),
            ["timestamp", "actual_q"]
        );
        assert_eq!(
            split_names(b"timestamp,actual_q"),
            ["timestamp", "actual_q"]
        );
        assert_eq!(split_names(b"a,,b"), ["a", "", "b"]);
        assert!(split_names(b"").is_empty());
    }

    #[test]
    fn every_output_field_has_a_value_of_its_type() {
        let lb = Loopback::start(LoopbackConfig::default()).unwrap();
        let sim = lock(&lb.sim);
        let mut names: Vec<String> = rtde::OUTPUT_FIELDS
            .iter()
            .map(|(n, _)| n.to_string())
            .collect();
        for i in 0..REGISTERS {
            for p in ["output", "input"] {
                names.push(format!("{p}_int_register_{i}"));
                names.push(format!("{p}_double_register_{i}"));
            }
        }
        for i in 64..128 {
            names.push(format!("output_bit_register_{i}"));
            names.push(format!("input_bit_register_{i}"));
        }
        for n in &names {
            let t = rtde::output_field_type(n).unwrap_or_else(|| panic!("{n}"));
            let v = sim.value(n).unwrap_or_else(|| panic!("{n}"));
            assert_eq!(v.kind(), t, "{n}");
        }
        assert!(sim.value("output_int_register_48").is_none());
        assert!(sim.value("no_such_field").is_none());
        // Holding the arm at home takes torque at the shoulder and elbow.
        let t = sim.gravity_torques();
        assert!(t[1].abs() > 1.0 && t.iter().all(|x| x.is_finite()), "{t:?}");
    }
}
