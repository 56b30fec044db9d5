//! In-process tests of the bus on iceoryx2's local transport.

use rowpilot_bus::lockstep::{Follower, Leader};
use rowpilot_bus::{Bus, BusConfig, Exit, Flow, Local, Trigger, Wake};
use rowpilot_core::Stamp;
use rowpilot_msgs::topics::{CAMERA_IMAGE, CONTROLLER_INPUTS, ROW_POSE};
use rowpilot_msgs::{ImageEncoding, ImageHeader, RowPose, VelocityCommand};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Duration;

fn bus(name: &str) -> Bus<Local> {
    static N: AtomicU32 = AtomicU32::new(0);
    let ns = format!(
        "t{}_{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    );
    Bus::new(&BusConfig {
        node_name: name.into(),
        namespace: ns,
    })
    .unwrap()
}

#[test]
fn messages_arrive_in_order() {
    let b = bus("order");
    let p = b.publisher::<RowPose>(&ROW_POSE).unwrap();
    let s = b.subscriber::<RowPose>(&ROW_POSE).unwrap();
    for i in 0..5 {
        p.send(&RowPose {
            stamp_ns: i,
            x_m: i as f64,
            valid: 1,
            ..Default::default()
        })
        .unwrap();
    }
    for i in 0..5 {
        assert_eq!(s.take().unwrap().unwrap().stamp_ns, i);
    }
    assert!(s.take().unwrap().is_none());
}

#[test]
fn wrong_type_on_a_topic_is_refused() {
    let b = bus("types");
    let e = b.publisher::<VelocityCommand>(&ROW_POSE).err().unwrap();
    assert!(e.to_string().contains("rowpilot.msgs.RowPose.v2"), "{e}");
    assert!(b.image_subscriber(&ROW_POSE).is_err());
}

#[test]
fn images_are_written_in_place_and_validated() {
    let b = bus("images");
    let mut p = b.image_publisher(&CAMERA_IMAGE, 64 * 48 * 3).unwrap();
    let s = b.image_subscriber(&CAMERA_IMAGE).unwrap();
    let h = ImageHeader {
        stamp_ns: 42,
        width: 64,
        height: 48,
        step: 64 * 3,
        encoding: ImageEncoding::Rgb8.code(),
        ..Default::default()
    };
    for frame in 0..3u8 {
        let seq = p
            .publish_with(h, |px| {
                for (i, b) in px.iter_mut().enumerate() {
                    *b = (i as u8).wrapping_add(frame);
                }
            })
            .unwrap();
        assert_eq!(seq, frame as u64);
        let img = s.take().unwrap().unwrap();
        assert_eq!(img.header().seq, frame as u64);
        assert_eq!(img.header().stamp_ns, 42);
        assert_eq!(img.pixels().len(), 64 * 48 * 3);
        assert!(
            img.pixels()
                .iter()
                .enumerate()
                .all(|(i, b)| *b == (i as u8).wrapping_add(frame))
        );
    }
    // A header that does not describe a valid image is refused before anything is loaned.
    let bad = ImageHeader { step: 3, ..h };
    assert!(p.publish_with(bad, |_| {}).is_err());
    let bad = ImageHeader { encoding: 99, ..h };
    assert!(p.publish_with(bad, |_| {}).is_err());
}

#[test]
fn node_loop_wakes_on_data_ticks_and_deadlines() {
    let b = bus("loop");
    let p = b.publisher::<VelocityCommand>(&CONTROLLER_INPUTS).unwrap();
    let s = b.subscriber::<VelocityCommand>(&CONTROLLER_INPUTS).unwrap();
    p.send(&VelocityCommand {
        u_mps: 0.5,
        ..Default::default()
    })
    .unwrap();
    let mut got = Vec::new();
    let mut deadlines = 0;
    let exit = b
        .run(
            &[
                Trigger::Deadline(&s, Duration::from_millis(30)),
                Trigger::Interval(Duration::from_millis(5)),
            ],
            |w| {
                match w {
                    Wake::Data(0) => {
                        while let Some(m) = s.take().unwrap() {
                            got.push(m.u_mps);
                        }
                    }
                    Wake::DeadlineMissed(0) => deadlines += 1,
                    _ => {}
                }
                if deadlines >= 2 {
                    Flow::Stop
                } else {
                    Flow::Continue
                }
            },
        )
        .unwrap();
    assert_eq!(exit, Exit::Stopped);
    assert_eq!(got, vec![0.5]);
    assert_eq!(deadlines, 2);
}

#[test]
fn lockstep_runs_stages_in_order() {
    let b = bus("lockstep");
    let ns = b.namespace().to_string();
    // Two follower threads, each with its own node in the same namespace.
    let mut handles = Vec::new();
    let order = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    for stage in 0..2u32 {
        let ns = ns.clone();
        let order = order.clone();
        handles.push(std::thread::spawn(move || {
            let fb = Bus::<Local>::new(&BusConfig {
                node_name: format!("f{stage}"),
                namespace: ns,
            })
            .unwrap();
            let f = Follower::new(&fb, stage).unwrap();
            while let Some(t) = f.next_tick(Duration::from_secs(5)).unwrap() {
                if t.shutdown == 1 {
                    break;
                }
                order.lock().unwrap().push((t.step, stage));
                f.done(&t).unwrap();
            }
        }));
    }
    let mut leader = Leader::new(&b, &[1, 1]).unwrap();
    leader
        .wait_for_followers(&b, Duration::from_secs(5))
        .unwrap();
    for k in 0..20u64 {
        assert_eq!(leader.step(Stamp(k * 1000)).unwrap(), k);
    }
    leader.shutdown(Stamp(0)).unwrap();
    for h in handles {
        h.join().unwrap();
    }
    let order = order.lock().unwrap();
    let want: Vec<(u64, u32)> = (0..20).flat_map(|k| [(k, 0), (k, 1)]).collect();
    assert_eq!(*order, want);
}
