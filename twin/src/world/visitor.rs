//! A visitor: an aircraft the world does not fly (a real autopilot's, in
//! a simulator: a hardware-in-the-loop twin), told where it truly is. Its
//! deer see it and flee from it as from one of the world's own drones, and
//! its patrol camera's frames are made here from the same sensing table,
//! deer and clutter. The world never moves it, charges it or referees it.

use super::World;
use super::moment::{CameraMoment, MomentDeer};
use crate::rng::{Rand, Stream};
use crate::sensing;
use glam::{DVec2, DVec3};
use guard_core::camera::{Camera, CameraPose};
use guard_core::mission::Detection;

/// The visitor's state.
#[derive(Debug, Clone)]
pub(super) struct Visitor {
    /// Where it is, local metres (z above the ground).
    at_m: DVec3,
    /// Its deterrent (lights, sound) is on.
    deterrent: bool,
    /// Its camera's detection draws.
    sensing: Rand,
}

/// The visitor's patrol frame before a renderer draws it
/// ([`World::visitor_view`]).
#[derive(Debug, Clone)]
pub struct VisitorView {
    /// The camera's true pose, the light and every deer in the field.
    pub moment: CameraMoment,
    /// The clutter's false positives in this frame, in the camera's pixels.
    pub clutter: Vec<Detection>,
}

/// Above this, metres, the visitor is in the air (deer heed it).
const AIRBORNE_M: f64 = 1.0;

impl World<'_> {
    /// The visitor is at `at_m` (local metres, z above the ground), its
    /// deterrent on or not. The first call brings it into the world.
    pub fn set_visitor(&mut self, at_m: DVec3, deterrent: bool) {
        let seed = self.cfg.seed;
        let v = self.visitor.get_or_insert_with(|| Visitor {
            at_m,
            deterrent,
            sensing: Rand::new(seed, Stream::Sensing.id(u64::from(u32::MAX))),
        });
        v.at_m = at_m;
        v.deterrent = deterrent;
        if self.herds.iter().any(|h| h.in_field()) {
            self.start_sensing();
        }
    }

    /// The visitor, when in the air: where, and its deterrent.
    pub(super) fn visitor_in_air(&self) -> Option<(DVec3, bool)> {
        self.visitor
            .as_ref()
            .filter(|v| v.at_m.z > AIRBORNE_M)
            .map(|v| (v.at_m, v.deterrent))
    }

    /// What the visitor's patrol camera `cam` (its true pose) detects now:
    /// the deer in view by the table's chance for their range and the
    /// light, and the clutter's false positives. Empty before
    /// [`World::set_visitor`].
    pub fn visitor_frame(&mut self, cam: &Camera) -> Vec<Detection> {
        let Some(mut v) = self.visitor.take() else {
            return Vec::new();
        };
        let now = self.now;
        let (dusk, dawn) = self.night.map_or((now, now), |n| (n.1, n.2));
        let l = sensing::light(&self.sc.sensing, now, dusk, dawn);
        let mut deer: Vec<DVec2> = Vec::new();
        let mut buf = Vec::new();
        for h in &self.herds {
            h.deer(now, &mut buf);
            deer.append(&mut buf);
        }
        let mut out = Vec::new();
        sensing::frame_detections(&self.sc.sensing, cam, l, &deer, &mut v.sensing, &mut out);
        self.clutter
            .detections(&self.sc.sensing, cam, l, &mut v.sensing, &mut out);
        self.visitor = Some(v);
        out
    }

    /// What the visitor's patrol camera `cam` (its true pose, `pose`) has
    /// in front of it now, for a renderer and a real detector in place of
    /// the table: every deer in the field as it stands, the light, and the
    /// clutter's false positives, which no renderer draws, by the table's
    /// chance. `None` before [`World::set_visitor`].
    pub fn visitor_view(&mut self, cam: &Camera, pose: CameraPose) -> Option<VisitorView> {
        let mut v = self.visitor.take()?;
        let now = self.now;
        let (dusk, dawn) = self.night.map_or((now, now), |n| (n.1, n.2));
        let l = sensing::light(&self.sc.sensing, now, dusk, dawn);
        let mut moment = CameraMoment::empty(now, 0, cam, pose, l);
        let mut buf = Vec::new();
        for (h, herd) in self.herds.iter().enumerate() {
            herd.deer(now, &mut buf);
            MomentDeer::of_herd(herd, h, &buf, &mut moment.deer);
        }
        let mut clutter = Vec::new();
        self.clutter
            .detections(&self.sc.sensing, cam, l, &mut v.sensing, &mut clutter);
        self.visitor = Some(v);
        Some(VisitorView { moment, clutter })
    }

    /// Herds that have come into the field so far.
    pub fn herds_come_in(&self) -> usize {
        self.incursions.len()
    }

    /// Times a herd has fled a drone or the visitor so far.
    pub fn scares(&self) -> u32 {
        self.herds.iter().map(|h| h.scares).sum()
    }
}
