//! PX4's own decisions as the core sees them: each change of PX4's mode or
//! failsafe flag, with the cause PX4's events and STATUSTEXT name, goes to
//! the core as `Input::Autopilot`. It reports; it never asks PX4 for
//! anything.

use super::*;

impl Px4Vehicle {
    /// The cause PX4's recent words name: the weightiest, then the latest.
    pub(super) fn named_cause(&mut self, now: Timestamp) -> Option<TakeoverCause> {
        while self
            .texts
            .front()
            .is_some_and(|s| now.since(s.at) > Duration::from_secs(10))
        {
            self.texts.pop_front();
        }
        self.texts
            .iter()
            .enumerate()
            .filter_map(|(i, s)| s.cause.map(|c| ((s.weight, i), c)))
            .max_by_key(|(k, _)| *k)
            .map(|(_, c)| c)
    }

    /// Tells the core of PX4's mode and failsafe flag when they change, and
    /// again when PX4 names a cause it had not named when they did.
    pub(super) fn report_autopilot(&mut self, now: Timestamp) {
        let cause = self.named_cause(now);
        let state = (self.custom_mode, self.failsafe, self.armed);
        if let Some((m, f, a, c)) = self.reported
            && (m, f, a) == state
            && (cause.is_none() || cause == c)
        {
            return;
        }
        self.reported = Some((state.0, state.1, state.2, cause));
        let mut detail = mode_name(self.custom_mode);
        if self.failsafe {
            detail.push_str(", failsafe");
        }
        for s in &self.texts {
            detail.push_str("; ");
            detail.push_str(&s.text);
        }
        self.inputs.push_back(Input::Autopilot(AutopilotStatus {
            mode: autopilot_mode(self.custom_mode),
            failsafe: self.failsafe,
            armed: self.armed,
            cause,
            detail,
        }));
    }
}
