//! The planner on a robot that is not a dVRK: a UR-type arm holding a needle driver.
//!
//! ```text
//! cargo run --release -p needle-planner --example other_robot
//! ```
//!
//! The planner knows nothing of robots: it returns needle **tip** poses in whatever frame the
//! entry and exit were given in (here the arm's base frame, metres). The robot's own code turns
//! each tip pose into its tool pose through the needle's pose in the driver's jaws, and streams
//! it. `Arm` below stands for that code (a UR's `servoL`, a KUKA's FRI, a ROS `PoseStamped`
//! topic); this example prints the commands. The first lines are the README's ten-line example.

use nalgebra::{Isometry3, Point3, Vector3};
use needle_planner::{plan_throw, tip_pose, PlanError, Settings, ThrowSpec};

/// Whatever streams Cartesian tool poses to your robot.
trait Arm {
    /// Commands the tool flange's pose in the base frame (m).
    fn servo_cp(&mut self, tool_in_base: &Isometry3<f64>);
}

/// Prints the commands instead of moving a robot.
struct PrintingArm(usize);

impl Arm for PrintingArm {
    fn servo_cp(&mut self, tool_in_base: &Isometry3<f64>) {
        let p = tool_in_base.translation.vector * 1e3;
        println!(
            "servo_cp {:2}: tool at ({:7.2}, {:7.2}, {:7.2}) mm",
            self.0, p.x, p.y, p.z
        );
        self.0 += 1;
    }
}

fn main() -> Result<(), PlanError> {
    let mut arm = PrintingArm(0);
    // --- the README's ten lines ---
    // tissue surface at z = 0.10 m in the arm's base frame; a 10 mm bite along x
    let entry = tip_pose(Point3::new(0.395, 0.0, 0.10), -Vector3::z(), -Vector3::y());
    let exit = tip_pose(Point3::new(0.405, 0.0, 0.10), Vector3::z(), -Vector3::y());
    let plan = plan_throw(&ThrowSpec::new(entry, exit), &Settings::default())?;
    // where the driver's tool frame sits in the needle's tip frame (from your grasp)
    let tool_in_tip = Isometry3::translation(0.0, 0.0, -0.015);
    for tip_in_base in &plan.poses {
        arm.servo_cp(&(tip_in_base * tool_in_tip));
    }
    // --- end ---
    println!(
        "{} poses, {:.0} mm {} circle needle ({:?})",
        plan.poses.len(),
        plan.needle.length() * 1e3,
        plan.needle.arc_fraction,
        plan.status
    );
    Ok(())
}
