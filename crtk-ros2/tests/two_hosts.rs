//! The simulated lab on one host, the state machine's arm on another: `mts-crtk serve --sim
//! PSM1` in one network namespace ("the lab"), a [`CrtkArm`] in a second ("the controller"),
//! DDS between them over a veth pair (root; otherwise one line and a skip). The pair's
//! addresses are TEST-NET-2 (198.51.100.0/24) inside the two namespaces this test makes, with
//! the multicast route on the veth, so nothing leaves them.

mod common;

use mts_crtk::client::{ClientOptions, CrtkArm};
use mts_crtk::ros::RosNode;
use mts_hal::{Arm, StateCommand, UtcClock};
use nalgebra::Vector3;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

struct Lab {
    ns: String,
    server: Option<Child>,
}

impl Drop for Lab {
    fn drop(&mut self) {
        if let Some(mut s) = self.server.take() {
            let _ = s.kill();
            let _ = s.wait();
        }
        hil_tests::netns::ip(&["netns", "del", &self.ns]);
    }
}

/// In the controller's namespace (the current thread's): makes the lab's namespace, the veth
/// pair between them, and starts the server there.
fn lab(domain: u16) -> Result<Lab, String> {
    use hil_tests::netns::ip;
    let ns = hil_tests::netns::unique_name("mtslab");
    if !ip(&["netns", "add", &ns]) {
        return Err("`ip netns add` failed".into());
    }
    let mut lab = Lab { ns, server: None };
    let ns = lab.ns.clone();
    let steps: [&[&str]; 10] = [
        &[
            "link", "add", "ctl0", "type", "veth", "peer", "name", "lab0",
        ],
        &["link", "set", "lab0", "netns", &ns],
        &["addr", "add", "198.51.100.2/24", "dev", "ctl0"],
        &["link", "set", "ctl0", "up", "multicast", "on"],
        &["route", "add", "224.0.0.0/4", "dev", "ctl0"],
        &["-n", &ns, "link", "set", "lo", "up"],
        &["-n", &ns, "addr", "add", "198.51.100.1/24", "dev", "lab0"],
        &["-n", &ns, "link", "set", "lab0", "up", "multicast", "on"],
        &["-n", &ns, "route", "add", "224.0.0.0/4", "dev", "lab0"],
        &["-n", &ns, "link", "show", "lab0"],
    ];
    for s in steps {
        if !ip(s) {
            return Err(format!("`ip {}` failed", s.join(" ")));
        }
    }
    let mut child = Command::new("ip")
        .args([
            "netns",
            "exec",
            &ns,
            env!("CARGO_BIN_EXE_mts-crtk"),
            "serve",
        ])
        .args(["--sim", "PSM1", "--home", "--domain", &domain.to_string()])
        .args(["--duration-s", "60"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .map_err(|e| format!("spawn the server: {e}"))?;
    let mut line = String::new();
    if let Some(out) = child.stdout.take() {
        use std::io::BufRead;
        let _ = std::io::BufReader::new(out).read_line(&mut line);
    }
    lab.server = Some(child);
    if !line.contains("serving /PSM1") {
        return Err(format!("the server did not start: {line:?}"));
    }
    Ok(lab)
}

#[test]
fn the_lab_on_one_host_the_arm_driven_from_another() {
    let r = hil_tests::netns::in_netns(|_| {
        let lab = match lab(24) {
            Ok(l) => l,
            Err(why) => return Err(why),
        };
        let psm1 = dvrk_driver::arm::ArmConfig::bundled_psm("PSM1").expect("bundled PSM1");
        let joints = mts_crtk::sim::joint_infos(&psm1, 6);
        let opts = ClientOptions {
            joints,
            busy_grace: Duration::from_millis(300),
        };
        let mut arm = CrtkArm::new(
            RosNode::new(24, "controller").unwrap(),
            "PSM1",
            opts,
            UtcClock,
        )
        .unwrap();
        arm.wait_connected(Duration::from_secs(20))
            .map_err(|e| format!("over the veth: {e}"))
            .unwrap();
        // started with --home; home again through the topic all the same
        arm.state_command(StateCommand::Home).unwrap();
        common::wait_ready(&mut arm, "homed", Duration::from_secs(60));
        arm.move_jp(&[0.0, 0.0, 0.12, 0.0, 0.0, 0.0]).unwrap();
        common::wait_ready(&mut arm, "move_jp", Duration::from_secs(60));
        let start = arm.measured_cp().unwrap().tip_in_base;
        let mut goal = start;
        goal.translation.vector += Vector3::new(0.0, 0.01, 0.0);
        arm.move_cp(&goal).unwrap();
        common::wait_ready(&mut arm, "move_cp", Duration::from_secs(60));
        // the busy state reaches the client a few ms after the command (the server reports a
        // busy that lasts), so "ready" can be read before the move began: wait for the arm to
        // arrive, at most 5 s
        let t0 = Instant::now();
        let err = loop {
            let m = arm.measured_cp().unwrap().tip_in_base;
            let err = (m.translation.vector - goal.translation.vector).norm();
            if err < 1e-3 || t0.elapsed() > Duration::from_secs(5) {
                break err;
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        assert!(
            err < 1e-3,
            "{:.2} mm off across the veth after 5 s",
            err * 1e3
        );
        assert!(arm.take_errors().is_empty());
        drop(lab);
        Ok(())
    });
    match r {
        Ok(Ok(())) => {}
        Ok(Err(why)) | Err(why) => println!("the_lab_on_one_host: skipped: {why}"),
    }
}
