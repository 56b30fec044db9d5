//! A helper process for the cross-process bus tests.
//!
//! `bus-peer frames <namespace> <count>`: publishes `count` 640×480 RGB frames, each only after the receiver
//! acknowledged the previous one (StepDone with step = seq), so none is dropped.
//! `bus-peer heartbeat <namespace> <period_ms>`: publishes a RowPose every period until killed or interrupted.

use rowpilot_bus::{Bus, BusConfig, Ipc};
use rowpilot_core::{Clock, SystemClock};
use rowpilot_msgs::topics::{ROW_POSE, SIM_STEP_DONE};
use rowpilot_msgs::{ImageEncoding, ImageHeader, RowPose, StepDone};
use rowpilot_system_tests::{HEIGHT, TEST_FRAMES, WIDTH, fill_frame};
use std::process::ExitCode;
use std::time::{Duration, Instant};

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("bus-peer: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: &[String]) -> Result<(), Box<dyn std::error::Error>> {
    let (mode, ns, n) = match args {
        [_, mode, ns, n] => (mode.as_str(), ns.clone(), n.parse::<u64>()?),
        _ => return Err("usage: bus-peer frames|heartbeat <namespace> <count|period_ms>".into()),
    };
    let bus = Bus::<Ipc>::new(&BusConfig {
        node_name: format!("bus-peer-{mode}"),
        namespace: ns,
    })?;
    match mode {
        "frames" => {
            let mut p = bus.image_publisher(&TEST_FRAMES, (WIDTH * HEIGHT * 3) as usize)?;
            let acks = bus.subscriber::<StepDone>(&SIM_STEP_DONE)?;
            let header = ImageHeader {
                width: WIDTH,
                height: HEIGHT,
                step: WIDTH * 3,
                encoding: ImageEncoding::Rgb8.code(),
                ..Default::default()
            };
            for seq in 0..n {
                let stamp_ns = SystemClock.now().as_ns();
                p.publish_with(ImageHeader { stamp_ns, ..header }, |px| fill_frame(seq, px))?;
                let start = Instant::now();
                loop {
                    if let Some(a) = acks.take_timeout(Duration::from_millis(100))?
                        && a.step == seq
                    {
                        break;
                    }
                    if start.elapsed() > Duration::from_secs(10) || bus.shutdown_requested() {
                        return Err(format!("no ack for frame {seq}").into());
                    }
                }
            }
        }
        "heartbeat" => {
            let p = bus.publisher::<RowPose>(&ROW_POSE)?;
            let mut k = 0u64;
            while !bus.shutdown_requested() {
                p.send(&RowPose {
                    stamp_ns: SystemClock.now().as_ns(),
                    image_seq: k,
                    valid: 1,
                    ..Default::default()
                })?;
                k += 1;
                std::thread::sleep(Duration::from_millis(n));
            }
        }
        other => return Err(format!("unknown mode `{other}`").into()),
    }
    Ok(())
}
