//! # rowpilot-bus: typed, zero-copy topics on iceoryx2
//!
//! * [`Bus`] is one iceoryx2 node. It is generic over the service type: production uses shared memory between
//!   processes ([`Ipc`]), unit tests an in-process transport ([`Local`]); the code is the same.
//! * Every topic is a publish–subscribe service plus a same-named event service. Publishing notifies the event
//!   service, so a subscriber sleeps in a [`iceoryx2::prelude::WaitSet`] instead of polling. The event
//!   service also reports peers: a publisher that appears, leaves cleanly, or dies (detected when the node loop
//!   cleans up dead nodes after a missed deadline).
//! * Images travel as `[u8]` slices with an [`ImageHeader`] user header. [`ImagePublisher::publish_with`] lends the
//!   producer the shared-memory slice itself, so the renderer or camera driver writes pixels in place: no copy of
//!   pixel data on the send path. [`ImageSubscriber`] hands out the received slice in place.
//! * [`Bus::run`] is the node loop: notifications, deadlines and intervals on one WaitSet; it returns cleanly on
//!   SIGINT/SIGTERM.
//! * [`lockstep`]: a leader (the simulator) ticks pipeline stages one after another and waits for each to finish,
//!   so a multi-process simulation is deterministic.
//!
//! Service names are `rowpilot/<namespace>/<topic>`; the namespace comes from [`BusConfig`], so tests and
//! several systems can share one machine.

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use rowpilot_msgs::ImageHeader;
use rowpilot_msgs::WireType;
use rowpilot_msgs::topics::Topic;
use std::cell::Cell;
use std::fmt::Debug;
use std::time::Duration;

pub mod lockstep;

type PubSubFactory<S, T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, T, ()>;
type ImageServiceFactory<S> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, [u8], ImageHeader>;

/// Shared-memory transport between processes.
pub type Ipc = ipc::Service;
/// In-process transport (unit tests).
pub type Local = local::Service;

/// Event id of "new data".
pub const EVENT_DATA: usize = 0;
/// Event id of "a publisher appeared".
pub const EVENT_PEER_JOINED: usize = 1;
/// Event id of "a publisher left cleanly".
pub const EVENT_PEER_LEFT: usize = 2;
/// Event id of "a publisher's process died".
pub const EVENT_PEER_DIED: usize = 3;

/// Everything that can go wrong on the bus, with the topic it concerns.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// A name is not acceptable to iceoryx2.
    #[error("invalid name `{name}`: {reason}")]
    Name {
        /// The name.
        name: String,
        /// Why.
        reason: String,
    },
    /// The node could not be created.
    #[error("cannot create node `{node}`: {reason}")]
    Node {
        /// Node name.
        node: String,
        /// Why.
        reason: String,
    },
    /// A service or port could not be opened or created (e.g. a type mismatch with a peer).
    #[error("topic `{topic}`: {what}: {reason}")]
    Port {
        /// The service name.
        topic: String,
        /// What was attempted.
        what: &'static str,
        /// Why.
        reason: String,
    },
    /// Sending, loaning or receiving failed.
    #[error("topic `{topic}`: {what}: {reason}")]
    Io {
        /// The service name.
        topic: String,
        /// What was attempted.
        what: &'static str,
        /// Why.
        reason: String,
    },
    /// An image header that does not describe its payload.
    #[error("topic `{topic}`: bad image: {reason}")]
    BadImage {
        /// The service name.
        topic: String,
        /// Why.
        reason: String,
    },
    /// The WaitSet failed.
    #[error("node loop: {0}")]
    Loop(String),
    /// A lock-step peer did not answer in time.
    #[error("lock-step: {0}")]
    Lockstep(String),
}

fn port_err(topic: &str, what: &'static str, e: impl Debug) -> BusError {
    BusError::Port {
        topic: topic.to_string(),
        what,
        reason: format!("{e:?}"),
    }
}

fn io_err(topic: &str, what: &'static str, e: impl Debug) -> BusError {
    BusError::Io {
        topic: topic.to_string(),
        what,
        reason: format!("{e:?}"),
    }
}

/// How a [`Bus`] is set up.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BusConfig {
    /// Node name (shown by `iox2 node list`).
    pub node_name: String,
    /// Namespace inserted into every service name.
    pub namespace: String,
}

impl BusConfig {
    /// A node in the namespace given by `ROWPILOT_NS`, or `default` when it is unset.
    pub fn from_env(node_name: &str) -> Self {
        BusConfig {
            node_name: node_name.to_string(),
            namespace: std::env::var("ROWPILOT_NS").unwrap_or_else(|_| "default".into()),
        }
    }
}

/// One iceoryx2 node with rowpilot's naming and QoS conventions.
pub struct Bus<S: Service> {
    node: Node<S>,
    namespace: String,
}

impl<S: Service> Bus<S> {
    /// Creates the node. SIGINT and SIGTERM are turned into a clean exit of [`Bus::run`].
    pub fn new(config: &BusConfig) -> Result<Self, BusError> {
        let name = NodeName::new(&config.node_name).map_err(|e| BusError::Name {
            name: config.node_name.clone(),
            reason: format!("{e:?}"),
        })?;
        let node = NodeBuilder::new()
            .name(&name)
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<S>()
            .map_err(|e| BusError::Node {
                node: config.node_name.clone(),
                reason: format!("{e:?}"),
            })?;
        if config.namespace.is_empty() || config.namespace.contains(char::is_whitespace) {
            return Err(BusError::Name {
                name: config.namespace.clone(),
                reason: "namespace must be non-empty and without spaces".into(),
            });
        }
        Ok(Bus {
            node,
            namespace: config.namespace.clone(),
        })
    }

    /// The underlying iceoryx2 node.
    pub fn node(&self) -> &Node<S> {
        &self.node
    }

    /// The namespace.
    pub fn namespace(&self) -> &str {
        &self.namespace
    }

    /// The full iceoryx2 service name of a topic.
    pub fn service_name(&self, topic: &Topic) -> String {
        format!("rowpilot/{}/{}", self.namespace, topic.name)
    }

    fn name(&self, topic: &Topic) -> Result<(String, ServiceName), BusError> {
        let s = self.service_name(topic);
        let n = ServiceName::new(&s).map_err(|e| BusError::Name {
            name: s.clone(),
            reason: format!("{e:?}"),
        })?;
        Ok((s, n))
    }

    fn event_service(
        &self,
        topic: &Topic,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<S>, BusError> {
        let (s, n) = self.name(topic)?;
        self.node
            .service_builder(&n)
            .event()
            .max_notifiers(topic.qos.max_publishers + 1)
            .max_listeners(topic.qos.max_subscribers + 1)
            .event_id_max_value(8)
            .notifier_created_event(EventId::new(EVENT_PEER_JOINED))
            .notifier_dropped_event(EventId::new(EVENT_PEER_LEFT))
            .notifier_dead_event(EventId::new(EVENT_PEER_DIED))
            .open_or_create()
            .map_err(|e| port_err(&s, "open event service", e))
    }

    /// The notifier a publisher wakes its subscribers with.
    fn data_notifier(&self, topic: &Topic) -> Result<Notifier<S>, BusError> {
        self.event_service(topic)?
            .notifier_builder()
            .default_event_id(EventId::new(EVENT_DATA))
            .create()
            .map_err(|e| port_err(&self.service_name(topic), "create notifier", e))
    }

    /// The listener a subscriber sleeps on.
    fn listener(&self, topic: &Topic) -> Result<Listener<S>, BusError> {
        self.event_service(topic)?
            .listener_builder()
            .create()
            .map_err(|e| port_err(&self.service_name(topic), "create listener", e))
    }

    fn pubsub_service<T: WireType>(
        &self,
        topic: &Topic,
    ) -> Result<(String, PubSubFactory<S, T>), BusError> {
        check_type::<T>(topic)?;
        let (s, n) = self.name(topic)?;
        let service = self
            .node
            .service_builder(&n)
            .publish_subscribe::<T>()
            .history_size(topic.qos.history)
            .subscriber_max_buffer_size(topic.qos.buffer)
            .max_publishers(topic.qos.max_publishers)
            .max_subscribers(topic.qos.max_subscribers)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| port_err(&s, "open publish-subscribe service", e))?;
        Ok((s, service))
    }

    /// A publisher of a fixed-size message.
    pub fn publisher<T: WireType>(&self, topic: &Topic) -> Result<Publisher<S, T>, BusError> {
        let (s, service) = self.pubsub_service::<T>(topic)?;
        let publisher = service
            .publisher_builder()
            .create()
            .map_err(|e| port_err(&s, "create publisher", e))?;
        let notifier = self.data_notifier(topic)?;
        Ok(Publisher {
            publisher,
            notifier,
            name: s,
            service,
        })
    }

    /// A subscriber of a fixed-size message.
    pub fn subscriber<T: WireType>(&self, topic: &Topic) -> Result<Subscriber<S, T>, BusError> {
        let (s, service) = self.pubsub_service::<T>(topic)?;
        let subscriber = service
            .subscriber_builder()
            .buffer_size(topic.qos.buffer)
            .create()
            .map_err(|e| port_err(&s, "create subscriber", e))?;
        let listener = self.listener(topic)?;
        Ok(Subscriber {
            subscriber,
            peers: PeerTracker::new(listener, s),
            service,
        })
    }

    fn image_service(&self, topic: &Topic) -> Result<(String, ImageServiceFactory<S>), BusError> {
        if topic.type_name != ImageHeader::TYPE_NAME {
            return Err(BusError::Port {
                topic: topic.name.into(),
                what: "open image service",
                reason: format!("topic carries {}, not images", topic.type_name),
            });
        }
        let (s, n) = self.name(topic)?;
        let service = self
            .node
            .service_builder(&n)
            .publish_subscribe::<[u8]>()
            .user_header::<ImageHeader>()
            .history_size(topic.qos.history)
            .subscriber_max_buffer_size(topic.qos.buffer)
            .max_publishers(topic.qos.max_publishers)
            .max_subscribers(topic.qos.max_subscribers)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| port_err(&s, "open image service", e))?;
        Ok((s, service))
    }

    /// A publisher of camera images of at most `max_bytes` (larger images grow the segment on demand).
    pub fn image_publisher(
        &self,
        topic: &Topic,
        max_bytes: usize,
    ) -> Result<ImagePublisher<S>, BusError> {
        let (s, service) = self.image_service(topic)?;
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(max_bytes.max(1))
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()
            .map_err(|e| port_err(&s, "create image publisher", e))?;
        let notifier = self.data_notifier(topic)?;
        Ok(ImagePublisher {
            publisher,
            notifier,
            name: s,
            seq: 0,
        })
    }

    /// A subscriber of camera images.
    pub fn image_subscriber(&self, topic: &Topic) -> Result<ImageSubscriber<S>, BusError> {
        let (s, service) = self.image_service(topic)?;
        let subscriber = service
            .subscriber_builder()
            .buffer_size(topic.qos.buffer)
            .create()
            .map_err(|e| port_err(&s, "create image subscriber", e))?;
        let listener = self.listener(topic)?;
        Ok(ImageSubscriber {
            subscriber,
            peers: PeerTracker::new(listener, s),
        })
    }

    /// Removes the resources of peers whose process died. Listeners of their topics receive a
    /// "peer died" event. Returns how many dead nodes were cleaned up.
    pub fn cleanup_dead_peers(&self) -> usize {
        let state = self.node.try_cleanup_dead_nodes();
        usize::try_from(state.cleanups).unwrap_or(usize::MAX)
    }

    /// True once SIGINT or SIGTERM was received.
    pub fn shutdown_requested(&self) -> bool {
        self.node.wait(Duration::ZERO).is_err()
    }

    /// The node loop: waits on every trigger, calls `handler` for each wake-up, and returns when the handler
    /// says [`Flow::Stop`] or a termination signal arrives.
    ///
    /// On a missed deadline the loop first cleans up dead nodes, so a subscriber whose publisher was killed is
    /// told [`Wake::PeerDied`] on the following wake-up.
    pub fn run(
        &self,
        triggers: &[Trigger<'_, S>],
        mut handler: impl FnMut(Wake) -> Flow,
    ) -> Result<Exit, BusError>
    where
        Listener<S>: SynchronousMultiplexing,
    {
        let waitset = WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<S>()
            .map_err(|e| BusError::Loop(format!("create waitset: {e:?}")))?;
        // Listener guards and interval guards have different attachment lifetimes, so they live apart.
        let mut listen_guards = Vec::with_capacity(triggers.len());
        let mut tick_guards = Vec::with_capacity(triggers.len());
        for (i, t) in triggers.iter().enumerate() {
            let attach_err = |e| BusError::Loop(format!("attach trigger {i}: {e:?}"));
            match t {
                Trigger::Data(src) => listen_guards.push((
                    i,
                    *src,
                    waitset
                        .attach_notification(src.peers().listener())
                        .map_err(attach_err)?,
                )),
                Trigger::Deadline(src, d) => listen_guards.push((
                    i,
                    *src,
                    waitset
                        .attach_deadline(src.peers().listener(), *d)
                        .map_err(attach_err)?,
                )),
                Trigger::Interval(d) => {
                    tick_guards.push((i, waitset.attach_interval(*d).map_err(attach_err)?))
                }
            }
        }
        let mut result = Ok(());
        let on_event = |id: WaitSetAttachmentId<S>| {
            for (i, g) in &tick_guards {
                if id.has_event_from(g) && handler(Wake::Tick(*i)) == Flow::Stop {
                    return CallbackProgression::Stop;
                }
            }
            for (i, src, g) in &listen_guards {
                let i = *i;
                if id.has_event_from(g) {
                    let ev = match src.peers().drain() {
                        Ok(ev) => ev,
                        Err(e) => {
                            result = Err(e);
                            return CallbackProgression::Stop;
                        }
                    };
                    let mut flow = Flow::Continue;
                    if ev.died > 0 {
                        flow = handler(Wake::PeerDied(i));
                    }
                    if flow == Flow::Continue && ev.left > 0 {
                        flow = handler(Wake::PeerLeft(i));
                    }
                    if flow == Flow::Continue && ev.data > 0 {
                        flow = handler(Wake::Data(i));
                    }
                    if flow == Flow::Stop {
                        return CallbackProgression::Stop;
                    }
                } else if id.has_missed_deadline(g) {
                    self.cleanup_dead_peers();
                    if handler(Wake::DeadlineMissed(i)) == Flow::Stop {
                        return CallbackProgression::Stop;
                    }
                }
            }
            CallbackProgression::Continue
        };
        let r = waitset
            .wait_and_process(on_event)
            .map_err(|e| BusError::Loop(format!("wait: {e:?}")))?;
        result?;
        Ok(match r {
            WaitSetRunResult::Interrupt => Exit::Interrupted,
            WaitSetRunResult::TerminationRequest => Exit::Terminated,
            WaitSetRunResult::StopRequest | WaitSetRunResult::AllEventsHandled => Exit::Stopped,
        })
    }
}

fn check_type<T: WireType>(topic: &Topic) -> Result<(), BusError> {
    if topic.type_name != T::TYPE_NAME {
        return Err(BusError::Port {
            topic: topic.name.into(),
            what: "type check",
            reason: format!("topic carries {}, not {}", topic.type_name, T::TYPE_NAME),
        });
    }
    Ok(())
}

/// What woke the node loop. The index is the trigger's position in the slice given to [`Bus::run`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wake {
    /// New samples on a subscribed topic.
    Data(usize),
    /// A deadline passed without a sample.
    DeadlineMissed(usize),
    /// A publisher of the topic left cleanly.
    PeerLeft(usize),
    /// A publisher's process died.
    PeerDied(usize),
    /// An interval elapsed.
    Tick(usize),
}

/// Whether the loop goes on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Flow {
    /// Keep running.
    Continue,
    /// Leave [`Bus::run`].
    Stop,
}

/// Why [`Bus::run`] returned.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Exit {
    /// The handler asked to stop.
    Stopped,
    /// SIGINT (Ctrl-C).
    Interrupted,
    /// SIGTERM.
    Terminated,
}

/// What the node loop waits on.
pub enum Trigger<'a, S: Service> {
    /// Wake when data arrives.
    Data(&'a dyn HasPeers<S>),
    /// Wake when data arrives, or when none arrived within the duration.
    Deadline(&'a dyn HasPeers<S>, Duration),
    /// Wake periodically.
    Interval(Duration),
}

/// Counts of events drained from a topic's event service.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PeerEvents {
    /// Data notifications.
    pub data: u64,
    /// Publishers that appeared.
    pub joined: u64,
    /// Publishers that left cleanly.
    pub left: u64,
    /// Publishers whose process died.
    pub died: u64,
}

/// The listener side of a topic's event service, with the peer events seen so far.
pub struct PeerTracker<S: Service> {
    listener: Listener<S>,
    name: String,
    total: Cell<PeerEvents>,
}

impl<S: Service> PeerTracker<S> {
    fn new(listener: Listener<S>, name: String) -> Self {
        PeerTracker {
            listener,
            name,
            total: Cell::new(PeerEvents::default()),
        }
    }

    /// The iceoryx2 listener (for a WaitSet).
    pub fn listener(&self) -> &Listener<S> {
        &self.listener
    }

    /// Drains pending events without blocking; returns what was drained and adds it to the totals.
    pub fn drain(&self) -> Result<PeerEvents, BusError> {
        let mut ev = PeerEvents::default();
        self.listener
            .try_wait(|a| count(&mut ev, a))
            .map_err(|e| io_err(&self.name, "wait for events", e))?;
        self.add(ev);
        Ok(ev)
    }

    /// Waits up to `timeout` for events, then drains them.
    pub fn wait(&self, timeout: Duration) -> Result<PeerEvents, BusError> {
        let mut ev = PeerEvents::default();
        self.listener
            .timed_wait(|a| count(&mut ev, a), timeout)
            .map_err(|e| io_err(&self.name, "wait for events", e))?;
        self.add(ev);
        Ok(ev)
    }

    fn add(&self, ev: PeerEvents) {
        let mut t = self.total.get();
        t.data += ev.data;
        t.joined += ev.joined;
        t.left += ev.left;
        t.died += ev.died;
        self.total.set(t);
    }

    /// Every event drained since creation.
    pub fn totals(&self) -> PeerEvents {
        self.total.get()
    }
}

fn count(ev: &mut PeerEvents, a: iceoryx2::port::EventActivation) {
    let n = a.count.max(1);
    match a.id.as_value() {
        EVENT_DATA => ev.data += n,
        EVENT_PEER_JOINED => ev.joined += n,
        EVENT_PEER_LEFT => ev.left += n,
        EVENT_PEER_DIED => ev.died += n,
        _ => {}
    }
}

/// Anything with a topic's event listener: subscribers of messages and of images.
pub trait HasPeers<S: Service> {
    /// The topic's event listener.
    fn peers(&self) -> &PeerTracker<S>;
}

/// Publishes fixed-size messages and notifies subscribers.
pub struct Publisher<S: Service, T: WireType> {
    publisher: iceoryx2::port::publisher::Publisher<S, T, ()>,
    notifier: Notifier<S>,
    name: String,
    service: PubSubFactory<S, T>,
}

impl<S: Service, T: WireType> Publisher<S, T> {
    /// Sends one message; returns how many subscribers received it.
    pub fn send(&self, msg: &T) -> Result<usize, BusError> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| io_err(&self.name, "loan", e))?;
        let n = sample
            .write_payload(*msg)
            .send()
            .map_err(|e| io_err(&self.name, "send", e))?;
        self.notifier
            .notify()
            .map_err(|e| io_err(&self.name, "notify", e))?;
        Ok(n)
    }

    /// The service name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Subscribers currently connected.
    pub fn subscriber_count(&self) -> usize {
        self.service.dynamic_config().number_of_subscribers()
    }
}

/// Receives fixed-size messages.
pub struct Subscriber<S: Service, T: WireType> {
    subscriber: iceoryx2::port::subscriber::Subscriber<S, T, ()>,
    peers: PeerTracker<S>,
    service: PubSubFactory<S, T>,
}

impl<S: Service, T: WireType> Subscriber<S, T> {
    /// The oldest queued message, if any.
    pub fn take(&self) -> Result<Option<T>, BusError> {
        match self.subscriber.receive() {
            Ok(Some(s)) => Ok(Some(*s.payload())),
            Ok(None) => Ok(None),
            Err(e) => Err(io_err(&self.peers.name, "receive", e)),
        }
    }

    /// Drains the queue and returns the newest message, if any.
    pub fn latest(&self) -> Result<Option<T>, BusError> {
        let mut last = None;
        while let Some(m) = self.take()? {
            last = Some(m);
        }
        Ok(last)
    }

    /// Waits up to `timeout` for a message.
    pub fn take_timeout(&self, timeout: Duration) -> Result<Option<T>, BusError> {
        if let Some(m) = self.take()? {
            return Ok(Some(m));
        }
        let deadline = std::time::Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            if left.is_zero() {
                return self.take();
            }
            self.peers.wait(left)?;
            if let Some(m) = self.take()? {
                return Ok(Some(m));
            }
        }
    }

    /// Publishers currently connected to the topic (dead ones count until cleaned up).
    pub fn publisher_count(&self) -> usize {
        self.service.dynamic_config().number_of_publishers()
    }

    /// The service name.
    pub fn name(&self) -> &str {
        &self.peers.name
    }
}

impl<S: Service, T: WireType> HasPeers<S> for Subscriber<S, T> {
    fn peers(&self) -> &PeerTracker<S> {
        &self.peers
    }
}

/// Publishes camera images written in place into shared memory.
pub struct ImagePublisher<S: Service> {
    publisher: iceoryx2::port::publisher::Publisher<S, [u8], ImageHeader>,
    notifier: Notifier<S>,
    name: String,
    seq: u64,
}

impl<S: Service> ImagePublisher<S> {
    /// Loans `header.step × header.height` bytes of shared memory for one image. Write the pixels in place with
    /// [`LoanedImage::pixels_mut`], then [`LoanedImage::send`]. `header.seq` is set by the publisher.
    ///
    /// The slice holds whatever a previous frame left in the reused chunk: the producer must write every byte.
    pub fn loan(&mut self, mut header: ImageHeader) -> Result<LoanedImage<'_, S>, BusError> {
        let len = header.payload_len().ok_or_else(|| BusError::BadImage {
            topic: self.name.clone(),
            reason: "step × height overflows".into(),
        })?;
        header.validate(len).map_err(|reason| BusError::BadImage {
            topic: self.name.clone(),
            reason,
        })?;
        header.seq = self.seq;
        let mut sample = self
            .publisher
            .loan_slice_uninit(len)
            .map_err(|e| io_err(&self.name, "loan image", e))?;
        *sample.user_header_mut() = header;
        // SAFETY: u8 has no invalid bit patterns, and the chunk lies in a shared-memory segment that the kernel
        // zero-filled when it was created; a reused chunk holds the bytes of an earlier frame. Every byte is
        // therefore initialised memory; the producer overwrites the slice before sending.
        let sample = unsafe { sample.assume_init() };
        Ok(LoanedImage {
            sample,
            owner: self,
        })
    }

    /// Loans an image, lets `fill` write the pixels in place, and sends it. Returns the sequence number.
    pub fn publish_with(
        &mut self,
        header: ImageHeader,
        fill: impl FnOnce(&mut [u8]),
    ) -> Result<u64, BusError> {
        let mut img = self.loan(header)?;
        fill(img.pixels_mut());
        img.send()
    }

    /// The service name.
    pub fn name(&self) -> &str {
        &self.name
    }
}

/// An image loaned from shared memory, being written in place.
pub struct LoanedImage<'a, S: Service> {
    sample: iceoryx2::sample_mut::SampleMut<S, [u8], ImageHeader>,
    owner: &'a mut ImagePublisher<S>,
}

impl<S: Service> LoanedImage<'_, S> {
    /// The pixel bytes to write (`step × height`).
    pub fn pixels_mut(&mut self) -> &mut [u8] {
        self.sample.payload_mut()
    }

    /// Sets the stamp (e.g. the exposure time, known only once the frame is complete).
    pub fn set_stamp_ns(&mut self, stamp_ns: u64) {
        self.sample.user_header_mut().stamp_ns = stamp_ns;
    }

    /// Sends the image and notifies subscribers. Returns its sequence number.
    pub fn send(self) -> Result<u64, BusError> {
        let seq = self.sample.user_header().seq;
        let owner = self.owner;
        self.sample
            .send()
            .map_err(|e| io_err(&owner.name, "send image", e))?;
        owner
            .notifier
            .notify()
            .map_err(|e| io_err(&owner.name, "notify", e))?;
        owner.seq += 1;
        Ok(seq)
    }
}

/// Receives camera images in place.
pub struct ImageSubscriber<S: Service> {
    subscriber: iceoryx2::port::subscriber::Subscriber<S, [u8], ImageHeader>,
    peers: PeerTracker<S>,
}

/// A received image: the header and the pixels, still in shared memory.
pub struct ImageSample<S: Service> {
    sample: iceoryx2::sample::Sample<S, [u8], ImageHeader>,
}

impl<S: Service> ImageSample<S> {
    /// The header.
    pub fn header(&self) -> &ImageHeader {
        self.sample.user_header()
    }

    /// The pixel bytes (`step × height`).
    pub fn pixels(&self) -> &[u8] {
        self.sample.payload()
    }
}

impl<S: Service> ImageSubscriber<S> {
    /// The oldest queued image. A header inconsistent with its payload is an error, never a panic.
    pub fn take(&self) -> Result<Option<ImageSample<S>>, BusError> {
        match self.subscriber.receive() {
            Ok(Some(sample)) => {
                let h = *sample.user_header();
                h.validate(sample.payload().len())
                    .map_err(|reason| BusError::BadImage {
                        topic: self.peers.name.clone(),
                        reason,
                    })?;
                Ok(Some(ImageSample { sample }))
            }
            Ok(None) => Ok(None),
            Err(e) => Err(io_err(&self.peers.name, "receive image", e)),
        }
    }

    /// Drains the queue and returns the newest image.
    pub fn latest(&self) -> Result<Option<ImageSample<S>>, BusError> {
        let mut last = None;
        while let Some(s) = self.take()? {
            last = Some(s);
        }
        Ok(last)
    }

    /// The service name.
    pub fn name(&self) -> &str {
        &self.peers.name
    }
}

impl<S: Service> HasPeers<S> for ImageSubscriber<S> {
    fn peers(&self) -> &PeerTracker<S> {
        &self.peers
    }
}

/// Sets iceoryx2's log level from `IOX2_LOG_LEVEL`, defaulting to errors only (binaries call this once).
pub fn init_iceoryx2_logging() {
    iceoryx2::prelude::set_log_level_from_env_or(LogLevel::Error);
}
