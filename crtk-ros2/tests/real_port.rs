//! `mts-crtk serve --port udp:IP --io-config FILE`, the path for real boards, against simulated
//! Rev 9 QLA boards standing in for them: the boards of the real PSM1 s/n 28007 IO file served
//! with a PSM plant at 127.0.0.100+id:1394 (as `mts-sim boards --arm PSM1` serves them), the
//! server a separate process that finds them as it would find a lab's, a [`CrtkArm`] driving it.
//! Inside a private network namespace (root; otherwise one line and a skip): port 1394 and
//! DDS's multicast stay there.

mod common;

use mts_crtk::client::{ClientOptions, CrtkArm};
use mts_crtk::ros::RosNode;
use mts_hal::{Arm, Gripper, OperatingState, StateCommand, UtcClock};
use mts_sim::boards::{
    self, BoardConfig, BoardKind, ClockMode, Rig, RigConfig, UdpConfig, UdpMode,
};
use mts_sim::plant::{attach_psm, PsmPlantConfig};
use std::net::Ipv4Addr;
use std::process::{Command, Stdio};
use std::time::Duration;

const IO_FILE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../dvrk-driver/config/dvrk/jhu-dVRK/sawRobotIO1394-PSM1-28007.json"
);

#[test]
fn serve_on_a_dvrk_port_with_the_arms_io_file() {
    let r = hil_tests::netns::in_netns(|ns| {
        use hil_tests::netns::ip;
        if !(ip(&["link", "set", "lo", "multicast", "on"])
            && ip(&["route", "add", "224.0.0.0/4", "dev", "lo"]))
        {
            return Err("no multicast route on the namespace's loopback".to_string());
        }
        run(ns);
        Ok(())
    });
    match r {
        Ok(Ok(())) => {}
        Ok(Err(why)) | Err(why) => println!("serve_on_a_dvrk_port: skipped: {why}"),
    }
}

fn run(ns: &str) {
    let cfg = dvrk_driver::arm::ArmConfig::from_io_file(IO_FILE, None).expect("PSM1 IO file");
    let boards_cfg = cfg
        .boards
        .iter()
        .map(|b| BoardConfig::new(b.id, BoardKind::Qla))
        .collect();
    let mut rig = Rig::new(RigConfig::ethernet_only(boards_cfg)).unwrap();
    let plant = attach_psm(&mut rig, &cfg, PsmPlantConfig::default()).unwrap();
    let sim = boards::shared(rig, ClockMode::Wall);
    let base = Ipv4Addr::new(127, 0, 0, 100);
    let boards = boards::serve_udp(
        &sim,
        UdpConfig {
            base,
            port: 1394,
            mode: UdpMode::LibraryCompatible,
        },
    )
    .expect("boards on 127.0.0.100+id:1394");
    // as a board's FPGA is never descheduled (root; refused otherwise, and said so)
    if let Some(note) = boards.set_realtime_priority(dvrk_driver::arm::psm::IO_THREAD_PRIORITY) {
        println!("real_port: {note}");
    }

    let mut server = Command::new("ip")
        .args(["netns", "exec", ns, env!("CARGO_BIN_EXE_mts-crtk"), "serve"])
        .args(["--port", "udp:127.0.0.100", "--io-config", IO_FILE])
        .args(["--domain", "26", "--duration-s", "60"])
        // the boards and the server share this 2-core machine with the rest of the suite
        .args(["--io-period-factor", "5"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn mts-crtk serve");
    let mut line = String::new();
    if let Some(out) = server.stdout.take() {
        use std::io::BufRead;
        let _ = std::io::BufReader::new(out).read_line(&mut line);
    }
    assert!(line.contains("serving /PSM1"), "server: {line:?}");

    let opts = ClientOptions {
        joints: mts_crtk::sim::joint_infos(&cfg, 6),
        busy_grace: Duration::from_millis(300),
    };
    let mut arm = CrtkArm::new(
        RosNode::new(26, "controller").unwrap(),
        "PSM1",
        opts,
        UtcClock,
    )
    .unwrap();
    arm.wait_connected(Duration::from_secs(20)).unwrap();
    assert_eq!(
        arm.operating_state().unwrap().state,
        OperatingState::Disabled,
        "the arm starts disabled, as the dVRK console starts it"
    );
    arm.state_command(StateCommand::Home).unwrap();
    common::wait_ready(&mut arm, "homed", Duration::from_secs(60));
    let goal = [-0.1, 0.1, 0.1, -0.2, 0.2, 0.1];
    arm.move_jp(&goal).unwrap();
    common::wait_ready(&mut arm, "move_jp", Duration::from_secs(60));
    arm.jaw_move_jp(0.5).unwrap();
    common::wait_ready(&mut arm, "jaw", Duration::from_secs(60));
    std::thread::sleep(Duration::from_millis(300));
    let q = arm.measured_js().unwrap().position;
    let truth = plant.truth();
    let _ = server.kill();
    let _ = server.wait();
    boards.shutdown();
    for (i, (a, b)) in q.iter().zip(goal).enumerate() {
        assert!((a - b).abs() < 3e-3, "joint {i}: measured {a}, goal {b}");
    }
    assert!((truth.jaw - 0.5).abs() < 0.05, "true jaw {}", truth.jaw);
    assert!(arm.take_errors().is_empty());
}
