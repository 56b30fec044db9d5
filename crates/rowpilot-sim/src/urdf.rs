//! URDF robots (thesis 5.1.1: the robot is described in URDF) read with `urdf-rs` into a small model of our own.
//!
//! Only what the simulator uses is kept: links with mass, inertia and collision shapes (box, cylinder,
//! sphere), joints (continuous, revolute, fixed) with origin and axis. A rowpilot robot must have a root link
//! `base_link` (the centre of the drive axle on the ground, REP-105), the joints `left_wheel_joint` and
//! `right_wheel_joint`, optionally `caster_swivel_joint`/`caster_wheel_joint`, and a `camera_link`. Every error
//! names the file and the element.
//!
//! Inertia tensors are used by their diagonal (principal axes along the link's inertial frame); the shipped
//! robots have diagonal tensors.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::path::{Path, PathBuf};

/// A collision shape in its link's frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// A box with half extents (m).
    Box([f64; 3]),
    /// A cylinder along the local z axis (URDF convention): radius and length (m).
    Cylinder { radius: f64, length: f64 },
    /// A sphere (m).
    Sphere { radius: f64 },
}

/// A link.
#[derive(Clone, Debug, PartialEq)]
pub struct Link {
    /// Name.
    pub name: String,
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the link frame (m) and the inertial frame's rotation.
    pub inertial_origin: Isometry3<f64>,
    /// Principal moments of inertia (kg m²).
    pub inertia: [f64; 3],
    /// Collision shapes with their poses in the link frame.
    pub collisions: Vec<(Isometry3<f64>, Shape)>,
    /// Visual shapes with their poses in the link frame.
    pub visuals: Vec<(Isometry3<f64>, Shape)>,
}

/// Joint kinds the simulator supports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Unlimited rotation about the axis.
    Continuous,
    /// Rotation about the axis within limits.
    Revolute,
    /// Rigid.
    Fixed,
}

/// A joint.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// Name.
    pub name: String,
    /// Kind.
    pub kind: JointKind,
    /// Index of the parent link.
    pub parent: usize,
    /// Index of the child link.
    pub child: usize,
    /// Pose of the child frame in the parent frame at zero angle.
    pub origin: Isometry3<f64>,
    /// Unit axis in the child (joint) frame.
    pub axis: Vector3<f64>,
}

/// A robot read from URDF.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotModel {
    /// The file it came from (for messages).
    pub source: PathBuf,
    /// Robot name.
    pub name: String,
    /// Links; index 0 is `base_link`.
    pub links: Vec<Link>,
    /// Joints.
    pub joints: Vec<Joint>,
}

/// A URDF problem, naming the file and the element.
#[derive(Debug, thiserror::Error)]
#[error("{file}: {element}: {message}")]
pub struct UrdfError {
    /// The file.
    pub file: String,
    /// The element, e.g. ``link `left_wheel` `` or `robot`.
    pub element: String,
    /// What is wrong.
    pub message: String,
}

fn iso(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = p.xyz.0;
    let [r, pi, ya] = p.rpy.0;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, pi, ya),
    )
}

fn shape(g: &urdf_rs::Geometry) -> Result<Shape, String> {
    let ok = |v: f64| v.is_finite() && v > 0.0;
    match g {
        urdf_rs::Geometry::Box { size } => {
            let [a, b, c] = size.0;
            if !(ok(a) && ok(b) && ok(c)) {
                return Err("box size must be three positive numbers".into());
            }
            Ok(Shape::Box([a / 2.0, b / 2.0, c / 2.0]))
        }
        urdf_rs::Geometry::Cylinder { radius, length } => {
            if !(ok(*radius) && ok(*length)) {
                return Err("cylinder radius and length must be positive".into());
            }
            Ok(Shape::Cylinder {
                radius: *radius,
                length: *length,
            })
        }
        urdf_rs::Geometry::Sphere { radius } => {
            if !ok(*radius) {
                return Err("sphere radius must be positive".into());
            }
            Ok(Shape::Sphere { radius: *radius })
        }
        urdf_rs::Geometry::Capsule { .. } => {
            Err("capsule geometry is not supported (use box, cylinder or sphere)".into())
        }
        urdf_rs::Geometry::Mesh { filename, .. } => Err(format!(
            "mesh geometry ({filename}) is not supported (use box, cylinder or sphere)"
        )),
    }
}

impl RobotModel {
    /// Read and check a URDF file.
    pub fn load(path: &Path) -> Result<Self, UrdfError> {
        let text = std::fs::read_to_string(path).map_err(|e| UrdfError {
            file: path.display().to_string(),
            element: "file".into(),
            message: e.to_string(),
        })?;
        Self::from_str(&text, path)
    }

    /// Parse and check URDF text; `source` names it in messages.
    pub fn from_str(text: &str, source: &Path) -> Result<Self, UrdfError> {
        let file = source.display().to_string();
        let err = |element: String, message: String| UrdfError {
            file: file.clone(),
            element,
            message,
        };
        let robot = urdf_rs::read_from_string(text)
            .map_err(|e| err("robot".into(), format!("not valid URDF: {e}")))?;
        // Links, base_link first.
        let mut names: Vec<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
        let Some(bi) = names.iter().position(|n| *n == "base_link") else {
            return Err(err(
                "robot".into(),
                "no link named `base_link` (the root, REP-105)".into(),
            ));
        };
        names.swap(0, bi);
        let mut links = Vec::with_capacity(robot.links.len());
        for name in &names {
            let l = robot
                .links
                .iter()
                .find(|l| l.name == *name)
                .expect("name from the list");
            let el = format!("link `{}`", l.name);
            let mass = l.inertial.mass.value;
            if !(mass.is_finite() && mass >= 0.0) {
                return Err(err(el, "inertial mass must be a number >= 0".into()));
            }
            let i = &l.inertial.inertia;
            let inertia = [i.ixx, i.iyy, i.izz];
            if inertia.iter().any(|v| !v.is_finite() || *v < 0.0) {
                return Err(err(el, "inertia ixx, iyy, izz must be numbers >= 0".into()));
            }
            let mut collisions = vec![];
            for (k, c) in l.collision.iter().enumerate() {
                collisions.push((
                    iso(&c.origin),
                    shape(&c.geometry).map_err(|m| err(format!("{el} collision {k}"), m))?,
                ));
            }
            let mut visuals = vec![];
            for v in &l.visual {
                if let Ok(s) = shape(&v.geometry) {
                    visuals.push((iso(&v.origin), s));
                }
            }
            links.push(Link {
                name: l.name.clone(),
                mass,
                inertial_origin: iso(&l.inertial.origin),
                inertia,
                collisions,
                visuals,
            });
        }
        let index = |n: &str| links.iter().position(|l| l.name == n);
        let mut joints = vec![];
        let mut has_parent = vec![false; links.len()];
        for j in &robot.joints {
            let el = format!("joint `{}`", j.name);
            let kind = match j.joint_type {
                urdf_rs::JointType::Continuous => JointKind::Continuous,
                urdf_rs::JointType::Revolute => JointKind::Revolute,
                urdf_rs::JointType::Fixed => JointKind::Fixed,
                ref other => {
                    return Err(err(
                        el,
                        format!(
                            "joint type {other:?} is not supported (continuous, revolute, fixed)"
                        ),
                    ));
                }
            };
            let parent = index(&j.parent.link).ok_or_else(|| {
                err(
                    el.clone(),
                    format!("parent link `{}` does not exist", j.parent.link),
                )
            })?;
            let child = index(&j.child.link).ok_or_else(|| {
                err(
                    el.clone(),
                    format!("child link `{}` does not exist", j.child.link),
                )
            })?;
            if child == 0 {
                return Err(err(el, "`base_link` must be the root, not a child".into()));
            }
            if std::mem::replace(&mut has_parent[child], true) {
                return Err(err(el, format!("link `{}` has two parents", j.child.link)));
            }
            let a = Vector3::from(j.axis.xyz.0);
            if kind != JointKind::Fixed && !(a.norm() > 1e-9 && a.iter().all(|v| v.is_finite())) {
                return Err(err(el, "axis must be a non-zero vector".into()));
            }
            joints.push(Joint {
                name: j.name.clone(),
                kind,
                parent,
                child,
                origin: iso(&j.origin),
                axis: if kind == JointKind::Fixed {
                    Vector3::x()
                } else {
                    a.normalize()
                },
            });
        }
        for (i, l) in links.iter().enumerate().skip(1) {
            if !has_parent[i] {
                return Err(err(
                    format!("link `{}`", l.name),
                    "not connected to base_link by any joint".into(),
                ));
            }
        }
        let model = RobotModel {
            source: source.to_path_buf(),
            name: robot.name.clone(),
            links,
            joints,
        };
        for required in ["left_wheel_joint", "right_wheel_joint"] {
            let j = model.joint(required).ok_or_else(|| {
                err(
                    format!("joint `{required}`"),
                    "missing (a rowpilot robot drives two wheels)".into(),
                )
            })?;
            if j.kind == JointKind::Fixed {
                return Err(err(
                    format!("joint `{required}`"),
                    "must be continuous or revolute".into(),
                ));
            }
            if model.wheel_radius(required).is_none() {
                return Err(err(
                    format!("link `{}`", model.links[j.child].name),
                    "a wheel needs a sphere or cylinder collision shape".into(),
                ));
            }
        }
        if model.link_pose("camera_link").is_none() {
            return Err(err(
                "link `camera_link`".into(),
                "missing (the camera's mount)".into(),
            ));
        }
        Ok(model)
    }

    /// A joint by name.
    pub fn joint(&self, name: &str) -> Option<&Joint> {
        self.joints.iter().find(|j| j.name == name)
    }

    /// The pose of link `name` in base_link with every joint at zero.
    pub fn link_pose(&self, name: &str) -> Option<Isometry3<f64>> {
        let mut i = self.links.iter().position(|l| l.name == name)?;
        let mut pose = Isometry3::identity();
        let mut guard = 0;
        while i != 0 {
            let j = self.joints.iter().find(|j| j.child == i)?;
            pose = j.origin * pose;
            i = j.parent;
            guard += 1;
            if guard > self.links.len() {
                return None;
            }
        }
        Some(pose)
    }

    /// Radius of the wheel driven by joint `joint` (from its child's collision sphere or cylinder).
    pub fn wheel_radius(&self, joint: &str) -> Option<f64> {
        let j = self.joint(joint)?;
        self.links[j.child]
            .collisions
            .iter()
            .find_map(|(_, s)| match s {
                Shape::Sphere { radius } | Shape::Cylinder { radius, .. } => Some(*radius),
                Shape::Box(_) => None,
            })
    }

    /// Tyre width of the wheel driven by `joint` (its visual cylinder's length), if given.
    pub fn wheel_width(&self, joint: &str) -> Option<f64> {
        let j = self.joint(joint)?;
        self.links[j.child]
            .visuals
            .iter()
            .find_map(|(_, s)| match s {
                Shape::Cylinder { length, .. } => Some(*length),
                _ => None,
            })
    }

    /// Distance between the wheel centres (m).
    pub fn track(&self) -> f64 {
        let l = self.link_pose(
            &self.links[self.joint("left_wheel_joint").map(|j| j.child).unwrap_or(0)].name,
        );
        let r = self.link_pose(
            &self.links[self
                .joint("right_wheel_joint")
                .map(|j| j.child)
                .unwrap_or(0)]
            .name,
        );
        match (l, r) {
            (Some(l), Some(r)) => (l.translation.vector - r.translation.vector).norm(),
            _ => 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ASSETS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../sim-assets/robots");

    #[test]
    fn shipped_robots_load_with_the_thesis_geometry() {
        let d = RobotModel::load(&Path::new(ASSETS).join("dogmatix.urdf")).unwrap();
        assert!((d.wheel_radius("left_wheel_joint").unwrap() - 0.2698).abs() < 1e-12);
        assert!((d.track() - 0.985).abs() < 1e-9);
        let cam = d.link_pose("camera_link").unwrap();
        assert!((cam.translation.z - 1.1).abs() < 1e-9);
        let a = RobotModel::load(&Path::new(ASSETS).join("asterix.urdf")).unwrap();
        assert!((a.track() - 1.5).abs() < 1e-9);
        let caster = a.link_pose("caster_wheel").unwrap();
        assert!(
            (caster.translation.y - 0.75).abs() < 1e-9,
            "Asterix's caster runs in the left wheel track"
        );
    }

    #[test]
    fn malformed_files_name_the_file_and_the_element() {
        let p = Path::new("bad.urdf");
        let e =
            RobotModel::from_str("<robot name=\"x\"><link name=\"a\"/></robot>", p).unwrap_err();
        assert_eq!(
            e.to_string(),
            "bad.urdf: robot: no link named `base_link` (the root, REP-105)"
        );
        let e = RobotModel::from_str("not xml at all <", p).unwrap_err();
        assert!(
            e.to_string().starts_with("bad.urdf: robot: not valid URDF"),
            "{e}"
        );
        let text = std::fs::read_to_string(Path::new(ASSETS).join("dogmatix.urdf")).unwrap();
        let broken = text.replacen(
            "<sphere radius=\"0.2698\"/>",
            "<mesh filename=\"wheel.stl\"/>",
            1,
        );
        let e = RobotModel::from_str(&broken, p).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("bad.urdf: link `left_wheel` collision 0: mesh geometry"),
            "{e}"
        );
        let broken = text.replace(
            "<parent link=\"caster_swivel\"/>",
            "<parent link=\"nowhere\"/>",
        );
        let e = RobotModel::from_str(&broken, p).unwrap_err();
        assert_eq!(
            e.to_string(),
            "bad.urdf: joint `caster_wheel_joint`: parent link `nowhere` does not exist"
        );
        let broken = text.replace("name=\"left_wheel_joint\"", "name=\"lw\"");
        let e = RobotModel::from_str(&broken, p).unwrap_err();
        assert!(
            e.to_string().contains("joint `left_wheel_joint`: missing"),
            "{e}"
        );
        let e = RobotModel::load(Path::new("/nonexistent/robot.urdf")).unwrap_err();
        assert!(
            e.to_string().starts_with("/nonexistent/robot.urdf: file:"),
            "{e}"
        );
    }
}
