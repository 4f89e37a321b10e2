//! The server's state and rules: clients, the topic and service relay, the safety gate in
//! front of the robot, the heartbeat watchdog and the simulated robot. Synchronous and
//! clock-driven (`now` is passed in), so the network layer ([`super::server`]) only moves text.
//!
//! Relay: a `publish` goes to every subscription to its topic (each client's bounded queues,
//! [`super::outbox`]). Services advertised by a client are called through the hub (the call's
//! `id` is rewritten and the answer routed back); `/umr/arm`, `/umr/estop`, `/umr/clear_estop`
//! and `/rosapi/get_time` are the server's own, since the gate's state lives here whoever the
//! robot is.
//!
//! Command topics (`/umr/ee_trajectory`, `/umr/gripper_trajectory`, `/umr/teleop_target`) pass
//! the gate ([`umr_core::robot::gate`]) and need a fresh heartbeat from their sender (and, for a
//! robot behind the gate, a pose reported in the last 500 ms); a robot behind the gate gets a
//! teleop target as a stream of steps at the rate limits, one per control period; whatever is
//! refused is answered with a `status` error and goes nowhere. Motion stops (the robot holds;
//! an external robot gets an empty trajectory) when the commanding client's heartbeat is older
//! than the timeout, when it disconnects, and on e-stop.
//!
//! Time: the wall clock, or with [`ServerConfig::use_sim_time`] the simulated time that the
//! robot behind the gate publishes on `/clock` (ROS's `use_sim_time`). Then heartbeat ages,
//! the robot's pose age, the end of an admitted motion, the teleop stream's steps and
//! `/rosapi/get_time` all run on that clock, so a simulator that renders slower than real time
//! is not stopped by a watchdog counting wall seconds; commands wait for the first `/clock`,
//! a clock that goes back is refused, and when its publisher disconnects motion stops and
//! commands wait for a clock again.

use std::collections::HashMap;
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use serde_json::{Value, json};
use umr_core::robot::gate::{Admitted, Gate};
use umr_core::robot::json_fields::Field;
use umr_core::robot::messages::{self, EeTrajectoryMsg, Header, PoseStamped, Stamp};
use umr_core::robot::rosbridge::{Level, Op};
use umr_core::robot::safety::teleop_step;
use umr_core::robot::sim_robot::SimRobot;
use umr_core::robot::topics;

use super::config::ServerConfig;
use super::outbox::Outbox;

/// A connected client's number.
pub type ClientId = u64;

/// Whether to keep a connection.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    /// Keep reading.
    Continue,
    /// Close it (failed authentication).
    Close,
}

/// Counters, for tests and benchmarks.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct HubStats {
    /// Messages published (by clients or the robot).
    pub published: u64,
    /// Commands the gate refused.
    pub refused: u64,
    /// Commands admitted.
    pub admitted: u64,
    /// Times motion was stopped by the watchdog, a disconnect or an e-stop.
    pub stops: u64,
    /// Messages dropped from full queues, over all clients (connected now).
    pub dropped: u64,
}

#[derive(Debug)]
struct Client {
    outbox: Arc<Outbox>,
    authed: bool,
    level: Level,
    /// When its last heartbeat arrived: on the hub's clock (simulated time with
    /// `--use-sim-time`) and on the wall clock.
    last_heartbeat: Option<Beat>,
}

/// A heartbeat's arrival on both clocks. The driver beats on the wall clock while the watchdog
/// counts simulated time, and the simulator's `/clock` reaches the hub on its own connection:
/// when its messages arrive in a burst (its process stalled, then sent what it had), beats that
/// arrived on time carry the older simulated time. So a beat is stale only when it is older than
/// the timeout on both clocks. Without simulated time the two are the same; with it, a driver
/// that stops beating is still stopped after the timeout of simulated time, since a simulator
/// never runs faster than real time.
#[derive(Debug, Clone, Copy)]
struct Beat {
    clock: Instant,
    wall: Instant,
}

impl Beat {
    fn fresh(self, now: Instant, wall: Instant, timeout: Duration) -> bool {
        now.saturating_duration_since(self.clock) <= timeout
            || wall.saturating_duration_since(self.wall) <= timeout
    }
}

#[derive(Debug)]
struct PendingCall {
    caller: ClientId,
    caller_id: Option<String>,
    service: String,
    provider: ClientId,
}

/// A teleop target approached one control period at a time for a robot behind the gate.
#[derive(Debug, Clone)]
struct TeleopStream {
    target: umr_core::geometry::Pose,
    commanded: umr_core::geometry::Pose,
    frame_id: String,
}

/// Motion for an external robot needs a pose reported this recently.
pub const MAX_ROBOT_POSE_AGE: Duration = Duration::from_millis(500);

#[derive(Debug, Clone, Copy)]
struct Commander {
    client: ClientId,
    /// When the admitted motion ends (`None`: teleop, until stopped).
    until: Option<Instant>,
}

/// Simulated time from `/clock`, as instants from a fixed origin.
#[derive(Debug)]
struct SimClock {
    origin: Instant,
    /// The latest `/clock` and the client that publishes it.
    latest: Option<(Duration, ClientId)>,
}

/// The server's state (see the module docs).
#[derive(Debug)]
pub struct Hub {
    config: ServerConfig,
    clients: HashMap<ClientId, Client>,
    next_client: ClientId,
    topic_types: HashMap<String, String>,
    services: HashMap<String, (ClientId, String)>,
    pending: HashMap<String, PendingCall>,
    next_call: u64,
    gate: Gate,
    sim: Option<SimRobot>,
    commander: Option<Commander>,
    last_tick: Option<Instant>,
    last_flags_sent: Option<(Instant, bool, bool)>,
    /// When an external robot last reported its pose.
    robot_pose_at: Option<Instant>,
    /// An external robot's teleoperation, streamed at the rate limits by the tick.
    teleop: Option<TeleopStream>,
    /// With `use_sim_time`: the simulator's clock.
    sim_clock: Option<SimClock>,
    stats: HubStats,
}

/// The server's own services.
const OWN_SERVICES: [(&str, &str); 4] = [
    (topics::ARM, topics::SET_BOOL),
    (topics::ESTOP, topics::TRIGGER),
    (topics::CLEAR_ESTOP, topics::TRIGGER),
    (topics::GET_TIME, topics::GET_TIME_TYPE),
];

/// The topics whose types are fixed by the robot link.
const KNOWN_TYPES: [(&str, &str); 13] = [
    (topics::EE_STATE, topics::POSE_STAMPED),
    (topics::GRIPPER_STATE, topics::FLOAT64),
    (topics::ESTOP_STATE, topics::BOOL),
    (topics::ARMED_STATE, topics::BOOL),
    (topics::EE_TRAJECTORY, topics::MULTI_DOF_JOINT_TRAJECTORY),
    (topics::GRIPPER_TRAJECTORY, topics::JOINT_TRAJECTORY),
    (topics::TELEOP_TARGET, topics::POSE_STAMPED),
    (topics::HEARTBEAT, topics::UINT64),
    (topics::POINTS, topics::POINT_CLOUD2),
    (topics::CLOCK, topics::CLOCK_TYPE),
    (topics::EPISODE_SEED, topics::UINT32),
    (topics::EPISODE_START, topics::STRING),
    (topics::EPISODE_STATUS, topics::STRING),
];

/// The frame the simulated robot reports in.
pub const SIM_FRAME: &str = "base";

/// Seconds since the Unix epoch, the stamps' clock.
fn wall_s() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// Two ROS type spellings name the same type (`pkg/msg/T` and ROS 1's `pkg/T`).
fn same_type(a: &str, b: &str) -> bool {
    let short = |s: &str| s.replace("/msg/", "/").replace("/srv/", "/");
    short(a) == short(b)
}

impl Hub {
    /// A hub with `config`'s gate and, if asked, the simulated robot at its home pose.
    #[must_use]
    pub fn new(config: ServerConfig) -> Self {
        let mut topic_types: HashMap<String, String> = KNOWN_TYPES
            .iter()
            .map(|(t, ty)| ((*t).to_owned(), (*ty).to_owned()))
            .collect();
        topic_types.shrink_to_fit();
        let sim_clock = config.use_sim_time.then(|| SimClock {
            origin: Instant::now(),
            latest: None,
        });
        let mut gate = Gate::new(config.limits);
        let sim = config.simulate.then(|| {
            let robot = SimRobot::new(SimRobot::home(), config.limits);
            gate.set_robot_pose(robot.base_from_ee(), SIM_FRAME);
            robot
        });
        Self {
            config,
            clients: HashMap::new(),
            next_client: 1,
            topic_types,
            services: HashMap::new(),
            pending: HashMap::new(),
            next_call: 1,
            gate,
            sim,
            commander: None,
            last_tick: None,
            last_flags_sent: None,
            robot_pose_at: None,
            teleop: None,
            sim_clock,
            stats: HubStats::default(),
        }
    }

    /// The hub's time for a wall-clock instant: the wall clock itself, or the simulated time.
    fn clock(&self, wall: Instant) -> Instant {
        match &self.sim_clock {
            None => wall,
            Some(clock) => clock.origin + clock.latest.map_or(Duration::ZERO, |(t, _)| t),
        }
    }

    /// The stamps' time (s): since the Unix epoch, or the simulated time.
    fn stamp_s(&self) -> f64 {
        match &self.sim_clock {
            None => wall_s(),
            Some(clock) => clock.latest.map_or(0.0, |(t, _)| t.as_secs_f64()),
        }
    }

    /// The latest simulated time (s), when running on it and a `/clock` has arrived.
    #[must_use]
    pub fn sim_time_s(&self) -> Option<f64> {
        self.sim_clock
            .as_ref()
            .and_then(|c| c.latest)
            .map(|(t, _)| t.as_secs_f64())
    }

    /// Counters so far.
    #[must_use]
    pub fn stats(&self) -> HubStats {
        HubStats {
            dropped: self.clients.values().map(|c| c.outbox.dropped()).sum(),
            ..self.stats
        }
    }

    /// The simulated robot, if running.
    #[must_use]
    pub fn sim(&self) -> Option<&SimRobot> {
        self.sim.as_ref()
    }

    /// The gate.
    #[must_use]
    pub fn gate(&self) -> &Gate {
        &self.gate
    }

    /// Register a new connection.
    pub fn connect(&mut self) -> (ClientId, Arc<Outbox>) {
        let id = self.next_client;
        self.next_client += 1;
        let outbox = Arc::new(Outbox::default());
        self.clients.insert(
            id,
            Client {
                outbox: Arc::clone(&outbox),
                authed: self.config.token.is_none(),
                level: Level::Error,
                last_heartbeat: None,
            },
        );
        (id, outbox)
    }

    /// A connection ended: its services go, calls waiting on them fail, and its motion stops.
    pub fn disconnect(&mut self, client: ClientId) {
        if let Some(c) = self.clients.remove(&client) {
            c.outbox.close();
        }
        self.services.retain(|_, (provider, _)| *provider != client);
        let failed: Vec<String> = self
            .pending
            .iter()
            .filter(|(_, p)| p.provider == client || p.caller == client)
            .map(|(k, _)| k.clone())
            .collect();
        for key in failed {
            if let Some(call) = self.pending.remove(&key)
                && call.caller != client
            {
                self.service_failure(
                    call.caller,
                    call.caller_id.as_deref(),
                    &call.service,
                    "the service's provider disconnected",
                );
            }
        }
        if self.commander.is_some_and(|c| c.client == client) {
            self.stop_motion("the commanding client disconnected");
        }
        if let Some(clock) = &mut self.sim_clock
            && clock
                .latest
                .is_some_and(|(_, publisher)| publisher == client)
        {
            clock.latest = None;
            self.stop_motion("the simulator publishing /clock disconnected");
        }
    }

    /// Handle one text message from `client`.
    pub fn handle_text(&mut self, client: ClientId, text: &str, now: Instant) -> Flow {
        let op = match Op::parse(text) {
            Ok(op) => op,
            Err(e) => {
                let authed = self.clients.get(&client).is_some_and(|c| c.authed);
                self.status(
                    client,
                    Level::Error,
                    e.id.as_deref(),
                    format!("refused: {e}"),
                );
                return if authed { Flow::Continue } else { Flow::Close };
            }
        };
        self.handle_op(client, op, now)
    }

    /// Handle one parsed operation from `client`.
    pub fn handle_op(&mut self, client: ClientId, op: Op, wall: Instant) -> Flow {
        let now = self.clock(wall);
        let Some(c) = self.clients.get_mut(&client) else {
            return Flow::Close;
        };
        if !c.authed {
            if let Op::Auth { mac } = &op
                && Some(mac.as_str()) == self.config.token.as_deref()
            {
                c.authed = true;
                return Flow::Continue;
            }
            let why = if matches!(op, Op::Auth { .. }) {
                "authentication failed: wrong token"
            } else {
                "authenticate first: this server needs the auth op with the token in `mac`"
            };
            self.status(client, Level::Error, op.id(), why);
            return Flow::Close;
        }
        match op {
            Op::SetLevel { level, .. } => c.level = level,
            // Topics stay known once advertised, as their types do.
            Op::Auth { .. } | Op::Status { .. } | Op::Unadvertise { .. } => {}
            Op::Unsupported { id, op, reason } => {
                self.status(
                    client,
                    Level::Error,
                    id.as_deref(),
                    format!("op {op:?} refused: {reason}"),
                );
            }
            Op::Advertise {
                id,
                topic,
                msg_type,
            } => self.advertise(client, id.as_deref(), &topic, &msg_type),
            Op::Subscribe {
                id,
                topic,
                msg_type,
                throttle_rate_ms,
                queue_length,
            } => {
                if let (Some(ty), Some(known)) = (&msg_type, self.topic_types.get(&topic))
                    && !same_type(ty, known)
                {
                    let msg =
                        format!("subscribe to {topic} refused: its type is {known}, not {ty}");
                    self.status(client, Level::Error, id.as_deref(), msg);
                    return Flow::Continue;
                }
                c.outbox.subscribe(
                    &topic,
                    id.as_deref(),
                    queue_length,
                    Duration::from_millis(throttle_rate_ms),
                );
                // The flags are latched, as ROS latches state topics: a new subscriber gets
                // the current value at once rather than within the second.
                let flag = match topic.as_str() {
                    topics::ESTOP_STATE => Some(self.gate.estopped()),
                    topics::ARMED_STATE => Some(self.gate.armed()),
                    _ => None,
                };
                if let Some(flag) = flag {
                    let text = json!({"op": "publish", "topic": topic, "msg": {"data": flag}});
                    c.outbox.publish(&topic, &Arc::from(text.to_string()));
                }
            }
            Op::Unsubscribe { id, topic } => {
                c.outbox.unsubscribe(&topic, id.as_deref());
            }
            Op::Publish { id, topic, msg } => {
                self.publish_from(client, id.as_deref(), &topic, msg, now, wall);
            }
            Op::CallService { id, service, args } => self.call_service(client, id, &service, &args),
            Op::AdvertiseService {
                id,
                service,
                service_type,
            } => self.advertise_service(client, id.as_deref(), service, service_type),
            Op::UnadvertiseService { service, .. } => {
                if self
                    .services
                    .get(&service)
                    .is_some_and(|(p, _)| *p == client)
                {
                    self.services.remove(&service);
                }
            }
            Op::ServiceResponse {
                id, values, result, ..
            } => self.service_response(client, id.as_deref().unwrap_or_default(), values, result),
        }
        Flow::Continue
    }

    fn advertise_service(
        &mut self,
        client: ClientId,
        id: Option<&str>,
        service: String,
        service_type: String,
    ) {
        if OWN_SERVICES.iter().any(|(s, _)| *s == service) {
            let msg = format!("{service} is the server's own service and cannot be taken over");
            self.status(client, Level::Error, id, msg);
        } else {
            self.services.insert(service, (client, service_type));
        }
    }

    /// A provider's answer, routed back to the caller under the caller's id.
    fn service_response(&mut self, client: ClientId, key: &str, values: Value, result: bool) {
        match self.pending.remove(key) {
            Some(call) if call.provider == client => {
                let answer = Op::ServiceResponse {
                    id: call.caller_id,
                    service: call.service,
                    values,
                    result,
                };
                self.send(call.caller, &answer);
            }
            Some(call) => {
                self.pending.insert(key.to_owned(), call);
                self.status(
                    client,
                    Level::Error,
                    Some(key),
                    "service_response for a call made to another provider",
                );
            }
            None => {
                self.status(
                    client,
                    Level::Warning,
                    Some(key),
                    "service_response for no pending call",
                );
            }
        }
    }

    fn advertise(&mut self, client: ClientId, id: Option<&str>, topic: &str, msg_type: &str) {
        match self.topic_types.get(topic) {
            Some(known) if !same_type(known, msg_type) => {
                let msg = format!("advertise {topic} refused: its type is {known}, not {msg_type}");
                self.status(client, Level::Error, id, msg);
            }
            Some(_) => {}
            None => {
                self.topic_types
                    .insert(topic.to_owned(), msg_type.to_owned());
            }
        }
    }

    /// A `publish` from a client.
    fn publish_from(
        &mut self,
        client: ClientId,
        id: Option<&str>,
        topic: &str,
        msg: Value,
        now: Instant,
        wall: Instant,
    ) {
        if !self.topic_types.contains_key(topic) {
            let text =
                format!("publish on {topic} refused: advertise it first (its type is unknown)");
            self.status(client, Level::Error, id, text);
            return;
        }
        let field = Field::root("msg", &msg);
        match topic {
            t if topics::COMMAND_TOPICS.contains(&t) => {
                self.command(client, id, topic, msg, now, wall);
            }
            topics::CLOCK => match messages::read_clock(&field) {
                Ok(stamp) => self.set_clock(client, id, stamp, &msg),
                Err(e) => self.refuse(client, id, topic, &e.to_string()),
            },
            topics::HEARTBEAT => match messages::read_uint64(&field) {
                Ok(_) => {
                    if let Some(c) = self.clients.get_mut(&client) {
                        c.last_heartbeat = Some(Beat { clock: now, wall });
                    }
                    self.relay(topic, &msg);
                }
                Err(e) => self.refuse(client, id, topic, &e.to_string()),
            },
            topics::EE_STATE
            | topics::GRIPPER_STATE
            | topics::ESTOP_STATE
            | topics::ARMED_STATE
                if self.sim.is_some() =>
            {
                let why = "the built-in simulated robot publishes the robot's state; start `umr robot --no-sim` to let another process be the robot";
                self.refuse(client, id, topic, why);
            }
            topics::EE_STATE => match PoseStamped::read(&field) {
                Ok(state) => {
                    self.gate.set_robot_pose(state.pose, &state.header.frame_id);
                    self.robot_pose_at = Some(now);
                    self.relay(topic, &msg);
                }
                Err(e) => self.refuse(client, id, topic, &e.to_string()),
            },
            topics::GRIPPER_STATE => match messages::read_float64(&field) {
                Ok(_) => self.relay(topic, &msg),
                Err(e) => self.refuse(client, id, topic, &e.to_string()),
            },
            topics::ESTOP_STATE => match messages::read_bool(&field) {
                Ok(true) if !self.gate.estopped() => self.estop("the robot reported its e-stop"),
                Ok(_) => {}
                Err(e) => self.refuse(client, id, topic, &e.to_string()),
            },
            topics::ARMED_STATE => match messages::read_bool(&field) {
                Ok(false) if self.gate.armed() => {
                    let _ = self.gate.set_armed(false);
                    self.stop_motion("the robot reported it is disarmed");
                }
                Ok(_) => {}
                Err(e) => self.refuse(client, id, topic, &e.to_string()),
            },
            _ => self.relay(topic, &msg),
        }
    }

    /// A message on a command topic: through the gate or refused.
    fn command(
        &mut self,
        client: ClientId,
        id: Option<&str>,
        topic: &str,
        msg: Value,
        now: Instant,
        wall: Instant,
    ) {
        let admitted = match self.gate.admit(topic, &msg) {
            Ok(a) => a,
            Err(refusal) => {
                self.refuse(client, id, topic, &refusal.to_string());
                return;
            }
        };
        if matches!(admitted, Admitted::Stop) {
            self.stats.admitted += 1;
            self.stop_motion("stop requested");
            return;
        }
        if !self.may_command(client, id, topic, now, wall) {
            return;
        }
        self.stats.admitted += 1;
        let until = |duration_s: f64| Some(now + Duration::from_secs_f64(duration_s.max(0.0)));
        let relayed = match admitted {
            Admitted::Stop => return,
            Admitted::EeTrajectory(traj) => {
                let end = until(traj.points.last().map_or(0.0, |p| p.time_s));
                self.commander = Some(Commander { client, until: end });
                if let Some(sim) = &mut self.sim {
                    sim.follow(traj.points);
                }
                msg
            }
            Admitted::GripperTrajectory(traj) => {
                let end = until(traj.points.last().map_or(0.0, |p| p.time_s));
                let longer = match self.commander {
                    Some(Commander {
                        client: c,
                        until: Some(u),
                    }) if c == client => end.max(Some(u)),
                    _ => end,
                };
                self.commander = Some(Commander {
                    client,
                    until: longer,
                });
                if let Some(sim) = &mut self.sim {
                    sim.follow_gripper(traj.points);
                }
                msg
            }
            Admitted::Teleop(target) => {
                self.commander = Some(Commander {
                    client,
                    until: None,
                });
                if let Some(sim) = &mut self.sim {
                    sim.teleop(target.pose);
                    target.to_json()
                } else {
                    // The robot behind the gate gets the target one control period's step at a
                    // time (from the tick), never the jump.
                    let commanded = self
                        .teleop
                        .as_ref()
                        .map(|t| t.commanded)
                        .or_else(|| self.gate.robot_pose().copied())
                        .unwrap_or(target.pose);
                    self.teleop = Some(TeleopStream {
                        target: target.pose,
                        commanded,
                        frame_id: target.header.frame_id,
                    });
                    return;
                }
            }
        };
        self.relay(topic, &relayed);
    }

    /// A `/clock` from `client`: with `use_sim_time` it sets the hub's time (never back);
    /// relayed either way.
    fn set_clock(&mut self, client: ClientId, id: Option<&str>, stamp: Stamp, msg: &Value) {
        if !(stamp.seconds.is_finite() && stamp.seconds >= 0.0) {
            self.refuse(client, id, topics::CLOCK, "the clock must not be negative");
            return;
        }
        let t = Duration::from_secs_f64(stamp.seconds);
        if let Some(clock) = &mut self.sim_clock {
            match clock.latest {
                Some((latest, _)) if t < latest => {
                    let why = format!(
                        "the clock went back from {:.3} s to {:.3} s: simulated time must never go back (continue it across episodes)",
                        latest.as_secs_f64(),
                        t.as_secs_f64()
                    );
                    self.refuse(client, id, topics::CLOCK, &why);
                    return;
                }
                _ => clock.latest = Some((t, client)),
            }
        }
        self.relay(topics::CLOCK, msg);
    }

    /// Whether `client` may command now: a fresh heartbeat, a robot that still reports (behind
    /// the gate), and no other client's motion under way; refuses otherwise.
    fn may_command(
        &mut self,
        client: ClientId,
        id: Option<&str>,
        topic: &str,
        now: Instant,
        wall: Instant,
    ) -> bool {
        if self.sim_clock.as_ref().is_some_and(|c| c.latest.is_none()) {
            let why = format!(
                "no {} from the simulator yet: `umr robot --use-sim-time` runs on the simulated time it publishes",
                topics::CLOCK
            );
            self.refuse(client, id, topic, &why);
            return false;
        }
        let timeout = self.config.heartbeat_timeout;
        let fresh = self
            .clients
            .get(&client)
            .and_then(|c| c.last_heartbeat)
            .is_some_and(|beat| beat.fresh(now, wall, timeout));
        if !fresh {
            let why = format!(
                "no heartbeat on {} from this client in the last {} ms: publish it at 10 Hz or more while commanding",
                topics::HEARTBEAT,
                self.config.heartbeat_timeout.as_millis()
            );
            self.refuse(client, id, topic, &why);
            return false;
        }
        if self.sim.is_none()
            && let Some(age) = self
                .robot_pose_at
                .map(|t| now.saturating_duration_since(t))
                .filter(|age| *age > MAX_ROBOT_POSE_AGE)
        {
            let why = format!(
                "the robot's last /umr/ee_state is {} ms old (more than {} ms): is the robot still there?",
                age.as_millis(),
                MAX_ROBOT_POSE_AGE.as_millis()
            );
            self.refuse(client, id, topic, &why);
            return false;
        }
        if let Some(c) = self.commander
            && c.client != client
            && self.motion_active(now)
        {
            self.refuse(
                client,
                id,
                topic,
                "another client is commanding the robot; stop it first",
            );
            return false;
        }
        true
    }

    /// Whether the current commander's motion is still under way.
    fn motion_active(&self, now: Instant) -> bool {
        match self.commander {
            None => false,
            Some(Commander { until: None, .. }) => true,
            Some(Commander { until: Some(u), .. }) => {
                now < u || self.sim.as_ref().is_some_and(SimRobot::moving)
            }
        }
    }

    fn refuse(&mut self, client: ClientId, id: Option<&str>, topic: &str, why: &str) {
        self.stats.refused += 1;
        self.status(client, Level::Error, id, format!("refused {topic}: {why}"));
    }

    /// Stop all motion: the simulated robot holds, an external robot gets an empty trajectory.
    fn stop_motion(&mut self, reason: &str) {
        self.stats.stops += 1;
        self.teleop = None;
        if let Some(sim) = &mut self.sim {
            sim.hold();
        }
        let stop = EeTrajectoryMsg {
            header: Header {
                stamp: Stamp { seconds: 0.0 },
                frame_id: String::new(),
            },
            points: Vec::new(),
        };
        self.relay(topics::EE_TRAJECTORY, &stop.to_json());
        if let Some(c) = self.commander.take() {
            self.status(
                c.client,
                Level::Warning,
                None,
                format!("motion stopped: {reason}"),
            );
        }
    }

    fn estop(&mut self, reason: &str) {
        self.gate.estop();
        if let Some(sim) = &mut self.sim {
            sim.estop();
        }
        self.stop_motion(reason);
        self.publish_flags(Instant::now());
    }

    /// Send a message on `topic` to every subscription.
    fn relay(&mut self, topic: &str, msg: &Value) {
        self.stats.published += 1;
        let text: Arc<str> =
            Arc::from(json!({"op": "publish", "topic": topic, "msg": msg}).to_string());
        for c in self.clients.values().filter(|c| c.authed) {
            c.outbox.publish(topic, &text);
        }
    }

    fn call_service(&mut self, client: ClientId, id: Option<String>, service: &str, args: &Value) {
        let field = Field::root("args", args);
        let own: Option<Result<Value, String>> = match service {
            topics::ARM => Some(match messages::read_bool(&field) {
                Ok(arm) => {
                    let result = self.gate.set_armed(arm).map_err(|e| e.to_string());
                    if let (Ok(()), Some(sim)) = (&result, &mut self.sim) {
                        let _ = sim.set_armed(arm);
                    }
                    if !arm {
                        self.stop_motion("disarmed");
                    }
                    self.publish_flags(Instant::now());
                    Ok(match result {
                        Ok(()) => {
                            json!({"success": true, "message": if arm { "armed" } else { "disarmed" }})
                        }
                        Err(e) => json!({"success": false, "message": e}),
                    })
                }
                Err(e) => Err(e.to_string()),
            }),
            topics::ESTOP => {
                self.estop("e-stop");
                Some(Ok(json!({"success": true, "message": "e-stop latched"})))
            }
            topics::CLEAR_ESTOP => {
                self.gate.clear_estop();
                if let Some(sim) = &mut self.sim {
                    sim.clear_estop();
                }
                self.publish_flags(Instant::now());
                Some(Ok(
                    json!({"success": true, "message": "e-stop released; the robot is disarmed"}),
                ))
            }
            topics::GET_TIME => {
                // ROS 2's `sec`/`nanosec`, and ROS 1's `secs`/`nsecs` too: roslibpy's `get_time`
                // reads only the latter.
                let mut time = Stamp {
                    seconds: self.stamp_s(),
                }
                .to_json();
                time["secs"] = time["sec"].clone();
                time["nsecs"] = time["nanosec"].clone();
                Some(Ok(json!({ "time": time })))
            }
            _ => None,
        };
        match own {
            Some(Ok(values)) => {
                let answer = Op::ServiceResponse {
                    id,
                    service: service.to_owned(),
                    values,
                    result: true,
                };
                self.send(client, &answer);
            }
            Some(Err(why)) => self.service_failure(client, id.as_deref(), service, &why),
            None => match self.services.get(service) {
                Some((provider, _)) => {
                    let provider = *provider;
                    let key = format!("umr_call_{}", self.next_call);
                    self.next_call += 1;
                    let forward = Op::CallService {
                        id: Some(key.clone()),
                        service: service.to_owned(),
                        args: args.clone(),
                    };
                    self.pending.insert(
                        key,
                        PendingCall {
                            caller: client,
                            caller_id: id,
                            service: service.to_owned(),
                            provider,
                        },
                    );
                    self.send(provider, &forward);
                }
                None => {
                    self.service_failure(
                        client,
                        id.as_deref(),
                        service,
                        &format!("service {service} does not exist"),
                    );
                }
            },
        }
    }

    fn service_failure(&mut self, client: ClientId, id: Option<&str>, service: &str, why: &str) {
        self.status(
            client,
            Level::Error,
            id,
            format!("call_service {service}: {why}"),
        );
        let answer = Op::ServiceResponse {
            id: id.map(str::to_owned),
            service: service.to_owned(),
            values: Value::String(why.to_owned()),
            result: false,
        };
        self.send(client, &answer);
    }

    fn send(&self, client: ClientId, op: &Op) {
        if let Some(c) = self.clients.get(&client) {
            c.outbox.reply(Arc::from(op.to_text()));
        }
    }

    fn status(&self, client: ClientId, level: Level, id: Option<&str>, msg: impl Into<String>) {
        if let Some(c) = self.clients.get(&client)
            && level != Level::None
            && level <= c.level.max(Level::Error)
        {
            c.outbox
                .reply(Arc::from(Op::status(level, id, msg).to_text()));
        }
    }

    /// Publish the e-stop and armed flags (on change and every second).
    fn publish_flags(&mut self, now: Instant) {
        let flags = (self.gate.estopped(), self.gate.armed());
        self.last_flags_sent = Some((now, flags.0, flags.1));
        self.relay(topics::ESTOP_STATE, &json!({"data": flags.0}));
        self.relay(topics::ARMED_STATE, &json!({"data": flags.1}));
    }

    /// One control period: step the simulated robot, run the watchdog, publish state.
    pub fn tick(&mut self, wall: Instant) {
        let now = self.clock(wall);
        if self.sim_clock.is_some() && self.last_tick.is_some_and(|t| t >= now) {
            // Simulated time stands still between `/clock`s: nothing to step or time out.
            self.publish_flags_if_due(wall);
            return;
        }
        let dt_s = self
            .last_tick
            .map_or(self.config.control_period.as_secs_f64(), |t| {
                now.saturating_duration_since(t).as_secs_f64()
            })
            .min(0.1);
        self.last_tick = Some(now);
        if let Some(c) = self.commander {
            let timeout = self.config.heartbeat_timeout;
            let alive = self
                .clients
                .get(&c.client)
                .and_then(|cl| cl.last_heartbeat)
                .is_some_and(|beat| beat.fresh(now, wall, timeout));
            if !self.motion_active(now) {
                self.commander = None;
            } else if !alive {
                self.stop_motion("the commanding client's heartbeat stopped");
            }
        }
        if let Some(stream) = &mut self.teleop {
            stream.commanded =
                teleop_step(&stream.commanded, &stream.target, dt_s, self.gate.limits());
            let step = PoseStamped {
                header: Header {
                    stamp: Stamp { seconds: 0.0 },
                    frame_id: stream.frame_id.clone(),
                },
                pose: stream.commanded,
            };
            self.relay(topics::TELEOP_TARGET, &step.to_json());
        }
        if let Some(sim) = &mut self.sim {
            sim.step(dt_s);
            let pose = sim.base_from_ee();
            let gripper = sim.gripper();
            self.gate.set_robot_pose(pose, SIM_FRAME);
            let state = PoseStamped {
                header: Header {
                    stamp: Stamp {
                        seconds: self.stamp_s(),
                    },
                    frame_id: SIM_FRAME.to_owned(),
                },
                pose,
            };
            self.relay(topics::EE_STATE, &state.to_json());
            self.relay(topics::GRIPPER_STATE, &json!({"data": gripper}));
        }
        self.publish_flags_if_due(wall);
    }

    /// Publish the flags when they changed or a wall-clock second went by.
    fn publish_flags_if_due(&mut self, wall: Instant) {
        let flags = (self.gate.estopped(), self.gate.armed());
        let due = match self.last_flags_sent {
            None => true,
            Some((t, e, a)) => {
                (e, a) != flags || wall.saturating_duration_since(t) >= Duration::from_secs(1)
            }
        };
        if due {
            self.publish_flags(wall);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use umr_core::robot::messages::EePoint;

    fn hub() -> (Hub, ClientId, Arc<Outbox>) {
        let mut hub = Hub::new(ServerConfig::default());
        let (client, outbox) = hub.connect();
        (hub, client, outbox)
    }

    fn texts(outbox: &Outbox) -> Vec<String> {
        outbox
            .take(Instant::now())
            .0
            .iter()
            .map(ToString::to_string)
            .collect()
    }

    /// 10 cm along x over 2 s, from the simulated robot's pose.
    fn slow_line(hub: &Hub) -> String {
        let start = hub.sim().unwrap().base_from_ee();
        let msg = EeTrajectoryMsg {
            header: Header {
                stamp: Stamp { seconds: 0.0 },
                frame_id: SIM_FRAME.into(),
            },
            points: (0..=20)
                .map(|i| EePoint {
                    time_s: 0.1 * f64::from(i),
                    pose: umr_core::geometry::Pose::translation(0.005 * f64::from(i), 0.0, 0.0)
                        * start,
                })
                .collect(),
        };
        json!({"op": "publish", "topic": topics::EE_TRAJECTORY, "msg": msg.to_json()}).to_string()
    }

    fn arm(hub: &mut Hub, client: ClientId, t: Instant) {
        let call = json!({"op": "call_service", "service": topics::ARM, "args": {"data": true}, "id": "a"});
        hub.handle_text(client, &call.to_string(), t);
    }

    fn beat(hub: &mut Hub, client: ClientId, t: Instant) {
        hub.handle_text(
            client,
            &json!({"op": "publish", "topic": topics::HEARTBEAT, "msg": {"data": 1}}).to_string(),
            t,
        );
    }

    #[test]
    fn motion_stops_at_the_first_control_step_after_the_heartbeat_timeout() {
        let (mut hub, client, outbox) = hub();
        hub.handle_text(
            client,
            r#"{"op":"set_level","level":"warning"}"#,
            Instant::now(),
        );
        let t0 = Instant::now();
        arm(&mut hub, client, t0);
        beat(&mut hub, client, t0);
        let line = slow_line(&hub);
        hub.handle_text(client, &line, t0);
        assert_eq!(hub.stats().admitted, 1, "{:?}", texts(&outbox));
        let mut t = t0;
        for _ in 0..10 {
            t += Duration::from_millis(10);
            hub.tick(t);
        }
        assert_eq!(hub.stats().stops, 0, "still within 100 ms of the heartbeat");
        let x_moving = hub.sim().unwrap().base_from_ee().translation.vector.x;
        t += Duration::from_millis(10);
        hub.tick(t);
        assert_eq!(
            hub.stats().stops,
            1,
            "stopped 110 ms after the last heartbeat"
        );
        let x_stopped = hub.sim().unwrap().base_from_ee().translation.vector.x;
        for _ in 0..20 {
            t += Duration::from_millis(10);
            hub.tick(t);
        }
        assert!((hub.sim().unwrap().base_from_ee().translation.vector.x - x_stopped).abs() < 1e-15);
        assert!(x_stopped >= x_moving);
        assert!(
            texts(&outbox)
                .iter()
                .any(|m| m.contains("motion stopped: the commanding client's heartbeat stopped"))
        );
    }

    #[test]
    fn a_command_without_a_fresh_heartbeat_or_from_a_second_client_is_refused() {
        let (mut hub, client, outbox) = hub();
        hub.handle_text(
            client,
            r#"{"op":"set_level","level":"info"}"#,
            Instant::now(),
        );
        let t0 = Instant::now();
        arm(&mut hub, client, t0);
        let line = slow_line(&hub);
        hub.handle_text(client, &line, t0);
        assert!(texts(&outbox).iter().any(|m| m.contains("no heartbeat")));
        beat(&mut hub, client, t0);
        hub.handle_text(client, &line, t0 + Duration::from_millis(150));
        assert!(
            texts(&outbox).iter().any(|m| m.contains("no heartbeat")),
            "a heartbeat 150 ms old is stale"
        );
        hub.handle_text(client, &line, t0 + Duration::from_millis(50));
        assert_eq!(hub.stats().admitted, 1);

        let (other, other_box) = hub.connect();
        beat(&mut hub, other, t0 + Duration::from_millis(60));
        hub.handle_text(other, &line, t0 + Duration::from_millis(60));
        assert!(
            texts(&other_box)
                .iter()
                .any(|m| m.contains("another client is commanding"))
        );
        hub.disconnect(client);
        assert_eq!(
            hub.stats().stops,
            1,
            "the commander's disconnect stops the motion"
        );
        assert!(!hub.sim().unwrap().moving());
    }

    #[test]
    fn service_calls_are_routed_to_their_provider_and_fail_when_it_leaves() {
        let (mut hub, caller, caller_box) = hub();
        let (provider, provider_box) = hub.connect();
        let now = Instant::now();
        hub.handle_text(provider, r#"{"op":"advertise_service","service":"/add","type":"example_interfaces/srv/AddTwoInts"}"#, now);
        hub.handle_text(
            caller,
            r#"{"op":"call_service","service":"/add","id":"mine","args":{"a":1,"b":2}}"#,
            now,
        );
        let forwarded = texts(&provider_box);
        let call: Value = serde_json::from_str(&forwarded[0]).unwrap();
        assert_eq!(call["args"]["a"], 1);
        let answer = json!({"op": "service_response", "service": "/add", "id": call["id"], "values": {"sum": 3}, "result": true});
        hub.handle_text(provider, &answer.to_string(), now);
        let got: Value = serde_json::from_str(&texts(&caller_box)[0]).unwrap();
        assert_eq!(
            (got["id"].as_str(), got["values"]["sum"].as_i64()),
            (Some("mine"), Some(3))
        );

        hub.handle_text(
            caller,
            r#"{"op":"call_service","service":"/add","id":"second"}"#,
            now,
        );
        hub.disconnect(provider);
        let failed = texts(&caller_box);
        assert!(
            failed
                .iter()
                .any(|m| m.contains("\"result\":false") && m.contains("second")),
            "{failed:?}"
        );
        hub.handle_text(
            caller,
            r#"{"op":"advertise_service","service":"/umr/estop","type":"std_srvs/srv/Trigger"}"#,
            now,
        );
        assert!(
            texts(&caller_box)
                .iter()
                .any(|m| m.contains("cannot be taken over"))
        );
    }

    #[test]
    fn a_robot_behind_the_gate_gets_teleop_as_rate_limited_steps_and_a_stale_pose_refuses_motion() {
        let mut hub = Hub::new(ServerConfig {
            simulate: false,
            ..ServerConfig::default()
        });
        let (robot, robot_box) = hub.connect();
        let (app, app_box) = hub.connect();
        let t0 = Instant::now();
        hub.handle_text(
            robot,
            &json!({"op": "subscribe", "topic": topics::TELEOP_TARGET, "queue_length": 1000})
                .to_string(),
            t0,
        );
        let home = umr_core::geometry::Pose::translation(0.4, 0.0, 0.3);
        let state = PoseStamped {
            header: Header {
                stamp: Stamp { seconds: 0.0 },
                frame_id: "base".into(),
            },
            pose: home,
        };
        hub.handle_text(
            robot,
            &json!({"op": "publish", "topic": topics::EE_STATE, "msg": state.to_json()})
                .to_string(),
            t0,
        );
        arm(&mut hub, app, t0);
        beat(&mut hub, app, t0);
        let target = PoseStamped {
            pose: umr_core::geometry::Pose::translation(0.5, 0.0, 0.3),
            ..state.clone()
        };
        hub.handle_text(
            app,
            &json!({"op": "publish", "topic": topics::TELEOP_TARGET, "msg": target.to_json()})
                .to_string(),
            t0,
        );
        assert_eq!(hub.stats().admitted, 1, "{:?}", texts(&app_box));
        assert!(
            texts(&robot_box)
                .iter()
                .all(|m| !m.contains("teleop_target")),
            "never the jump"
        );
        let mut t = t0;
        let mut x = 0.4;
        for _ in 0..8 {
            t += Duration::from_millis(10);
            beat(&mut hub, app, t);
            hub.tick(t);
            let sent = texts(&robot_box);
            let last: Value =
                serde_json::from_str(sent.iter().rfind(|m| m.contains("teleop_target")).unwrap())
                    .unwrap();
            let next_x = last["msg"]["pose"]["position"]["x"].as_f64().unwrap();
            assert!(
                (next_x - x - 0.0025).abs() < 1e-9,
                "one 0.25 m/s step per 10 ms: {x} -> {next_x}"
            );
            x = next_x;
        }
        // The robot stops reporting: after 500 ms, no new motion is admitted.
        let late = t + Duration::from_millis(600);
        beat(&mut hub, app, late);
        let trajectory = EeTrajectoryMsg {
            header: Header {
                stamp: Stamp { seconds: 0.0 },
                frame_id: "base".into(),
            },
            points: vec![
                EePoint {
                    time_s: 0.0,
                    pose: home,
                },
                EePoint {
                    time_s: 1.0,
                    pose: home,
                },
            ],
        };
        hub.handle_text(
            app,
            &json!({"op": "publish", "topic": topics::EE_TRAJECTORY, "msg": trajectory.to_json()})
                .to_string(),
            late,
        );
        assert!(texts(&app_box).iter().any(|m| m.contains("ms old")));
    }

    fn clock(hub: &mut Hub, client: ClientId, seconds: f64, wall: Instant) {
        let msg = json!({"op": "publish", "topic": topics::CLOCK, "msg": {"clock": Stamp { seconds }.to_json()}});
        hub.handle_text(client, &msg.to_string(), wall);
    }

    /// A publish of an Ee trajectory from `home` along x: `steps` steps of `step_m`, 0.1 s each.
    fn line_command(home: &umr_core::geometry::Pose, steps: u32, step_m: f64) -> String {
        let trajectory = EeTrajectoryMsg {
            header: Header {
                stamp: Stamp { seconds: 0.0 },
                frame_id: "world".into(),
            },
            points: (0..=steps)
                .map(|i| EePoint {
                    time_s: 0.1 * f64::from(i),
                    pose: umr_core::geometry::Pose::translation(step_m * f64::from(i), 0.0, 0.0)
                        * *home,
                })
                .collect(),
        };
        json!({"op": "publish", "topic": topics::EE_TRAJECTORY, "msg": trajectory.to_json()})
            .to_string()
    }

    #[test]
    fn with_sim_time_the_watchdog_and_the_motion_follow_the_simulators_clock() {
        let mut hub = Hub::new(ServerConfig {
            simulate: false,
            use_sim_time: true,
            ..ServerConfig::default()
        });
        let (robot, robot_box) = hub.connect();
        let (app, app_box) = hub.connect();
        let wall0 = Instant::now();
        for (who, level) in [(app, "warning"), (robot, "error")] {
            let set = json!({"op": "set_level", "level": level}).to_string();
            hub.handle_text(who, &set, wall0);
        }
        let subscribe = json!({"op": "subscribe", "topic": topics::EE_TRAJECTORY}).to_string();
        hub.handle_text(robot, &subscribe, wall0);
        let home = umr_core::geometry::Pose::translation(0.0, 0.0, 1.0);
        let state = PoseStamped {
            header: Header {
                stamp: Stamp { seconds: 0.0 },
                frame_id: "world".into(),
            },
            pose: home,
        };
        let publish_state = |hub: &mut Hub, wall: Instant| {
            let msg = json!({"op": "publish", "topic": topics::EE_STATE, "msg": state.to_json()});
            hub.handle_text(robot, &msg.to_string(), wall);
        };
        publish_state(&mut hub, wall0);
        arm(&mut hub, app, wall0);
        beat(&mut hub, app, wall0);
        let command = line_command(&home, 10, 0.002);
        hub.handle_text(app, &command, wall0);
        assert!(
            texts(&app_box).iter().any(|m| m.contains("no /clock")),
            "commands wait for the simulator's clock"
        );
        assert_eq!(hub.stats().admitted, 0);

        clock(&mut hub, robot, 10.0, wall0);
        publish_state(&mut hub, wall0);
        beat(&mut hub, app, wall0);
        hub.handle_text(app, &command, wall0);
        assert_eq!(hub.stats().admitted, 1, "{:?}", texts(&app_box));
        // The simulator renders slowly: two wall seconds go by while its clock stands still.
        let mut wall = wall0;
        for _ in 0..200 {
            wall += Duration::from_millis(10);
            hub.tick(wall);
        }
        assert_eq!(hub.stats().stops, 0, "no simulated time went by");
        // 50 ms of simulated time past the last heartbeat: still fine; 110 ms: stopped.
        clock(&mut hub, robot, 10.05, wall);
        publish_state(&mut hub, wall);
        hub.tick(wall);
        assert_eq!(hub.stats().stops, 0);
        clock(&mut hub, robot, 10.11, wall);
        hub.tick(wall);
        assert_eq!(hub.stats().stops, 1, "{:?}", texts(&app_box));
        let to_robot = texts(&robot_box);
        assert!(
            to_robot
                .iter()
                .any(|m| m.contains("ee_trajectory") && m.contains("\"points\":[]")),
            "the robot is told to stop: {to_robot:?}"
        );

        // The clock must not go back.
        clock(&mut hub, robot, 9.0, wall);
        assert!(texts(&robot_box).iter().any(|m| m.contains("went back")));
        assert_eq!(hub.sim_time_s(), Some(10.11));

        // get_time answers the simulated time.
        let call = json!({"op": "call_service", "service": topics::GET_TIME, "id": "t"});
        hub.handle_text(app, &call.to_string(), wall);
        let answers = texts(&app_box);
        let time: Value =
            serde_json::from_str(answers.iter().rfind(|m| m.contains("\"t\"")).unwrap()).unwrap();
        assert_eq!(time["values"]["time"]["sec"], 10);

        // The simulator leaves: commands wait for a clock again.
        hub.disconnect(robot);
        assert_eq!(hub.sim_time_s(), None);
        beat(&mut hub, app, wall);
        hub.handle_text(app, &command, wall);
        assert!(texts(&app_box).iter().any(|m| m.contains("no /clock")));
    }

    #[test]
    fn with_sim_time_beats_on_time_survive_a_burst_of_the_simulators_clock() {
        let mut hub = Hub::new(ServerConfig {
            simulate: false,
            use_sim_time: true,
            ..ServerConfig::default()
        });
        let (robot, _robot_box) = hub.connect();
        let (app, app_box) = hub.connect();
        let wall0 = Instant::now();
        let home = umr_core::geometry::Pose::translation(0.0, 0.0, 1.0);
        let state = json!({"op": "publish", "topic": topics::EE_STATE, "msg": PoseStamped {
            header: Header { stamp: Stamp { seconds: 0.0 }, frame_id: "world".into() },
            pose: home,
        }.to_json()})
        .to_string();
        clock(&mut hub, robot, 10.0, wall0);
        hub.handle_text(robot, &state, wall0);
        arm(&mut hub, app, wall0);
        beat(&mut hub, app, wall0);
        let command = line_command(&home, 20, 0.001);
        hub.handle_text(app, &command, wall0);
        assert_eq!(hub.stats().admitted, 1, "{:?}", texts(&app_box));
        // The driver beats every 50 ms of wall time; the simulator's clock messages stall for
        // 200 ms and then arrive at once, 200 ms of simulated time later than the last beat's.
        let mut wall = wall0;
        for _ in 0..4 {
            wall += Duration::from_millis(50);
            beat(&mut hub, app, wall);
            hub.tick(wall);
        }
        for k in 1..=4 {
            clock(&mut hub, robot, 10.0 + 0.05 * f64::from(k), wall);
            hub.tick(wall);
        }
        assert_eq!(
            hub.stats().stops,
            0,
            "the beats came on time: {:?}",
            texts(&app_box)
        );
        // Then the beats stop: 60 ms later on both clocks, still running; 120 ms, stopped.
        wall += Duration::from_millis(60);
        clock(&mut hub, robot, 10.26, wall);
        hub.tick(wall);
        assert_eq!(hub.stats().stops, 0);
        wall += Duration::from_millis(60);
        clock(&mut hub, robot, 10.32, wall);
        hub.tick(wall);
        assert_eq!(hub.stats().stops, 1, "{:?}", texts(&app_box));
    }
}
