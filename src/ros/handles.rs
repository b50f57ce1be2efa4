//! Publishers and subscriptions as nodes use them, whichever middleware carries them: a
//! backend supplies a [`RawPublisher`] and feeds a [`Queue`]; the typed handles here do the
//! rest (names, counts, waiting).

use super::error::RosError;
use super::msg::Message;
use std::collections::VecDeque;
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// The keep-last queue between a middleware's receive thread and the node: when full, the
/// oldest message goes, as with ROS queues.
pub(crate) struct Queue<M> {
    state: Mutex<QueueState<M>>,
    ready: Condvar,
    depth: usize,
}

struct QueueState<M> {
    items: VecDeque<M>,
    dropped: u64,
    errors: u64,
    last_error: Option<String>,
}

impl<M> Queue<M> {
    /// An empty queue keeping the newest `depth` messages (at least one).
    pub(crate) fn new(depth: usize) -> Arc<Self> {
        Arc::new(Queue {
            state: Mutex::new(QueueState {
                items: VecDeque::new(),
                dropped: 0,
                errors: 0,
                last_error: None,
            }),
            ready: Condvar::new(),
            depth: depth.max(1),
        })
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, QueueState<M>> {
        // A panicking sender cannot leave the queue inconsistent: keep going.
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Queues a received message, dropping the oldest when full.
    pub(crate) fn push(&self, m: M) {
        let mut s = self.lock();
        if s.items.len() >= self.depth {
            s.items.pop_front();
            s.dropped += 1;
        }
        s.items.push_back(m);
        drop(s);
        self.ready.notify_one();
    }

    /// Records a message that arrived but could not be decoded.
    pub(crate) fn error(&self, e: String) {
        let mut s = self.lock();
        s.errors += 1;
        s.last_error = Some(e);
    }
}

/// What a middleware's publisher does; [`Publisher`] wraps one.
pub(crate) trait RawPublisher<M>: Send + Sync {
    /// Sends `msg` on `topic` (the name is for error messages).
    fn publish(&self, msg: M, topic: &str) -> Result<(), RosError>;
    /// Number of subscribers currently matched.
    fn subscriber_count(&self) -> usize;
    /// Messages dropped because a reliable subscriber had not acknowledged the earlier ones
    /// ([`super::Qos::drop_when_full`]); ROS 1 queues them in rosrust instead.
    fn dropped(&self) -> u64 {
        0
    }
}

/// A typed publisher on either middleware.
pub struct Publisher<M: Message> {
    inner: Box<dyn RawPublisher<M>>,
    topic: String,
}

impl<M: Message> Publisher<M> {
    /// A publisher on the resolved `topic` sending through `inner`.
    pub(crate) fn new(topic: String, inner: Box<dyn RawPublisher<M>>) -> Self {
        Publisher { inner, topic }
    }

    /// Sends `msg`. On ROS 1 a zero Header.stamp is replaced by the current time (rosrust).
    pub fn publish(&self, msg: M) -> Result<(), RosError> {
        self.inner.publish(msg, &self.topic)
    }

    /// The resolved topic name.
    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// Number of subscribers currently matched.
    pub fn subscriber_count(&self) -> usize {
        self.inner.subscriber_count()
    }

    /// Messages dropped so far because the send window was full of messages a reliable
    /// subscriber had not acknowledged (a subscriber too slow or gone without a word).
    pub fn dropped(&self) -> u64 {
        self.inner.dropped()
    }

    /// Waits until at least `n` subscribers are matched; false on timeout. Useful because
    /// messages sent before a subscriber connects are lost unless the topic is latched.
    pub fn wait_for_subscribers(&self, n: usize, timeout: Duration) -> bool {
        let end = Instant::now() + timeout;
        while self.subscriber_count() < n {
            if Instant::now() >= end {
                return false;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        true
    }
}

/// Whatever keeps a middleware delivering to a subscription; dropping it stops delivery
/// (rosrust unsubscribes; the ROS 2 receive thread ends).
pub(crate) type DeliveryHandle = Box<dyn Send + Sync>;

/// A typed subscription on either middleware; messages wait in a keep-last queue of the
/// subscription's depth until taken.
pub struct Subscription<M> {
    queue: Arc<Queue<M>>,
    topic: String,
    _handle: DeliveryHandle,
}

impl<M> Subscription<M> {
    /// A subscription on the resolved `topic` reading `queue`, fed while `handle` lives.
    pub(crate) fn new(topic: String, queue: Arc<Queue<M>>, handle: DeliveryHandle) -> Self {
        Subscription {
            queue,
            topic,
            _handle: handle,
        }
    }

    /// The next queued message, if any, without waiting.
    pub fn try_recv(&self) -> Option<M> {
        self.queue.lock().items.pop_front()
    }

    /// The next message, waiting up to `timeout` for one.
    pub fn recv_timeout(&self, timeout: Duration) -> Option<M> {
        let end = Instant::now() + timeout;
        let mut s = self.queue.lock();
        loop {
            if let Some(m) = s.items.pop_front() {
                return Some(m);
            }
            let now = Instant::now();
            if now >= end {
                return None;
            }
            s = self
                .queue
                .ready
                .wait_timeout(s, end - now)
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
    }

    /// Everything queued, oldest first.
    pub fn drain(&self) -> Vec<M> {
        self.queue.lock().items.drain(..).collect()
    }

    /// Messages dropped because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.queue.lock().dropped
    }

    /// Messages that arrived but could not be decoded, and the last such error.
    pub fn decode_errors(&self) -> (u64, Option<String>) {
        let s = self.queue.lock();
        (s.errors, s.last_error.clone())
    }

    /// The resolved topic name.
    pub fn topic(&self) -> &str {
        &self.topic
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assert_send_sync<T: Send + Sync>() {}

    #[test]
    fn handles_can_move_to_threads() {
        use crate::ros::msg::sensor_msgs::Image;
        assert_send_sync::<Publisher<Image>>();
        assert_send_sync::<Subscription<Image>>();
    }

    #[test]
    fn queue_keeps_the_newest() {
        let q = Queue::new(2);
        for i in 0..5 {
            q.push(i);
        }
        let s = Subscription::new("/t".into(), q.clone(), Box::new(()));
        assert_eq!(s.dropped(), 3);
        assert_eq!(s.drain(), vec![3, 4]);
        assert_eq!(s.recv_timeout(Duration::from_millis(10)), None);
        q.error("bad CDR".into());
        assert_eq!(s.decode_errors(), (1, Some("bad CDR".to_string())));
        let q2 = q.clone();
        let t = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(20));
            q2.push(7);
        });
        assert_eq!(s.recv_timeout(Duration::from_secs(5)), Some(7));
        t.join().unwrap();
    }
}
