//! A rosbridge v2 client for the robot link's topics and services (`docs/robot-link.md`).
//!
//! Non-blocking: [`RobotLink::poll`] handles what arrived and sends what is due — the heartbeat
//! every 50 ms while commanding (the server stops motion 100 ms after the last one) and a
//! `/rosapi/get_time` call every second, whose round trip is the latency shown. When the
//! connection drops, the link says so at once and sends nothing more.

use std::cell::{Cell, RefCell};
use std::collections::{HashMap, VecDeque};
use std::rc::Rc;
use std::sync::Arc;

use serde_json::{Value, json};
use umr_core::geometry::Pose;
use umr_core::robot::episode_start::EpisodeStart;
use umr_core::robot::json_fields::Field;
use umr_core::robot::messages::{self, PoseStamped};
use umr_core::robot::point_cloud::PointCloud;
use umr_core::robot::rosbridge::{Level, Op};
use umr_core::robot::safety::{SafetyLimits, Violation, check_trajectory};
use umr_core::robot::topics;
use umr_core::robot::trajectory::Trajectory;
use web_time::{Duration, Instant};

/// How often the heartbeat is sent while commanding.
pub const HEARTBEAT_PERIOD: Duration = Duration::from_millis(50);
/// How often the round trip is measured.
pub const PING_PERIOD: Duration = Duration::from_secs(1);
/// Status lines kept.
const STATUS_LINES: usize = 50;

/// The connection.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkState {
    /// Waiting for the socket to open.
    Connecting,
    /// Open.
    Connected,
    /// Closed, with why.
    Closed(String),
}

/// What the robot last reported.
#[derive(Debug, Clone, Default)]
pub struct RobotState {
    /// `base_from_ee` from `/umr/ee_state`.
    pub base_from_ee: Option<Pose>,
    /// Its `frame_id`.
    pub frame_id: String,
    /// `/umr/gripper_state`.
    pub gripper: Option<f64>,
    /// `/umr/estop_state`.
    pub estopped: Option<bool>,
    /// `/umr/armed_state`.
    pub armed: Option<bool>,
    /// When the last `/umr/ee_state` arrived.
    pub pose_received_at: Option<Instant>,
    /// Its `header.stamp` (s): the robot's own clock, simulated time behind a simulator.
    pub pose_stamp_s: Option<f64>,
    /// The latest `/umr/points` (after [`RobotLink::watch_scene`]).
    pub cloud: Option<Arc<PointCloud>>,
    /// How many clouds have arrived (to tell a new one from the last).
    pub clouds_received: u64,
    /// Why the latest `/umr/points` could not be read, if it could not.
    pub cloud_error: Option<String>,
    /// The latest `/umr/episode_status` JSON (after [`RobotLink::watch_scene`]).
    pub episode: Option<Value>,
}

impl RobotState {
    /// `succeeded` of the latest episode status (the task succeeded at some step of it).
    #[must_use]
    pub fn episode_succeeded(&self) -> Option<bool> {
        self.episode
            .as_ref()
            .and_then(|e| e.get("succeeded"))
            .and_then(Value::as_bool)
    }

    /// `instruction` of the latest episode status (the simulator's task).
    #[must_use]
    pub fn episode_instruction(&self) -> Option<&str> {
        self.episode
            .as_ref()
            .and_then(|e| e.get("instruction"))
            .and_then(Value::as_str)
    }
}

/// Something that happened on the link.
#[derive(Debug, Clone, PartialEq)]
pub enum LinkEvent {
    /// The socket opened.
    Opened,
    /// The socket closed or failed.
    Closed(String),
    /// A `status` from the server.
    Status {
        /// Its level.
        level: Level,
        /// Its text.
        msg: String,
    },
    /// The answer to a call made with [`RobotLink::call`].
    ServiceResult {
        /// The id the call returned.
        id: String,
        /// The service.
        service: String,
        /// `result` and, for `std_srvs`, `values.success`.
        success: bool,
        /// `values.message`, or the failure's text.
        message: String,
    },
}

/// Why a command was not sent.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LinkError {
    /// The socket is not open.
    #[error("not connected to the robot")]
    NotConnected,
    /// The robot's pose is not known.
    #[error("the robot's pose is not known yet")]
    NoRobotPose,
    /// The local safety check refused it.
    #[error("refused before sending: {0}")]
    Refused(#[from] Violation),
    /// The socket could not be created.
    #[error("cannot connect to {url}: {reason}")]
    Connect {
        /// The URL.
        url: String,
        /// Why.
        reason: String,
    },
}

/// A connection to a rosbridge v2 server speaking the robot link.
pub struct RobotLink {
    sender: Rc<RefCell<ewebsock::WsSender>>,
    receiver: ewebsock::WsReceiver,
    url: String,
    token: Option<String>,
    state: LinkState,
    robot: RobotState,
    limits: SafetyLimits,
    next_id: u64,
    pending: HashMap<String, (String, Instant)>,
    statuses: VecDeque<(Level, String)>,
    round_trip: Option<Duration>,
    heartbeat: Rc<Cell<u64>>,
    #[cfg(target_arch = "wasm32")]
    heartbeat_timer: Option<HeartbeatTimer>,
    last_heartbeat: Option<Instant>,
    last_ping: Option<Instant>,
    commanding: bool,
    watch_scene: bool,
    advertised_episode_topics: Vec<&'static str>,
}

impl std::fmt::Debug for RobotLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RobotLink")
            .field("url", &self.url)
            .field("state", &self.state)
            .field("robot", &self.robot)
            .finish_non_exhaustive()
    }
}

impl RobotLink {
    /// Open a connection to `url`; `token` is sent in an `auth` op first when given.
    ///
    /// # Errors
    /// When the socket cannot even be created (a malformed URL in the browser).
    pub fn connect(url: &str, token: Option<String>) -> Result<Self, LinkError> {
        Self::connect_with_wakeup(url, token, || {})
    }

    /// As [`RobotLink::connect`], calling `wake_up` when something arrives (to repaint a UI).
    ///
    /// # Errors
    /// As [`RobotLink::connect`].
    pub fn connect_with_wakeup(
        url: &str,
        token: Option<String>,
        wake_up: impl Fn() + Send + Sync + 'static,
    ) -> Result<Self, LinkError> {
        let (sender, receiver) =
            ewebsock::connect_with_wakeup(url, ewebsock::Options::default(), wake_up).map_err(
                |reason| LinkError::Connect {
                    url: url.to_owned(),
                    reason,
                },
            )?;
        Ok(Self {
            sender: Rc::new(RefCell::new(sender)),
            receiver,
            url: url.to_owned(),
            token: token.filter(|t| !t.is_empty()),
            state: LinkState::Connecting,
            robot: RobotState::default(),
            limits: SafetyLimits::default(),
            next_id: 1,
            pending: HashMap::new(),
            statuses: VecDeque::new(),
            round_trip: None,
            heartbeat: Rc::new(Cell::new(0)),
            #[cfg(target_arch = "wasm32")]
            heartbeat_timer: None,
            last_heartbeat: None,
            last_ping: None,
            commanding: false,
            watch_scene: false,
            advertised_episode_topics: Vec::new(),
        })
    }

    /// The URL.
    #[must_use]
    pub fn url(&self) -> &str {
        &self.url
    }

    /// The connection's state.
    #[must_use]
    pub fn state(&self) -> &LinkState {
        &self.state
    }

    /// Whether the socket is open.
    #[must_use]
    pub fn is_connected(&self) -> bool {
        self.state == LinkState::Connected
    }

    /// What the robot last reported.
    #[must_use]
    pub fn robot(&self) -> &RobotState {
        &self.robot
    }

    /// The last measured round trip to the server.
    #[must_use]
    pub fn round_trip(&self) -> Option<Duration> {
        self.round_trip
    }

    /// The last status lines from the server, oldest first.
    #[must_use]
    pub fn statuses(&self) -> impl DoubleEndedIterator<Item = &(Level, String)> {
        self.statuses.iter()
    }

    /// Whether heartbeats are being sent.
    #[must_use]
    pub fn commanding(&self) -> bool {
        self.commanding
    }

    /// The limits the local preview verdict uses (the server's gate has the final word).
    pub fn set_limits(&mut self, limits: SafetyLimits) {
        self.limits = limits;
    }

    /// The limits the local preview verdict uses.
    #[must_use]
    pub fn limits(&self) -> &SafetyLimits {
        &self.limits
    }

    fn send_op(&mut self, op: &Op) {
        if self.is_connected() {
            self.sender
                .borrow_mut()
                .send(ewebsock::WsMessage::Text(op.to_text()));
        }
    }

    fn publish(&mut self, topic: &str, msg: Value) {
        self.send_op(&Op::Publish {
            id: None,
            topic: topic.to_owned(),
            msg,
        });
    }

    /// Also receive the robot's view and its episode (`/umr/points`, `/umr/episode_status`,
    /// the latest of each), as a policy driver needs; from now and after every reconnect.
    pub fn watch_scene(&mut self) {
        self.watch_scene = true;
        self.subscribe_scene();
    }

    fn subscribe_scene(&mut self) {
        for (topic, msg_type) in [
            (topics::POINTS, topics::POINT_CLOUD2),
            (topics::EPISODE_STATUS, topics::STRING),
        ] {
            self.send_op(&Op::Subscribe {
                id: None,
                topic: topic.to_owned(),
                msg_type: Some(msg_type.to_owned()),
                throttle_rate_ms: 0,
                queue_length: 1,
            });
        }
    }

    /// Ask the simulator behind the link for a new episode whose initial state `seed` fixes.
    pub fn new_episode(&mut self, seed: u32) {
        self.advertise_episode_topic(topics::EPISODE_SEED, topics::UINT32);
        self.robot.episode = None;
        self.publish(topics::EPISODE_SEED, json!({ "data": seed }));
    }

    /// Ask the simulator behind the link for a new episode with objects moved after the seeded
    /// placement (`/umr/episode_start`); its status carries `start.id` as `start_id`.
    pub fn start_episode(&mut self, start: &EpisodeStart) {
        self.advertise_episode_topic(topics::EPISODE_START, topics::STRING);
        self.robot.episode = None;
        self.publish(topics::EPISODE_START, start.message());
    }

    fn advertise_episode_topic(&mut self, topic: &'static str, msg_type: &str) {
        if !self.advertised_episode_topics.contains(&topic) {
            self.advertised_episode_topics.push(topic);
            self.send_op(&Op::Advertise {
                id: None,
                topic: topic.to_owned(),
                msg_type: msg_type.to_owned(),
            });
        }
    }

    fn on_open(&mut self) {
        if let Some(token) = self.token.clone() {
            self.send_op(&Op::Auth { mac: token });
        }
        self.send_op(&Op::SetLevel {
            id: None,
            level: Level::Warning,
        });
        for (topic, msg_type) in [
            (topics::EE_STATE, topics::POSE_STAMPED),
            (topics::GRIPPER_STATE, topics::FLOAT64),
            (topics::ESTOP_STATE, topics::BOOL),
            (topics::ARMED_STATE, topics::BOOL),
        ] {
            self.send_op(&Op::Subscribe {
                id: None,
                topic: topic.to_owned(),
                msg_type: Some(msg_type.to_owned()),
                throttle_rate_ms: 0,
                queue_length: 10,
            });
        }
        if self.watch_scene {
            self.subscribe_scene();
        }
        self.advertised_episode_topics.clear();
        for (topic, msg_type) in [
            (topics::EE_TRAJECTORY, topics::MULTI_DOF_JOINT_TRAJECTORY),
            (topics::GRIPPER_TRAJECTORY, topics::JOINT_TRAJECTORY),
            (topics::TELEOP_TARGET, topics::POSE_STAMPED),
            (topics::HEARTBEAT, topics::UINT64),
        ] {
            self.send_op(&Op::Advertise {
                id: None,
                topic: topic.to_owned(),
                msg_type: msg_type.to_owned(),
            });
        }
    }

    /// Handle everything that arrived and send what is due; returns what happened.
    pub fn poll(&mut self, now: Instant) -> Vec<LinkEvent> {
        let mut events = Vec::new();
        while let Some(event) = self.receiver.try_recv() {
            match event {
                ewebsock::WsEvent::Opened => {
                    self.state = LinkState::Connected;
                    self.on_open();
                    events.push(LinkEvent::Opened);
                }
                ewebsock::WsEvent::Message(ewebsock::WsMessage::Text(text)) => {
                    self.on_text(&text, now, &mut events);
                }
                ewebsock::WsEvent::Message(_) => {}
                ewebsock::WsEvent::Error(e) => {
                    self.close(format!("connection error: {e}"), &mut events);
                }
                ewebsock::WsEvent::Closed => {
                    self.close("the server closed the connection".into(), &mut events);
                }
            }
        }
        if self.is_connected() {
            if cfg!(not(target_arch = "wasm32"))
                && self.commanding
                && self
                    .last_heartbeat
                    .is_none_or(|t| now.duration_since(t) >= HEARTBEAT_PERIOD)
            {
                self.send_heartbeat(now);
            }
            if self
                .last_ping
                .is_none_or(|t| now.duration_since(t) >= PING_PERIOD)
            {
                self.last_ping = Some(now);
                self.call(topics::GET_TIME, json!({}), now);
            }
        }
        events
    }

    fn close(&mut self, why: String, events: &mut Vec<LinkEvent>) {
        if !matches!(self.state, LinkState::Closed(_)) {
            self.state = LinkState::Closed(why.clone());
            self.set_commanding(false);
            events.push(LinkEvent::Closed(why));
        }
    }

    fn on_text(&mut self, text: &str, now: Instant, events: &mut Vec<LinkEvent>) {
        let Ok(op) = Op::parse(text) else {
            return;
        };
        match op {
            Op::Publish { topic, msg, .. } => {
                let field = Field::root("msg", &msg);
                match topic.as_str() {
                    topics::EE_STATE => {
                        if let Ok(state) = PoseStamped::read(&field) {
                            self.robot.base_from_ee = Some(state.pose);
                            self.robot.frame_id = state.header.frame_id;
                            self.robot.pose_received_at = Some(now);
                            self.robot.pose_stamp_s = Some(state.header.stamp.seconds);
                        }
                    }
                    topics::GRIPPER_STATE => {
                        self.robot.gripper = messages::read_float64(&field).ok();
                    }
                    topics::ESTOP_STATE => self.robot.estopped = messages::read_bool(&field).ok(),
                    topics::ARMED_STATE => self.robot.armed = messages::read_bool(&field).ok(),
                    topics::POINTS => match PointCloud::read(&field) {
                        Ok(cloud) => {
                            self.robot.cloud = Some(Arc::new(cloud));
                            self.robot.clouds_received += 1;
                            self.robot.cloud_error = None;
                        }
                        Err(e) => self.robot.cloud_error = Some(e.to_string()),
                    },
                    topics::EPISODE_STATUS => {
                        self.robot.episode = msg
                            .get("data")
                            .and_then(Value::as_str)
                            .and_then(|text| serde_json::from_str(text).ok());
                    }
                    _ => {}
                }
            }
            Op::Status { level, msg, .. } => {
                if self.statuses.len() >= STATUS_LINES {
                    self.statuses.pop_front();
                }
                self.statuses.push_back((level, msg.clone()));
                if level == Level::Warning && msg.starts_with("motion stopped") {
                    self.set_commanding(false);
                }
                events.push(LinkEvent::Status { level, msg });
            }
            Op::ServiceResponse {
                id,
                service,
                values,
                result,
            } => {
                let Some(id) = id else { return };
                let Some((_, sent)) = self.pending.remove(&id) else {
                    return;
                };
                if service == topics::GET_TIME {
                    self.round_trip = Some(now.duration_since(sent));
                    return;
                }
                let success = result
                    && values
                        .get("success")
                        .and_then(Value::as_bool)
                        .unwrap_or(result);
                let message = values
                    .get("message")
                    .and_then(Value::as_str)
                    .map(str::to_owned)
                    .or_else(|| values.as_str().map(str::to_owned))
                    .unwrap_or_default();
                events.push(LinkEvent::ServiceResult {
                    id,
                    service,
                    success,
                    message,
                });
            }
            _ => {}
        }
    }

    /// Call `service` with `args`; the answer comes as [`LinkEvent::ServiceResult`] with the
    /// returned id.
    pub fn call(&mut self, service: &str, args: Value, now: Instant) -> String {
        let id = format!("umr_{}", self.next_id);
        self.next_id += 1;
        self.pending.insert(id.clone(), (service.to_owned(), now));
        self.send_op(&Op::CallService {
            id: Some(id.clone()),
            service: service.to_owned(),
            args,
        });
        id
    }

    /// Arm or disarm.
    pub fn arm(&mut self, armed: bool, now: Instant) -> String {
        self.call(topics::ARM, json!({"data": armed}), now)
    }

    /// Latch the e-stop and stop commanding.
    pub fn estop(&mut self, now: Instant) -> String {
        self.set_commanding(false);
        self.call(topics::ESTOP, json!({}), now)
    }

    /// Release the e-stop (the robot stays disarmed).
    pub fn clear_estop(&mut self, now: Instant) -> String {
        self.call(topics::CLEAR_ESTOP, json!({}), now)
    }

    fn send_heartbeat(&mut self, now: Instant) {
        self.last_heartbeat = Some(now);
        if self.is_connected() {
            beat(&self.sender, &self.heartbeat);
        }
    }

    /// Start or stop commanding: heartbeats flow while it is on. Natively [`RobotLink::poll`]
    /// sends them; in the browser a page timer does, because the page's frames can be far apart
    /// (hundreds of ms with software WebGL) while its thread is free. A page whose thread hangs
    /// or whose tab is hidden (timers slowed to 1 Hz) stops beating, and the robot stops.
    fn set_commanding(&mut self, on: bool) {
        self.commanding = on;
        #[cfg(target_arch = "wasm32")]
        {
            if on && self.heartbeat_timer.is_none() {
                self.heartbeat_timer =
                    HeartbeatTimer::start(Rc::clone(&self.sender), Rc::clone(&self.heartbeat));
            } else if !on {
                self.heartbeat_timer = None;
            }
        }
    }

    /// The local verdict on `trajectory` from the robot's current pose (what the preview shows).
    ///
    /// # Errors
    /// No known pose, or the first violation.
    pub fn verdict(&self, trajectory: &Trajectory) -> Result<(), LinkError> {
        let pose = self.robot.base_from_ee.ok_or(LinkError::NoRobotPose)?;
        check_trajectory(trajectory, &pose, &self.limits)?;
        Ok(())
    }

    /// Send a previewed trajectory: heartbeat first, then the end-effector and gripper parts.
    /// The local verdict is checked again here; the server's gate checks it once more.
    ///
    /// # Errors
    /// Not connected, no pose, or refused by the local check (nothing is sent then).
    pub fn execute(&mut self, trajectory: &Trajectory, now: Instant) -> Result<(), LinkError> {
        if !self.is_connected() {
            return Err(LinkError::NotConnected);
        }
        self.verdict(trajectory)?;
        let frame = self.robot.frame_id.clone();
        self.set_commanding(true);
        self.send_heartbeat(now);
        self.publish(
            topics::EE_TRAJECTORY,
            trajectory.ee_message(&frame).to_json(),
        );
        self.publish(
            topics::GRIPPER_TRAJECTORY,
            trajectory.gripper_message(&frame).to_json(),
        );
        Ok(())
    }

    /// Send a teleoperation target (the server approaches it at its rate limits).
    ///
    /// # Errors
    /// Not connected.
    pub fn teleop(&mut self, base_from_target: &Pose, now: Instant) -> Result<(), LinkError> {
        if !self.is_connected() {
            return Err(LinkError::NotConnected);
        }
        self.set_commanding(true);
        if self
            .last_heartbeat
            .is_none_or(|t| now.duration_since(t) >= HEARTBEAT_PERIOD)
        {
            self.send_heartbeat(now);
        }
        let msg = PoseStamped {
            header: messages::Header {
                stamp: messages::Stamp { seconds: 0.0 },
                frame_id: self.robot.frame_id.clone(),
            },
            pose: *base_from_target,
        };
        self.publish(topics::TELEOP_TARGET, msg.to_json());
        Ok(())
    }

    /// Stop: an empty trajectory (the robot holds) and no more heartbeats.
    pub fn stop(&mut self) {
        self.set_commanding(false);
        let frame = self.robot.frame_id.clone();
        self.publish(
            topics::EE_TRAJECTORY,
            Trajectory::default().ee_message(&frame).to_json(),
        );
    }

    /// Stop heartbeats without stopping (the motion finished).
    pub fn finish(&mut self) {
        self.set_commanding(false);
    }
}

/// Publish one heartbeat (the next count) on `sender`.
fn beat(sender: &RefCell<ewebsock::WsSender>, count: &Cell<u64>) {
    count.set(count.get() + 1);
    let op = Op::Publish {
        id: None,
        topic: topics::HEARTBEAT.to_owned(),
        msg: json!({"data": count.get()}),
    };
    // On the page's one thread nothing else holds it while a timer runs; natively the link
    // is used from one thread. A beat that finds it busy is skipped.
    if let Ok(mut sender) = sender.try_borrow_mut() {
        sender.send(ewebsock::WsMessage::Text(op.to_text()));
    }
}

/// The page's heartbeat: a `setInterval` every [`HEARTBEAT_PERIOD`], cleared when dropped.
#[cfg(target_arch = "wasm32")]
struct HeartbeatTimer {
    id: i32,
    _tick: wasm_bindgen::closure::Closure<dyn FnMut()>,
}

#[cfg(target_arch = "wasm32")]
impl HeartbeatTimer {
    fn start(sender: Rc<RefCell<ewebsock::WsSender>>, count: Rc<Cell<u64>>) -> Option<Self> {
        use wasm_bindgen::JsCast as _;
        let tick = wasm_bindgen::closure::Closure::<dyn FnMut()>::new(move || {
            beat(&sender, &count);
        });
        let period_ms = i32::try_from(HEARTBEAT_PERIOD.as_millis()).unwrap_or(50);
        let id = web_sys::window()?
            .set_interval_with_callback_and_timeout_and_arguments_0(
                tick.as_ref().unchecked_ref(),
                period_ms,
            )
            .ok()?;
        Some(Self { id, _tick: tick })
    }
}

#[cfg(target_arch = "wasm32")]
impl Drop for HeartbeatTimer {
    fn drop(&mut self) {
        if let Some(window) = web_sys::window() {
            window.clear_interval_with_handle(self.id);
        }
    }
}
