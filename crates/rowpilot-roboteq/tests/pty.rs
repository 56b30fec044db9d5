//! Reliability tests R2, R5, R8–R14 and R17 (short) of roboteq.md §2.3 (R19 is `soak.rs`): the driver
//! against the emulator over a real pseudo-terminal, in real time. Times are taken on the
//! emulator's clock (what the controller would see).
//!
//! Long variants (documented in the README):
//! `ROWPILOT_R17_S=3600 cargo test --release -p rowpilot-roboteq --features serial --test pty r17 -- --nocapture`

mod common;
mod live;

use live::{Live, secs_from_env, thread_cpu_s};

use common::{go_value, is_stop_command};
use rowpilot_roboteq::serial::{EmulatorHost, Faults, SerialConnector};
use rowpilot_roboteq::{
    Driver, DriverConfig, EmulatorConfig, FaultFlags, LinkState, Mdc2230, ResumeAfterTrip,
};
use std::time::{Duration, Instant};

/// R2 over a real tty (raw on both ends: no CRLF, no local echo): init completes, in order.
#[test]
fn r2_init_over_pty() {
    let mut live = Live::new(EmulatorConfig {
        power_on_stream: Some((vec!["?A".into(), "?V".into()], 10)),
        ..Default::default()
    });
    live.ready();
    let log = live.log_since(0.0);
    let lines: Vec<&str> = log.iter().map(|(_, l)| l.as_str()).collect();
    assert_eq!(&lines[..2], ["!G 1 0", "!G 2 0"], "{lines:?}");
    assert!(lines.iter().all(|l| !l.contains('\n')));
    let pos = |x: &str| lines.iter().position(|l| *l == x).unwrap();
    assert!(pos("# C") < pos("^ECHOF 1") && pos("^ECHOF 1") < pos("^RWD 250"));
    assert!(pos("^RWD 250") < pos("~RWD") && pos("~RWD") < pos("?FID"));
    assert!(!lines.contains(&"^RWD 0"));
    let st = *live.d().stats();
    assert_eq!(st.malformed, 0, "{st:?}");
}

/// R8/R9 in real time: zero on both channels within CMD_STALE + 1 period, then only stops.
#[test]
fn r8_r9_staleness_over_pty() {
    let mut live = Live::new(EmulatorConfig::default());
    live.ready();
    live.drive_for(Duration::from_millis(800), Some([3.0, 3.0]));
    let t_stop = live.emu_ms();
    live.drive_for(Duration::from_millis(1200), None);
    let bangs = live.bangs_since(t_stop);
    let zero = bangs
        .iter()
        .find(|(_, l)| go_value(l) == Some((2, 0)))
        .map(|(t, _)| *t)
        .expect("no zero");
    println!(
        "R8: zero on the wire {:.1} ms after the last upstream command",
        zero - t_stop
    );
    assert!(zero - t_stop <= 350.0, "zero after {} ms", zero - t_stop);
    assert!(
        bangs
            .iter()
            .filter(|(t, _)| *t >= zero)
            .all(|(_, l)| is_stop_command(l))
    );
    live.host.with_model(|m| assert_eq!(m.rpm(0), 0.0));
}

/// R10: the driver dies with the wheels at speed: the controller's watchdog trips within
/// RWD (250 ms) + one tick and the wheels ramp to zero.
#[test]
fn r10_driver_death_trips_the_watchdog() {
    let mut live = Live::new(EmulatorConfig::default());
    live.ready();
    live.drive_for(Duration::from_millis(800), Some([3.0, 3.0]));
    assert!(live.host.with_model(|m| m.rpm(0)) > 100.0);
    live.driver = None; // as SIGKILL: no more bytes, the port closes
    std::thread::sleep(Duration::from_millis(900));
    let (trip, bang) = live.host.with_model(|m| m.last_trip()).expect("no trip");
    println!(
        "R10: watchdog tripped {:.1} ms after the last command",
        trip - bang
    );
    assert!(trip - bang <= 250.0 + 10.0, "{}", trip - bang);
    live.host
        .with_model(|m| assert_eq!((m.rpm(0), m.rpm(1)), (0.0, 0.0)));
}

/// R11: after a trip, a restarted driver (with an old non-zero upstream command) never lets
/// the controller resume the pre-trip speed, even with `resume_after_trip = OnAnyBang`.
#[test]
fn r11_resume_after_trip_is_safe() {
    let mut live = Live::new(EmulatorConfig {
        resume_after_trip: ResumeAfterTrip::OnAnyBang,
        ..Default::default()
    });
    live.ready();
    live.drive_for(Duration::from_millis(600), Some([3.0, -3.0]));
    let stamp = live.now();
    std::thread::sleep(Duration::from_millis(500)); // the driver hangs: RWD trips
    let (trip, _) = live.host.with_model(|m| m.last_trip()).expect("no trip");
    // The hung driver comes back (same process), then a restarted one (new connection).
    live.drive_for(Duration::from_millis(300), None);
    let mut fresh = Driver::new(
        DriverConfig::default(),
        SerialConnector::new(live.host.path()),
    );
    live.driver = None;
    fresh.set_command(3.0, -3.0, stamp); // stale: from before the restart
    live.driver = Some(fresh);
    let t_restart = live.emu_ms();
    live.ready();
    live.drive_for(Duration::from_millis(300), None);
    let moving = live
        .host
        .with_model(|m| m.last_moving_drive())
        .unwrap_or(0.0);
    assert!(
        moving < trip,
        "a non-zero target was applied after the trip (at {moving} ms, trip {trip} ms)"
    );
    let bangs = live.bangs_since(t_restart);
    assert!(is_stop_command(&bangs[0].1), "{bangs:?}");
    // A fresh command moves again.
    live.drive_for(Duration::from_millis(300), Some([3.0, -3.0]));
    assert!(live.host.with_model(|m| m.last_moving_drive()).unwrap() > trip);
}

/// R12: USB unplug: detected within 100 ms, stop demanded, no busy loop while gone (< 5 % CPU),
/// reconnected within 2 s of the port reappearing (on a new pty behind the same link), and the
/// R2 init sequence completes before any motion.
#[test]
fn r12_unplug_and_reappear() {
    let mut live = Live::new(EmulatorConfig::default());
    live.ready();
    live.drive_for(Duration::from_millis(500), Some([2.0, 2.0]));
    live.host.hang_up(Duration::from_millis(1000));
    let t_unplug = Instant::now();
    let detect = live
        .run_until(Duration::from_secs(1), |l, s| {
            let now = l.now();
            l.d().set_command(2.0, 2.0, now);
            s.state == LinkState::Disconnected
        })
        .expect("unplug not detected");
    assert!(live.last.unwrap().stop_demanded);
    let cpu0 = thread_cpu_s();
    let wall0 = Instant::now();
    while t_unplug.elapsed() < Duration::from_millis(900) {
        let now = live.now();
        live.d().set_command(2.0, 2.0, now);
        live.spin();
    }
    let cpu = (thread_cpu_s() - cpu0) / wall0.elapsed().as_secs_f64();
    let t_back = live.emu_ms();
    let reconnect = live
        .run_until(Duration::from_secs(4), |l, s| {
            let now = l.now();
            l.d().set_command(2.0, 2.0, now);
            s.state == LinkState::Ready
        })
        .expect("no reconnect");
    println!(
        "R12: unplug detected in {:.1} ms, {:.2} % CPU while unplugged, READY {:.0} ms after the unplug",
        detect.as_secs_f64() * 1e3,
        cpu * 100.0,
        t_unplug.elapsed().as_secs_f64() * 1e3
    );
    assert!(detect <= Duration::from_millis(100), "{detect:?}");
    assert!(cpu < 0.05, "{cpu}");
    assert!(
        t_unplug.elapsed() < Duration::from_millis(1000 + 2000),
        "{reconnect:?}"
    );
    assert!(live.d().stats().connects >= 2, "reconnected to the new pty");
    let lines: Vec<String> = live.log_since(t_back).into_iter().map(|(_, l)| l).collect();
    let fid = lines
        .iter()
        .position(|l| l == "?FID")
        .expect("no init after reconnect");
    let first_bang = lines.iter().position(|l| l.starts_with('!')).unwrap();
    assert!(is_stop_command(&lines[first_bang]));
    assert!(
        lines[..fid]
            .iter()
            .filter(|l| l.starts_with('!'))
            .all(|l| is_stop_command(l)),
        "{lines:?}"
    );
    assert!(live.d().stats().disconnects >= 1);
}

/// R13: the cable is pulled (fd open, silence): TELEMETRY_STALE within TEL_STALE + 50 ms and a
/// stop demand; automatic recovery when the output resumes.
#[test]
fn r13_cable_pulled() {
    let mut live = Live::new(EmulatorConfig::default());
    live.ready();
    live.drive_for(Duration::from_millis(300), Some([1.0, 1.0]));
    live.host.set_faults(Faults {
        stall: true,
        ..Default::default()
    });
    let stale = live
        .run_until(Duration::from_secs(1), |l, s| {
            let now = l.now();
            l.d().set_command(1.0, 1.0, now);
            s.state != LinkState::Ready && s.stop_demanded
        })
        .expect("silence not detected");
    live.drive_for(Duration::from_millis(800), Some([1.0, 1.0]));
    live.host.set_faults(Faults::default());
    let recover = live
        .run_until(Duration::from_secs(5), |l, s| {
            let now = l.now();
            l.d().set_command(1.0, 1.0, now);
            s.state == LinkState::Ready
        })
        .expect("no recovery");
    println!(
        "R13: silence flagged after {:.1} ms, recovered {:.0} ms after output resumed",
        stale.as_secs_f64() * 1e3,
        recover.as_secs_f64() * 1e3
    );
    assert!(stale <= Duration::from_millis(200), "{stale:?}");
}

/// R14 in real time: `!EX` reaches the controller within 10 ms of the request.
#[test]
fn r14_estop_latency_over_pty() {
    let mut live = Live::new(EmulatorConfig::default());
    live.ready();
    live.drive_for(Duration::from_millis(400), Some([3.0, 3.0]));
    let t_req = live.emu_ms();
    live.d().set_estop(true);
    live.drive_for(Duration::from_millis(200), Some([3.0, 3.0]));
    let ex = live
        .bangs_since(t_req)
        .into_iter()
        .find(|(_, l)| l == "!EX")
        .expect("no !EX");
    println!(
        "R14: !EX at the controller {:.2} ms after the request",
        ex.0 - t_req
    );
    assert!(ex.0 - t_req <= 10.0, "{}", ex.0 - t_req);
    assert!(
        live.d()
            .telemetry()
            .fault_flags
            .has(FaultFlags::EMERGENCY_STOP)
    );
    assert!(!live.log_since(0.0).iter().any(|(_, l)| l == "!MG"));
}

/// R5 on the wire: bit flips, dropped and inserted bytes: malformed lines are dropped, and the
/// odometry count still equals the controller's once the line is clean again.
#[test]
fn r5_garbled_wire() {
    let mut live = Live::new(EmulatorConfig::default());
    live.ready();
    // Baselines at standstill (a moving counter differs from the last reading by the latency).
    live.drive_for(Duration::from_millis(200), None);
    let c0 = live.host.with_model(|m| [m.counter(0), m.counter(1)]);
    let base = live.d().telemetry().counts;
    live.host.set_faults(Faults {
        bit_flip: 1e-3,
        drop_byte: 1e-3,
        insert_byte: 1e-3,
        ..Default::default()
    });
    live.drive_for(Duration::from_secs(3), Some([2.0, -2.0]));
    live.host.set_faults(Faults::default());
    live.drive_for(Duration::from_millis(600), Some([2.0, -2.0]));
    live.drive_for(Duration::from_millis(700), None);
    let c1 = live.host.with_model(|m| [m.counter(0), m.counter(1)]);
    let t = *live.d().telemetry();
    let st = *live.d().stats();
    assert!(st.malformed > 0, "{st:?}");
    assert_eq!(t.counts[0] - base[0], c1[0].wrapping_sub(c0[0]) as i64);
    assert_eq!(t.counts[1] - base[1], c1[1].wrapping_sub(c0[1]) as i64);
}

/// R17 (short variant; `ROWPILOT_R17_S` for the full hour): 115200-baud pacing, full telemetry
/// and 20 Hz commands: the output backlog stays under 1 s of data, command-to-wire p99 < 5 ms,
/// and nothing is dropped.
#[test]
fn r17_throughput() {
    let dur = secs_from_env("ROWPILOT_R17_S", 8.0);
    let mut live = Live::new(EmulatorConfig::default());
    live.host.set_faults(Faults {
        throttle: true,
        ..Default::default()
    });
    live.ready();
    let t0 = Instant::now();
    while t0.elapsed() < dur {
        let now = live.now();
        let w = (now.as_secs_f64() * 0.5).sin() * 3.0;
        live.d().set_command(w, -w, now);
        live.spin();
    }
    let st = *live.d().stats();
    let (_, out, backlog) = live.host.counters();
    let p99 = st.command_delay_quantile_ms(0.99);
    println!(
        "R17: {:.0} s, {} bytes from the controller ({:.0} B/s), max backlog {} B, command-to-wire p99 {:.1} ms, {} malformed, {} timeouts",
        dur.as_secs_f64(),
        out,
        out as f64 / dur.as_secs_f64(),
        backlog,
        p99,
        st.malformed,
        st.timeouts
    );
    assert!(backlog < 11_520, "{backlog}");
    assert!(p99 < 5.0, "{p99}");
    assert_eq!((st.malformed, st.timeouts, st.naks), (0, 0, 0), "{st:?}");
    assert_eq!(live.last.unwrap().state, LinkState::Ready);
}

/// R3 and R6 over the pty: 10 000 requests mixed with 20 Hz motion commands, echo forced back on
/// and a controller reset mid-run, foreign lines and stray acks injected: 0 misattributed.
#[test]
fn r3_r6_echo_and_demultiplexing_over_pty() {
    use rowpilot_roboteq::RequestResult;
    use rowpilot_roboteq::command::{Command, names};
    let mut live = Live::new(EmulatorConfig {
        mxrpm: [3000, 2900],
        eppr: [500, 1000],
        ..Default::default()
    });
    live.ready();
    let asks: [(Command, i64); 4] = [
        (Command::get_config(names::MXRPM, Some(1)), 3000),
        (Command::get_config(names::MXRPM, Some(2)), 2900),
        (Command::get_config(names::EPPR, Some(1)), 500),
        (Command::get_config(names::EPPR, Some(2)), 1000),
    ];
    let (mut answered, mut wrong, mut lost, mut k) = (0, 0, 0, 0usize);
    let mut pending: Vec<(u32, i64)> = Vec::new();
    let t0 = Instant::now();
    while answered + lost < 10_000 {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "too slow: {answered} answered"
        );
        let now = live.now();
        live.d().set_command(1.0, 1.0, now);
        if k == 3000 {
            live.host.with_model(|m| m.force_echo(true));
        }
        if k == 6000 {
            live.host.with_model(|m| m.reset());
        }
        if k % 97 == 0 {
            live.host.inject(b"&x:foreign script says hi\r+\rHLD\r");
        }
        while pending.len() < 4 {
            let (cmd, want) = asks[k % asks.len()];
            match live.d().request(cmd) {
                Ok(t) => {
                    pending.push((t, want));
                    k += 1;
                }
                Err(_) => break,
            }
        }
        live.spin();
        pending.retain(
            |&(t, want)| match live.driver.as_mut().unwrap().take_result(t) {
                Some(RequestResult::Values(v)) => {
                    answered += 1;
                    wrong += (v.as_slice() != [want]) as u32;
                    false
                }
                Some(_) => {
                    lost += 1;
                    false
                }
                None => true,
            },
        );
    }
    let st = *live.d().stats();
    println!(
        "R3/R6: {answered} answered, {wrong} misattributed, {lost} lost (reset, re-init) in {:.1} s; {} echoes, {} unknown lines",
        t0.elapsed().as_secs_f64(),
        st.echoes,
        st.unknown
    );
    assert_eq!(wrong, 0);
    assert!(lost < 100, "{lost}");
    assert!(st.echoes > 1000 && st.unknown > 50, "{st:?}");
}

/// R7 over the pty: 5 % NAKs and 5 % lost replies are retried without a fault; a persistent NAK
/// faults with a stop demand within 2 command periods (plus the retries' timeouts).
#[test]
fn r7_nak_and_lost_replies_over_pty() {
    let mut live = Live::new(EmulatorConfig::default());
    live.ready();
    live.host.with_model(|m| {
        m.set_nak_rate(0.05);
        m.set_drop_reply_rate(0.05);
    });
    live.drive_for(Duration::from_secs(5), Some([2.0, 2.0]));
    let st = *live.d().stats();
    assert!(st.retries > 5 && st.naks > 2, "{st:?}");
    assert_eq!(live.last.unwrap().state, LinkState::Ready);
    live.host.with_model(|m| {
        m.set_nak_rate(1.0);
        m.set_drop_reply_rate(0.0);
    });
    let t = live
        .run_until(Duration::from_secs(2), |l, s| {
            let now = l.now();
            l.d().set_command(2.0, 2.0, now);
            s.fault == Some(rowpilot_roboteq::Fault::CommandRejected) && s.stop_demanded
        })
        .expect("no fault");
    println!(
        "R7: persistent NAK → fault after {:.0} ms",
        t.as_secs_f64() * 1e3
    );
    assert!(t <= Duration::from_millis(100 + 2 * 3 * 30 + 20), "{t:?}");
}

/// R22 over the pty: upstream already publishing non-zero before the driver starts: the first
/// `!` is zero and nothing moves until a command stamped after READY.
#[test]
fn r22_startup_safety_over_pty() {
    let mut live = Live::new(EmulatorConfig::default());
    live.d().set_command(3.0, 3.0, Duration::ZERO);
    live.ready();
    live.drive_for(Duration::from_millis(300), None);
    assert_eq!(live.d().stats().motion_commands, 0);
    assert!(live.host.with_model(|m| m.last_moving_drive()).is_none());
    let bangs = live.bangs_since(0.0);
    assert!(is_stop_command(&bangs[0].1), "{bangs:?}");
    live.drive_for(Duration::from_millis(300), Some([3.0, 3.0]));
    assert!(live.host.with_model(|m| m.rpm(0)) > 100.0);
}

/// While unplugged, the link to the controller is gone, as a device node is on a real unplug. It
/// used to keep pointing at the closed pty, whose number the kernel gives to the next pty opened:
/// when another test's emulator took it during the hang-up, this driver reconnected to that
/// stranger (CI: R19 saw 0 NAKs in 463 lines at a 10 % rate; R5 counted another driver's
/// commands on its odometry).
#[test]
fn unplugged_link_never_points_at_a_stranger() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("roboteq");
    let host =
        EmulatorHost::start(Mdc2230::new(EmulatorConfig::default()), Some(&link), 7).unwrap();
    let old = host.device();
    host.hang_up(Duration::from_millis(400));
    // The host's 1 kHz loop closes the master within a few milliseconds.
    std::thread::sleep(Duration::from_millis(50));
    // Another emulator starts meanwhile and may get the freed pty number.
    let other = EmulatorHost::start(Mdc2230::new(EmulatorConfig::default()), None, 8).unwrap();
    std::thread::sleep(Duration::from_millis(50));
    if let Ok(target) = std::fs::read_link(&link) {
        assert_ne!(
            target,
            other.device(),
            "the link points at another emulator's pty"
        );
        assert_ne!(target, old, "the link points at the unplugged pty");
    }
    // Back after the hang-up, on a new pty behind the same link.
    let t0 = Instant::now();
    loop {
        if let Ok(target) = std::fs::read_link(&link)
            && target == host.device()
            && target != old
        {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(3), "link not re-pointed");
        std::thread::sleep(Duration::from_millis(5));
    }
    assert_ne!(host.device(), other.device());
}
