//! Reliability test R19 of roboteq.md §2.3 (short variant): the driver against the emulator over a
//! real pseudo-terminal, in real time, through a schedule of faults.
//!
//! It is a test binary of its own because its leak check reads the process's resident set: in
//! `pty.rs` the other tests ran in parallel threads of the same process, and their buffers counted
//! against the soak (a CI run once saw 3640 → 4012 kB, +10.2 %, with no leak in the driver).
//!
//! Long variant (documented in the README):
//! `ROWPILOT_SOAK_S=86400 cargo test --release -p rowpilot-roboteq --features serial --test soak -- --nocapture`

mod live;

use live::{Live, rss_kb, secs_from_env};
use rowpilot_roboteq::serial::Faults;
use rowpilot_roboteq::{EmulatorConfig, LinkState};
use std::time::{Duration, Instant};

/// R19 (short variant; `ROWPILOT_SOAK_S` for 24 h): a fault schedule mixing garbling, NAKs and
/// lost replies, unplugs and silence. No panic, RSS growth < 10 %, every injected fault
/// detected, every recovery completed.
#[test]
fn r19_soak() {
    let dur = secs_from_env("ROWPILOT_SOAK_S", 16.0);
    let mut live = Live::new(EmulatorConfig::default());
    live.ready();
    let t0 = Instant::now();
    let mut rss0 = 0;
    let (mut unplugs, mut stalls, mut garbles) = (0u64, 0u64, 0u64);
    let mut stale_seen = 0u64;
    let mut recoveries = 0u64;
    let mut k = 0u64;
    while t0.elapsed() < dur {
        // One 4 s cycle: 1 s of each fault, each followed by recovery.
        let phase = k % 4;
        k += 1;
        let before = *live.d().stats();
        match phase {
            0 => {
                live.host.set_faults(Faults {
                    bit_flip: 2e-3,
                    drop_byte: 1e-3,
                    insert_byte: 1e-3,
                    ..Default::default()
                });
                garbles += 1;
            }
            // 10 % NAKs and 10 % lost replies: in the ~40 wheel-command lines of the phase the chance of
            // no fault at all is 0.8^40 ≈ 1e-4 (at 5 % each it was 1.5 %, and a loaded machine sends fewer
            // lines: a CI run once saw none).
            1 => live.host.with_model(|m| {
                m.set_nak_rate(0.10);
                m.set_drop_reply_rate(0.10);
            }),
            2 => {
                live.host.hang_up(Duration::from_millis(500));
                unplugs += 1;
            }
            _ => {
                live.host.set_faults(Faults {
                    stall: true,
                    ..Default::default()
                });
                stalls += 1;
            }
        }
        let t_fault = Instant::now();
        let mut saw_stale = false;
        // Garbling is random per byte (bit flips, drops, inserts at 4e-3 per byte of the replies), and a hit
        // on a digit can still parse: on a loaded machine one second once gave no malformed line at all
        // (CI, session 10). NAKs and lost replies are random per line, and a loaded machine sends fewer
        // lines: one CI second once gave no retry (session 14). These two phases last until their fault has
        // been seen, at most 5 s; the others 1 s.
        let seen = |l: &mut Live| {
            let s = *l.d().stats();
            match phase {
                0 => s.malformed > before.malformed,
                1 => s.retries > before.retries,
                _ => true,
            }
        };
        loop {
            let t = t_fault.elapsed();
            if t >= Duration::from_millis(1000) && (seen(&mut live) || t >= Duration::from_secs(5))
            {
                break;
            }
            let now = live.now();
            live.d().set_command(1.0, 1.0, now);
            let s = live.spin();
            saw_stale |= s.state != LinkState::Ready;
        }
        live.host.set_faults(Faults::default());
        live.host.with_model(|m| {
            m.set_nak_rate(0.0);
            m.set_drop_reply_rate(0.0);
        });
        let after = *live.d().stats();
        match phase {
            0 => assert!(after.malformed > before.malformed, "garbling not detected"),
            1 => assert!(
                after.retries > before.retries,
                "NAKs not retried: {} lines, {} NAKs, {} timeouts in {:?}",
                after.lines - before.lines,
                after.naks - before.naks,
                after.timeouts - before.timeouts,
                t_fault.elapsed()
            ),
            2 => assert!(
                after.disconnects > before.disconnects,
                "unplug not detected"
            ),
            _ => {
                assert!(saw_stale, "silence not detected");
                stale_seen += 1;
            }
        }
        live.run_until(Duration::from_secs(5), |l, s| {
            let now = l.now();
            l.d().set_command(1.0, 1.0, now);
            s.state == LinkState::Ready
        })
        .expect("no recovery");
        recoveries += 1;
        if k == 4 {
            rss0 = rss_kb();
        }
    }
    let rss1 = rss_kb();
    println!(
        "R19: {:.0} s, {garbles} garble, {unplugs} unplug, {stalls} stall phases; {recoveries} recoveries; RSS {rss0} → {rss1} kB",
        t0.elapsed().as_secs_f64()
    );
    assert_eq!(stale_seen, stalls);
    if rss0 > 0 {
        assert!((rss1 as f64) < rss0 as f64 * 1.10, "RSS {rss0} → {rss1} kB");
    }
}
