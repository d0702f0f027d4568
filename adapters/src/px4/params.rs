//! The PX4 parameters GUARD's rules rely on, and what each value means for
//! them: the failsafes that the takeover and start-up rules answer
//! (docs/flying.md, docs/unattended.md), read by `guard doctor` before a
//! night. Pure: a value in, a verdict out; nothing is ever set on PX4.

/// How a value sits with GUARD's rules.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Verdict {
    /// As GUARD's rules expect.
    Ok,
    /// Flyable, but not GUARD's set-up: said with why.
    Warn,
    /// GUARD's rules would not hold: fix it before a night.
    Fail,
}

/// One parameter GUARD's rules rely on.
pub struct Rule {
    /// PX4's name.
    pub name: &'static str,
    /// What GUARD wants, in words.
    pub want: &'static str,
    /// The verdict on a value, and why.
    pub judge: fn(f64) -> (Verdict, &'static str),
}

fn offboard_loss_action(v: f64) -> (Verdict, &'static str) {
    match v as i64 {
        3 => (
            Verdict::Ok,
            "returns when the companion is lost (GUARD's set-up)",
        ),
        5 => (
            Verdict::Ok,
            "holds when the companion is lost; GUARD takes the hold back once",
        ),
        4 => (
            Verdict::Warn,
            "lands where it is when the companion is lost: in the field, away from the dock",
        ),
        _ => (
            Verdict::Fail,
            "falls back to a stick mode when the companion is lost: with no pilot it hovers until the battery failsafe",
        ),
    }
}

fn low_battery_action(v: f64) -> (Verdict, &'static str) {
    match v as i64 {
        3 => (
            Verdict::Ok,
            "returns at the critical level and lands at the emergency level (GUARD's set-up)",
        ),
        1 => (Verdict::Ok, "returns at the critical level"),
        2 => (
            Verdict::Warn,
            "lands where it is at the critical level: in the field",
        ),
        _ => (
            Verdict::Fail,
            "only warns on a low battery: nothing backs up GUARD's own reserve",
        ),
    }
}

fn geofence_action(v: f64) -> (Verdict, &'static str) {
    match v as i64 {
        2 => (
            Verdict::Ok,
            "holds at the fence; GUARD asks for PX4's return after 30 s",
        ),
        3 => (Verdict::Ok, "returns at the fence"),
        5 => (Verdict::Warn, "lands at the fence: in the field"),
        4 => (
            Verdict::Fail,
            "terminates the flight at the fence: the drone falls",
        ),
        _ => (Verdict::Fail, "does not act at the fence GUARD uploads"),
    }
}

fn offboard_loss_timeout(v: f64) -> (Verdict, &'static str) {
    if v > 0.0 && v <= 2.0 {
        (Verdict::Ok, "PX4 acts within 2 s of GUARD's last setpoint")
    } else if v > 0.0 && v <= 5.0 {
        (
            Verdict::Warn,
            "PX4 keeps flying the last setpoint for more than 2 s when GUARD stops",
        )
    } else {
        (
            Verdict::Fail,
            "PX4 takes too long (or never) to act when GUARD's setpoints stop",
        )
    }
}

fn preflight_disarm(v: f64) -> (Verdict, &'static str) {
    if v > 0.0 {
        (
            Verdict::Ok,
            "PX4 disarms a vehicle armed on the ground that does not take off; GUARD's start-up waits for it",
        )
    } else {
        (
            Verdict::Fail,
            "PX4 never disarms a vehicle left armed on the ground: a restarted GUARD would wait for ever",
        )
    }
}

fn imu_noise_acc(v: f64) -> (Verdict, &'static str) {
    if (v - 0.35).abs() < 1e-6 {
        (
            Verdict::Warn,
            "EKF2's default: right only for a quiet IMU (SIH's is noisier: 1.0); tell EKF2 the IMU's noise for tag landings",
        )
    } else {
        (Verdict::Ok, "set for this IMU")
    }
}

fn imu_noise_gyr(v: f64) -> (Verdict, &'static str) {
    if (v - 0.015).abs() < 1e-6 {
        (
            Verdict::Warn,
            "EKF2's default: right only for a quiet IMU (SIH's is noisier: 0.1); tell EKF2 the IMU's noise for tag landings",
        )
    } else {
        (Verdict::Ok, "set for this IMU")
    }
}

/// Every parameter `guard doctor` reads.
pub const RULES: [Rule; 7] = [
    Rule {
        name: "COM_OBL_RC_ACT",
        want: "3 (return) or 5 (hold)",
        judge: offboard_loss_action,
    },
    Rule {
        name: "COM_LOW_BAT_ACT",
        want: "3 (return, then land)",
        judge: low_battery_action,
    },
    Rule {
        name: "GF_ACTION",
        want: "2 (hold) or 3 (return)",
        judge: geofence_action,
    },
    Rule {
        name: "COM_OF_LOSS_T",
        want: "at most 2 s",
        judge: offboard_loss_timeout,
    },
    Rule {
        name: "COM_DISARM_PRFLT",
        want: "more than 0 s",
        judge: preflight_disarm,
    },
    Rule {
        name: "EKF2_ACC_NOISE",
        want: "the IMU's accelerometer noise",
        judge: imu_noise_acc,
    },
    Rule {
        name: "EKF2_GYR_NOISE",
        want: "the IMU's gyro noise",
        judge: imu_noise_gyr,
    },
];

#[cfg(test)]
mod tests {
    use super::*;

    fn judge(name: &str, v: f64) -> Verdict {
        let r = RULES.iter().find(|r| r.name == name).expect("a rule");
        (r.judge)(v).0
    }

    #[test]
    fn guards_set_up_passes_and_each_unsafe_value_fails() {
        for (name, v) in [
            ("COM_OBL_RC_ACT", 3.0),
            ("COM_LOW_BAT_ACT", 3.0),
            ("GF_ACTION", 2.0),
            ("COM_OF_LOSS_T", 1.0),
            ("COM_DISARM_PRFLT", 10.0),
            ("EKF2_ACC_NOISE", 1.0),
            ("EKF2_GYR_NOISE", 0.1),
        ] {
            assert_eq!(judge(name, v), Verdict::Ok, "{name} {v}");
        }
        // PX4's defaults for the two failsafes GUARD sets.
        assert_eq!(judge("COM_OBL_RC_ACT", 0.0), Verdict::Fail);
        assert_eq!(judge("COM_LOW_BAT_ACT", 0.0), Verdict::Fail);
        assert_eq!(judge("GF_ACTION", 4.0), Verdict::Fail);
        assert_eq!(judge("GF_ACTION", 1.0), Verdict::Fail);
        assert_eq!(judge("COM_OF_LOSS_T", 10.0), Verdict::Fail);
        assert_eq!(judge("COM_DISARM_PRFLT", -1.0), Verdict::Fail);
        assert_eq!(judge("COM_OBL_RC_ACT", 4.0), Verdict::Warn);
        assert_eq!(judge("EKF2_ACC_NOISE", 0.35), Verdict::Warn);
    }
}
