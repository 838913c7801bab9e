//! The MQTT output: one rumqttc client on the service's tokio runtime. QoS 1 throughout,
//! a persistent session (clean_session = 0, so unacknowledged publishes are re-sent after
//! a reconnect, MQTT 3.1.1 §4.4), a retained availability topic with a last will, and
//! Home Assistant discovery re-published (retained) on every connect. The broker being
//! away costs nothing but counters: the dispatcher's `publish` never waits, the number
//! of publishes not yet acknowledged is bounded (full ⇒ dropped and counted), and the
//! connection is retried with a doubling back-off.

use std::collections::HashSet;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use rumqttc::{AsyncClient, Event, LastWill, MqttOptions, Outgoing, Packet, QoS};
use tokio::sync::watch;
use tokio::task::JoinHandle;

use super::config::MqttConfig;
use super::counters::EventCounters;
use super::discovery;

/// Why `publish` did not hand the message over.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum PublishError {
    /// `limit` publishes are waiting for the broker's acknowledgement already.
    Full,
    /// The output's task has ended (service stopping).
    Closed,
}

/// The dispatcher's end of one MQTT output.
pub struct MqttOutput {
    cfg: MqttConfig,
    client: AsyncClient,
    /// Publishes handed to the client and not yet acknowledged (events, discovery and
    /// availability alike): the bound on what a long outage can pile up.
    outstanding: Arc<AtomicU64>,
    limit: u64,
    /// Events whose discovery message the task publishes on every connect.
    known: Arc<Mutex<HashSet<String>>>,
    counters: Arc<EventCounters>,
}

impl MqttOutput {
    /// Starts the client task on `rt`. `events`: the event names known now (from the
    /// output's list and the layout); others get their discovery message on first use.
    pub fn spawn(
        cfg: &MqttConfig,
        events: &[String],
        limit: usize,
        counters: Arc<EventCounters>,
        shutdown: watch::Receiver<bool>,
        rt: &tokio::runtime::Handle,
    ) -> (MqttOutput, JoinHandle<()>) {
        let mut o = MqttOptions::new(cfg.client_id.clone(), cfg.host.clone(), cfg.port);
        o.set_keep_alive(Duration::from_secs(cfg.keep_alive_s.max(1)))
            .set_clean_session(false)
            .set_last_will(LastWill::new(
                discovery::availability_topic(cfg),
                discovery::OFFLINE,
                QoS::AtLeastOnce,
                true,
            ))
            // Re-sent publishes after a reconnect go out back to back.
            .set_pending_throttle(Duration::ZERO);
        let (client, eventloop) = AsyncClient::new(o, limit.max(1) + events.len() + 2);
        let known: Arc<Mutex<HashSet<String>>> =
            Arc::new(Mutex::new(events.iter().cloned().collect()));
        let outstanding = Arc::new(AtomicU64::new(0));
        counters.mqtt_outputs.fetch_add(1, Ordering::Relaxed);
        let task = Task {
            cfg: cfg.clone(),
            client: client.clone(),
            outstanding: outstanding.clone(),
            known: known.clone(),
            counters: counters.clone(),
        };
        let h = rt.spawn(task.run(eventloop, shutdown));
        (
            MqttOutput {
                cfg: cfg.clone(),
                client,
                outstanding,
                limit: limit.max(1) as u64,
                known,
                counters,
            },
            h,
        )
    }

    /// One activation of `event`: a QoS 1 `press` on its topic (after its discovery
    /// message, the first time this event is seen). Never waits.
    pub fn publish(&self, event: &str) -> Result<(), PublishError> {
        let first = self
            .known
            .lock()
            .map(|mut k| k.insert(event.to_string()))
            .unwrap_or(false);
        if first && self.cfg.discovery {
            let (t, p) = discovery_message(&self.cfg, event);
            self.hand_over(t, p, true)?;
        }
        self.hand_over(
            discovery::event_topic(&self.cfg, event),
            discovery::PRESS.into(),
            false,
        )
    }

    fn hand_over(&self, topic: String, payload: String, retain: bool) -> Result<(), PublishError> {
        // Counted before it is handed over: the broker's PUBACK may be processed by the
        // client task before `try_publish` even returns here.
        if self.outstanding.fetch_add(1, Ordering::AcqRel) >= self.limit {
            release(&self.outstanding);
            return Err(PublishError::Full);
        }
        match self
            .client
            .try_publish(topic, QoS::AtLeastOnce, retain, payload)
        {
            Ok(()) => Ok(()),
            Err(e) => {
                release(&self.outstanding);
                match e {
                    rumqttc::ClientError::TryRequest(_) => Err(PublishError::Full),
                    _ => Err(PublishError::Closed),
                }
            }
        }
    }

    /// Publishes not yet acknowledged by the broker.
    pub fn outstanding(&self) -> u64 {
        self.outstanding.load(Ordering::Acquire)
    }

    pub fn counters(&self) -> &EventCounters {
        &self.counters
    }
}

/// One publish fewer waiting for its acknowledgement (never below zero: a re-sent
/// publish may be acknowledged twice).
fn release(outstanding: &AtomicU64) {
    let _ = outstanding.fetch_update(Ordering::AcqRel, Ordering::Acquire, |n| {
        Some(n.saturating_sub(1))
    });
}

fn discovery_message(cfg: &MqttConfig, event: &str) -> (String, String) {
    (
        discovery::discovery_topic(cfg, event),
        discovery::trigger_config(cfg, event).to_string(),
    )
}

struct Task {
    cfg: MqttConfig,
    client: AsyncClient,
    outstanding: Arc<AtomicU64>,
    known: Arc<Mutex<HashSet<String>>>,
    counters: Arc<EventCounters>,
}

impl Task {
    async fn run(self, mut eventloop: rumqttc::EventLoop, mut shutdown: watch::Receiver<bool>) {
        let broker = format!("{}:{}", self.cfg.host, self.cfg.port);
        let min = Duration::from_millis(self.cfg.backoff_min_ms.max(1));
        let max = Duration::from_millis(self.cfg.backoff_max_ms).max(min);
        let mut backoff = min;
        let mut connected = false;
        let mut down_since_logged = false;
        loop {
            if *shutdown.borrow() {
                break;
            }
            let ev = tokio::select! {
                ev = eventloop.poll() => ev,
                _ = shutdown.changed() => break,
            };
            match ev {
                Ok(Event::Incoming(Packet::ConnAck(_))) => {
                    connected = true;
                    backoff = min;
                    self.counters.mqtt_connects.fetch_add(1, Ordering::Relaxed);
                    self.counters.mqtt_connected.fetch_add(1, Ordering::Relaxed);
                    if down_since_logged {
                        tracing::info!("events: MQTT broker {broker} reachable again");
                    } else {
                        tracing::info!("events: MQTT broker {broker} connected");
                    }
                    down_since_logged = false;
                    self.announce();
                }
                Ok(Event::Incoming(Packet::PubAck(_))) => {
                    self.counters.acked.fetch_add(1, Ordering::Relaxed);
                    release(&self.outstanding);
                }
                Ok(Event::Outgoing(Outgoing::Disconnect)) => break,
                Ok(_) => {}
                Err(e) => {
                    if connected {
                        connected = false;
                        self.counters.mqtt_connected.fetch_sub(1, Ordering::Relaxed);
                    }
                    self.counters.mqtt_failures.fetch_add(1, Ordering::Relaxed);
                    if !down_since_logged {
                        tracing::warn!(
                            "events: MQTT broker {broker}: {e}; retrying (unacknowledged \
                             publishes are kept and re-sent)"
                        );
                        down_since_logged = true;
                    }
                    tokio::select! {
                        _ = tokio::time::sleep(backoff) => {}
                        _ = shutdown.changed() => break,
                    }
                    backoff = (backoff * 2).min(max);
                }
            }
        }
        if connected {
            // A clean goodbye: the last will is only for a vanished service.
            let _ = self.client.try_publish(
                discovery::availability_topic(&self.cfg),
                QoS::AtLeastOnce,
                true,
                discovery::OFFLINE,
            );
            let _ = self.client.try_disconnect();
            let _ = tokio::time::timeout(Duration::from_millis(500), async {
                while let Ok(ev) = eventloop.poll().await {
                    if matches!(ev, Event::Outgoing(Outgoing::Disconnect)) {
                        break;
                    }
                }
            })
            .await;
            self.counters.mqtt_connected.fetch_sub(1, Ordering::Relaxed);
        }
    }

    /// Availability and discovery, retained, on every connect: a broker that restarted
    /// without persistence has forgotten them.
    fn announce(&self) {
        let mut msgs = vec![(
            discovery::availability_topic(&self.cfg),
            discovery::ONLINE.to_string(),
        )];
        if self.cfg.discovery {
            let mut names: Vec<String> = self
                .known
                .lock()
                .map(|k| k.iter().cloned().collect())
                .unwrap_or_default();
            names.sort();
            msgs.extend(names.iter().map(|e| discovery_message(&self.cfg, e)));
        }
        for (t, p) in msgs {
            self.outstanding.fetch_add(1, Ordering::AcqRel);
            if let Err(e) = self.client.try_publish(t, QoS::AtLeastOnce, true, p) {
                release(&self.outstanding);
                tracing::warn!("events: MQTT announcement not queued: {e}");
            }
        }
    }
}
