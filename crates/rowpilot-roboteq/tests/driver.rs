//! The driver against the emulator on a virtual clock (in-memory link): the protocol rules of
//! roboteq.md §2.3 that do not depend on a real tty. The same rules are exercised over a real
//! pty with real time in `tests/pty.rs`.

mod common;

use common::*;
use proptest::prelude::*;
use rowpilot_roboteq::command::{Command, names};
use rowpilot_roboteq::{
    DriverConfig, EmulatorConfig, Fault, LinkState, RequestResult, ResumeAfterMg,
};

fn index_of(log: &[(f64, String)], line: &str) -> usize {
    log.iter()
        .position(|(_, l)| l == line)
        .unwrap_or_else(|| panic!("{line} never sent: {log:?}"))
}

/// R2: zero first, then `# C`, `^ECHOF 1`, `^RWD 250`, the read-backs and the firmware check,
/// and READY only after them; a controller already streaming with echo on is handled.
#[test]
fn r2_init_sequence() {
    let emu = EmulatorConfig {
        power_on_stream: Some((vec!["?A".into(), "?V".into()], 10)),
        ..Default::default()
    };
    let mut rig = Rig::new(emu);
    rig.drive_for(100.0, None); // the stream runs before the driver connects
    let t_ready = rig.ready();
    let log = rig.log();
    let first_bangs: Vec<&str> = log
        .iter()
        .filter(|(_, l)| l.starts_with('!'))
        .take(2)
        .map(|(_, l)| l.as_str())
        .collect();
    assert_eq!(first_bangs, ["!G 1 0", "!G 2 0"]);
    let order = [
        "!G 2 0", "# C", "^ECHOF 1", "^RWD 250", "~RWD", "~ECHOF", "?FID",
    ];
    let idx: Vec<usize> = order.iter().map(|l| index_of(&log, l)).collect();
    assert!(idx.windows(2).all(|w| w[0] < w[1]), "{log:?}");
    assert!(!log.iter().any(|(_, l)| l == "^RWD 0"));
    rig.link.with_model(|m| {
        assert!(!m.echo() && m.rwd_ms() == 250);
    });
    assert_eq!(rig.driver.mxrpm(), [3000, 3000]);
    assert!(t_ready < 100.0, "READY after {t_ready} ms");
    assert!(
        rig.driver.stats().echoes > 0,
        "echo lines were seen and ignored"
    );
}

/// R2 (negative): a wrong firmware id never reaches READY and never moves.
#[test]
fn r2_wrong_firmware_stays_stopped() {
    let emu = EmulatorConfig {
        fid: "Acme motor box 1.0".into(),
        ..Default::default()
    };
    let mut rig = Rig::new(emu);
    rig.drive_for(3000.0, Some([3.0, 3.0]));
    let s = rig.last.unwrap();
    assert_eq!(s.state, LinkState::Fault);
    assert_eq!(s.fault, Some(Fault::WrongFirmware));
    assert!(s.stop_demanded);
    assert_eq!(rig.driver.stats().motion_commands, 0);
    assert!(rig.bangs_since(0.0).iter().all(|(_, l)| is_stop_command(l)));
}

/// R22: upstream already publishing non-zero before READY: no motion until a command stamped
/// after READY arrives; the first `!` is zero.
#[test]
fn r22_startup_safety() {
    let mut rig = Rig::new(EmulatorConfig::default());
    rig.driver.set_command(3.0, 3.0, ms(0.0));
    rig.ready();
    rig.drive_for(200.0, None); // the old command stays stale
    assert_eq!(rig.driver.stats().motion_commands, 0);
    rig.drive_for(300.0, Some([3.0, 3.0]));
    assert!(rig.driver.stats().motion_commands > 0);
    let bangs = rig.bangs_since(0.0);
    assert!(is_stop_command(&bangs[0].1));
    rig.link
        .with_model(|m| assert!(m.rpm(0) > 100.0, "moving: {}", m.rpm(0)));
}

/// R8 and R9: upstream goes quiet → zero on both channels within CMD_STALE + 1 period, and
/// while stale only stop commands are sent.
#[test]
fn r8_r9_upstream_staleness() {
    let mut rig = Rig::new(EmulatorConfig::default());
    rig.ready();
    rig.drive_for(1000.0, Some([3.0, -3.0]));
    let t_stop = rig.t_ms;
    let last_cmd = t_stop - 1.0 - ((t_stop - 1.0) % 50.0).min(49.0);
    let _ = last_cmd;
    rig.drive_for(1500.0, None);
    let bangs = rig.bangs_since(t_stop);
    let zero_at = |ch: u8| {
        bangs
            .iter()
            .find(|(_, l)| go_value(l) == Some((ch, 0)))
            .map(|(t, _)| *t)
            .expect("no zero command")
    };
    let dt = zero_at(1).max(zero_at(2)) - t_stop;
    // The last command was stamped at most 50 ms before t_stop: zero within 300 + 50 ms of it.
    assert!(dt <= 350.0, "zero after {dt} ms");
    let first_zero = zero_at(1).min(zero_at(2));
    assert!(
        bangs
            .iter()
            .filter(|(t, _)| *t >= first_zero)
            .all(|(_, l)| is_stop_command(l)),
        "{bangs:?}"
    );
    rig.link.with_model(|m| assert_eq!(m.rpm(0), 0.0));
    assert!(rig.last.unwrap().upstream_stale);
}

/// R14: `!EX` goes out on the same spin, ahead of queued commands; FF 0x10 is reported; `!MG`
/// is never sent automatically (start, reconnect, timeout), only on an operator reset with the
/// input released, followed by zero commands; with `KeepCmd` nothing resumes.
#[test]
fn r14_estop_path() {
    let mut rig = Rig::new(EmulatorConfig {
        resume_after_mg: ResumeAfterMg::KeepCmd,
        ..Default::default()
    });
    rig.ready();
    rig.drive_for(500.0, Some([3.0, 3.0]));
    rig.driver.set_estop(true);
    let t_req = rig.t_ms;
    rig.step(0.0);
    let ex = rig
        .bangs_since(t_req)
        .into_iter()
        .find(|(_, l)| l == "!EX")
        .expect("!EX not sent");
    assert!(ex.0 - t_req <= 1.0);
    rig.drive_for(200.0, Some([3.0, 3.0]));
    assert!(
        rig.driver
            .telemetry()
            .fault_flags
            .has(rowpilot_roboteq::FaultFlags::EMERGENCY_STOP)
    );
    let s = rig.last.unwrap();
    assert!(s.estop_active && s.stop_demanded);
    // Reconnect and a stale period with the input still pressed, then released: no `!MG`.
    rig.link.set_connected(false);
    rig.drive_for(300.0, None);
    rig.link.set_connected(true);
    rig.drive_for(1500.0, Some([3.0, 3.0]));
    rig.driver.set_estop(false);
    rig.drive_for(1000.0, Some([3.0, 3.0]));
    assert!(!rig.log().iter().any(|(_, l)| l == "!MG"));
    rig.link.with_model(|m| assert!(m.estopped()));
    assert!(rig.last.unwrap().stop_demanded);
    // Operator reset.
    let t_reset = rig.t_ms;
    assert!(rig.driver.operator_reset());
    rig.drive_for(20.0, None);
    let after: Vec<String> = rig
        .bangs_since(t_reset)
        .into_iter()
        .map(|(_, l)| l)
        .collect();
    assert_eq!(&after[..3], ["!MG", "!G 1 0", "!G 2 0"], "{after:?}");
    rig.link.with_model(|m| {
        assert!(!m.estopped());
        assert_eq!((m.command(0), m.command(1)), (0, 0));
    });
}

/// R14: an operator reset is refused while the e-stop input is pressed.
#[test]
fn r14_reset_refused_while_pressed() {
    let mut rig = Rig::new(EmulatorConfig::default());
    rig.ready();
    rig.driver.set_estop(true);
    rig.drive_for(100.0, None);
    assert!(!rig.driver.operator_reset());
    rig.drive_for(100.0, None);
    assert!(!rig.log().iter().any(|(_, l)| l == "!MG"));
}

/// R7: 5 % NAKs and 5 % lost replies are retried (≤ 2 times) without a fault; a persistent NAK
/// on motion commands raises a fault and a stop demand within 2 command periods.
#[test]
fn r7_nak_and_lost_replies() {
    let mut rig = Rig::new(EmulatorConfig::default());
    rig.ready();
    rig.link.with_model(|m| {
        m.set_nak_rate(0.05);
        m.set_drop_reply_rate(0.05);
    });
    rig.drive_for(20_000.0, Some([2.0, 2.0]));
    let st = *rig.driver.stats();
    assert!(
        st.retries > 20 && st.naks > 10 && st.timeouts > 10,
        "{st:?}"
    );
    assert_eq!(rig.last.unwrap().state, LinkState::Ready, "{:?}", rig.last);
    // Persistent NAK.
    rig.link.with_model(|m| {
        m.set_nak_rate(1.0);
        m.set_drop_reply_rate(0.0);
    });
    let t = rig
        .run_until(1000.0, |r, s| {
            r.driver.set_command(2.0, 2.0, ms(r.t_ms));
            s.fault == Some(Fault::CommandRejected) && s.stop_demanded
        })
        .expect("no fault");
    println!("R7 (virtual): persistent NAK → fault after {t} ms");
    assert!(t <= 100.0 + 2.0 * 30.0 * 3.0, "fault after {t} ms");
}

/// R3 and R6: 10 000 ad-hoc requests mixed with motion commands, with echo forced back on and a
/// controller reset mid-run, foreign script lines, stray acks and a live telemetry stream:
/// every answer reaches the request that asked for it (0 misattributed).
#[test]
fn r3_r6_echo_and_demultiplexing() {
    let mut rig = Rig::new(EmulatorConfig {
        mxrpm: [3000, 2900],
        eppr: [500, 1000],
        ..Default::default()
    });
    rig.ready();
    let asks: [(Command, i64); 5] = [
        (Command::get_config(names::MXRPM, Some(1)), 3000),
        (Command::get_config(names::MXRPM, Some(2)), 2900),
        (Command::get_config(names::EPPR, Some(1)), 500),
        (Command::get_config(names::EPPR, Some(2)), 1000),
        (Command::get_config(names::MAC, Some(2)), 20000),
    ];
    let (mut answered, mut wrong, mut lost) = (0, 0, 0);
    let mut k = 0usize;
    let mut pending: Vec<(u32, i64)> = Vec::new();
    while answered + lost < 10_000 {
        if (rig.t_ms as u64).is_multiple_of(50) {
            rig.driver.set_command(1.0, 1.0, ms(rig.t_ms));
        }
        if k == 3000 {
            rig.link.with_model(|m| m.force_echo(true));
        }
        if k == 6000 {
            rig.link.with_model(|m| m.reset()); // echo on, RWD 1000, stream gone
        }
        if k.is_multiple_of(97) {
            rig.link.inject(b"&x:foreign script says hi\r+\rHLD\r");
        }
        if pending.len() < 4 {
            let (cmd, want) = asks[k % asks.len()];
            if let Ok(t) = rig.driver.request(cmd) {
                pending.push((t, want));
                k += 1;
            }
        }
        let before = rig.last.map(|s| s.state);
        let st = rig.step(1.0);
        if std::env::var("R3_TRACE").is_ok() && Some(st.state) != before {
            eprintln!("{} k={k} {:?} {:?}", rig.t_ms, st.state, st.fault);
        }
        pending.retain(|&(t, want)| match rig.driver.take_result(t) {
            Some(RequestResult::Values(v)) => {
                answered += 1;
                if v.as_slice() != [want] {
                    wrong += 1;
                }
                false
            }
            Some(_) => {
                lost += 1;
                false
            }
            None => true,
        });
        assert!(rig.t_ms < 600_000.0, "stuck");
    }
    assert_eq!(wrong, 0, "misattributed replies");
    assert!(lost < 100, "{lost} requests lost");
    let st = *rig.driver.stats();
    assert!(st.echoes > 1000 && st.unknown > 100, "{st:?}");
    // A runtime query is refused while the stream runs (it would displace it from the history).
    assert_eq!(
        rig.driver.request(Command::query(names::T, Some(2))),
        Err(rowpilot_roboteq::RequestError::WouldDisturbStream)
    );
    assert_eq!(rig.last.unwrap().state, LinkState::Ready);
    rig.link.with_model(|m| {
        assert!(
            !m.echo() && m.rwd_ms() == 250,
            "re-initialised after the reset"
        )
    });
}

/// R13 (virtual time): a silent link → TELEMETRY_STALE within TEL_STALE + 50 ms and a stop
/// demand; automatic recovery.
#[test]
fn r13_silent_link_virtual() {
    let mut rig = Rig::new(EmulatorConfig::default());
    rig.ready();
    rig.drive_for(300.0, Some([1.0, 1.0]));
    rig.link
        .set_corruption(Some(Box::new(|b: &mut Vec<u8>| b.clear())));
    let t = rig
        .run_until(1000.0, |_, s| {
            s.state == LinkState::TelemetryStale && s.stop_demanded
        })
        .unwrap();
    assert!(t <= 150.0 + 50.0, "stale after {t} ms");
    rig.drive_for(1000.0, Some([1.0, 1.0]));
    rig.link.set_corruption(None);
    let t = rig
        .run_until(5000.0, |r, s| {
            r.driver.set_command(1.0, 1.0, ms(r.t_ms));
            s.state == LinkState::Ready
        })
        .unwrap();
    assert!(t < 2500.0, "recovered after {t} ms");
}

/// A controller fault that forbids motion stops the wheels; it clears when the flag clears.
#[test]
fn controller_fault_flags_stop_motion() {
    let mut rig = Rig::new(EmulatorConfig::default());
    rig.ready();
    rig.drive_for(300.0, Some([2.0, 2.0]));
    rig.link.with_model(|m| m.inject_fault_flags(0x01 | 0x04));
    rig.drive_for(300.0, Some([2.0, 2.0]));
    let s = rig.last.unwrap();
    assert!(
        matches!(s.fault, Some(Fault::Controller(f)) if f.0 == 0x05),
        "{s:?}"
    );
    assert_eq!(s.commanded_rad_s, [0.0, 0.0]);
    rig.link.with_model(|m| m.inject_fault_flags(0));
    rig.drive_for(300.0, Some([2.0, 2.0]));
    assert_eq!(rig.last.unwrap().state, LinkState::Ready);
}

/// Odometry from counters follows the emulated wheels exactly (thesis 4.1 scale).
#[test]
fn counts_follow_the_wheels() {
    let mut rig = Rig::new(EmulatorConfig::default());
    rig.ready();
    let c0 = rig.link.with_model(|m| [m.counter(0), m.counter(1)]);
    rig.drive_for(3000.0, Some([2.0, -1.0]));
    rig.drive_for(1000.0, None);
    let c1 = rig.link.with_model(|m| [m.counter(0), m.counter(1)]);
    let t = rig.driver.telemetry();
    assert_eq!(t.counts[0], (c1[0] - c0[0]) as i64);
    assert_eq!(t.counts[1], (c1[1] - c0[1]) as i64);
    // ~2 rad/s for ~3 s on the left wheel.
    assert!(
        (t.wheel_angle_rad[0] - 6.0).abs() < 0.6,
        "{}",
        t.wheel_angle_rad[0]
    );
    assert!(t.wheel_angle_rad[1] < -2.0);
}

fn corrupt_with(
    seed: u64,
    flip: f64,
    drop: f64,
    insert: f64,
) -> rowpilot_roboteq::emulator::Corruption {
    let mut s = seed | 1;
    let mut rnd = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    Box::new(move |buf: &mut Vec<u8>| {
        let mut out = Vec::with_capacity(buf.len());
        for &b in buf.iter() {
            if rnd() < insert {
                out.push((rnd() * 256.0) as u8);
            }
            if rnd() < drop {
                continue;
            }
            if rnd() < flip {
                out.push(b ^ (1 << ((rnd() * 8.0) as u32).min(7)));
            } else {
                out.push(b);
            }
        }
        if rnd() < 0.01 {
            out.extend(std::iter::repeat_n(b'7', 300)); // an overlong line without CR
        }
        *buf = out;
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]
    /// R5: a corrupted telemetry stream never panics the driver; every accepted count increment
    /// is physically possible, the accumulated count equals the controller's own once a clean
    /// reading arrives (absolute counters: a plausible corrupted reading cancels out), and every
    /// `!G` the driver writes is the upstream command or zero: no value from a corrupted line
    /// reaches odometry or the motors.
    #[test]
    fn r5_corruption_never_reaches_odometry_or_motors(seed in any::<u64>(), flip in 0.0f64..0.01,
                                                      drop in 0.0f64..0.005, insert in 0.0f64..0.005,
                                                      left in -3.0f64..3.0, right in -3.0f64..3.0) {
        let mut rig = Rig::with(EmulatorConfig::default(), DriverConfig::default());
        rig.ready();
        let c0 = rig.link.with_model(|m| [m.counter(0), m.counter(1)]);
        let base = rig.driver.telemetry().counts;
        rig.link.set_corruption(Some(corrupt_with(seed, flip, drop, insert)));
        let t_corrupt = rig.t_ms;
        rig.drive_for(3000.0, Some([left, right]));
        rig.link.set_corruption(None);
        rig.drive_for(600.0, Some([left, right]));
        rig.drive_for(800.0, None);
        let c1 = rig.link.with_model(|m| [m.counter(0), m.counter(1)]);
        let t = rig.driver.telemetry();
        prop_assert_eq!(t.counts[0] - base[0], c1[0].wrapping_sub(c0[0]) as i64);
        prop_assert_eq!(t.counts[1] - base[1], c1[1].wrapping_sub(c0[1]) as i64);
        let scale = rig.driver.config().left.scale;
        let allowed = [scale.go_value(left, 3000), scale.go_value(right, 3000)];
        for (_, l) in rig.bangs_since(t_corrupt) {
            if let Some((ch, v)) = go_value(&l) {
                prop_assert!(v == 0 || v == allowed[ch as usize - 1], "{} not in {:?}", l, allowed);
            }
        }
    }
}
