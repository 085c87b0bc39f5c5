//! [`RemotePr2`]: the [`Pr2`] trait over a line-delimited JSON protocol on TCP, so a real
//! robot's bridge (e.g. a ROS node) can serve it. The protocol is in `docs/pr2-protocol.md`:
//!
//! * one JSON object per line, UTF-8, `\n`-terminated, one reply per request;
//! * requests `{"op": ..., ...}`: `hello` (`version`), `wait_for_operator` (`seed`),
//!   `observe_receiver`, `move_to` (`height`, `distance`), `shake` (`amplitude`),
//!   `read_amounts`, `return_home`;
//! * replies `{"ok": true, ...}` with `version`, `receiver: [x, y]`,
//!   `reached: {height, distance}`, `cameras: [[4 numbers], [4 numbers]]`,
//!   `poured`/`spilled`; or `{"ok": false, "error": "unreachable" | ..., "reason": ...}`.
//!
//! The client sends `hello` on connect and refuses a different version. Connecting and every
//! reply have timeouts ([`Error::Timeout`]); a closed connection is [`Error::Disconnected`];
//! garbage, missing or non-finite fields and out-of-range values are [`Error::Protocol`].
//! Actions outside the safety bounds are refused ([`Error::InvalidParameter`]) before
//! anything is sent.

use std::io::{BufRead, BufReader, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::time::Duration;

use serde_json::{Value, json};

use crate::error::{Error, Result};
use crate::pr2::{Amounts, CameraReading, PourPose, Pr2, SafetyBounds};

/// The protocol version this client speaks.
pub const PROTOCOL_VERSION: u64 = 1;

/// A robot served over TCP (module docs).
pub struct RemotePr2 {
    reader: BufReader<TcpStream>,
    writer: TcpStream,
    safety: SafetyBounds,
}

fn protocol(reason: impl Into<String>) -> Error {
    Error::Protocol {
        reason: reason.into(),
    }
}

fn number(v: &Value, key: &str) -> Result<f64> {
    match v.get(key).and_then(Value::as_f64) {
        Some(x) if x.is_finite() => Ok(x),
        _ => Err(protocol(format!("reply has no finite number `{key}`: {v}"))),
    }
}

fn in_range(what: &str, v: f64, lo: f64, hi: f64) -> Result<f64> {
    if (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err(protocol(format!("{what} = {v} is outside [{lo}, {hi}]")))
    }
}

impl RemotePr2 {
    /// Connects, sets the timeouts and checks the protocol version.
    ///
    /// # Errors
    /// [`Error::Timeout`] when connecting or the handshake takes longer than the timeouts,
    /// [`Error::Protocol`] for a wrong version or a malformed reply, I/O errors.
    pub fn connect(
        address: impl ToSocketAddrs,
        safety: SafetyBounds,
        connect_timeout: Duration,
        reply_timeout: Duration,
    ) -> Result<Self> {
        let addr = address
            .to_socket_addrs()?
            .next()
            .ok_or_else(|| Error::invalid("address", "resolves to nothing"))?;
        let stream =
            TcpStream::connect_timeout(&addr, connect_timeout).map_err(|e| match e.kind() {
                std::io::ErrorKind::TimedOut | std::io::ErrorKind::WouldBlock => Error::Timeout {
                    what: format!("connecting to {addr}"),
                },
                _ => Error::Io(e),
            })?;
        stream.set_read_timeout(Some(reply_timeout))?;
        stream.set_write_timeout(Some(reply_timeout))?;
        stream.set_nodelay(true)?;
        let mut robot = RemotePr2 {
            reader: BufReader::new(stream.try_clone()?),
            writer: stream,
            safety,
        };
        let reply = robot.request("hello", json!({"op": "hello", "version": PROTOCOL_VERSION}))?;
        let version = reply.get("version").and_then(Value::as_u64);
        if version != Some(PROTOCOL_VERSION) {
            return Err(protocol(format!(
                "the robot speaks version {version:?}, this client {PROTOCOL_VERSION}"
            )));
        }
        Ok(robot)
    }

    /// Sends one request and reads its reply; an `ok: false` reply becomes an error.
    fn request(&mut self, op: &str, message: Value) -> Result<Value> {
        let line = format!("{message}\n");
        self.writer
            .write_all(line.as_bytes())
            .map_err(|e| self.io_error(op, e))?;
        let mut reply = String::new();
        let n = self
            .reader
            .read_line(&mut reply)
            .map_err(|e| self.io_error(op, e))?;
        if n == 0 {
            return Err(Error::Disconnected {
                what: op.to_string(),
            });
        }
        let v: Value = serde_json::from_str(reply.trim()).map_err(|e| {
            protocol(format!(
                "reply to `{op}` is not JSON ({e}): {:?}",
                reply.trim()
            ))
        })?;
        match v.get("ok").and_then(Value::as_bool) {
            Some(true) => Ok(v),
            Some(false) => {
                let kind = v.get("error").and_then(Value::as_str).unwrap_or("error");
                let reason = v
                    .get("reason")
                    .and_then(Value::as_str)
                    .unwrap_or("no reason given")
                    .to_string();
                Err(if kind == "unreachable" {
                    Error::Unreachable { reason }
                } else {
                    protocol(format!("`{op}` failed: {kind}: {reason}"))
                })
            }
            None => Err(protocol(format!(
                "reply to `{op}` has no boolean `ok`: {v}"
            ))),
        }
    }

    fn io_error(&self, op: &str, e: std::io::Error) -> Error {
        match e.kind() {
            std::io::ErrorKind::TimedOut | std::io::ErrorKind::WouldBlock => Error::Timeout {
                what: format!("the reply to `{op}`"),
            },
            std::io::ErrorKind::BrokenPipe
            | std::io::ErrorKind::ConnectionReset
            | std::io::ErrorKind::ConnectionAborted
            | std::io::ErrorKind::UnexpectedEof => Error::Disconnected {
                what: op.to_string(),
            },
            _ => Error::Io(e),
        }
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
        match v
            .get("receiver")
            .and_then(Value::as_array)
            .map(|a| a.iter().map(Value::as_f64).collect::<Option<Vec<f64>>>())
        {
            Some(Some(p)) if p.len() == 2 && p.iter().all(|x| x.is_finite() && x.abs() < 10.0) => {
                Ok([p[0], p[1]])
            }
            _ => Err(protocol(format!(
                "`receiver` must be two finite numbers within 10 m: {v}"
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
        let reached = v
            .get("reached")
            .ok_or_else(|| protocol(format!("`move_to` reply has no `reached`: {v}")))?;
        Ok(PourPose {
            height: in_range("reached height", number(reached, "height")?, -1.0, 2.0)?,
            distance: in_range("reached distance", number(reached, "distance")?, -1.0, 2.0)?,
        })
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
        let rows: Option<Vec<Vec<f64>>> = v.get("cameras").and_then(Value::as_array).map(|cams| {
            cams.iter()
                .filter_map(|c| {
                    c.as_array()
                        .map(|r| r.iter().filter_map(Value::as_f64).collect())
                })
                .collect()
        });
        match rows {
            Some(r)
                if r.len() == 2
                    && r.iter().all(|c| {
                        c.len() == 4 && c.iter().all(|x| x.is_finite() && x.abs() < 10.0)
                    }) =>
            {
                Ok(CameraReading {
                    cameras: [
                        [r[0][0], r[0][1], r[0][2], r[0][3]],
                        [r[1][0], r[1][1], r[1][2], r[1][3]],
                    ],
                })
            }
            _ => Err(protocol(format!(
                "`cameras` must be two rows of four finite numbers: {v}"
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
