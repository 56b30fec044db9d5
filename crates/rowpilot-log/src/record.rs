//! `rowpilot log record`: subscribe to every rowpilot topic of a namespace and write them to MCAP.
//!
//! The loop sleeps in the bus's WaitSet and wakes on data; on SIGINT/SIGTERM (or after the requested duration)
//! it finalises the file, so an interrupted recording is complete. Besides the JSON form of every message it
//! derives what Foxglove's 3-D panel needs: `/tf` (odom → base_link) from odometry and a `PoseInFrame` of the
//! detected row.

use crate::{LogError, Recorder};
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::{Service, SynchronousMultiplexing};
use rowpilot_bus::{
    Bus, BusError, Exit, Flow, HasPeers, ImageSubscriber, PeerTracker, Subscriber, Trigger, Wake,
};
use rowpilot_core::{Frame, Pose2};
use rowpilot_msgs::topics::{self, Topic};
use rowpilot_msgs::*;
use std::time::{Duration, Instant};

/// What a recording session did.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RecordStats {
    /// Messages written (including derived Foxglove messages).
    pub messages: u64,
    /// Why recording stopped.
    pub exit: Exit,
}

/// Failure of a recording session.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The bus failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// Writing failed.
    #[error(transparent)]
    Log(#[from] LogError),
}

trait Source<S: Service> {
    fn drain(&self, rec: &mut Recorder) -> Result<(), RecordError>;
    fn tracker(&self) -> &PeerTracker<S>;
}

struct Json<S: Service, T: WireType> {
    sub: Subscriber<S, T>,
    topic: String,
    derive: fn(&T, &mut Recorder) -> Result<(), LogError>,
}

impl<S: Service, T: WireType> Source<S> for Json<S, T> {
    fn drain(&self, rec: &mut Recorder) -> Result<(), RecordError> {
        while let Some(m) = self.sub.take()? {
            rec.write_json(&self.topic, &m)?;
            (self.derive)(&m, rec)?;
        }
        Ok(())
    }
    fn tracker(&self) -> &PeerTracker<S> {
        self.sub.peers()
    }
}

struct Images<S: Service> {
    sub: ImageSubscriber<S>,
    topic: String,
}

impl<S: Service> Source<S> for Images<S> {
    fn drain(&self, rec: &mut Recorder) -> Result<(), RecordError> {
        while let Some(img) = self.sub.take()? {
            rec.write_image(&self.topic, img.header(), img.pixels())?;
        }
        Ok(())
    }
    fn tracker(&self) -> &PeerTracker<S> {
        self.sub.peers()
    }
}

impl<S: Service> HasPeers<S> for Box<dyn Source<S>> {
    fn peers(&self) -> &PeerTracker<S> {
        self.tracker()
    }
}

fn nothing<T>(_: &T, _: &mut Recorder) -> Result<(), LogError> {
    Ok(())
}

fn odom_tf(m: &WheelOdometry, rec: &mut Recorder) -> Result<(), LogError> {
    let p = Pose2::new(m.x_m, m.y_m, m.yaw_rad).to_pose3();
    rec.write_transform(m.stamp_ns, Frame::Odom, Frame::BaseLink, &p)
}

fn row_pose_3d(m: &RowPose, rec: &mut Recorder) -> Result<(), LogError> {
    if m.valid == 0 {
        return Ok(());
    }
    let frame = Frame::from_code(m.frame).unwrap_or(Frame::BaseLink);
    let p = Pose2::new(m.x_m, m.y_m, m.yaw_rad).to_pose3();
    rec.write_pose("/row/pose/3d", m.stamp_ns, frame, &p)
}

fn row_estimate_3d(m: &RowEstimate, rec: &mut Recorder) -> Result<(), LogError> {
    if m.valid == 0 {
        return Ok(());
    }
    let frame = Frame::from_code(m.frame).unwrap_or(Frame::Odom);
    let p = Pose2::new(m.state[0], m.state[1], m.yaw_rad).to_pose3();
    rec.write_pose("/row/kalman/pose/3d", m.stamp_ns, frame, &p)
}

fn json<S: Service + 'static, T: WireType>(
    bus: &Bus<S>,
    t: &Topic,
    derive: fn(&T, &mut Recorder) -> Result<(), LogError>,
) -> Result<Box<dyn Source<S>>, BusError> {
    Ok(Box::new(Json {
        sub: bus.subscriber::<T>(t)?,
        topic: t.ros_name(),
        derive,
    }))
}

fn sources<S: Service + 'static>(bus: &Bus<S>) -> Result<Vec<Box<dyn Source<S>>>, BusError> {
    use topics::*;
    let mut v: Vec<Box<dyn Source<S>>> = vec![Box::new(Images {
        sub: bus.image_subscriber(&CAMERA_IMAGE)?,
        topic: CAMERA_IMAGE.ros_name(),
    })];
    v.push(json::<S, RowPose>(bus, &ROW_POSE, row_pose_3d)?);
    v.push(json::<S, RowEstimate>(bus, &ROW_ESTIMATE, row_estimate_3d)?);
    v.push(json::<S, VelocityCommand>(
        bus,
        &CONTROLLER_INPUTS,
        nothing,
    )?);
    v.push(json::<S, VelocityCommand>(bus, &TELEOP, nothing)?);
    v.push(json::<S, rowpilot_msgs::SafetyCommand>(
        bus, &SAFETY, nothing,
    )?);
    v.push(json::<S, WheelSpeeds>(bus, &WHEEL_COMMANDS, nothing)?);
    v.push(json::<S, WheelSpeeds>(bus, &WHEEL_SPEEDS, nothing)?);
    v.push(json::<S, WheelOdometry>(bus, &ODOMETRY, odom_tf)?);
    v.push(json::<S, Imu>(bus, &IMU, nothing)?);
    v.push(json::<S, NavState>(bus, &NAV_STATE, nothing)?);
    v.push(json::<S, MotorStatus>(bus, &MOTOR_STATUS, nothing)?);
    v.push(json::<S, GroundTruth>(bus, &GROUND_TRUTH, nothing)?);
    // Every recordable topic is covered (the lock-step handshake is not data).
    debug_assert_eq!(v.len(), topics::ALL.len() - 2);
    Ok(v)
}

/// Records every topic of `bus`'s namespace into `rec` until interrupted or `duration` has passed.
pub fn run<S: Service + 'static>(
    bus: &Bus<S>,
    mut rec: Recorder,
    duration: Option<Duration>,
) -> Result<RecordStats, RecordError>
where
    Listener<S>: SynchronousMultiplexing,
{
    let srcs = sources(bus)?;
    let mut triggers: Vec<Trigger<'_, S>> = srcs
        .iter()
        .map(|s| Trigger::Data(s as &dyn HasPeers<S>))
        .collect();
    triggers.push(Trigger::Interval(Duration::from_millis(100)));
    let start = Instant::now();
    let mut failure: Option<RecordError> = None;
    let exit = bus.run(&triggers, |w| match w {
        Wake::Data(i) => match srcs[i].drain(&mut rec) {
            Ok(()) => Flow::Continue,
            Err(e) => {
                failure = Some(e);
                Flow::Stop
            }
        },
        Wake::Tick(_) if duration.is_some_and(|d| start.elapsed() >= d) => Flow::Stop,
        _ => Flow::Continue,
    })?;
    if let Some(e) = failure {
        // The recorder is finished by Drop; report the first error.
        return Err(e);
    }
    // Whatever arrived before the stop is kept.
    for s in &srcs {
        s.drain(&mut rec)?;
    }
    let messages = rec.finish()?;
    Ok(RecordStats { messages, exit })
}
