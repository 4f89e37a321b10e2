//! A client's outgoing messages: one bounded queue per subscription (rosbridge's
//! `queue_length`, oldest dropped first, drops counted) released no faster than its
//! `throttle_rate`, and one bounded queue for replies (status, service responses). A slow
//! consumer therefore costs at most its queues' lengths in memory, never more.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

/// Replies kept for a client that is behind (status, service responses).
pub const REPLY_QUEUE_LENGTH: usize = 1000;

/// One subscription's queue.
#[derive(Debug)]
struct SubscriptionQueue {
    topic: String,
    id: Option<String>,
    queue: VecDeque<Arc<str>>,
    capacity: usize,
    throttle: Duration,
    last_sent: Option<Instant>,
}

#[derive(Debug, Default)]
struct State {
    replies: VecDeque<Arc<str>>,
    subscriptions: Vec<SubscriptionQueue>,
    dropped: u64,
    closed: bool,
}

/// A client's outgoing queues, shared between the hub (which fills them) and the client's
/// writer task (which drains them).
#[derive(Debug, Default)]
pub struct Outbox {
    state: Mutex<State>,
    /// Wakes the writer when something was queued.
    pub notify: tokio::sync::Notify,
}

impl Outbox {
    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Queue a reply.
    pub fn reply(&self, text: Arc<str>) {
        {
            let mut s = self.lock();
            if s.closed {
                return;
            }
            if s.replies.len() >= REPLY_QUEUE_LENGTH {
                s.replies.pop_front();
                s.dropped += 1;
            }
            s.replies.push_back(text);
        }
        self.notify.notify_one();
    }

    /// Add a subscription (a second one with the same topic and id replaces the first).
    pub fn subscribe(
        &self,
        topic: &str,
        id: Option<&str>,
        queue_length: usize,
        throttle: Duration,
    ) {
        let mut s = self.lock();
        s.subscriptions
            .retain(|q| !(q.topic == topic && q.id.as_deref() == id));
        s.subscriptions.push(SubscriptionQueue {
            topic: topic.to_owned(),
            id: id.map(str::to_owned),
            queue: VecDeque::new(),
            capacity: queue_length.max(1),
            throttle,
            last_sent: None,
        });
    }

    /// Remove the subscriptions to `topic` with `id` (all of them when `id` is `None`);
    /// whether any remain on the topic.
    pub fn unsubscribe(&self, topic: &str, id: Option<&str>) -> bool {
        let mut s = self.lock();
        s.subscriptions
            .retain(|q| !(q.topic == topic && (id.is_none() || q.id.as_deref() == id)));
        s.subscriptions.iter().any(|q| q.topic == topic)
    }

    /// Queue a published message on `topic` for every subscription to it.
    pub fn publish(&self, topic: &str, text: &Arc<str>) {
        let mut queued = false;
        {
            let mut s = self.lock();
            if s.closed {
                return;
            }
            let mut dropped = 0;
            for q in s.subscriptions.iter_mut().filter(|q| q.topic == topic) {
                if q.queue.len() >= q.capacity {
                    q.queue.pop_front();
                    dropped += 1;
                }
                q.queue.push_back(Arc::clone(text));
                queued = true;
            }
            s.dropped += dropped;
        }
        if queued {
            self.notify.notify_one();
        }
    }

    /// Take what may be sent at `now`, and when the next throttled message becomes due.
    pub fn take(&self, now: Instant) -> (Vec<Arc<str>>, Option<Instant>) {
        let mut s = self.lock();
        let mut out: Vec<Arc<str>> = s.replies.drain(..).collect();
        let mut next_due: Option<Instant> = None;
        for q in &mut s.subscriptions {
            if q.queue.is_empty() {
                continue;
            }
            if q.throttle.is_zero() {
                out.extend(q.queue.drain(..));
                continue;
            }
            let due = q.last_sent.map_or(now, |t| t + q.throttle);
            if due <= now {
                if let Some(text) = q.queue.pop_front() {
                    out.push(text);
                }
                q.last_sent = Some(now);
                if !q.queue.is_empty() {
                    next_due = Some(
                        next_due.map_or(now + q.throttle, |d: Instant| d.min(now + q.throttle)),
                    );
                }
            } else {
                next_due = Some(next_due.map_or(due, |d: Instant| d.min(due)));
            }
        }
        (out, next_due)
    }

    /// Messages dropped so far because a queue was full.
    pub fn dropped(&self) -> u64 {
        self.lock().dropped
    }

    /// Messages waiting.
    pub fn queued(&self) -> usize {
        let s = self.lock();
        s.replies.len() + s.subscriptions.iter().map(|q| q.queue.len()).sum::<usize>()
    }

    /// Stop accepting messages and wake the writer so that it ends.
    pub fn close(&self) {
        self.lock().closed = true;
        self.notify.notify_one();
    }

    /// Whether closed.
    pub fn is_closed(&self) -> bool {
        self.lock().closed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_slow_consumer_keeps_the_newest_queue_length_messages() {
        let outbox = Outbox::default();
        outbox.subscribe("/t", None, 3, Duration::ZERO);
        for i in 0..10 {
            outbox.publish("/t", &Arc::from(i.to_string()));
        }
        outbox.publish("/other", &Arc::from("x"));
        assert_eq!(outbox.dropped(), 7);
        let (sent, _) = outbox.take(Instant::now());
        assert_eq!(
            sent.iter().map(AsRef::as_ref).collect::<Vec<&str>>(),
            ["7", "8", "9"]
        );
        assert_eq!(outbox.queued(), 0);
    }

    #[test]
    fn throttled_subscriptions_release_one_message_per_period() {
        let outbox = Outbox::default();
        let period = Duration::from_millis(100);
        outbox.subscribe("/t", Some("a"), 10, period);
        for i in 0..3 {
            outbox.publish("/t", &Arc::from(i.to_string()));
        }
        let t0 = Instant::now();
        let (sent, due) = outbox.take(t0);
        assert_eq!(sent.len(), 1);
        assert_eq!(due, Some(t0 + period));
        assert!(outbox.take(t0 + Duration::from_millis(50)).0.is_empty());
        assert_eq!(outbox.take(t0 + period).0.len(), 1);
        assert!(!outbox.unsubscribe("/t", None));
        outbox.close();
        outbox.reply(Arc::from("late"));
        assert_eq!(outbox.queued(), 0);
    }
}
