//! Lock-step execution for deterministic multi-process simulation.
//!
//! The simulator is the [`Leader`]. For each simulation step it publishes the sensor data stamped with the
//! simulation time, then ticks the pipeline stages in order (stage 0: vision, 1: row filter, 2: controller, ...)
//! and waits until every follower of a stage has answered [`StepDone`] before ticking the next stage. A stage
//! therefore always sees everything the earlier stages published for this step and nothing from the next, so the
//! run does not depend on process scheduling: the same seed gives the same outputs, whether the nodes run in one
//! process or in several.

use crate::{Bus, BusError, Publisher, Subscriber};
use iceoryx2::prelude::Service;
use rowpilot_core::Stamp;
use rowpilot_msgs::topics::{SIM_CLOCK, SIM_STEP_DONE};
use rowpilot_msgs::{ClockTick, StepDone};
use std::time::{Duration, Instant};

/// Drives lock-step followers.
pub struct Leader<S: Service> {
    ticks: Publisher<S, ClockTick>,
    done: Subscriber<S, StepDone>,
    followers_per_stage: Vec<u32>,
    step: u64,
    /// How long a stage may take before the leader gives up.
    pub timeout: Duration,
}

impl<S: Service> Leader<S> {
    /// A leader for stages with the given number of followers each.
    pub fn new(bus: &Bus<S>, followers_per_stage: &[u32]) -> Result<Self, BusError> {
        Ok(Leader {
            ticks: bus.publisher(&SIM_CLOCK)?,
            done: bus.subscriber(&SIM_STEP_DONE)?,
            followers_per_stage: followers_per_stage.to_vec(),
            step: 0,
            timeout: Duration::from_secs(5),
        })
    }

    /// Waits until every stage has at least its number of followers connected (their tick subscribers exist).
    pub fn wait_for_followers(&self, bus: &Bus<S>, timeout: Duration) -> Result<(), BusError> {
        let want: u32 = self.followers_per_stage.iter().sum();
        let start = Instant::now();
        // Each follower publishes StepDone, so the publisher count of the done topic counts followers.
        while (self.done.publisher_count() as u32) < want {
            if start.elapsed() > timeout {
                return Err(BusError::Lockstep(format!(
                    "only {} of {want} followers connected after {timeout:?}",
                    self.done.publisher_count()
                )));
            }
            if bus.shutdown_requested() {
                return Err(BusError::Lockstep("interrupted".into()));
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        Ok(())
    }

    /// Runs every stage for simulation time `stamp`, one stage after the other.
    pub fn step(&mut self, stamp: Stamp) -> Result<u64, BusError> {
        let step = self.step;
        for (stage, &n) in self.followers_per_stage.iter().enumerate() {
            let stage = stage as u32;
            self.ticks.send(&ClockTick {
                stamp_ns: stamp.as_ns(),
                step,
                stage,
                shutdown: 0,
            })?;
            let mut answered = 0;
            let start = Instant::now();
            while answered < n {
                let left = self.timeout.saturating_sub(start.elapsed());
                if left.is_zero() {
                    return Err(BusError::Lockstep(format!(
                        "stage {stage} answered {answered} of {n} for step {step} within {:?}",
                        self.timeout
                    )));
                }
                if let Some(d) = self.done.take_timeout(left)?
                    && d.step == step
                    && d.stage == stage
                {
                    answered += 1;
                }
            }
        }
        self.step += 1;
        Ok(step)
    }

    /// Tells every follower to exit.
    pub fn shutdown(&self, stamp: Stamp) -> Result<(), BusError> {
        for stage in 0..self.followers_per_stage.len() as u32 {
            self.ticks.send(&ClockTick {
                stamp_ns: stamp.as_ns(),
                step: self.step,
                stage,
                shutdown: 1,
            })?;
        }
        Ok(())
    }
}

/// One pipeline stage's side of the handshake.
pub struct Follower<S: Service> {
    ticks: Subscriber<S, ClockTick>,
    done: Publisher<S, StepDone>,
    stage: u32,
}

impl<S: Service> Follower<S> {
    /// A follower of `stage`.
    pub fn new(bus: &Bus<S>, stage: u32) -> Result<Self, BusError> {
        Ok(Follower {
            ticks: bus.subscriber(&SIM_CLOCK)?,
            done: bus.publisher(&SIM_STEP_DONE)?,
            stage,
        })
    }

    /// The tick subscriber (to put in a node loop).
    pub fn ticks(&self) -> &Subscriber<S, ClockTick> {
        &self.ticks
    }

    /// The next tick for this stage, waiting up to `timeout`. Ticks of other stages are skipped.
    pub fn next_tick(&self, timeout: Duration) -> Result<Option<ClockTick>, BusError> {
        let start = Instant::now();
        loop {
            let left = timeout.saturating_sub(start.elapsed());
            match self.ticks.take_timeout(left)? {
                Some(t) if t.stage == self.stage => return Ok(Some(t)),
                Some(_) => continue,
                None => return Ok(None),
            }
        }
    }

    /// Reports the tick as processed.
    pub fn done(&self, tick: &ClockTick) -> Result<(), BusError> {
        self.done.send(&StepDone {
            stamp_ns: tick.stamp_ns,
            step: tick.step,
            stage: self.stage,
            reserved: 0,
        })?;
        Ok(())
    }
}
