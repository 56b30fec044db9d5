//! The bus across real processes, on shared memory.

use rowpilot_bus::{Bus, BusConfig, Flow, Ipc, Trigger, Wake};
use rowpilot_msgs::topics::{ROW_POSE, SIM_STEP_DONE};
use rowpilot_msgs::{RowPose, StepDone};
use rowpilot_system_tests::{HEIGHT, TEST_FRAMES, WIDTH, checksum, fill_frame};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

fn namespace(test: &str) -> String {
    format!(
        "{test}_{}_{}",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_nanos()
            % 1_000_000_007
    )
}

fn peer(args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_bus-peer"))
        .args(args)
        .spawn()
        .expect("spawn bus-peer")
}

fn signal(child: &Child, sig: i32) {
    // SAFETY: kill(2) on our own child's pid.
    unsafe { libc::kill(child.id() as i32, sig) };
}

#[test]
fn every_640x480_frame_arrives_intact_in_another_process() {
    let ns = namespace("frames");
    let bus = Bus::<Ipc>::new(&BusConfig {
        node_name: "frames-rx".into(),
        namespace: ns.clone(),
    })
    .unwrap();
    let frames = bus.image_subscriber(&TEST_FRAMES).unwrap();
    let acks = bus.publisher::<StepDone>(&SIM_STEP_DONE).unwrap();
    const N: u64 = 120;
    let mut child = peer(&["frames", &ns, &N.to_string()]);
    let mut expected = vec![0u8; (WIDTH * HEIGHT * 3) as usize];
    let mut next = 0u64;
    let start = Instant::now();
    while next < N {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "stalled at frame {next}"
        );
        let Some(img) = frames.take().unwrap() else {
            frames_wait(&frames);
            continue;
        };
        let h = *img.header();
        assert_eq!(h.seq, next, "frames must arrive in order, none missing");
        assert_eq!((h.width, h.height, h.step), (WIDTH, HEIGHT, WIDTH * 3));
        fill_frame(h.seq, &mut expected);
        assert_eq!(
            checksum(img.pixels()),
            checksum(&expected),
            "frame {next} corrupted"
        );
        drop(img);
        acks.send(&StepDone {
            step: h.seq,
            ..Default::default()
        })
        .unwrap();
        next += 1;
    }
    assert!(child.wait().unwrap().success());
}

fn frames_wait(frames: &rowpilot_bus::ImageSubscriber<Ipc>) {
    use rowpilot_bus::HasPeers;
    frames.peers().wait(Duration::from_millis(50)).unwrap();
}

#[test]
fn subscriber_is_told_within_its_deadline_when_the_publisher_stops() {
    let ns = namespace("deadline");
    let bus = Bus::<Ipc>::new(&BusConfig {
        node_name: "deadline-rx".into(),
        namespace: ns.clone(),
    })
    .unwrap();
    let sub = bus.subscriber::<RowPose>(&ROW_POSE).unwrap();
    let mut child = peer(&["heartbeat", &ns, "10"]);
    let deadline = Duration::from_millis(150);
    let mut received = 0u32;
    let mut stopped_at: Option<Instant> = None;
    let mut last_data = Instant::now();
    let mut noticed = None;
    let mut left = false;
    bus.run(
        &[
            Trigger::Deadline(&sub, deadline),
            Trigger::Interval(Duration::from_secs(20)),
        ],
        |w| match w {
            Wake::Data(_) => {
                while sub.take().unwrap().is_some() {
                    received += 1;
                    last_data = Instant::now();
                }
                if received >= 20 && stopped_at.is_none() {
                    signal(&child, libc::SIGINT);
                    stopped_at = Some(Instant::now());
                }
                Flow::Continue
            }
            Wake::PeerLeft(_) => {
                left = true;
                Flow::Continue
            }
            Wake::DeadlineMissed(_) if stopped_at.is_some() => {
                noticed = Some(last_data.elapsed());
                Flow::Stop
            }
            Wake::Tick(_) => panic!("no deadline miss within 20 s"),
            _ => Flow::Continue,
        },
    )
    .unwrap();
    assert!(
        child.wait().unwrap().success(),
        "the peer exits cleanly on SIGINT"
    );
    let silent_for = noticed.expect("deadline missed");
    assert!(
        silent_for >= deadline,
        "told only after the deadline: {silent_for:?}"
    );
    assert!(
        silent_for < deadline * 4,
        "told within the deadline (plus scheduling slack): {silent_for:?}"
    );
    assert!(received >= 20);
    // A clean exit drops the notifier, which the event service reports.
    assert!(left, "the clean exit of the publisher was reported");
}

#[test]
fn killed_peer_is_detected() {
    let ns = namespace("killed");
    let bus = Bus::<Ipc>::new(&BusConfig {
        node_name: "killed-rx".into(),
        namespace: ns.clone(),
    })
    .unwrap();
    let sub = bus.subscriber::<RowPose>(&ROW_POSE).unwrap();
    let mut child = peer(&["heartbeat", &ns, "5"]);
    // Wait for data so we know the peer is up.
    assert!(sub.take_timeout(Duration::from_secs(10)).unwrap().is_some());
    assert_eq!(sub.publisher_count(), 1);
    signal(&child, libc::SIGKILL);
    child.wait().unwrap();
    let start = Instant::now();
    let mut died = false;
    bus.run(
        &[
            Trigger::Deadline(&sub, Duration::from_millis(100)),
            Trigger::Interval(Duration::from_secs(10)),
        ],
        |w| match w {
            Wake::Data(_) => {
                while sub.take().unwrap().is_some() {}
                Flow::Continue
            }
            Wake::PeerDied(_) => {
                died = true;
                Flow::Stop
            }
            Wake::Tick(_) => Flow::Stop,
            _ => Flow::Continue,
        },
    )
    .unwrap();
    assert!(died, "death of the publisher was reported");
    assert!(start.elapsed() < Duration::from_secs(5));
    // Another node (here: another test's loop) may be cleaning the same dead node concurrently; the
    // publisher's entry disappears once that cleanup completes.
    let t = Instant::now();
    while sub.publisher_count() != 0 && t.elapsed() < Duration::from_secs(5) {
        bus.cleanup_dead_peers();
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_eq!(
        sub.publisher_count(),
        0,
        "the dead publisher was cleaned up"
    );
}
