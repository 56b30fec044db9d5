//! The robot in rapier: URDF links → rigid bodies, joints → impulse joints, the Roboteq-like wheel motors,
//! and the ground.
//!
//! * Every link reached through a continuous or revolute joint is a rigid body; links on fixed joints (the
//!   camera) are merged into their parent. Mass and inertia come from the URDF `<inertial>` (colliders have
//!   zero density); colliders from the URDF `<collision>` shapes.
//! * Joints are rapier revolute joints built from the URDF origin and axis. The drive joints carry velocity
//!   motors: like the Roboteq's closed loop (thesis 4.3) the set-point ramps at an acceleration limit and the
//!   motor servoes the wheel's speed to it with a torque limit, so the wheels slip when the ground cannot
//!   take the torque (tight turns, 8.2).
//! * The ground is a large fixed box with its top at z = 0; only wheels touch it (the chassis is in a
//!   collision group that only meets the ground, so a tipped robot still lands on it).
//!
//! glam types (rapier's math) stay in this module: the rest of the crate sees nalgebra `Isometry3<f64>`.

use crate::urdf::{JointKind, RobotModel, Shape};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;

/// Motor and contact parameters.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotorSpec {
    /// Wheel acceleration limit of the set-point ramp (rad/s²).
    pub max_accel_rad_s2: f64,
    /// Torque limit of each drive motor (N m).
    pub max_torque_nm: f64,
    /// Servo stiffness factor of the velocity motor.
    pub gain: f64,
    /// Tyre–ground friction coefficient.
    pub friction: f64,
    /// Physics rate (Hz).
    pub physics_hz: f64,
}

impl Default for MotorSpec {
    fn default() -> Self {
        MotorSpec {
            max_accel_rad_s2: 3.0,
            max_torque_nm: 120.0,
            gain: 1000.0,
            friction: 0.9,
            physics_hz: 200.0,
        }
    }
}

fn to_glam(p: &Isometry3<f64>) -> Pose {
    let t = p.translation.vector;
    let q = p.rotation.quaternion();
    Pose::from_parts(
        Vector::new(t.x as f32, t.y as f32, t.z as f32),
        Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32),
    )
}

fn from_glam(p: &Pose) -> Isometry3<f64> {
    let t = p.translation;
    let q = p.rotation;
    Isometry3::from_parts(
        Translation3::new(t.x as f64, t.y as f64, t.z as f64),
        UnitQuaternion::new_normalize(nalgebra::Quaternion::new(
            q.w as f64, q.x as f64, q.y as f64, q.z as f64,
        )),
    )
}

fn vec3(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x as f64, v.y as f64, v.z as f64)
}

/// A ground contact of the robot at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactPoint {
    /// Where the wheel touches the ground (world, m).
    pub x: f64,
    /// y (m).
    pub y: f64,
    /// Half-width of the footprint across the rolling direction (m).
    pub half_width: f64,
    /// Rolling direction (rad).
    pub heading: f64,
}

/// The simulated robot.
pub struct PhysicsRobot {
    world: PhysicsWorld,
    base: RigidBodyHandle,
    wheels: [(ImpulseJointHandle, RigidBodyHandle, Vector3<f64>); 2],
    caster_wheel: Option<RigidBodyHandle>,
    wheel_radius: [f64; 2],
    wheel_width: [f64; 2],
    caster_radius: f64,
    caster_width: f64,
    setpoint: [f64; 2],
    target: [f64; 2],
    spec: MotorSpec,
    angle: [f64; 2],
}

const GROUND: Group = Group::GROUP_1;
const CHASSIS: Group = Group::GROUP_2;
const WHEELS: Group = Group::GROUP_3;

impl PhysicsRobot {
    /// Build `model` standing on the ground at `start` (x, y, yaw).
    pub fn new(model: &RobotModel, start: rowpilot_core::Pose2, spec: MotorSpec) -> Self {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -9.81);
        world.integration_parameters.dt = (1.0 / spec.physics_hz) as f32;
        world.insert_collider(
            ColliderBuilder::cuboid(5000.0, 5000.0, 0.5)
                .translation(Vector::new(0.0, 0.0, -0.5))
                .friction(spec.friction as f32)
                .collision_groups(InteractionGroups::new(
                    GROUND,
                    CHASSIS | WHEELS,
                    InteractionTestMode::And,
                )),
            None,
        );
        let start3 = Isometry3::from_parts(
            Translation3::new(start.x, start.y, 0.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, start.yaw),
        );
        // Which body each link belongs to, and the link's pose in that body.
        let n = model.links.len();
        let mut body_of: Vec<Option<(usize, Isometry3<f64>)>> = vec![None; n];
        body_of[0] = Some((0, Isometry3::identity()));
        let mut order = vec![0usize];
        let mut k = 0;
        while k < order.len() {
            let parent = order[k];
            for j in model.joints.iter().filter(|j| j.parent == parent) {
                let (pb, ppose) = body_of[parent].expect("parent placed");
                body_of[j.child] = Some(if j.kind == JointKind::Fixed {
                    (pb, ppose * j.origin)
                } else {
                    (j.child, Isometry3::identity())
                });
                order.push(j.child);
            }
            k += 1;
        }
        let mut handles: Vec<Option<RigidBodyHandle>> = vec![None; n];
        for &li in &order {
            let (b, _) = body_of[li].expect("placed");
            if b != li {
                continue;
            }
            let pose = start3 * model.link_pose(&model.links[li].name).expect("tree");
            // Mass of this link and of every link merged into it.
            let mut mp = MassProperties::default();
            for (lj, bo) in body_of.iter().enumerate() {
                if let Some((bb, off)) = bo
                    && *bb == li
                    && model.links[lj].mass > 0.0
                {
                    let l = &model.links[lj];
                    let io = off * l.inertial_origin;
                    let m = MassProperties::with_principal_inertia_frame(
                        Vector::new(
                            io.translation.x as f32,
                            io.translation.y as f32,
                            io.translation.z as f32,
                        ),
                        l.mass as f32,
                        Vector::new(
                            l.inertia[0] as f32,
                            l.inertia[1] as f32,
                            l.inertia[2] as f32,
                        ),
                        to_glam(&io).rotation,
                    );
                    mp += m;
                }
            }
            let builder = RigidBodyBuilder::dynamic()
                .pose(to_glam(&pose))
                .can_sleep(false)
                .additional_mass_properties(mp);
            let h = world.bodies.insert(builder);
            handles[li] = Some(h);
        }
        // Colliders.
        for (li, bo) in body_of.iter().enumerate() {
            let Some((b, off)) = bo else { continue };
            let body = handles[*b].expect("body");
            let is_chassis = *b == 0;
            for (pose, shape) in &model.links[li].collisions {
                let p = off * pose;
                let (builder, p) = match shape {
                    Shape::Box(h) => (
                        ColliderBuilder::cuboid(h[0] as f32, h[1] as f32, h[2] as f32),
                        p,
                    ),
                    Shape::Sphere { radius } => (ColliderBuilder::ball(*radius as f32), p),
                    // rapier's cylinders run along y, URDF's along z.
                    Shape::Cylinder { radius, length } => (
                        ColliderBuilder::cylinder((*length / 2.0) as f32, *radius as f32),
                        p * UnitQuaternion::from_euler_angles(
                            std::f64::consts::FRAC_PI_2,
                            0.0,
                            0.0,
                        ),
                    ),
                };
                let groups = if is_chassis { CHASSIS } else { WHEELS };
                let c = builder
                    .position(to_glam(&p))
                    .density(0.0)
                    .friction(if is_chassis {
                        0.5
                    } else {
                        spec.friction as f32
                    })
                    .collision_groups(InteractionGroups::new(
                        groups,
                        GROUND,
                        InteractionTestMode::And,
                    ));
                world
                    .colliders
                    .insert_with_parent(c, body, &mut world.bodies);
            }
        }
        // Joints.
        let mut joint_handles = std::collections::HashMap::new();
        for j in model.joints.iter().filter(|j| j.kind != JointKind::Fixed) {
            let (pb, ppose) = body_of[j.parent].expect("placed");
            let frame = ppose * j.origin;
            // Joint frames with x along the axis.
            let align =
                UnitQuaternion::rotation_between(&Vector3::x(), &j.axis).unwrap_or_else(|| {
                    UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::PI)
                });
            let f1 = frame * Isometry3::from_parts(Translation3::identity(), align);
            let f2 = Isometry3::from_parts(Translation3::identity(), align);
            let mut b = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
                .local_frame1(to_glam(&f1))
                .local_frame2(to_glam(&f2));
            if j.name == "left_wheel_joint" || j.name == "right_wheel_joint" {
                b = b
                    .motor_velocity(JointAxis::AngX, 0.0, spec.gain as f32)
                    .motor_max_force(JointAxis::AngX, spec.max_torque_nm as f32);
            }
            let h = world.impulse_joints.insert(
                handles[pb].expect("body"),
                handles[j.child].expect("body"),
                b.build(),
                true,
            );
            joint_handles.insert(j.name.clone(), h);
        }
        let wheel = |name: &str| {
            let j = model.joint(name).expect("checked by the loader");
            let (pb, ppose) = body_of[j.parent].expect("placed");
            let axis_in_base = if pb == 0 {
                (ppose * j.origin).rotation * j.axis
            } else {
                j.axis
            };
            (
                joint_handles[name],
                handles[j.child].expect("body"),
                axis_in_base,
            )
        };
        let caster_wheel = model
            .joint("caster_wheel_joint")
            .and_then(|j| handles[j.child]);
        let caster_radius = model
            .joint("caster_wheel_joint")
            .and_then(|_| model.wheel_radius("caster_wheel_joint"))
            .unwrap_or(0.0);
        PhysicsRobot {
            wheels: [wheel("left_wheel_joint"), wheel("right_wheel_joint")],
            base: handles[0].expect("base"),
            caster_wheel,
            wheel_radius: [
                model.wheel_radius("left_wheel_joint").unwrap_or(0.1),
                model.wheel_radius("right_wheel_joint").unwrap_or(0.1),
            ],
            wheel_width: [
                model.wheel_width("left_wheel_joint").unwrap_or(0.1),
                model.wheel_width("right_wheel_joint").unwrap_or(0.1),
            ],
            caster_radius,
            caster_width: model.wheel_width("caster_wheel_joint").unwrap_or(0.05),
            world,
            setpoint: [0.0; 2],
            target: [0.0; 2],
            spec,
            angle: [0.0; 2],
        }
    }

    /// Physics step length (s).
    pub fn dt(&self) -> f64 {
        self.world.integration_parameters.dt as f64
    }

    /// Ask for wheel speeds (rad/s, positive forward); non-finite requests are a stop.
    pub fn command(&mut self, left_rad_s: f64, right_rad_s: f64) {
        self.target = [left_rad_s, right_rad_s].map(|v| if v.is_finite() { v } else { 0.0 });
    }

    /// Advance by one physics step.
    pub fn step(&mut self) {
        let dt = self.dt();
        let a = self.spec.max_accel_rad_s2 * dt;
        for i in 0..2 {
            let d = (self.target[i] - self.setpoint[i]).clamp(-a, a);
            self.setpoint[i] += d;
            let (jh, _, _) = self.wheels[i];
            if let Some(j) = self.world.impulse_joints.get_mut(jh, false) {
                j.data.set_motor_velocity(
                    JointAxis::AngX,
                    self.setpoint[i] as f32,
                    self.spec.gain as f32,
                );
            }
        }
        self.world.step();
        let speeds = self.wheel_speeds();
        for (a, s) in self.angle.iter_mut().zip(speeds) {
            *a += s * dt;
        }
    }

    /// Wheel angular speeds relative to the chassis about their axles (rad/s): what the encoders see.
    pub fn wheel_speeds(&self) -> [f64; 2] {
        let base = &self.world.bodies[self.base];
        let rot = from_glam(base.position()).rotation;
        let wb = vec3(base.angvel());
        self.wheels.map(|(_, wh, axis)| {
            let w = vec3(self.world.bodies[wh].angvel());
            (w - wb).dot(&(rot * axis))
        })
    }

    /// Wheel angles integrated since the start (rad).
    pub fn wheel_angles(&self) -> [f64; 2] {
        self.angle
    }

    /// The motors' current set-points after the ramp (rad/s).
    pub fn setpoints(&self) -> [f64; 2] {
        self.setpoint
    }

    /// base_link in the world.
    pub fn base_pose(&self) -> Isometry3<f64> {
        from_glam(self.world.bodies[self.base].position())
    }

    /// Linear (world) and angular (world) velocity of base_link.
    pub fn base_velocity(&self) -> (Vector3<f64>, Vector3<f64>) {
        let b = &self.world.bodies[self.base];
        (vec3(b.linvel()), vec3(b.angvel()))
    }

    /// The ground contacts: left wheel, right wheel, caster wheel (if any).
    pub fn contacts(&self) -> [Option<ContactPoint>; 3] {
        let base = self.base_pose();
        let yaw = base.rotation.euler_angles().2;
        let c = |h: RigidBodyHandle, r: f64, w: f64| {
            let p = self.world.bodies[h].translation();
            let vel = self.world.bodies[h].linvel();
            let heading = if vel.x.hypot(vel.y) > 1e-3 {
                (vel.y as f64).atan2(vel.x as f64)
            } else {
                yaw
            };
            let _ = r;
            ContactPoint {
                x: p.x as f64,
                y: p.y as f64,
                half_width: w / 2.0,
                heading,
            }
        };
        [
            Some(c(
                self.wheels[0].1,
                self.wheel_radius[0],
                self.wheel_width[0],
            )),
            Some(c(
                self.wheels[1].1,
                self.wheel_radius[1],
                self.wheel_width[1],
            )),
            self.caster_wheel
                .map(|h| c(h, self.caster_radius, self.caster_width)),
        ]
    }

    /// Wheel radii (left, right) from the URDF (m).
    pub fn wheel_radii(&self) -> [f64; 2] {
        self.wheel_radius
    }
}
