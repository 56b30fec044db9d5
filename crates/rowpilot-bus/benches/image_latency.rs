//! Cross-process latency of 640×480×3 frames: publisher → subscriber, p50 and p99.
//!
//! Run: `cargo bench -p rowpilot-bus --bench image_latency` (add `-- --frames 20000` for more samples).
//!
//! The bench re-executes itself as the subscriber process. The publisher loans a frame in shared memory, writes
//! all 921 600 bytes in place, stamps it with `CLOCK_MONOTONIC` and sends it; the subscriber takes the stamp
//! difference the moment it holds the sample (the clock is the same in both processes), touches the first and
//! last pixel, and acknowledges. Frames are sent one at a time (after the acknowledgement), so the numbers are
//! pure latency, not queueing. Two subscriber modes: `event` (sleeps in a WaitSet, woken by the event service:
//! what nodes do) and `poll` (spins on the subscriber: the transport alone). Criterion reports means, not
//! percentiles, so this bench has its own harness.

use rowpilot_bus::{Bus, BusConfig, HasPeers, Ipc};
use rowpilot_core::{Clock, SystemClock};
use rowpilot_msgs::topics::{IMAGE_QOS, Qos, SIM_STEP_DONE, Topic};
use rowpilot_msgs::{ImageEncoding, ImageHeader, StepDone, WireType};
use std::time::{Duration, Instant};

const W: u32 = 640;
const H: u32 = 480;
const TOPIC: Topic = Topic {
    name: "bench/frames",
    type_name: ImageHeader::TYPE_NAME,
    qos: Qos {
        buffer: 4,
        ..IMAGE_QOS
    },
};

fn main() {
    if let Ok(spec) = std::env::var("ROWPILOT_LAT_CHILD") {
        let (ns, mode) = spec.split_once(':').expect("ns:mode");
        child(ns, mode);
        return;
    }
    let args: Vec<String> = std::env::args().collect();
    let frames = args
        .iter()
        .position(|a| a == "--frames")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok())
        .unwrap_or(5000usize);
    println!(
        "640x480x3 frame latency, publisher -> subscriber in another process ({frames} frames each)"
    );
    println!(
        "{:<8} {:>9} {:>9} {:>9} {:>9}",
        "mode", "p50 µs", "p90 µs", "p99 µs", "max µs"
    );
    for mode in ["poll", "event"] {
        let mut lat = parent(mode, frames);
        lat.sort_unstable();
        let q = |p: f64| lat[((lat.len() as f64 - 1.0) * p).round() as usize] as f64 / 1000.0;
        println!(
            "{:<8} {:>9.1} {:>9.1} {:>9.1} {:>9.1}",
            mode,
            q(0.5),
            q(0.9),
            q(0.99),
            *lat.last().unwrap() as f64 / 1000.0
        );
    }
}

fn parent(mode: &str, frames: usize) -> Vec<u64> {
    let ns = format!("bench{}_{mode}", std::process::id());
    let bus = Bus::<Ipc>::new(&BusConfig {
        node_name: "lat-pub".into(),
        namespace: ns.clone(),
    })
    .unwrap();
    let mut p = bus.image_publisher(&TOPIC, (W * H * 3) as usize).unwrap();
    let acks = bus.subscriber::<StepDone>(&SIM_STEP_DONE).unwrap();
    let mut child = std::process::Command::new(std::env::current_exe().unwrap())
        .env("ROWPILOT_LAT_CHILD", format!("{ns}:{mode}"))
        .spawn()
        .unwrap();
    // Wait until the child's acknowledgement publisher exists, i.e. it is subscribed.
    let start = Instant::now();
    while acks.publisher_count() == 0 {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "child did not start"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    let header = ImageHeader {
        width: W,
        height: H,
        step: W * 3,
        encoding: ImageEncoding::Rgb8.code(),
        ..Default::default()
    };
    let warmup = 200;
    let mut lat = Vec::with_capacity(frames);
    for i in 0..(warmup + frames) as u64 {
        let mut img = p.loan(header).unwrap();
        img.pixels_mut().fill(i as u8);
        img.set_stamp_ns(SystemClock.now().as_ns());
        let seq = img.send().unwrap();
        loop {
            match acks.take_timeout(Duration::from_secs(5)).unwrap() {
                Some(a) if a.step == seq => {
                    if i >= warmup as u64 {
                        lat.push(a.stamp_ns);
                    }
                    break;
                }
                Some(_) => continue,
                None => panic!("no acknowledgement for frame {seq}"),
            }
        }
    }
    // Tell the child to stop: a frame with height 1.
    p.publish_with(
        ImageHeader {
            height: 1,
            ..header
        },
        |px| px.fill(0),
    )
    .unwrap();
    child.wait().unwrap();
    lat
}

fn child(ns: &str, mode: &str) {
    let bus = Bus::<Ipc>::new(&BusConfig {
        node_name: "lat-sub".into(),
        namespace: ns.into(),
    })
    .unwrap();
    let sub = bus.image_subscriber(&TOPIC).unwrap();
    let ack = bus.publisher::<StepDone>(&SIM_STEP_DONE).unwrap();
    let _ = StepDone::TYPE_NAME;
    loop {
        let img = match sub.take().unwrap() {
            Some(img) => img,
            None => {
                if mode == "event" {
                    sub.peers().wait(Duration::from_secs(5)).unwrap();
                } else {
                    std::hint::spin_loop();
                }
                continue;
            }
        };
        let now = SystemClock.now().as_ns();
        let h = *img.header();
        let px = img.pixels();
        std::hint::black_box((px[0], px[px.len() - 1]));
        drop(img);
        if h.height == 1 {
            return;
        }
        ack.send(&StepDone {
            step: h.seq,
            stamp_ns: now.saturating_sub(h.stamp_ns),
            ..Default::default()
        })
        .unwrap();
    }
}
