//! Set-up: each jaw's zero reference, as a lab takes it before a task.
//!
//! A closed jaw's reading is the angle where the jaws stopped (on the wire in the SNAP's groove,
//! on the faces, or on each other) shifted by what the encoder cannot see: the tool's jaw zero
//! offset (a degree or two, per instrument), the backlash of the jaw's cables (always on the
//! closing side, since every check closes from open), their stretch under the squeeze, and the
//! pots' bias of the encoders. The empty–seated–pinched thresholds of
//! [`mts_hal::SnapJaw::jaw_contact`] lie only 2.6° and 1.3° from the contact angles they
//! separate, so the reading is compared with a reference taken with the same tool, closed the
//! same way, at a known contact:
//!
//! - the **left** jaw closes on nothing (the jaws meet: contact angle 0);
//! - the **right** jaw holds the needle at `N_S` as loaded at the start (seated in the groove:
//!   the SNAP's seated contact angle; a flat jaw's wire contact).
//!
//! Each jaw's offset (reading − contact angle) is subtracted from its later readings
//! ([`SutureTask::jaw_reading`]). What remains differs from the reference condition only by
//! the squeeze (the servo pushes harder on a jaw that stopped earlier: a few tenths of a
//! degree) and by the coupling's error across wrist poses; both stay well inside the margins.
//! The state machine reads only the jaws' measured angles here, as a real PSM gives them.

use super::phase::{JawZeroStage, Phase};
use super::SutureTask;
use crate::perception::NeedlePerception;
use crate::planning::ThrowPlanner;
use crate::report::{FailureCause, Role};
use mts_hal::{Arm, Gripper, StereoCamera};

impl<A, S, P, N> SutureTask<A, S, P, N>
where
    A: Arm + Gripper,
    S: StereoCamera,
    P: ThrowPlanner,
    N: NeedlePerception,
{
    /// The set-up of the jaws' zero references (module docs), then planning.
    pub(super) fn jaw_zero(&mut self, stage: JawZeroStage) -> Result<(), FailureCause> {
        match stage {
            JawZeroStage::Close => {
                if self.belief.holder != Some(Role::Left) {
                    self.queue_jaw(Role::Left, mts_hal::gripper::JAW_CLOSED_RAD);
                }
                self.transition(
                    Phase::JawZero(JawZeroStage::Read),
                    "left jaw closing on nothing".into(),
                );
            }
            JawZeroStage::Read => {
                let snap = self.cfg.snap.is_some();
                let wire = self.cfg.needle.wire_diameter;
                let seated = self.grips.snap.contact_angle(wire, snap);
                let mut notes = Vec::new();
                for role in [Role::Right, Role::Left] {
                    let contact = match self.belief.holder {
                        Some(r) if r == role => seated,
                        // the right jaw is open unless it holds the needle
                        _ if role == Role::Right => continue,
                        _ => 0.0,
                    };
                    let (_, raw) = self.raw_jaw_reading(role)?;
                    let offset = raw - contact;
                    let name = if role == Role::Right { "right" } else { "left" };
                    if offset.is_finite() && offset.abs() <= self.cfg.handling.jaw_zero_limit {
                        self.jaws.offset[role.index()] = Some(offset);
                        notes.push(format!("{name} {:+.2}°", offset.to_degrees()));
                    } else {
                        notes.push(format!(
                            "{name} refused ({:+.2}° off, limit {:.1}°)",
                            offset.to_degrees(),
                            self.cfg.handling.jaw_zero_limit.to_degrees()
                        ));
                    }
                }
                self.jaws.done = true;
                if self.belief.holder != Some(Role::Left) {
                    self.queue_jaw(Role::Left, mts_hal::gripper::JAW_OPEN_RAD);
                }
                self.transition(
                    Phase::Plan,
                    format!("jaw zero references: {}", notes.join(", ")),
                );
            }
        }
        Ok(())
    }
}
