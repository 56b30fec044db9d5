//! Ground truth and automatic scoring (what the thesis judged by eye from plots).
//!
//! At every physics step the scorer knows the robot's true pose, the field's true row centre lines and where
//! the wheels and the caster touch the ground. From that it keeps:
//!
//! * the lateral and heading error to the nearest followed (middle) row while the robot says it is following
//!   and base_link is alongside the row (RMS, max): after the row's end the robot drives out blind on
//!   odometry for d_r (5.7) over bare headland, where there is no crop to be accurate about;
//! * **crop damage**: every crop plant whose stem lies under a wheel or caster footprint is counted once
//!   (Dogmatix's centred caster rides on the middle row, so it damages by design, and that is counted);
//! * rows completed: a followed row is complete when the robot has followed it from within 1 m of one end to
//!   within 1 m of the other;
//! * turn outcomes: for each entry into a new row, which row and the lateral/heading error at entry.

use crate::field::{Field, PlantKind};
use crate::physics::ContactPoint;
use rowpilot_core::{Pose2, angle::undirected_diff};

/// The truth at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Truth {
    /// Robot pose in the world (m, rad).
    pub pose: Pose2,
    /// Index (bed) of the nearest followed row.
    pub row: u32,
    /// Signed lateral offset of base_link from that row's centre line, positive to its left (m).
    pub lateral_m: f64,
    /// Heading relative to the row, undirected, in [−π/2, π/2) (rad).
    pub heading_rad: f64,
    /// The row's centre line at the robot: point (x, y) and direction (rad).
    pub row_line: [f64; 3],
    /// base_link is between the row's two ends (not out in the headland).
    pub alongside: bool,
}

/// One entry into a row.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct RowEntry {
    /// Bed index entered.
    pub row: u32,
    /// Lateral error when following started (m).
    pub lateral_m: f64,
    /// Heading error when following started (rad).
    pub heading_rad: f64,
}

/// The scores of a run.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct Summary {
    /// Samples while following.
    pub samples: u64,
    /// RMS lateral error while following (m).
    pub lateral_rms_m: f64,
    /// Largest |lateral error| while following (m).
    pub lateral_max_m: f64,
    /// Mean |lateral error| while following (m).
    pub lateral_mean_m: f64,
    /// RMS heading error while following (rad).
    pub heading_rms_rad: f64,
    /// Crop plants under a wheel or caster.
    pub crop_damage: u64,
    /// Of which under the caster.
    pub crop_damage_caster: u64,
    /// Crop plants in the field.
    pub crop_plants: u64,
    /// Followed rows in the field.
    pub rows_total: u32,
    /// Rows followed end to end.
    pub rows_completed: u32,
    /// Entries into rows.
    pub row_entries: Vec<RowEntry>,
}

/// The scorer.
#[derive(Clone, Debug)]
pub struct Scorer {
    cell: f64,
    origin: [f64; 2],
    nx: usize,
    ny: usize,
    grid: Vec<Vec<u32>>,
    damaged: Vec<bool>,
    sum_lat2: f64,
    sum_lat: f64,
    sum_head2: f64,
    max_lat: f64,
    samples: u64,
    crop_damage: u64,
    caster_damage: u64,
    coverage: Vec<(f64, f64)>,
    was_following: bool,
    entries: Vec<RowEntry>,
}

impl Scorer {
    /// A scorer for `field`.
    pub fn new(field: &Field) -> Self {
        let cell = 0.25;
        let [xmin, ymin, xmax, ymax] = field.bounds;
        let nx = ((xmax - xmin) / cell).ceil() as usize + 1;
        let ny = ((ymax - ymin) / cell).ceil() as usize + 1;
        let mut grid = vec![Vec::new(); nx * ny];
        for (i, p) in field.plants.iter().enumerate() {
            if p.kind != PlantKind::Crop {
                continue;
            }
            let cx = (((p.x - xmin) / cell).floor().max(0.0) as usize).min(nx - 1);
            let cy = (((p.y - ymin) / cell).floor().max(0.0) as usize).min(ny - 1);
            grid[cy * nx + cx].push(i as u32);
        }
        Scorer {
            cell,
            origin: [xmin, ymin],
            nx,
            ny,
            grid,
            damaged: vec![false; field.plants.len()],
            sum_lat2: 0.0,
            sum_lat: 0.0,
            sum_head2: 0.0,
            max_lat: 0.0,
            samples: 0,
            crop_damage: 0,
            caster_damage: 0,
            coverage: vec![(f64::INFINITY, f64::NEG_INFINITY); field.spec.beds as usize],
            was_following: false,
            entries: vec![],
        }
    }

    /// The truth for a robot at `pose` in `field`.
    pub fn truth(field: &Field, pose: &Pose2) -> Truth {
        let mut best: Option<(f64, &crate::field::Row)> = None;
        for r in field.followed_rows() {
            let x = pose.x.clamp(r.x0, r.x1);
            let d = (pose.y - r.y_at(x)).abs();
            if best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, r));
            }
        }
        let Some((_, r)) = best else {
            return Truth {
                pose: *pose,
                ..Default::default()
            };
        };
        let x = pose.x.clamp(r.x0, r.x1);
        let (y, a) = (r.y_at(x), r.heading_at(x));
        let line = rowpilot_core::Line2::new(x, y, a);
        Truth {
            pose: *pose,
            row: r.bed,
            lateral_m: line.signed_distance(nalgebra::Point2::new(pose.x, pose.y)),
            heading_rad: undirected_diff(pose.yaw, a),
            row_line: [x, y, a],
            alongside: (r.x0..=r.x1).contains(&pose.x),
        }
    }

    /// Fold in one instant: the robot at `pose` with its ground `contacts`, `following` a row or not.
    pub fn update(
        &mut self,
        field: &Field,
        pose: &Pose2,
        contacts: &[Option<ContactPoint>; 3],
        following: bool,
    ) -> Truth {
        let t = Self::truth(field, pose);
        if following && t.alongside {
            self.samples += 1;
            self.sum_lat2 += t.lateral_m * t.lateral_m;
            self.sum_lat += t.lateral_m.abs();
            self.sum_head2 += t.heading_rad * t.heading_rad;
            self.max_lat = self.max_lat.max(t.lateral_m.abs());
        }
        if following {
            if !self.was_following {
                self.entries.push(RowEntry {
                    row: t.row,
                    lateral_m: t.lateral_m,
                    heading_rad: t.heading_rad,
                });
            }
            if t.lateral_m.abs() < 0.3 {
                let c = &mut self.coverage[t.row as usize];
                c.0 = c.0.min(pose.x);
                c.1 = c.1.max(pose.x);
            }
        }
        self.was_following = following;
        for (k, c) in contacts.iter().enumerate() {
            let Some(c) = c else { continue };
            let r = c.half_width;
            let (x0, x1) = (
                ((c.x - r - self.origin[0]) / self.cell).floor(),
                ((c.x + r - self.origin[0]) / self.cell).floor(),
            );
            let (y0, y1) = (
                ((c.y - r - self.origin[1]) / self.cell).floor(),
                ((c.y + r - self.origin[1]) / self.cell).floor(),
            );
            if x1 < 0.0 || y1 < 0.0 {
                continue;
            }
            for cy in (y0.max(0.0) as usize)..=(y1 as usize).min(self.ny - 1) {
                for cx in (x0.max(0.0) as usize)..=(x1 as usize).min(self.nx - 1) {
                    for &pi in &self.grid[cy * self.nx + cx] {
                        let p = &field.plants[pi as usize];
                        // The stem (a third of the canopy) under the tyre.
                        if !self.damaged[pi as usize]
                            && (p.x - c.x).hypot(p.y - c.y) < r + p.radius / 3.0
                        {
                            self.damaged[pi as usize] = true;
                            self.crop_damage += 1;
                            if k == 2 {
                                self.caster_damage += 1;
                            }
                        }
                    }
                }
            }
        }
        t
    }

    /// Is crop plant `i` damaged?
    pub fn is_damaged(&self, i: usize) -> bool {
        self.damaged.get(i).copied().unwrap_or(false)
    }

    /// Crop plants damaged and rows completed so far (cheap, for per-step messages).
    pub fn counts(&self, field: &Field) -> (u64, u32) {
        let rows_completed = field
            .followed_rows()
            .filter(|r| {
                let c = self.coverage[r.bed as usize];
                c.0 <= r.x0 + 1.0 && c.1 >= r.x1 - 1.0
            })
            .count() as u32;
        (self.crop_damage, rows_completed)
    }

    /// The scores so far.
    pub fn summary(&self, field: &Field) -> Summary {
        let n = self.samples.max(1) as f64;
        let rows_completed = self.counts(field).1;
        Summary {
            samples: self.samples,
            lateral_rms_m: (self.sum_lat2 / n).sqrt(),
            lateral_max_m: self.max_lat,
            lateral_mean_m: self.sum_lat / n,
            heading_rms_rad: (self.sum_head2 / n).sqrt(),
            crop_damage: self.crop_damage,
            crop_damage_caster: self.caster_damage,
            crop_plants: field
                .plants
                .iter()
                .filter(|p| p.kind == PlantKind::Crop)
                .count() as u64,
            rows_total: field.spec.beds,
            rows_completed,
            row_entries: self.entries.clone(),
        }
    }
}
