//! `FakePx4`: a scripted PX4 for the adapter's tests, in the spirit of
//! quinn-proto's `Pair`. Its clock steps to the adapter's next deadline
//! (or to PX4's own next heartbeat or position report), it answers each
//! COMMAND_LONG as the test says, arms, switches modes, follows offboard
//! setpoints, lands and disarms, and keeps everything both sides said. It
//! is a stand-in for the autopilot's protocol, not for its physics: it
//! moves straight at a set speed.

use super::*;

/// How PX4 answers a command: `None` says nothing (a lost ack).
pub(super) type Answer = Box<dyn FnMut(&COMMAND_LONG_DATA) -> Option<MavResult>>;

/// A scripted PX4 and the adapter under test.
pub(super) struct FakePx4 {
    pub v: Px4Vehicle,
    pub now: Timestamp,
    /// Everything the adapter sent, with when.
    pub sent: Vec<(Timestamp, MavMessage)>,
    /// Everything the core heard, with when.
    pub inputs: Vec<(Timestamp, Input)>,
    pub armed: bool,
    pub custom_mode: u32,
    pub status: MavState,
    /// PX4's local position, NED metres.
    pub ned: [f32; 3],
    /// PX4 sends its heartbeat and position (false: a silent link).
    pub talking: bool,
    /// Flying speed towards a setpoint, and the landing's descent, m/s.
    pub speed_mps: f32,
    pub answer: Answer,
    target: Option<[f32; 3]>,
    /// Inputs already handed out by `take_inputs`.
    taken: usize,
    next_beat: Timestamp,
    next_report: Timestamp,
}

/// PX4's report period, s.
const REPORT_S: f64 = 0.1;

impl FakePx4 {
    /// PX4 disarmed on the pad at the station (its origin) with the fence
    /// on board and its home on the station, answering every command
    /// with ACCEPTED.
    pub fn on_the_pad(c: VehicleConfig) -> Self {
        let station = c.station_m;
        let home = c.frame.to_wgs84(station);
        let mut v = Px4Vehicle::new(c, t(0.0));
        v.fence = Upload::Accepted;
        v.home = Some(home);
        let mut f = FakePx4 {
            v,
            now: t(0.0),
            sent: Vec::new(),
            inputs: Vec::new(),
            armed: false,
            custom_mode: 0,
            status: MavState::MAV_STATE_STANDBY,
            ned: [0.0; 3],
            talking: true,
            speed_mps: 5.0,
            answer: Box::new(|_| Some(MavResult::MAV_RESULT_ACCEPTED)),
            target: None,
            taken: 0,
            next_beat: t(0.0),
            next_report: t(0.0),
        };
        f.px4_says();
        f.pump();
        f
    }

    /// PX4 in OFFBOARD, armed, holding 15 m over north `n`, east `e`.
    pub fn flying(c: VehicleConfig, n: f32, e: f32) -> Self {
        let mut f = FakePx4::on_the_pad(c);
        f.armed = true;
        f.custom_mode = u32::from(px4_mode::OFFBOARD) << 16;
        f.status = MavState::MAV_STATE_ACTIVE;
        f.ned = [n, e, -15.0];
        f.target = Some(f.ned);
        f.px4_says();
        f.pump();
        f
    }

    /// The core's command, now.
    pub fn command(&mut self, c: &Command) {
        self.v.handle_command(self.now, c);
        self.pump();
    }

    /// When the next step is: the adapter's next deadline or PX4's next
    /// report, whichever is first.
    fn next_step(&self) -> Timestamp {
        let mut next = self.v.poll_timeout();
        if self.talking {
            next = next.min(self.next_beat).min(self.next_report);
        }
        next.max(self.now)
    }

    /// One step, to [`FakePx4::next_step`].
    pub fn step(&mut self) {
        self.now = self.next_step();
        if self.talking && self.now >= self.next_report {
            self.fly(REPORT_S as f32);
            self.px4_reports();
            self.next_report = self.now + Duration::from_secs_f64(REPORT_S);
        }
        if self.talking && self.now >= self.next_beat {
            self.px4_beats();
            self.next_beat = self.now + Duration::from_secs(1);
        }
        self.v.handle_timeout(self.now);
        self.pump();
    }

    /// Steps through every deadline up to `at` (seconds on the tests'
    /// clock), and stops there.
    pub fn run_to(&mut self, at: f64) {
        let at = t(at);
        while self.next_step() <= at {
            self.step();
        }
        self.now = self.now.max(at);
    }

    /// Steps for `secs` of the fake clock.
    pub fn run_for(&mut self, secs: f64) {
        let end = self.now.since(t(0.0)).as_secs_f64() + secs;
        self.run_to(end);
    }

    /// PX4 sends `m` at `at`, after the steps up to then.
    pub fn receive_at(&mut self, at: f64, m: &MavMessage) {
        self.run_to(at);
        self.v.handle_message(self.now, 1, m);
        self.pump();
    }

    /// The core's command at `at`, after the steps up to then.
    pub fn command_at(&mut self, at: f64, c: &Command) {
        self.run_to(at);
        self.command(c);
    }

    /// The inputs the core heard since the last call.
    pub fn take_inputs(&mut self) -> Vec<Input> {
        let from = self.taken.min(self.inputs.len());
        self.taken = self.inputs.len();
        self.inputs[from..].iter().map(|(_, i)| i.clone()).collect()
    }

    /// Steps until the core hears an input that `want` accepts, for at
    /// most `secs`; the input, and when it came.
    pub fn run_until(
        &mut self,
        secs: f64,
        want: impl Fn(&Input) -> bool,
    ) -> Option<(Timestamp, Input)> {
        let end = self.now + Duration::from_secs_f64(secs);
        let from = self.inputs.len();
        while self.now < end {
            self.step();
            if let Some(i) = self.inputs[from..].iter().find(|(_, i)| want(i)) {
                return Some(i.clone());
            }
        }
        None
    }

    /// The adapter's messages sent from index `from` on.
    pub fn sent_since(&self, from: usize) -> Vec<MavMessage> {
        self.sent[from..].iter().map(|(_, m)| m.clone()).collect()
    }

    /// The COMMAND_LONGs of `cmd` sent, retransmissions included.
    pub fn sends_of(&self, cmd: MavCmd) -> usize {
        self.sent
            .iter()
            .filter(|(_, m)| matches!(m, MavMessage::COMMAND_LONG(c) if c.command == cmd))
            .count()
    }

    /// Everything both sides have to say now, until quiet.
    fn pump(&mut self) {
        while let Some(m) = self.v.poll_transmit() {
            self.sent.push((self.now, m.clone()));
            self.px4_hears(&m);
        }
        while let Some(i) = self.v.poll_input() {
            self.inputs.push((self.now, i));
        }
    }

    fn px4_hears(&mut self, m: &MavMessage) {
        match m {
            MavMessage::COMMAND_LONG(c) => {
                let Some(result) = (self.answer)(c) else {
                    return;
                };
                if result == MavResult::MAV_RESULT_ACCEPTED {
                    self.carry_out(c);
                }
                let ack = MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
                    command: c.command,
                    result,
                    ..Default::default()
                });
                self.v.handle_message(self.now, 1, &ack);
                if result == MavResult::MAV_RESULT_ACCEPTED {
                    self.px4_says();
                }
            }
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp) => {
                self.target = Some([sp.x, sp.y, sp.z]);
            }
            _ => {}
        }
    }

    fn carry_out(&mut self, c: &COMMAND_LONG_DATA) {
        match c.command {
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
                self.armed = c.param1 == 1.0;
                self.status = if self.armed {
                    MavState::MAV_STATE_ACTIVE
                } else {
                    MavState::MAV_STATE_STANDBY
                };
            }
            MavCmd::MAV_CMD_DO_SET_MODE => self.custom_mode = (c.param2 as u32) << 16,
            MavCmd::MAV_CMD_NAV_LAND => self.custom_mode = (4 << 16) | (6 << 24),
            MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH => self.custom_mode = (4 << 16) | (5 << 24),
            _ => {}
        }
    }

    /// PX4's flight for `dt` seconds: OFFBOARD follows the setpoint, LAND
    /// and RTL come down where they are (over the pad for RTL), and on
    /// the ground PX4's land detector disarms.
    fn fly(&mut self, dt: f32) {
        if !self.armed {
            return;
        }
        let main = (self.custom_mode >> 16) & 0xFF;
        let sub = (self.custom_mode >> 24) & 0xFF;
        let goal = match (main, sub) {
            (6, _) => self.target,
            (4, 5) => Some([0.0, 0.0, 0.0]),
            (4, 6) => Some([self.ned[0], self.ned[1], 0.0]),
            _ => None,
        };
        let Some(g) = goal else { return };
        let d = [g[0] - self.ned[0], g[1] - self.ned[1], g[2] - self.ned[2]];
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let k = if len > 0.0 {
            (self.speed_mps * dt / len).min(1.0)
        } else {
            0.0
        };
        for (p, d) in self.ned.iter_mut().zip(d) {
            *p += d * k;
        }
        if self.ned[2] >= 0.0 && main == 4 {
            self.ned[2] = 0.0;
            self.armed = false;
            self.status = MavState::MAV_STATE_STANDBY;
        }
    }

    fn px4_beats(&mut self) {
        let mut h = heartbeat(self.custom_mode, self.armed);
        if let MavMessage::HEARTBEAT(b) = &mut h {
            b.system_status = self.status;
        }
        self.v.handle_message(self.now, 1, &h);
    }

    fn px4_reports(&mut self) {
        let [x, y, z] = self.ned;
        self.v.handle_message(
            self.now,
            1,
            &MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                x,
                y,
                z,
                ..Default::default()
            }),
        );
        // PX4's land detector: on the ground until it climbs, armed or not.
        let landed_state = if z > -0.05 {
            MavLandedState::MAV_LANDED_STATE_ON_GROUND
        } else {
            MavLandedState::MAV_LANDED_STATE_IN_AIR
        };
        self.v.handle_message(
            self.now,
            1,
            &MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
                vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
                landed_state,
            }),
        );
    }

    /// A heartbeat and a report at once (after a change of PX4's).
    fn px4_says(&mut self) {
        if self.talking {
            self.px4_beats();
            self.px4_reports();
        }
    }
}
