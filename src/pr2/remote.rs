//! [`RemotePr2`]: the [`Pr2`] trait over a line-delimited JSON protocol on TCP, so a real
//! robot's bridge (e.g. a ROS node) can serve it. The protocol (version 2) is in
//! `docs/pr2-protocol.md`:
//!
//! * one JSON object per line, UTF-8, `\n`-terminated, one reply per request, every
//!   request carrying an `id` that its reply must echo;
//! * requests `{"op": ..., "id": n, ...}`: `hello` (`version`, `token`),
//!   `wait_for_operator` (`seed`), `observe_receiver`, `move_to` (`height`, `distance`),
//!   `shake` (`amplitude`), `read_amounts`, `return_home`;
//! * replies `{"ok": true, "id": n, ...}` with `version`, `receiver: [x, y]`,
//!   `reached: {height, distance}`, `cameras: [[4 numbers], [4 numbers]]`,
//!   `poured`/`spilled`; or `{"ok": false, "id": n, "error": ..., "reason": ...}`.
//!
//! Hard limits: a reply must arrive *whole* within the reply timeout (a total deadline, not
//! one per byte) and be at most [`MAX_REPLY_BYTES`] long; error messages quote at most
//! [`QUOTE_CHARS`] characters of what the peer sent. After a timeout or a protocol error
//! the connection is marked dead (a late reply can never be taken for the next request's);
//! every later call is [`RobotError::Disconnected`] until the caller connects again. The
//! schema is strict: exact array lengths and types, amounts in `[0, 1]`, the reached pose
//! within [`REACH_TOLERANCE`] of the request and inside the safety bounds. The handshake
//! carries a shared-secret token (no token, no robot). Actions outside the safety bounds
//! are refused ([`Error::InvalidParameter`]) before anything is sent.

use std::io::{Read, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::time::{Duration, Instant};

use serde_json::{Value, json};

use crate::error::{Error, Result};
use crate::pr2::RobotError;
use crate::pr2::{Amounts, CameraReading, PourPose, Pr2, SafetyBounds};

/// The protocol version this client speaks.
pub const PROTOCOL_VERSION: u64 = 2;
/// The longest reply line accepted (64 KiB).
pub const MAX_REPLY_BYTES: usize = 64 << 10;
/// How much of the peer's data an error message quotes.
pub const QUOTE_CHARS: usize = 120;
/// How far the reached pose may be from the requested one (metres, per coordinate).
pub const REACH_TOLERANCE: f64 = 0.01;

/// A robot served over TCP (module docs).
pub struct RemotePr2 {
    stream: TcpStream,
    /// Bytes received after the last complete line.
    pending: Vec<u8>,
    reply_timeout: Duration,
    next_id: u64,
    /// Why the connection may no longer be used, once it may not.
    dead: Option<String>,
    safety: SafetyBounds,
}

fn protocol(reason: impl Into<String>) -> Error {
    RobotError::Protocol {
        reason: reason.into(),
    }
    .into()
}

/// At most [`QUOTE_CHARS`] characters of the peer's data.
fn quote(text: &str) -> String {
    let mut q: String = text.chars().take(QUOTE_CHARS).collect();
    if text.chars().nth(QUOTE_CHARS).is_some() {
        q.push('…');
    }
    q
}

fn number(v: &Value, key: &str) -> Result<f64> {
    match v.get(key).and_then(Value::as_f64) {
        Some(x) if x.is_finite() => Ok(x),
        _ => Err(protocol(format!(
            "reply has no finite number `{key}`: {}",
            quote(&v.to_string())
        ))),
    }
}

fn in_range(what: &str, v: f64, lo: f64, hi: f64) -> Result<f64> {
    if (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err(protocol(format!("{what} = {v} is outside [{lo}, {hi}]")))
    }
}

/// Exactly `n` finite numbers within `limit` in magnitude.
fn numbers(v: Option<&Value>, n: usize, limit: f64) -> Option<Vec<f64>> {
    let a = v?.as_array()?;
    if a.len() != n {
        return None;
    }
    a.iter()
        .map(|x| x.as_f64().filter(|x| x.is_finite() && x.abs() < limit))
        .collect()
}

impl RemotePr2 {
    /// Connects, sets the timeouts and does the handshake (protocol version and token).
    ///
    /// # Errors
    /// [`RobotError::Timeout`] when connecting or the handshake takes longer than the timeouts,
    /// [`RobotError::Protocol`] for a wrong version, a refused token or a malformed reply, I/O
    /// errors.
    pub fn connect(
        address: impl ToSocketAddrs,
        safety: SafetyBounds,
        token: &str,
        connect_timeout: Duration,
        reply_timeout: Duration,
    ) -> Result<Self> {
        let addr = address
            .to_socket_addrs()?
            .next()
            .ok_or_else(|| Error::invalid("address", "resolves to nothing"))?;
        let stream =
            TcpStream::connect_timeout(&addr, connect_timeout).map_err(|e| match e.kind() {
                std::io::ErrorKind::TimedOut | std::io::ErrorKind::WouldBlock => {
                    RobotError::Timeout {
                        what: format!("connecting to {addr}"),
                    }
                    .into()
                }
                _ => Error::Io(e),
            })?;
        stream.set_write_timeout(Some(reply_timeout))?;
        stream.set_nodelay(true)?;
        let mut robot = RemotePr2 {
            stream,
            pending: Vec::new(),
            reply_timeout,
            next_id: 1,
            dead: None,
            safety,
        };
        let reply = robot.request(
            "hello",
            json!({"op": "hello", "version": PROTOCOL_VERSION, "token": token}),
        )?;
        let version = reply.get("version").and_then(Value::as_u64);
        if version != Some(PROTOCOL_VERSION) {
            return Err(protocol(format!(
                "the robot speaks version {version:?}, this client {PROTOCOL_VERSION}"
            )));
        }
        Ok(robot)
    }

    /// Whether the connection can still be used (no timeout or protocol error so far).
    pub fn is_alive(&self) -> bool {
        self.dead.is_none()
    }

    /// Sends one request and reads its reply; an `ok: false` reply becomes an error. A
    /// timeout, a disconnection or a protocol error marks the connection dead.
    fn request(&mut self, op: &str, mut message: Value) -> Result<Value> {
        if let Some(why) = &self.dead {
            return Err(RobotError::Disconnected {
                what: format!("`{op}`: the connection was given up after {why}; reconnect"),
            }
            .into());
        }
        let id = self.next_id;
        self.next_id += 1;
        message["id"] = json!(id);
        let result = self.exchange(op, id, &message);
        if let Err(e) = &result
            && matches!(
                e.task_error::<RobotError>(),
                Some(
                    RobotError::Timeout { .. }
                        | RobotError::Protocol { .. }
                        | RobotError::Disconnected { .. }
                )
            )
        {
            self.dead = Some(format!("`{op}` failed ({e})"));
        }
        result
    }

    fn exchange(&mut self, op: &str, id: u64, message: &Value) -> Result<Value> {
        let line = format!("{message}\n");
        self.stream
            .write_all(line.as_bytes())
            .map_err(|e| io_error(op, e))?;
        let reply = self.read_line(op)?;
        let v: Value = serde_json::from_str(reply.trim()).map_err(|e| {
            protocol(format!(
                "reply to `{op}` is not JSON ({e}): {}",
                quote(reply.trim())
            ))
        })?;
        if v.get("id").and_then(Value::as_u64) != Some(id) {
            return Err(protocol(format!(
                "reply to `{op}` (request {id}) carries id {}",
                quote(&v.get("id").map_or("none".into(), Value::to_string))
            )));
        }
        match v.get("ok").and_then(Value::as_bool) {
            Some(true) => Ok(v),
            Some(false) => {
                let kind = v.get("error").and_then(Value::as_str).unwrap_or("error");
                let reason = quote(
                    v.get("reason")
                        .and_then(Value::as_str)
                        .unwrap_or("no reason given"),
                );
                Err(if kind == "unreachable" {
                    RobotError::Unreachable { reason }.into()
                } else {
                    protocol(format!("`{op}` failed: {}: {reason}", quote(kind)))
                })
            }
            None => Err(protocol(format!(
                "reply to `{op}` has no boolean `ok`: {}",
                quote(&v.to_string())
            ))),
        }
    }

    /// One reply line, whole within the reply timeout and at most [`MAX_REPLY_BYTES`].
    fn read_line(&mut self, op: &str) -> Result<String> {
        let deadline = Instant::now() + self.reply_timeout;
        loop {
            if let Some(end) = self.pending.iter().position(|&b| b == b'\n') {
                let line: Vec<u8> = self.pending.drain(..=end).collect();
                return String::from_utf8(line)
                    .map_err(|_| protocol(format!("reply to `{op}` is not UTF-8")));
            }
            if self.pending.len() > MAX_REPLY_BYTES {
                return Err(protocol(format!(
                    "reply to `{op}` is longer than {MAX_REPLY_BYTES} bytes: {}",
                    quote(&String::from_utf8_lossy(&self.pending[..QUOTE_CHARS]))
                )));
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(RobotError::Timeout {
                    what: format!("the reply to `{op}`"),
                }
                .into());
            }
            self.stream.set_read_timeout(Some(left))?;
            let mut chunk = [0u8; 4096];
            match self.stream.read(&mut chunk) {
                Ok(0) => {
                    return Err(RobotError::Disconnected {
                        what: op.to_string(),
                    }
                    .into());
                }
                Ok(n) => self.pending.extend_from_slice(&chunk[..n]),
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(io_error(op, e)),
            }
        }
    }

    /// The reached pose, checked against the request and the safety bounds.
    fn check_reached(&self, asked: PourPose, reached: &Value) -> Result<PourPose> {
        let got = PourPose {
            height: number(reached, "height")?,
            distance: number(reached, "distance")?,
        };
        let s = self.safety;
        for (what, a, g, [lo, hi]) in [
            ("height", asked.height, got.height, s.height),
            ("distance", asked.distance, got.distance, s.distance),
        ] {
            if (g - a).abs() > REACH_TOLERANCE || !(lo..=hi).contains(&g) {
                return Err(protocol(format!(
                    "reached {what} {g} for a request of {a} (tolerance {REACH_TOLERANCE}, \
                     safety bounds [{lo}, {hi}])"
                )));
            }
        }
        Ok(got)
    }
}

fn io_error(op: &str, e: std::io::Error) -> Error {
    match e.kind() {
        std::io::ErrorKind::TimedOut | std::io::ErrorKind::WouldBlock => RobotError::Timeout {
            what: format!("the reply to `{op}`"),
        }
        .into(),
        std::io::ErrorKind::BrokenPipe
        | std::io::ErrorKind::ConnectionReset
        | std::io::ErrorKind::ConnectionAborted
        | std::io::ErrorKind::UnexpectedEof => RobotError::Disconnected {
            what: op.to_string(),
        }
        .into(),
        _ => Error::Io(e),
    }
}

impl Pr2 for RemotePr2 {
    fn wait_for_operator(&mut self, seed: u64) -> Result<()> {
        self.request(
            "wait_for_operator",
            json!({"op": "wait_for_operator", "seed": seed}),
        )?;
        Ok(())
    }

    fn observe_receiver(&mut self) -> Result<[f64; 2]> {
        let v = self.request("observe_receiver", json!({"op": "observe_receiver"}))?;
        match numbers(v.get("receiver"), 2, 10.0) {
            Some(p) => Ok([p[0], p[1]]),
            None => Err(protocol(format!(
                "`receiver` must be two finite numbers within 10 m: {}",
                quote(&v.to_string())
            ))),
        }
    }

    fn move_to(&mut self, pose: PourPose) -> Result<PourPose> {
        let s = self.safety;
        for (what, v, [lo, hi]) in [
            ("height", pose.height, s.height),
            ("distance", pose.distance, s.distance),
        ] {
            if !(v.is_finite() && (lo..=hi).contains(&v)) {
                return Err(Error::invalid(
                    what,
                    format!("{v} is outside the safety bounds [{lo}, {hi}]; nothing was sent"),
                ));
            }
        }
        let v = self.request(
            "move_to",
            json!({"op": "move_to", "height": pose.height, "distance": pose.distance}),
        )?;
        let reached = v.get("reached").ok_or_else(|| {
            protocol(format!(
                "`move_to` reply has no `reached`: {}",
                quote(&v.to_string())
            ))
        })?;
        self.check_reached(pose, reached)
    }

    fn shake(&mut self, amplitude: f64) -> Result<CameraReading> {
        let [lo, hi] = self.safety.amplitude;
        if !(amplitude.is_finite() && (lo..=hi).contains(&amplitude)) {
            return Err(Error::invalid(
                "amplitude",
                format!("{amplitude} is outside the safety bounds [{lo}, {hi}]; nothing was sent"),
            ));
        }
        let v = self.request("shake", json!({"op": "shake", "amplitude": amplitude}))?;
        let rows = v
            .get("cameras")
            .and_then(Value::as_array)
            .filter(|cams| cams.len() == 2)
            .and_then(|cams| {
                cams.iter()
                    .map(|c| numbers(Some(c), 4, 10.0))
                    .collect::<Option<Vec<_>>>()
            });
        match rows {
            Some(r) => Ok(CameraReading {
                cameras: [
                    [r[0][0], r[0][1], r[0][2], r[0][3]],
                    [r[1][0], r[1][1], r[1][2], r[1][3]],
                ],
            }),
            None => Err(protocol(format!(
                "`cameras` must be two rows of exactly four finite numbers: {}",
                quote(&v.to_string())
            ))),
        }
    }

    fn read_amounts(&mut self) -> Result<Amounts> {
        let v = self.request("read_amounts", json!({"op": "read_amounts"}))?;
        Ok(Amounts {
            poured: in_range("poured", number(&v, "poured")?, 0.0, 1.0)?,
            spilled: in_range("spilled", number(&v, "spilled")?, 0.0, 1.0)?,
        })
    }

    fn return_home(&mut self) -> Result<()> {
        self.request("return_home", json!({"op": "return_home"}))?;
        Ok(())
    }
}
