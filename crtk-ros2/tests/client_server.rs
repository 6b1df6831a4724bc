//! The client ([`CrtkArm`]) against the server ([`ArmServer`]) over real DDS (RustDDS, UDP on
//! loopback), inside a private network namespace (root; otherwise each test prints one line and
//! skips): DDS discovery multicasts, and that must stay on the namespace's own loopback.
//!
//! `ideal_arm_*`: the server drives `mts-hal`'s ideal arm in the test's thread (its command log
//! shows what reached the arm); `simulated_psm_*`: `mts-crtk`'s simulated PSM (boards, plant,
//! `dvrk-driver`) served from a thread, driven by the client as the state machine would, and
//! judged by the plant's true tool tip.

mod common;

use mts_crtk::client::{ClientOptions, CrtkArm};
use mts_crtk::msg;
use mts_crtk::ros::RosNode;
use mts_crtk::server::{guard, ArmServer, GuardConfig, ServerOptions};
use mts_hal::limits::WorkspaceBox;
use mts_hal::mock::{Command, IdealArm};
use mts_hal::{Arm, Clock, Gripper, OperatingState, StateCommand, SystemClock, UtcClock};
use nalgebra::{Isometry3, Vector3};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Runs `f` in a fresh network namespace whose loopback carries multicast; `None` (after one
/// line saying why) where that cannot be made.
fn in_private_net<R: Send + 'static>(
    test: &str,
    f: impl FnOnce() -> R + Send + 'static,
) -> Option<R> {
    let r = hil_tests::netns::in_netns(move |_| {
        use hil_tests::netns::ip;
        let ok = ip(&["link", "set", "lo", "multicast", "on"])
            && ip(&["route", "add", "224.0.0.0/4", "dev", "lo"]);
        ok.then(f)
    });
    match r {
        Ok(Some(v)) => Some(v),
        Ok(None) => {
            println!("{test}: skipped: no multicast route on the namespace's loopback");
            None
        }
        Err(why) => {
            println!("{test}: skipped: {why}");
            None
        }
    }
}

/// Steps `server` (if any) and polls until `done` or `timeout` (wall clock: DDS is real time).
fn pump<S: FnMut(), D: FnMut() -> bool>(mut step: S, mut done: D, timeout: Duration) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < timeout {
        step();
        if done() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    false
}

#[test]
fn ideal_arm_driven_through_the_client_and_bad_commands_refused() {
    in_private_net("ideal_arm_driven_through_the_client", || {
        let clock = Arc::new(SystemClock::new());
        let arm = IdealArm::new("PSM1", clock.clone());
        let joints = arm.configuration_js().to_vec();
        let cfg = GuardConfig {
            workspace: WorkspaceBox {
                min: [-0.2, -0.2, -0.2],
                max: [0.2, 0.2, 0.2],
            },
            ..GuardConfig::default()
        };
        let epoch = UtcClock.now().saturating_sub(clock.now());
        let node = RosNode::new(21, "server").expect("server node");
        let mut server = ArmServer::new(
            node,
            vec![("PSM1".to_string(), guard(arm, clock.clone(), &cfg))],
            ServerOptions::default(),
            epoch,
        )
        .expect("server");
        let opts = ClientOptions {
            joints,
            busy_grace: Duration::from_millis(100),
        };
        let mut client =
            CrtkArm::new(RosNode::new(21, "client").unwrap(), "/PSM1", opts, UtcClock).unwrap();
        let c2 = clock.clone();
        let mut step = || server.step(c2.now());

        // discovery, then the first state
        assert!(
            pump(
                &mut step,
                || client.measured_js().is_ok() && client.operating_state().is_ok(),
                Duration::from_secs(20)
            ),
            "no state from the server"
        );
        assert_eq!(
            client.operating_state().unwrap().state,
            OperatingState::Disabled
        );
        // before enable, a motion command is refused by the client itself
        assert!(client.move_jp(&[0.0; 6]).is_err());

        client.state_command(StateCommand::Enable).unwrap();
        assert!(pump(
            &mut step,
            || client.operating_state().unwrap().state == OperatingState::Enabled,
            Duration::from_secs(5)
        ));
        client.state_command(StateCommand::Home).unwrap();
        assert!(
            pump(
                &mut step,
                || client.operating_state().unwrap().is_ready(),
                Duration::from_secs(5)
            ),
            "{:?}",
            client.operating_state()
        );

        // move_cp, then the measured pose follows
        let goal = Isometry3::new(Vector3::new(0.01, -0.02, -0.1), Vector3::new(0.0, 0.2, 0.0));
        client.move_cp(&goal).unwrap();
        assert!(
            pump(
                &mut step,
                || {
                    let m = client.measured_cp().unwrap().tip_in_base;
                    (m.translation.vector - goal.translation.vector).norm() < 1e-9
                        && !client.operating_state().unwrap().is_busy
                },
                Duration::from_secs(5)
            ),
            "measured_cp {:?}",
            client.measured_cp()
        );
        assert!(client.measured_cp().unwrap().timestamp.as_secs() > 1_600_000_000);

        // servo_jp: a small step is applied, and the joint names travel with it
        let mut q = client.measured_js().unwrap().position;
        q[0] += 0.0005;
        client.servo_jp(&q).unwrap();
        assert!(pump(
            &mut step,
            || (client.measured_js().unwrap().position[0] - q[0]).abs() < 1e-12,
            Duration::from_secs(5)
        ));

        // servo_cp: a 0.5 mm step of the tip
        let mut tip = client.measured_cp().unwrap().tip_in_base;
        tip.translation.vector.x += 0.0005;
        client.servo_cp(&tip).unwrap();
        assert!(pump(
            &mut step,
            || (client.measured_cp().unwrap().tip_in_base.translation.vector
                - tip.translation.vector)
                .norm()
                < 1e-9,
            Duration::from_secs(5)
        ));
        q = client.measured_js().unwrap().position;

        // the jaw, streamed and moved
        client.jaw_servo_jp(0.2).unwrap();
        assert!(pump(
            &mut step,
            || client
                .jaw_measured_js()
                .is_ok_and(|j| (j.position[0] - 0.2).abs() < 1e-12),
            Duration::from_secs(5)
        ));
        client.jaw_move_jp(0.3).unwrap();
        assert!(pump(
            &mut step,
            || client
                .jaw_measured_js()
                .is_ok_and(|j| (j.position[0] - 0.3).abs() < 1e-12),
            Duration::from_secs(5)
        ));

        // refused by the server's decorators: a joint out of range, a goal out of the box,
        // a step too fast for a stream
        let mut far = q.clone();
        far[0] = 0.45; // inside the arm's ±0.5 m, but the stream's step is too fast
        client.servo_jp(&far).unwrap();
        let out_of_box = Isometry3::translation(0.0, 0.0, -0.3);
        client.move_cp(&out_of_box).unwrap();
        let mut beyond = q.clone();
        beyond[2] = 0.7; // outside the joint's ±0.5 m
        client.move_jp(&beyond).unwrap();

        // and by the server's reading: NaN, a stale stamp, an unknown joint name, sent raw
        let mut raw = RosNode::new(21, "raw").unwrap();
        let servo = raw.publisher::<msg::JointState>("/PSM1/servo_jp").unwrap();
        let state = raw
            .publisher::<msg::StringStamped>("/PSM1/state_command")
            .unwrap();
        // let the raw writers be discovered before they write
        let _ = pump(&mut step, || false, Duration::from_millis(1500));
        let fresh = msg::Time::from_duration(UtcClock.now());
        let stale = msg::Time::from_duration(UtcClock.now() - Duration::from_secs(5));
        let js = |stamp: msg::Time, names: Vec<String>, p: Vec<f64>| msg::JointState {
            header: msg::Header {
                stamp,
                frame_id: String::new(),
            },
            name: names,
            position: p,
            ..Default::default()
        };
        let mut nan = q.clone();
        nan[3] = f64::NAN;
        servo.publish(js(fresh, vec![], nan)).unwrap();
        servo.publish(js(stale, vec![], q.clone())).unwrap();
        let mut names: Vec<String> = (0..6).map(|i| format!("j{i}")).collect();
        names[0] = "x".into();
        servo.publish(js(fresh, names, q.clone())).unwrap();
        state
            .publish(msg::StringStamped {
                header: msg::Header {
                    stamp: fresh,
                    frame_id: String::new(),
                },
                string: "fly".into(),
            })
            .unwrap();

        let mut errors = Vec::new();
        let wanted = [
            "servo_jp refused: x speed",
            "move_cp refused: tool tip z",
            "move_jp refused: joint z goal 0.7",
            "servo_jp refused: position of joint rx is not finite",
            "servo_jp refused: stale",
            "servo_jp refused: joint \"j1\"",
            "state_command refused: unknown state command \"fly\"",
        ];
        let all_seen = pump(
            &mut step,
            || {
                errors.extend(client.take_errors());
                wanted.iter().all(|w| errors.iter().any(|e| e.contains(w)))
            },
            Duration::from_secs(10),
        );
        assert!(all_seen, "errors seen: {errors:#?}");

        // none of the refused commands reached the arm
        let ideal = server.arm_mut("/PSM1").unwrap().inner().inner().inner();
        for c in &ideal.log {
            match c {
                Command::ServoJp(p) | Command::MoveJp(p) => {
                    assert!(p.iter().all(|v| v.is_finite()), "{c:?}");
                    assert!(p[0] < 0.4 && p[2] < 0.5, "{c:?}");
                }
                Command::MoveCp(p) => assert!(p.translation.z > -0.2, "{c:?}"),
                _ => {}
            }
        }
        let st = server.stats("/PSM1").unwrap();
        assert_eq!(st.refused, 7, "{st:?}");
        assert!(st.accepted >= 7, "{st:?}");
    });
}

#[cfg(feature = "sim")]
#[test]
fn simulated_psm_homed_and_moved_through_the_client() {
    in_private_net("simulated_psm_homed_and_moved_through_the_client", || {
        let sim = mts_crtk::sim::SimArms::start(&["PSM1".to_string()], &[], 3, 11)
            .expect("simulated PSM1");
        let psm = sim.arms().remove(0);
        let joints = psm.configuration_js().to_vec();
        let arm_clock = psm.clock();
        let stop = Arc::new(AtomicBool::new(false));
        let stop2 = stop.clone();
        let server = std::thread::spawn(move || {
            let epoch = UtcClock.now().saturating_sub(arm_clock.now());
            let guarded = guard(psm, arm_clock.clone(), &GuardConfig::default());
            let mut server = ArmServer::new(
                RosNode::new(22, "server").expect("node"),
                vec![("PSM1".to_string(), guarded)],
                ServerOptions::default(),
                epoch,
            )
            .expect("server");
            server.run(&arm_clock, &stop2);
            server.stats("/PSM1")
        });
        let opts = ClientOptions {
            joints,
            busy_grace: Duration::from_millis(300),
        };
        let mut arm =
            CrtkArm::new(RosNode::new(22, "client").unwrap(), "PSM1", opts, UtcClock).unwrap();
        arm.wait_connected(Duration::from_secs(20))
            .expect("connected");
        arm.state_command(StateCommand::Home).unwrap();
        common::wait_ready(&mut arm, "homing", Duration::from_secs(60));
        arm.move_jp(&[0.1, -0.1, 0.12, 0.2, 0.1, -0.1]).unwrap();
        common::wait_ready(&mut arm, "move_jp", Duration::from_secs(30));
        let start = arm.measured_cp().unwrap().tip_in_base;
        let goal = Isometry3::from_parts(
            (start.translation.vector + Vector3::new(0.01, -0.005, 0.003)).into(),
            start.rotation,
        );
        arm.move_cp(&goal).unwrap();
        common::wait_ready(&mut arm, "move_cp", Duration::from_secs(30));
        arm.jaw_move_jp(0.4).unwrap();
        common::wait_ready(&mut arm, "jaw", Duration::from_secs(30));
        // let the PID settle
        std::thread::sleep(Duration::from_millis(300));
        let measured = arm.measured_cp().unwrap().tip_in_base;
        let (true_tip, true_jaw) = sim.truth(0).unwrap();
        stop.store(true, Ordering::Release);
        let stats = server.join().unwrap().unwrap();
        let err = |p: &Isometry3<f64>| (p.translation.vector - goal.translation.vector).norm();
        // the measured tip (driver's kinematics through the topics) and the plant's true tip
        assert!(
            err(&measured) < 1e-3,
            "measured {:.2} mm off",
            err(&measured) * 1e3
        );
        assert!(
            err(&true_tip) < 1.5e-3,
            "true tip {:.2} mm off",
            err(&true_tip) * 1e3
        );
        assert!((true_jaw - 0.4).abs() < 0.05, "jaw {true_jaw}");
        assert_eq!(stats.refused, 0, "{stats:?}: {:?}", arm.take_errors());
        assert!(stats.accepted >= 4, "{stats:?}");
    });
}

/// The lockstep link (`mts_crtk::lockstep`): on a manual clock, with no sleep between the
/// steps, every command is taken by the server when `deliver` returns and every state message
/// by the gated client when it answers, by the topics' sequence numbers; the probes of the
/// handshake never reach the arm.
#[test]
fn lockstep_link_delivers_every_message_before_the_clock_moves() {
    use mts_crtk::lockstep::{Gate, LockstepLink};
    use mts_hal::mock::ManualClock;
    in_private_net("lockstep_link_delivers_every_message", || {
        let clock = Arc::new(ManualClock::new());
        let dyn_clock: Arc<dyn Clock> = clock.clone();
        let start = Isometry3::translation(0.0, 0.0, -0.1);
        let arm = IdealArm::ready_at("PSM1", dyn_clock, &start);
        let joints = arm.configuration_js().to_vec();
        let node = RosNode::new(23, "server").expect("server node");
        let served = vec![(
            "PSM1".to_string(),
            guard(arm, clock.clone(), &GuardConfig::default()),
        )];
        let server =
            ArmServer::new(node, served, ServerOptions::default(), Duration::ZERO).unwrap();
        let gate = Gate::new(Duration::from_secs(20));
        let mut link = LockstepLink::new(
            server,
            vec![("/PSM1".into(), gate.clone())],
            Duration::from_secs(20),
        )
        .unwrap();
        let opts = ClientOptions {
            joints,
            busy_grace: Duration::from_millis(50),
        };
        let mut client = CrtkArm::new(
            RosNode::new(23, "client").unwrap(),
            "PSM1",
            opts,
            clock.clone(),
        )
        .unwrap();
        link.connect(clock.now(), &mut [&mut client])
            .expect("handshake");
        let mut client = client.gated(gate.clone());
        // what reached the ideal arm behind the server's decorators
        fn arm_log(
            link: &mut LockstepLink<mts_crtk::server::Guarded<IdealArm, Arc<ManualClock>>>,
        ) -> Vec<Command> {
            link.server_mut()
                .arm_mut("/PSM1")
                .map(|a| a.inner().inner().inner().log.clone())
                .unwrap_or_default()
        }
        assert!(
            client.take_errors().is_empty(),
            "the probes' refusals are taken off"
        );
        let q0 = client.measured_js().unwrap().position;
        for k in 1..=100 {
            let mut q = q0.clone();
            q[0] += 1e-5 * k as f64;
            client.servo_jp(&q).unwrap();
            link.deliver(clock.now()).unwrap();
            // the server has taken it at once: the arm has it before the clock moves
            let logged = arm_log(&mut link).last().cloned();
            assert_eq!(logged, Some(Command::ServoJp(q.clone())), "step {k}");
            clock.advance(Duration::from_millis(10));
            link.publish(clock.now());
            // and the client has the state published after it, with no wait of its own
            let js = client.measured_js().unwrap();
            assert_eq!(js.position, q, "step {k}");
        }
        let (sent, _) = client.counts();
        let (_, taken) = link.server_mut().counts("/PSM1").unwrap();
        assert_eq!(sent.get("servo_jp"), taken.get("servo_jp"));
        // nothing but the stream (and no probe) reached the arm
        let log = arm_log(&mut link);
        assert_eq!(log.len(), 100, "{:?}", &log[..log.len().min(5)]);
    });
}
