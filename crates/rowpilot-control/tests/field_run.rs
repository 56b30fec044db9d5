//! The state machine, the row filter and the controllers on a scripted field (no simulator, no camera):
//! a kinematic robot (unicycle with the wheel limits), a "camera" that reports the row under the robot when
//! enough of it is in view, the thesis's pipeline (filter → state machine → controllers).
//!
//! Checks: the state sequence of Fig. 7.10 on a 3-row field, gaps shorter than d_r do not end a row, the turn
//! lands on the next row, and with Asterix's geometry no wheel or caster footprint touches a plant.

use rowpilot_control::wheels::{twist_from_wheels, wheels_from_twist};
use rowpilot_control::{
    EndOfRowConfig, NavConfig, NavInput, NavState, Navigator, Reason, RobotGeometry, WheelLimits,
};
use rowpilot_core::{Line2, Pose2, angle::undirected_diff};
use rowpilot_estimation::{RowFilter, RowFilterConfig, row_in_odom};

/// A straight row along x at lateral position y, with gaps.
#[derive(Clone, Debug)]
struct Row {
    y: f64,
    x0: f64,
    x1: f64,
    gaps: Vec<(f64, f64)>,
    /// The row the camera follows (the bed's middle row).
    followed: bool,
}

impl Row {
    fn has_plant_at(&self, x: f64) -> bool {
        x >= self.x0 && x <= self.x1 && !self.gaps.iter().any(|(a, b)| x > *a && x < *b)
    }
    /// Distance from p to the nearest plant of this row (plants every 5 cm).
    fn distance(&self, px: f64, py: f64) -> f64 {
        let mut best = f64::INFINITY;
        let mut x = self.x0;
        while x <= self.x1 {
            if self.has_plant_at(x) {
                best = best.min(((px - x).powi(2) + (py - self.y).powi(2)).sqrt());
            }
            x += 0.05;
        }
        best
    }
}

/// The camera: sees the ground from 0.6 m to 2.1 m ahead of the axle, ±0.35 m to the sides; reports the
/// followed row in base_link if at least 0.3 m of it is in view (the detector's minimum line length).
fn camera(rows: &[Row], pose: &Pose2, noise: &mut Noise) -> Option<Line2> {
    for r in rows.iter().filter(|r| r.followed) {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        let mut x = r.x0;
        while x <= r.x1 {
            if r.has_plant_at(x) {
                let b = pose.inverse_transform_point(nalgebra::Point2::new(x, r.y));
                if (0.6..=2.1).contains(&b.x) && b.y.abs() <= 0.35 {
                    lo = lo.min(b.x);
                    hi = hi.max(b.x);
                }
            }
            x += 0.05;
        }
        if hi - lo >= 0.3 && undirected_diff(pose.yaw, 0.0).abs() < 0.5 {
            let line_world = Line2::new(0.5 * (lo + hi), 0.0, 0.0); // placeholder replaced below
            let _ = line_world;
            // The row in base_link: through the robot-frame point of (x_mid, y) with direction −ψ, plus noise.
            let mid = pose.transform_point(nalgebra::Point2::new(0.5 * (lo + hi), 0.0));
            let p = pose.inverse_transform_point(nalgebra::Point2::new(mid.x, r.y));
            return Some(Line2::new(
                p.x,
                p.y + 0.01 * noise.normal(),
                -pose.yaw + 0.01 * noise.normal(),
            ));
        }
    }
    None
}

struct Noise(u64);
impl Noise {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (a, b) = (self.uniform().max(1e-300), self.uniform());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    }
}

struct Outcome {
    states: Vec<NavState>,
    transitions: Vec<(NavState, NavState, Reason, Pose2)>,
    /// Lateral error to the followed row while following, after the first 2 m of each row (the start pose is 4 cm and 3° off).
    following_errors: Vec<f64>,
    /// Closest approach of each contact (left wheel, right wheel, caster) to any plant, and the same for the
    /// caster against followed (middle) rows only.
    min_clearance: [f64; 3],
    caster_on_middle_row_fraction: f64,
    max_inner_wheel_rad_s_in_turns: f64,
}

fn drive(geom: RobotGeometry, rows: &[Row], start: Pose2, seconds: f64) -> Outcome {
    let mut nav = Navigator::new(NavConfig {
        track_m: geom.track_m,
        end_of_row: EndOfRowConfig::for_robot(&geom, 0.6, 0.3, 0.2),
        ..NavConfig::default()
    });
    let mut filter = RowFilter::new(RowFilterConfig::default());
    let limits = WheelLimits::default();
    let mut noise = Noise(42);
    let dt = 0.05;
    let mut pose = start;
    let mut wheels = (0.0, 0.0);
    let mut out = Outcome {
        states: vec![NavState::Start],
        transitions: vec![],
        following_errors: vec![],
        min_clearance: [f64::INFINITY; 3],
        caster_on_middle_row_fraction: 0.0,
        max_inner_wheel_rad_s_in_turns: 0.0,
    };
    let (mut caster_on, mut following_steps) = (0usize, 0usize);
    let mut row_start_distance = 0.0;
    let mut travelled = 0.0;
    for k in 0..(seconds / dt) as usize {
        let t = k as f64 * dt;
        // Camera at 10 Hz.
        let mut updated = false;
        if k % 2 == 0
            && let Some(z) = camera(rows, &pose, &mut noise)
        {
            let m = row_in_odom(&z, &pose);
            updated = filter.step(&m.line, m.anchor).outcome.accepted();
        }
        let o = nav.step(&NavInput {
            t_s: t,
            pose,
            row: filter.estimate(),
            row_updated: updated,
            estop: false,
        });
        if o.reset_row_filter {
            filter.reset();
        }
        if let Some(tr) = o.transition {
            out.transitions.push((tr.from, tr.to, tr.reason, pose));
            if tr.to != *out.states.last().unwrap() {
                out.states.push(tr.to);
            }
            if tr.to == NavState::FollowRow {
                row_start_distance = travelled;
            }
        }
        if o.state.is_final() {
            break;
        }
        let request = wheels_from_twist(geom.wheel_radius_m, geom.track_m, o.u_mps, o.omega_rad_s);
        wheels = limits.apply(request, wheels, dt);
        if o.state == NavState::Turn && o.omega_rad_s != 0.0 {
            let inner = wheels.0.abs().min(wheels.1.abs());
            out.max_inner_wheel_rad_s_in_turns = out.max_inner_wheel_rad_s_in_turns.max(inner);
        }
        let (u, w) = twist_from_wheels(geom.wheel_radius_m, geom.track_m, wheels.0, wheels.1);
        let dth = w * dt;
        let (a, b) = if dth.abs() < 1e-9 {
            (1.0, 0.0)
        } else {
            (dth.sin() / dth, (1.0 - dth.cos()) / dth)
        };
        let (s, c) = pose.yaw.sin_cos();
        pose = Pose2::new(
            pose.x + u * dt * (a * c - b * s),
            pose.y + u * dt * (a * s + b * c),
            rowpilot_core::wrap_pi(pose.yaw + dth),
        );
        travelled += (u * dt).abs();
        // Footprints.
        for (i, (p, r)) in geom.contacts_at(&pose).iter().enumerate() {
            for row in rows {
                let d = row.distance(p.x, p.y) - r;
                out.min_clearance[i] = out.min_clearance[i].min(d);
            }
        }
        if o.state == NavState::FollowRow {
            // Of the steps where the caster is alongside plants of a followed row, how many it is on them.
            let (cp, cr) = geom.contacts_at(&pose)[2];
            if rows
                .iter()
                .any(|r| r.followed && r.has_plant_at(cp.x) && (r.y - cp.y).abs() < 0.5)
            {
                following_steps += 1;
                if rows
                    .iter()
                    .filter(|r| r.followed)
                    .any(|r| r.distance(cp.x, cp.y) < cr)
                {
                    caster_on += 1;
                }
            }
            if travelled - row_start_distance > 2.0
                && let Some(row) = rows
                    .iter()
                    .filter(|r| r.followed && pose.x >= r.x0 && pose.x <= r.x1)
                    .min_by(|a, b| (a.y - pose.y).abs().total_cmp(&(b.y - pose.y).abs()))
            {
                out.following_errors.push(pose.y - row.y);
            }
        }
    }
    out.caster_on_middle_row_fraction = caster_on as f64 / following_steps.max(1) as f64;
    out
}

fn bed(y: f64, len: f64, side_rows: f64, gaps: Vec<(f64, f64)>) -> Vec<Row> {
    let mut v = vec![Row {
        y,
        x0: 0.0,
        x1: len,
        gaps: gaps.clone(),
        followed: true,
    }];
    if side_rows > 0.0 {
        v.push(Row {
            y: y - side_rows,
            x0: 0.0,
            x1: len,
            gaps: gaps.clone(),
            followed: false,
        });
        v.push(Row {
            y: y + side_rows,
            x0: 0.0,
            x1: len,
            gaps,
            followed: false,
        });
    }
    v
}

use NavState::*;
const FIG_7_10: [NavState; 14] = [
    Start,
    FollowRow,
    Turn,
    DetectNewRow,
    Start,
    FollowRow,
    Turn,
    DetectNewRow,
    Start,
    FollowRow,
    Turn,
    DetectNewRow,
    Start,
    Done,
];

#[test]
fn dogmatix_three_rows_follow_the_fig_7_10_sequence_and_land_on_each_next_row() {
    let g = RobotGeometry::DOGMATIX;
    let mut rows = bed(0.0, 8.0, 0.0, vec![(3.0, 3.6)]); // a 0.6 m gap: shorter than d_r
    rows.extend(bed(g.track_m, 8.0, 0.0, vec![(5.0, 5.5)]));
    rows.extend(bed(2.0 * g.track_m, 8.0, 0.0, vec![]));
    let o = drive(g, &rows, Pose2::new(-0.8, 0.04, 0.05), 400.0);
    assert_eq!(
        o.states,
        FIG_7_10,
        "transitions: {:?}",
        o.transitions.iter().map(|t| (t.1, t.2)).collect::<Vec<_>>()
    );
    // Every turn ended within 5 cm and 3° of the next row (the first two; after the third there is none).
    let turns: Vec<Pose2> = o
        .transitions
        .iter()
        .filter(|t| t.2 == Reason::TurnComplete)
        .map(|t| t.3)
        .collect();
    assert_eq!(turns.len(), 3);
    for (i, p) in turns.iter().take(2).enumerate() {
        let y_next = (i + 1) as f64 * g.track_m;
        println!(
            "turn {i}: ended {:.1} mm off the next row, heading error {:.2}°",
            1000.0 * (p.y - y_next),
            undirected_diff(p.yaw, 0.0).to_degrees()
        );
        assert!(
            (p.y - y_next).abs() < 0.05,
            "turn {i} ended {} m off the next row",
            p.y - y_next
        );
        assert!(
            undirected_diff(p.yaw, 0.0).abs() < 3f64.to_radians(),
            "turn {i} heading {}",
            p.yaw
        );
    }
    assert!(
        o.max_inner_wheel_rad_s_in_turns < 0.05,
        "inner wheel turned at {} rad/s",
        o.max_inner_wheel_rad_s_in_turns
    );
    let rms = (o.following_errors.iter().map(|e| e * e).sum::<f64>()
        / o.following_errors.len() as f64)
        .sqrt();
    let max = o
        .following_errors
        .iter()
        .fold(0.0f64, |a, e| a.max(e.abs()));
    println!(
        "following: lateral RMS {:.2} cm, max {:.2} cm over {} samples",
        rms * 100.0,
        max * 100.0,
        o.following_errors.len()
    );
    assert!(rms < 0.01 && max < 0.03);
    // Dogmatix's centred caster rides on the middle row by design (thesis 7): counted, not hidden.
    assert!(
        o.caster_on_middle_row_fraction > 0.9,
        "caster on row {:.2}",
        o.caster_on_middle_row_fraction
    );
}

#[test]
fn a_gap_longer_than_d_r_ends_the_row() {
    let g = RobotGeometry::DOGMATIX;
    let rows = bed(0.0, 10.0, 0.0, vec![(3.0, 6.0)]); // 3 m gap > d_r = 2.1 m
    let o = drive(g, &rows, Pose2::new(-0.8, 0.0, 0.0), 60.0);
    let eor = o
        .transitions
        .iter()
        .find(|t| t.2 == Reason::EndOfRow)
        .expect("no end of row");
    assert!(eor.3.x > 3.0 && eor.3.x < 6.0, "ended at x = {}", eor.3.x);
}

#[test]
fn asterix_turns_are_crop_safe() {
    let g = RobotGeometry::ASTERIX;
    let mut rows = vec![];
    for i in 0..3 {
        rows.extend(bed(i as f64 * g.track_m, 8.0, 0.3, vec![(4.0, 4.4)]));
    }
    let o = drive(g, &rows, Pose2::new(-1.2, 0.03, -0.03), 400.0);
    assert_eq!(o.states, FIG_7_10);
    let plant_radius = 0.03;
    println!(
        "closest approach to a plant (m): left wheel {:.3}, right wheel {:.3}, caster {:.3}",
        o.min_clearance[0], o.min_clearance[1], o.min_clearance[2]
    );
    for (i, c) in o.min_clearance.iter().enumerate() {
        assert!(
            *c > plant_radius,
            "contact {i} came within {c} m of a plant"
        );
    }
}
