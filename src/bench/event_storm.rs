//! `dgui bench loop --event-storm`: environment-button activations fired as fast as
//! `--event-rate` asks, through the real dispatcher and MQTT output to a real broker
//! (Debian's mosquitto, started here on a loopback address), while the RT loop runs —
//! to show that the loop's lateness does not move (compare a run without the flag).

use std::net::TcpStream;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use dgui_rt::mode::Mode;
use dgui_rt::runner::monotonic_now;

use crate::events::config::{EventsConfig, MqttConfig, OutputConfig, OutputKind};
use crate::events::counters::EventCounters;
use crate::events::dispatch::{channel, Dispatcher, INBOX};
use crate::events::EventActivation;

pub struct Storm {
    stop: Arc<AtomicBool>,
    threads: Vec<std::thread::JoinHandle<()>>,
    counters: Arc<EventCounters>,
    broker: Option<Child>,
    dir: PathBuf,
    rt: Option<tokio::runtime::Runtime>,
    shutdown: tokio::sync::watch::Sender<bool>,
    rate: u32,
}

impl Storm {
    /// Starts mosquitto on `ip`:1883 (when installed) and a feeder firing `rate`
    /// activations per second over 16 event names (no rate limit, so each one is sent).
    pub fn start(ip: &str, rate: u32) -> anyhow::Result<Storm> {
        let dir = std::env::temp_dir().join(format!("dgui-storm-{}", std::process::id()));
        std::fs::create_dir_all(&dir)?;
        let conf = dir.join("mosquitto.conf");
        std::fs::write(
            &conf,
            format!("listener 1883 {ip}\nallow_anonymous true\nlog_dest none\n"),
        )?;
        let broker = Command::new("/usr/sbin/mosquitto")
            .arg("-c")
            .arg(&conf)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .ok();
        if broker.is_none() {
            eprintln!("event storm: /usr/sbin/mosquitto not found; publishing to no broker");
        }
        for _ in 0..200 {
            if TcpStream::connect((ip, 1883)).is_ok() {
                break;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let m = MqttConfig {
            host: ip.into(),
            client_id: "dgui-storm".into(),
            backoff_min_ms: 100,
            backoff_max_ms: 1000,
            ..MqttConfig::default()
        };
        let mut o = OutputConfig::new("storm", OutputKind::Mqtt(m));
        o.min_interval_ms = 0;
        let cfg = EventsConfig {
            queue: 256,
            record: None,
            outputs: vec![o],
        };
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .enable_all()
            .build()?;
        let (shutdown, srx) = tokio::sync::watch::channel(false);
        let counters = Arc::new(EventCounters::default());
        let names: Vec<String> = (0..16).map(|i| format!("storm{i}")).collect();
        let (mut d, _tasks) = Dispatcher::start(&cfg, &names, counters.clone(), srx, rt.handle())?;
        let (tx, rx) = channel(INBOX);
        let stop = Arc::new(AtomicBool::new(false));
        let s1 = stop.clone();
        let dispatcher = std::thread::Builder::new()
            .name("storm-dispatch".into())
            .spawn(move || {
                d.run(&rx, &|| Mode::Armed, &monotonic_now, &|| {
                    s1.load(Ordering::Acquire)
                })
            })?;
        let s2 = stop.clone();
        let c2 = counters.clone();
        let period = Duration::from_secs_f64(1.0 / f64::from(rate.max(1)));
        let feeder = std::thread::Builder::new()
            .name("storm-feed".into())
            .spawn(move || {
                let mut i = 0u64;
                while !s2.load(Ordering::Acquire) {
                    let ev = EventActivation {
                        event: format!("storm{}", i % 16),
                        button_id: format!("{}", i % 16),
                        label: None,
                        at_ns: monotonic_now().as_micros() * 1000,
                    };
                    c2.activations.fetch_add(1, Ordering::Relaxed);
                    if !tx.send(ev, false) {
                        c2.dropped_full.fetch_add(1, Ordering::Relaxed);
                    }
                    i += 1;
                    std::thread::sleep(period);
                }
            })?;
        Ok(Storm {
            stop,
            threads: vec![dispatcher, feeder],
            counters,
            broker,
            dir,
            rt: Some(rt),
            shutdown,
            rate,
        })
    }

    /// Stops it and prints its figures as one JSON line.
    pub fn finish(mut self) {
        self.stop.store(true, Ordering::Release);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
        let c = &self.counters;
        let g = |a: &std::sync::atomic::AtomicU64| a.load(Ordering::Relaxed);
        println!(
            "{{\"bench\":\"loop.event_storm\",\"rate_per_s\":{},\"activations\":{},\"sent\":{},\"acked\":{},\"dropped_full\":{},\"mqtt_failures\":{}}}",
            self.rate,
            g(&c.activations),
            g(&c.sent),
            g(&c.acked),
            g(&c.dropped_full),
            g(&c.mqtt_failures)
        );
    }
}

impl Drop for Storm {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        let _ = self.shutdown.send(true);
        if let Some(rt) = self.rt.take() {
            rt.shutdown_timeout(Duration::from_millis(500));
        }
        if let Some(mut b) = self.broker.take() {
            let _ = b.kill();
            let _ = b.wait();
        }
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}
