//! The navigation state machine (thesis 5.7, Fig. 5.17).
//!
//! | state | the robot | leaves when | to | reason |
//! |---|---|---|---|---|
//! | 1 `Start` | stands still, counts row updates; after `widen_fov_after_s` asks the vision node to widen its field of view | `start_detections` updates | 2 | `RowsFound` |
//! | | | `start_timeout_s` without them | `Done` | `SearchTimeout` |
//! | 2 `FollowRow` | row controller (3.11) on the filtered row at `speed_mps` | d_r (5.7) driven without a valid update | 3 | `EndOfRow` |
//! | | | … and that was the last row (`rows`, when known) | `Done` | `FieldComplete` |
//! | 3 `Turn` | stops, then the turning controller (5.9), 180°, left/right alternating from `first_turn` | turned 180° | 4 | `TurnComplete` |
//! | 4 `DetectNewRow` | straight ahead on the turn's final heading, counts row updates | `new_row_detections` updates | 1 | `NewRowFound` |
//! | | | `new_row_max_distance_m` driven without them | 1 | `NewRowTimeout` |
//! | any | | e-stop | `Aborted` | `EStop` |
//!
//! This is the thesis's sequence: on a 3-row field with unknown row count it runs 1 2 3 4 1 2 3 4 1 2 3 4 1 and
//! terminates from state 1 (6.5, Fig. 7.10). When the number of rows is configured, the last row ends the run
//! without a turn into nothing.
//!
//! The turn starts from standstill: state 3 first commands zero until the robot moves slower than
//! `stopped_mps` (measured from the pose), because with the motors' acceleration limit the inner wheel would
//! otherwise still roll forward at the start of the pivot and shift it.
//!
//! Whenever a new row is about to be entered (into 3 and into 4) the output asks for the row filter to be reset
//! (thesis 5.7: "re-initialisation when a new row is entered"). Every transition is reported with its reason.
//!
//! Beyond the thesis, from the end of a row until the next one is followed the output carries the row to enter
//! (`expected_row`, in odom): the line of the robot's path while it saw the row (weighted towards the row's
//! end, `next_row_path_m`), moved over by the turn's lateral shift ([`next_row`]). Odometry carries it
//! through the headland, and the row filter starts the new row on the detected row that is this one
//! (`rowpilot_estimation::association`), not on whichever row the detector reports as its centre.
//! The machine is a pure function of its inputs and its state: the same inputs give the same outputs.

use crate::end_of_row::{EndOfRow, EndOfRowConfig};
use crate::line_error::line_error;
use crate::row::RowController;
use crate::turn::{Turn, TurnConfig, TurnDirection};
use rowpilot_core::{Line2, Pose2, angle::angle_diff};

/// The four states of Fig. 5.17 and the two final ones.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum NavState {
    /// State 1: stationary, searching for rows.
    Start,
    /// State 2: following a row.
    FollowRow,
    /// State 3: turning in the headland.
    Turn,
    /// State 4: driving straight to find the next row.
    DetectNewRow,
    /// Finished.
    Done,
    /// Stopped by an e-stop.
    Aborted,
}

impl NavState {
    /// The thesis's state number (1–4), 5 and 6 for the final states (the wire code of `NavStateCode`).
    pub fn code(self) -> u32 {
        match self {
            NavState::Start => 1,
            NavState::FollowRow => 2,
            NavState::Turn => 3,
            NavState::DetectNewRow => 4,
            NavState::Done => 5,
            NavState::Aborted => 6,
        }
    }

    /// True for `Done` and `Aborted`.
    pub fn is_final(self) -> bool {
        matches!(self, NavState::Done | NavState::Aborted)
    }
}

/// Why a transition happened (the wire code of `ReasonCode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Reason {
    /// No transition yet.
    None,
    /// Enough row updates in state 1.
    RowsFound,
    /// State 1 widened the camera's field of view.
    FovExpanded,
    /// State 1 found nothing in time.
    SearchTimeout,
    /// No valid update for d_r.
    EndOfRow,
    /// 180° turned.
    TurnComplete,
    /// Enough updates in state 4.
    NewRowFound,
    /// The last configured row is done.
    FieldComplete,
    /// Emergency stop.
    EStop,
    /// Perception (or another input the node needs) went stale: holding at zero speed.
    Stale,
    /// State 4 drove its maximum distance without a row.
    NewRowTimeout,
}

impl Reason {
    /// The wire code (`rowpilot_msgs::ReasonCode`).
    pub fn code(self) -> u32 {
        match self {
            Reason::None => 0,
            Reason::RowsFound => 1,
            Reason::FovExpanded => 2,
            Reason::SearchTimeout => 3,
            Reason::EndOfRow => 4,
            Reason::TurnComplete => 5,
            Reason::NewRowFound => 6,
            Reason::FieldComplete => 7,
            Reason::EStop => 8,
            Reason::Stale => 9,
            Reason::NewRowTimeout => 10,
        }
    }
}

/// Parameters of the state machine and the controllers it runs.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NavConfig {
    /// Forward speed u while following and searching (m/s).
    pub speed_mps: f64,
    /// The row controller (3.11).
    pub row: RowController,
    /// The turning controller (5.9).
    pub turn: TurnConfig,
    /// End of row (5.7).
    pub end_of_row: EndOfRowConfig,
    /// Track of the robot (m), for u_r of (5.9).
    pub track_m: f64,
    /// Row updates needed in state 1.
    pub start_detections: u32,
    /// Time in state 1 before the field of view is widened (s).
    pub widen_fov_after_s: f64,
    /// Time in state 1 before giving up (s).
    pub start_timeout_s: f64,
    /// Row updates needed in state 4.
    pub new_row_detections: u32,
    /// Longest drive in state 4 before stopping to search (m).
    pub new_row_max_distance_m: f64,
    /// Direction of the first turn.
    pub first_turn: TurnDirection,
    /// Alternate left and right (serpentine); false = always `first_turn`.
    pub alternate_turns: bool,
    /// Number of rows in the field, if known: the run ends after the last one.
    pub rows: Option<u32>,
    /// Heading-hold gain in state 4 (1/s).
    pub heading_kp: f64,
    /// Below this speed (m/s, from the pose) the robot counts as stopped before a turn.
    pub stopped_mps: f64,
    /// In states 1 and 4 a row update counts only if the row passes within this distance of the robot
    /// and within `row_capture_angle_rad` of its heading (beyond the thesis): from the empty headland past the
    /// last bed the camera still sees the previous bed's rows about one bed spacing to the side, and those
    /// must not start a phantom row.
    pub row_capture_offset_m: f64,
    /// See `row_capture_offset_m`.
    pub row_capture_angle_rad: f64,
    /// The row to enter after a turn is the row just followed, moved over by the turn (beyond the thesis): the
    /// followed row is taken as the line through the robot's path while it had row updates, weighted down
    /// by this distance driven (m) so that a curved row counts near its end. The path is straighter than the
    /// filter's last estimate, whose direction at a row's end can be off (3° in `weedy` Dogmatix seed 15: the
    /// last short stubs), 15 cm at the next row's start, three metres on.
    pub next_row_path_m: f64,
}

impl Default for NavConfig {
    fn default() -> Self {
        NavConfig {
            speed_mps: 0.3,
            row: RowController::default(),
            turn: TurnConfig::default(),
            end_of_row: EndOfRowConfig::default(),
            track_m: crate::robot::RobotGeometry::DOGMATIX.track_m,
            start_detections: 5,
            widen_fov_after_s: 5.0,
            start_timeout_s: 15.0,
            new_row_detections: 3,
            new_row_max_distance_m: 3.0,
            first_turn: TurnDirection::Left,
            alternate_turns: true,
            rows: None,
            heading_kp: 1.0,
            stopped_mps: 0.005,
            row_capture_offset_m: 0.3,
            row_capture_angle_rad: 0.5,
            next_row_path_m: 6.0,
        }
    }
}

impl NavConfig {
    /// Check the numbers.
    pub fn validate(&self) -> Result<(), String> {
        self.row.validate().map_err(|e| format!("row.{e}"))?;
        if !(self.speed_mps > 0.0 && self.speed_mps.is_finite()) {
            return Err("speed_mps must be a finite number > 0".into());
        }
        if self.track_m.is_nan() || self.track_m <= 0.0 {
            return Err("track_m must be > 0".into());
        }
        if !(self.turn.kp > 0.0
            && self.turn.omega_max_rad_s > 0.0
            && self.turn.omega_min_rad_s >= 0.0)
        {
            return Err("turn: kp and omega_max_rad_s must be > 0, omega_min_rad_s >= 0".into());
        }
        if self.turn.omega_min_rad_s > self.turn.omega_max_rad_s {
            return Err("turn.omega_min_rad_s must not exceed turn.omega_max_rad_s".into());
        }
        if self.end_of_row.distance_m() <= 0.0 || !self.end_of_row.distance_m().is_finite() {
            return Err("end_of_row: the lengths must add up to a finite d_r > 0".into());
        }
        if self.start_timeout_s < self.widen_fov_after_s {
            return Err("start_timeout_s must be >= widen_fov_after_s".into());
        }
        if !(self.row_capture_offset_m > 0.0 && self.row_capture_angle_rad > 0.0) {
            return Err("row_capture_offset_m and row_capture_angle_rad must be > 0".into());
        }
        if !(self.next_row_path_m > 0.0 && self.next_row_path_m.is_finite()) {
            return Err("next_row_path_m must be a finite number > 0".into());
        }
        Ok(())
    }
}

/// One step's input.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NavInput {
    /// Time (s), monotonic.
    pub t_s: f64,
    /// The robot's pose in odom.
    pub pose: Pose2,
    /// The current filtered row in odom, if the filter has one.
    pub row: Option<Line2>,
    /// A valid row update (accepted by the filter) arrived since the last step.
    pub row_updated: bool,
    /// Emergency stop requested.
    pub estop: bool,
}

/// A state change.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transition {
    /// From.
    pub from: NavState,
    /// To (the same state for events like `FovExpanded`).
    pub to: NavState,
    /// Why.
    pub reason: Reason,
    /// When (s).
    pub t_s: f64,
}

/// One step's output.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NavOutput {
    /// Forward speed reference u_r (m/s).
    pub u_mps: f64,
    /// Yaw rate reference ω_r (rad/s).
    pub omega_rad_s: f64,
    /// The state after this step.
    pub state: NavState,
    /// The reason of the last transition.
    pub reason: Reason,
    /// The transition in this step, if any.
    pub transition: Option<Transition>,
    /// Ask the vision node for its widened field of view.
    pub widen_fov: bool,
    /// Reset the row filter now (a new row will be entered).
    pub reset_row_filter: bool,
    /// Index of the row followed or searched for (0-based).
    pub row_index: u32,
    /// Direction of the current or next turn.
    pub turn_direction: TurnDirection,
    /// Distance driven in this state (m).
    pub distance_in_state_m: f64,
    /// d and θ of the robot from the row while following (m, rad).
    pub line_error: Option<(f64, f64)>,
    /// The row to enter next (odom), from the end of a row until the next one is followed: the row just
    /// followed moved over by the turn's lateral shift to the side of the turn. The row filter starts on
    /// the detected row that is this one without doubt instead of on the detector's centre row.
    pub expected_row: Option<Line2>,
}

/// The state machine.
#[derive(Clone, Debug)]
pub struct Navigator {
    config: NavConfig,
    state: NavState,
    reason: Reason,
    t_state_s: Option<f64>,
    distance_in_state_m: f64,
    last_pose: Option<Pose2>,
    last_t_s: Option<f64>,
    detections: u32,
    widened: bool,
    turn: Option<Turn>,
    end_of_row: EndOfRow,
    next_turn: TurnDirection,
    heading_ref: f64,
    row_index: u32,
    rows_completed: u32,
    expected_row: Option<Line2>,
    path: PathLine,
}

impl Navigator {
    /// A machine in state 1.
    pub fn new(config: NavConfig) -> Self {
        Navigator {
            config,
            state: NavState::Start,
            reason: Reason::None,
            t_state_s: None,
            distance_in_state_m: 0.0,
            last_pose: None,
            last_t_s: None,
            detections: 0,
            widened: false,
            turn: None,
            end_of_row: EndOfRow::default(),
            next_turn: config.first_turn,
            heading_ref: 0.0,
            row_index: 0,
            rows_completed: 0,
            expected_row: None,
            path: PathLine::default(),
        }
    }

    /// The parameters.
    pub fn config(&self) -> &NavConfig {
        &self.config
    }

    /// The current state.
    pub fn state(&self) -> NavState {
        self.state
    }

    /// Rows followed to their end so far.
    pub fn rows_completed(&self) -> u32 {
        self.rows_completed
    }

    fn enter(&mut self, to: NavState, reason: Reason, t_s: f64, out: &mut NavOutput) {
        let from = self.state;
        self.state = to;
        self.reason = reason;
        self.t_state_s = Some(t_s);
        self.distance_in_state_m = 0.0;
        self.detections = 0;
        out.transition = Some(Transition {
            from,
            to,
            reason,
            t_s,
        });
    }

    /// A row update that can start following: the row passes near the robot, roughly along its heading.
    fn captured(&self, input: &NavInput) -> bool {
        input.row_updated
            && input
                .row
                .and_then(|l| crate::line_error(&l, &input.pose))
                .is_some_and(|(d, t)| {
                    d.abs() <= self.config.row_capture_offset_m
                        && t.abs() <= self.config.row_capture_angle_rad
                })
    }

    /// Hold: zero speed with `reason`, without advancing the state machine (its timers and
    /// distances continue from where they were when the input comes back). Used by the node
    /// when perception goes stale (reliability test R21).
    pub fn hold(&self, reason: Reason) -> NavOutput {
        NavOutput {
            u_mps: 0.0,
            omega_rad_s: 0.0,
            state: self.state,
            reason,
            transition: None,
            widen_fov: false,
            reset_row_filter: false,
            row_index: self.row_index,
            turn_direction: self.next_turn,
            distance_in_state_m: self.distance_in_state_m,
            line_error: None,
            expected_row: self.expected_row,
        }
    }

    /// The lateral shift of a headland turn (m): the turn's diameter, by default the track.
    pub fn turn_shift_m(&self) -> f64 {
        self.config.turn.diameter_m.unwrap_or(self.config.track_m)
    }

    /// Advance by one step.
    pub fn step(&mut self, input: &NavInput) -> NavOutput {
        // Zero speed in the current state unless the state below commands otherwise.
        let mut out = self.hold(self.reason);
        if !(input.t_s.is_finite() && input.pose.is_finite()) {
            // Garbage in: no motion, no transition.
            return out;
        }
        if input.estop && !self.state.is_final() {
            self.enter(NavState::Aborted, Reason::EStop, input.t_s, &mut out);
        }
        if self.state.is_final() {
            out.state = self.state;
            out.reason = self.reason;
            return out;
        }
        let t_state = *self.t_state_s.get_or_insert(input.t_s);
        let ds = match self.last_pose {
            Some(p) => ((input.pose.x - p.x).powi(2) + (input.pose.y - p.y).powi(2)).sqrt(),
            None => 0.0,
        };
        self.last_pose = Some(input.pose);
        let speed = match self.last_t_s.replace(input.t_s) {
            Some(t0) if input.t_s > t0 => ds / (input.t_s - t0),
            _ => 0.0,
        };
        self.distance_in_state_m += ds;
        let c = self.config;
        let in_state_s = input.t_s - t_state;
        match self.state {
            NavState::Start => {
                if self.captured(input) {
                    self.detections += 1;
                }
                if self.detections >= c.start_detections.max(1) {
                    self.widened = false;
                    self.end_of_row.reset();
                    self.expected_row = None;
                    self.path = PathLine::default();
                    self.enter(NavState::FollowRow, Reason::RowsFound, input.t_s, &mut out);
                } else if in_state_s >= c.start_timeout_s {
                    self.enter(NavState::Done, Reason::SearchTimeout, input.t_s, &mut out);
                } else if in_state_s >= c.widen_fov_after_s && !self.widened {
                    self.widened = true;
                    self.reason = Reason::FovExpanded;
                    out.transition = Some(Transition {
                        from: NavState::Start,
                        to: NavState::Start,
                        reason: Reason::FovExpanded,
                        t_s: input.t_s,
                    });
                }
            }
            NavState::FollowRow => {
                if self.end_of_row.step(&c.end_of_row, ds, input.row_updated) {
                    self.rows_completed += 1;
                    if c.rows.is_some_and(|n| self.rows_completed >= n) {
                        self.enter(NavState::Done, Reason::FieldComplete, input.t_s, &mut out);
                    } else {
                        self.turn = None;
                        out.reset_row_filter = true;
                        self.expected_row = self.path.line().or(input.row).map(|row| {
                            next_row(&row, input.pose.yaw, self.next_turn, self.turn_shift_m())
                        });
                        self.enter(NavState::Turn, Reason::EndOfRow, input.t_s, &mut out);
                    }
                } else {
                    // The path counts while the row is seen (not in the blind drive out of it).
                    if self.end_of_row.since_update_m() <= PATH_FRESH_M {
                        self.path.add(input.pose, ds, c.next_row_path_m);
                    }
                    out.u_mps = c.speed_mps;
                    if let Some(e) = input
                        .row
                        .as_ref()
                        .and_then(|row| line_error(row, &input.pose))
                    {
                        out.omega_rad_s = c.row.omega(e.0, e.1, c.speed_mps);
                        out.line_error = Some(e);
                    }
                }
            }
            NavState::Turn => {
                if self.turn.is_none() && speed > c.stopped_mps {
                    // Still rolling out of the row: stop first.
                    out.turn_direction = self.next_turn;
                    out.state = self.state;
                    out.reason = self.reason;
                    out.distance_in_state_m = self.distance_in_state_m;
                    return out;
                }
                let turn = self
                    .turn
                    .get_or_insert_with(|| Turn::start(input.pose.yaw, self.next_turn, &c.turn));
                let cmd = turn.step(input.pose.yaw, c.track_m, &c.turn);
                if cmd.done {
                    self.heading_ref = turn.target_yaw();
                    self.turn = None;
                    if c.alternate_turns {
                        self.next_turn = self.next_turn.opposite();
                    }
                    self.row_index += 1;
                    out.reset_row_filter = true;
                    self.enter(
                        NavState::DetectNewRow,
                        Reason::TurnComplete,
                        input.t_s,
                        &mut out,
                    );
                } else {
                    out.u_mps = cmd.u_mps;
                    out.omega_rad_s = cmd.omega_rad_s;
                }
            }
            NavState::DetectNewRow => {
                if self.captured(input) {
                    self.detections += 1;
                }
                if self.detections >= c.new_row_detections.max(1) {
                    self.enter(NavState::Start, Reason::NewRowFound, input.t_s, &mut out);
                } else if self.distance_in_state_m >= c.new_row_max_distance_m {
                    self.enter(NavState::Start, Reason::NewRowTimeout, input.t_s, &mut out);
                } else {
                    out.u_mps = c.speed_mps;
                    let w = c.heading_kp * angle_diff(self.heading_ref, input.pose.yaw);
                    out.omega_rad_s = w.clamp(-c.turn.omega_max_rad_s, c.turn.omega_max_rad_s);
                }
            }
            NavState::Done | NavState::Aborted => {}
        }
        out.state = self.state;
        out.reason = self.reason;
        out.widen_fov = self.state == NavState::Start && self.widened;
        out.row_index = self.row_index;
        out.turn_direction = self.turn.map(|t| t.direction()).unwrap_or(self.next_turn);
        out.distance_in_state_m = self.distance_in_state_m;
        if self.state.is_final() {
            self.expected_row = None;
        }
        out.expected_row = self.expected_row;
        out
    }
}

/// The path counts towards the followed row while the last row update is at most this far behind (m).
const PATH_FRESH_M: f64 = 0.25;

/// A line fitted to the robot's path (total least squares), every step weighted by its length and older
/// steps down by exp(−distance since / scale): fixed-size sums, no allocation. The line is reported through
/// the last pose added (where the row was last seen) with the fitted direction: on a curved row the fit's
/// centroid lies a scale back along the curve, off the row's end.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct PathLine {
    last: [f64; 2],
    w: f64,
    x: f64,
    y: f64,
    xx: f64,
    xy: f64,
    yy: f64,
}

impl PathLine {
    fn add(&mut self, pose: Pose2, ds: f64, scale_m: f64) {
        if !(ds.is_finite() && ds > 0.0 && pose.is_finite()) {
            return;
        }
        let k = (-ds / scale_m).exp();
        let (px, py) = (pose.x, pose.y);
        self.last = [px, py];
        self.w = self.w * k + ds;
        self.x = self.x * k + ds * px;
        self.y = self.y * k + ds * py;
        self.xx = self.xx * k + ds * px * px;
        self.xy = self.xy * k + ds * px * py;
        self.yy = self.yy * k + ds * py * py;
    }

    /// The fitted line, once at least a metre of path is in (by weight).
    fn line(&self) -> Option<Line2> {
        if self.w < 1.0 {
            return None;
        }
        let (mx, my) = (self.x / self.w, self.y / self.w);
        let sxx = self.xx / self.w - mx * mx;
        let sxy = self.xy / self.w - mx * my;
        let syy = self.yy / self.w - my * my;
        // Direction of the principal axis of the scatter.
        let yaw = 0.5 * (2.0 * sxy).atan2(sxx - syy);
        let l = Line2::new(self.last[0], self.last[1], yaw);
        l.is_finite().then_some(l)
    }
}

/// The row a headland turn towards `direction` leads to from `row` (followed with heading `yaw`): `row` moved
/// by `shift_m` along its normal on that side, its point with it. Rows are undirected: the side is taken from
/// the heading.
pub fn next_row(row: &Line2, yaw: f64, direction: TurnDirection, shift_m: f64) -> Line2 {
    let left = nalgebra::Vector2::new(-yaw.sin(), yaw.cos());
    let mut n = nalgebra::Vector2::new(-row.yaw.sin(), row.yaw.cos());
    if n.dot(&left) < 0.0 {
        n = -n;
    }
    let p = row.point + n * (direction.sign() * shift_m);
    Line2::new(p.x, p.y, row.yaw)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input(t: f64, pose: Pose2, updated: bool) -> NavInput {
        NavInput {
            t_s: t,
            pose,
            row: Some(Line2::new(0.0, 0.0, 0.0)),
            row_updated: updated,
            estop: false,
        }
    }

    #[test]
    fn searches_widens_and_gives_up_without_rows() {
        let mut n = Navigator::new(NavConfig::default());
        let mut events = vec![];
        for i in 0..200 {
            let o = n.step(&input(i as f64 * 0.1, Pose2::IDENTITY, false));
            assert_eq!((o.u_mps, o.omega_rad_s), (0.0, 0.0));
            if let Some(t) = o.transition {
                events.push((t.to, t.reason, (t.t_s * 10.0).round() / 10.0));
            }
        }
        assert_eq!(
            events,
            vec![
                (NavState::Start, Reason::FovExpanded, 5.0),
                (NavState::Done, Reason::SearchTimeout, 15.0)
            ]
        );
    }

    #[test]
    fn garbage_and_estop_stop_the_robot() {
        let mut n = Navigator::new(NavConfig::default());
        for i in 0..5 {
            n.step(&input(i as f64 * 0.1, Pose2::IDENTITY, true));
        }
        let o = n.step(&input(0.6, Pose2::IDENTITY, true));
        assert_eq!(o.state, NavState::FollowRow);
        assert!(o.u_mps > 0.0);
        let o = n.step(&input(0.7, Pose2::new(f64::NAN, 0.0, 0.0), true));
        assert_eq!(
            (o.u_mps, o.omega_rad_s, o.state),
            (0.0, 0.0, NavState::FollowRow)
        );
        let o = n.step(&NavInput {
            estop: true,
            ..input(0.8, Pose2::IDENTITY, true)
        });
        assert_eq!(
            (o.u_mps, o.state, o.reason),
            (0.0, NavState::Aborted, Reason::EStop)
        );
        let o = n.step(&input(0.9, Pose2::IDENTITY, true));
        assert_eq!((o.u_mps, o.state), (0.0, NavState::Aborted));
    }

    /// A row one bed spacing to the side (the previous bed, seen from the empty headland) never starts
    /// following; the row under the robot does.
    #[test]
    fn only_a_row_under_the_robot_is_captured() {
        let mut n = Navigator::new(NavConfig::default());
        for i in 0..100 {
            let o = n.step(&NavInput {
                row: Some(Line2::new(0.0, 0.98, 0.0)),
                ..input(i as f64 * 0.1, Pose2::IDENTITY, true)
            });
            assert_eq!(
                o.state,
                NavState::Start,
                "captured a row 0.98 m to the side"
            );
        }
        let mut n = Navigator::new(NavConfig::default());
        let mut state = NavState::Start;
        for i in 0..10 {
            state = n
                .step(&NavInput {
                    row: Some(Line2::new(0.0, 0.05, 0.02)),
                    ..input(i as f64 * 0.1, Pose2::IDENTITY, true)
                })
                .state;
        }
        assert_eq!(state, NavState::FollowRow);
    }

    /// At a row's end the row to enter next is the row just followed — the line of the robot's path while it
    /// saw the row, or the filter's estimate after less than a metre of it — one turn shift over on the
    /// turn's side (undirected: a row stored with the opposite direction gives the same row); it is kept
    /// through the turn and the search and dropped once the new row is followed.
    #[test]
    fn the_next_row_is_one_turn_shift_over_until_it_is_followed() {
        for (row_yaw, seen) in [(0.02, 100), (0.02 + std::f64::consts::PI, 100), (0.02, 20)] {
            let config = NavConfig::default();
            let shift = config.track_m;
            let mut n = Navigator::new(config);
            let mut t = 0.0;
            let mut x = 0.0;
            let row = Line2::new(3.0, 0.01, row_yaw);
            let mut expected = None;
            // Follow along +x, then lose the row: end of row after d_r.
            for i in 0..400 {
                t += 0.1;
                x += 0.03;
                let o = n.step(&NavInput {
                    row: Some(row),
                    ..input(t, Pose2::new(x, 0.0, 0.0), i < seen)
                });
                if o.state == NavState::Turn {
                    expected = o.expected_row;
                    break;
                }
                assert_eq!(o.expected_row, None, "state {:?}", o.state);
            }
            let e = expected.expect("the row ended with a turn and an expected row");
            // First turn left: the next row is `shift` to the left of the followed row: the path (y = 0) after
            // 3 m with updates, the filter's row after 0.6 m.
            let followed = if seen == 100 {
                Line2::new(0.0, 0.0, 0.0)
            } else {
                row
            };
            let want = next_row(&followed, 0.0, TurnDirection::Left, shift);
            assert!(
                want.signed_distance(e.point).abs() < 1e-9,
                "{e:?} against {want:?}"
            );
            let d = followed.signed_distance(e.point) * followed.direction().x.signum();
            assert!((d - shift).abs() < 1e-9, "{d} against {shift}");
            let a = angle_diff(e.yaw, followed.yaw).abs();
            assert!(a < 1e-9 || (a - std::f64::consts::PI).abs() < 1e-9, "{a}");
            // Turned left by 180°: in state 4, then state 1 and following again: the expectation goes.
            let mut o = n.step(&input(t + 0.1, Pose2::new(x, 0.0, 0.0), false));
            let mut yaw = 0.0f64;
            let mut k = 0;
            while o.state == NavState::Turn {
                k += 1;
                assert!(k < 10_000, "turn never ended");
                t += 0.1;
                yaw += 0.05;
                o = n.step(&input(
                    t,
                    Pose2::new(x, 0.0, yaw.min(std::f64::consts::PI)),
                    false,
                ));
                assert_eq!(o.expected_row, Some(e));
            }
            assert_eq!(o.state, NavState::DetectNewRow);
            let mut states = vec![];
            for _ in 0..40 {
                t += 0.1;
                let o = n.step(&NavInput {
                    row: Some(e),
                    ..input(t, Pose2::new(x, shift, std::f64::consts::PI), true)
                });
                states.push(o.state);
                if o.state == NavState::FollowRow {
                    assert_eq!(o.expected_row, None);
                } else {
                    assert_eq!(o.expected_row, Some(e), "{:?}", o.state);
                }
            }
            assert_eq!(states.last(), Some(&NavState::FollowRow), "{states:?}");
        }
    }

    /// On a curved path the fitted row passes through the last pose (where the row was last seen), along the
    /// path's recent direction; on a straight one it is the path itself.
    #[test]
    fn the_path_line_ends_where_the_row_was_last_seen() {
        let mut p = PathLine::default();
        assert_eq!(p.line(), None);
        let r = 20.0;
        let mut last = Pose2::IDENTITY;
        for i in 1..=200 {
            let a = i as f64 * 0.05 / r;
            last = Pose2::new(r * a.sin(), r * (1.0 - a.cos()), a);
            p.add(last, 0.05, 6.0);
        }
        let l = p.line().unwrap();
        assert!((l.point.x - last.x).abs() < 1e-9 && (l.point.y - last.y).abs() < 1e-9);
        // The weights reach back about 6 m of the 10 m arc: the direction is the tangent a few metres back.
        let back = angle_diff(last.yaw, l.yaw).abs();
        assert!(back > 0.05 && back < 0.3, "{back}");
        let mut q = PathLine::default();
        for i in 0..100 {
            q.add(
                Pose2::new(i as f64 * 0.05, 0.3 + i as f64 * 0.005, 0.1),
                0.05,
                6.0,
            );
        }
        let l = q.line().unwrap();
        assert!((l.yaw - 0.1f64.atan()).abs() < 1e-9, "{}", l.yaw);
    }

    #[test]
    fn codes_match_the_wire_contract() {
        assert_eq!(NavState::DetectNewRow.code(), 4);
        assert_eq!(Reason::NewRowTimeout.code(), 10);
        assert!(NavConfig::default().validate().is_ok());
    }
}
