//! Latency and rates of `mts-crtk`'s server on a simulated PSM, over RustDDS on loopback
//! (inside a private network namespace: root). Not a criterion bench: a real-time system
//! measured on the wall clock, one run.
//!
//! `cargo bench -p mts-crtk --bench crtk_latency [-- STEPS RATE_HZ]` (default 200 steps, 100 Hz):
//! a simulated PSM1 (boards, plant, `dvrk-driver` at 1.5 kHz on the wall clock) served by
//! `ArmServer` from one thread; a second DDS participant in this process homes it, moves it to
//! a start pose, then sends `servo_jp` steps of 2 mrad on the outer yaw, alternating, every
//! 150 ms, and times from each publish to the first `setpoint_js` and the first `measured_js`
//! that show it (setpoint: half the step; measured: 0.5 mrad). Then it counts every state
//! topic's messages for 5 s.

use mts_crtk::msg;
use mts_crtk::ros::RosNode;
use mts_crtk::ros2_client::Subscription;
use mts_crtk::server::{guard, ArmServer, GuardConfig, ServerOptions};
use mts_hal::{Clock, UtcClock};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

fn pct(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    v[((v.len() - 1) as f64 * p).round() as usize]
}

fn take_all<M: msg::RosMessage>(s: &Subscription<M>) -> Vec<M> {
    let mut out = Vec::new();
    while let Ok(Some((m, _))) = s.take() {
        out.push(m);
    }
    out
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    let steps: usize = args.first().and_then(|s| s.parse().ok()).unwrap_or(200);
    let rate: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(100.0);
    let r = hil_tests::netns::in_netns(move |_| {
        use hil_tests::netns::ip;
        if !(ip(&["link", "set", "lo", "multicast", "on"])
            && ip(&["route", "add", "224.0.0.0/4", "dev", "lo"]))
        {
            println!("crtk_latency: skipped: no multicast route on the namespace's loopback");
            return;
        }
        run(steps, rate);
    });
    if let Err(why) = r {
        println!("crtk_latency: skipped: {why}");
    }
}

fn run(steps: usize, rate: f64) {
    let sim = mts_crtk::sim::SimArms::start(&["PSM1".to_string()], &[], 1, 5).expect("sim");
    let psm = sim.arms().remove(0);
    let clock = psm.clock();
    let stop = Arc::new(AtomicBool::new(false));
    let stop2 = stop.clone();
    let opts = ServerOptions {
        rate_hz: rate,
        ..ServerOptions::default()
    };
    let server = std::thread::spawn(move || {
        let epoch = UtcClock.now().saturating_sub(clock.now());
        let g = guard(psm, clock.clone(), &GuardConfig::default());
        let mut s = ArmServer::new(
            RosNode::new(30, "server").unwrap(),
            vec![("PSM1".to_string(), g)],
            opts,
            epoch,
        )
        .unwrap();
        s.run(&clock, &stop2);
    });
    let mut node = RosNode::new(30, "bench").unwrap();
    let sub_js = node
        .subscription::<msg::JointState>("/PSM1/measured_js")
        .unwrap();
    let sub_sp = node
        .subscription::<msg::JointState>("/PSM1/setpoint_js")
        .unwrap();
    let sub_state = node
        .subscription::<msg::OperatingState>("/PSM1/operating_state")
        .unwrap();
    let others = ["measured_cp", "setpoint_cp"].map(|t| {
        node.subscription::<msg::PoseStamped>(&format!("/PSM1/{t}"))
            .unwrap()
    });
    let sub_cv = node
        .subscription::<msg::TwistStamped>("/PSM1/measured_cv")
        .unwrap();
    let jaw = ["jaw/measured_js", "jaw/setpoint_js"].map(|t| {
        node.subscription::<msg::JointState>(&format!("/PSM1/{t}"))
            .unwrap()
    });
    let cmd = node
        .publisher::<msg::StringStamped>("/PSM1/state_command")
        .unwrap();
    let servo = node.publisher::<msg::JointState>("/PSM1/servo_jp").unwrap();
    let move_jp = node.publisher::<msg::JointState>("/PSM1/move_jp").unwrap();
    let header = || msg::Header {
        stamp: msg::Time::from_duration(UtcClock.now()),
        frame_id: String::new(),
    };
    let wait_state = |want: &dyn Fn(&msg::OperatingState) -> bool, secs: u64| {
        let t0 = Instant::now();
        loop {
            if take_all(&sub_state).iter().any(want) {
                return;
            }
            assert!(t0.elapsed().as_secs() < secs, "state not reached");
            std::thread::sleep(Duration::from_millis(2));
        }
    };
    wait_state(&|s| s.state == "DISABLED", 20);
    cmd.publish(msg::StringStamped {
        header: header(),
        string: "home".into(),
    })
    .unwrap();
    wait_state(&|s| s.is_homed && !s.is_busy && s.state == "ENABLED", 60);
    let start = vec![0.1, -0.1, 0.12, 0.2, 0.1, -0.1];
    move_jp
        .publish(msg::JointState {
            header: header(),
            position: start.clone(),
            ..Default::default()
        })
        .unwrap();
    wait_state(&|s| s.is_busy, 5);
    wait_state(&|s| !s.is_busy, 30);
    std::thread::sleep(Duration::from_millis(500));
    let mut rest = take_all(&sub_js).last().map_or(start[0], |m| m.position[0]);
    take_all(&sub_sp);
    take_all(&sub_state);
    let stream_start = Instant::now();
    let mut states_in_stream = 0;

    let step = 0.002;
    let (mut to_setpoint, mut to_measured) = (Vec::new(), Vec::new());
    let mut missed = 0;
    let mut q = start.clone();
    for k in 0..steps {
        let base = q[0];
        q[0] = start[0] + if k % 2 == 0 { step } else { 0.0 };
        let sign = (q[0] - base).signum();
        let t0 = Instant::now();
        servo
            .publish(msg::JointState {
                header: header(),
                position: q.clone(),
                ..Default::default()
            })
            .unwrap();
        let (mut sp, mut ms) = (None, None);
        let mut last = rest;
        while t0.elapsed() < Duration::from_millis(150) {
            for m in take_all(&sub_sp) {
                if sp.is_none() && (m.position[0] - base).abs() > step / 2.0 {
                    sp = Some(t0.elapsed());
                }
            }
            for m in take_all(&sub_js) {
                if ms.is_none() && (m.position[0] - rest) * sign > 0.0005 {
                    ms = Some(t0.elapsed());
                }
                last = m.position[0];
            }
            states_in_stream += take_all(&sub_state).len();
            std::thread::sleep(Duration::from_micros(200));
        }
        rest = last;
        match (sp, ms) {
            (Some(a), Some(b)) => {
                to_setpoint.push(a.as_secs_f64() * 1e3);
                to_measured.push(b.as_secs_f64() * 1e3);
            }
            _ => missed += 1,
        }
    }
    states_in_stream += take_all(&sub_state).len();
    let stream_s = stream_start.elapsed().as_secs_f64();
    // sustained rates
    take_all(&sub_js);
    take_all(&sub_sp);
    take_all(&sub_cv);
    take_all(&sub_state);
    for s in others.iter() {
        take_all(s);
    }
    for s in jaw.iter() {
        take_all(s);
    }
    let mut states = Vec::new();
    let window = Duration::from_secs(5);
    let t0 = Instant::now();
    let mut counts = [0usize; 8];
    while t0.elapsed() < window {
        counts[0] += take_all(&sub_js).len();
        counts[1] += take_all(&sub_sp).len();
        counts[2] += take_all(&others[0]).len();
        counts[3] += take_all(&others[1]).len();
        counts[4] += take_all(&sub_cv).len();
        counts[5] += take_all(&jaw[0]).len();
        counts[6] += take_all(&jaw[1]).len();
        let st = take_all(&sub_state);
        counts[7] += st.len();
        states.extend(st);
        std::thread::sleep(Duration::from_millis(1));
    }
    let secs = t0.elapsed().as_secs_f64();
    stop.store(true, Ordering::Release);
    server.join().unwrap();
    println!(
        "servo_jp -> setpoint_js change: p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms ({} steps, {} missed)",
        pct(&mut to_setpoint.clone(), 0.5),
        pct(&mut to_setpoint.clone(), 0.99),
        pct(&mut to_setpoint, 1.0),
        steps,
        missed
    );
    println!(
        "servo_jp -> measured_js change (0.5 of 2 mrad): p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms",
        pct(&mut to_measured.clone(), 0.5),
        pct(&mut to_measured.clone(), 0.99),
        pct(&mut to_measured, 1.0),
    );
    println!(
        "operating_state during the servo_jp steps: {states_in_stream} messages in {stream_s:.1} s"
    );
    let names = [
        "measured_js",
        "setpoint_js",
        "measured_cp",
        "setpoint_cp",
        "measured_cv",
        "jaw/measured_js",
        "jaw/setpoint_js",
        "operating_state",
    ];
    if std::env::var_os("CRTK_BENCH_STATES").is_some() {
        for s in &states {
            println!("{s:?}");
        }
    }
    for (n, c) in names.iter().zip(counts) {
        println!("/PSM1/{n}: {:.1} Hz over {secs:.1} s", c as f64 / secs);
    }
}
