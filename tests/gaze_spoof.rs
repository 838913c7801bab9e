//! The live client accepts gaze only from the glasses' own endpoint, and only data that
//! parses brings its link up (issue 18). Loopback, each test on its own 127.0.0.N; waits
//! are bounded and asserts are on what was delivered, not on timing.

use std::net::{IpAddr, UdpSocket};
use std::time::{Duration, Instant};

use dgui::gaze::{
    GazeEvent, GazeSource, LinkStatus, Next, Stream, TobiiConfig, TobiiGlasses, VideoTransport,
    TOBII_PORT,
};
use dgui::sim::glasses::{ArucoFrames, ScriptedGaze, SimGlasses, SimGlassesConfig};

fn ip(n: u8) -> IpAddr {
    IpAddr::from([127, 0, 0, n])
}

fn client_cfg(n: u8) -> TobiiConfig {
    TobiiConfig {
        address: ip(n),
        video: VideoTransport::None,
        keepalive_ms: 300,
        link_timeout_ms: 1500,
        ..TobiiConfig::default()
    }
}

fn gaze(ts: u64, gidx: u64, gp: [f64; 2]) -> String {
    format!(
        r#"{{"ts":{ts},"s":0,"gidx":{gidx},"l":12000,"gp":[{},{}]}}"#,
        gp[0], gp[1]
    )
}

const SPOOF: [f64; 2] = [0.9, 0.1];

#[test]
fn gaze_from_another_port_on_the_glasses_ip_is_never_delivered() {
    let sim_cfg = SimGlassesConfig {
        listen: ip(70),
        width: 320,
        height: 240,
        extras: false,
        ..Default::default()
    };
    let frames = ArucoFrames::default_layout(320, 240).unwrap();
    let sim = SimGlasses::spawn(
        sim_cfg,
        Box::new(frames),
        Box::new(ScriptedGaze::fixed(0.3, 0.6)),
    )
    .unwrap();
    // Unspecified bind: the client picks the address that routes to the glasses.
    let mut client = TobiiGlasses::connect(&client_cfg(70)).unwrap();
    let target = client.data_addr();
    assert!(!target.ip().is_unspecified(), "bound to every interface");
    let spoofer = UdpSocket::bind((ip(70), 0)).unwrap();

    let (mut real, mut spoofed, mut last_ts, mut sent) = (0u32, 0u32, None::<u64>, 0u64);
    let end = Instant::now() + Duration::from_secs(30);
    while Instant::now() < end && real < 150 {
        // Aimed just ahead of the real clock, as the attacker in issue 18 did.
        if let Some(ts) = last_ts {
            for k in 0..4 {
                let d = gaze(ts + 5_000 + k * 1_000, 1_000_000 + sent, SPOOF);
                sent += u64::from(spoofer.send_to(d.as_bytes(), target).is_ok());
            }
        }
        if let Next::Event(GazeEvent::Gaze(s)) = client.next_event(Duration::from_millis(20)) {
            match s.gp {
                Some(p) if (p[0] - SPOOF[0]).abs() < 1e-9 => spoofed += 1,
                _ => {
                    real += 1;
                    last_ts = Some(s.device_ts);
                }
            }
        }
    }
    let c = client.counters();
    assert!(real >= 150, "real gaze stopped: {c:?}");
    assert!(sent >= 100, "the spoofer sent {sent}");
    assert_eq!(spoofed, 0, "spoofed samples delivered; counters {c:?}");
    // Seen and counted, not silently lost: the caregiver's `ctl status` shows the attack.
    assert!(
        c.foreign_datagrams * 2 >= sent,
        "{sent} spoofed datagrams sent, {} counted as foreign",
        c.foreign_datagrams
    );
    drop(client);
    sim.shutdown();
}

#[test]
fn garbage_from_the_glasses_endpoint_never_brings_the_link_up() {
    let glasses = UdpSocket::bind((ip(71), TOBII_PORT)).unwrap();
    glasses
        .set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    let mut client = TobiiGlasses::connect(&client_cfg(71)).unwrap();
    let (_, client_addr) = glasses.recv_from(&mut [0u8; 1500]).expect("a keep-alive");

    let mut links = Vec::new();
    let pump =
        |client: &mut TobiiGlasses, links: &mut Vec<_>, done: &dyn Fn(&TobiiGlasses) -> bool| {
            let end = Instant::now() + Duration::from_secs(20);
            while Instant::now() < end && !done(client) {
                if let Next::Event(GazeEvent::Link { stream, status }) =
                    client.next_event(Duration::from_millis(50))
                {
                    links.push((stream, status));
                }
            }
        };
    for i in 0..100 {
        let junk = format!("not json {i} \u{0}\u{ff}");
        glasses.send_to(junk.as_bytes(), client_addr).unwrap();
    }
    pump(&mut client, &mut links, &|c| {
        c.counters().datagrams.rejected_total() >= 100
    });
    assert!(client.counters().datagrams.rejected_total() >= 100);
    assert!(links.is_empty(), "garbage changed the link: {links:?}");
    assert_ne!(client.status().gaze, LinkStatus::Up);

    // The same endpoint with real data does bring it up: the test above is not vacuous.
    for i in 0..3u64 {
        let d = gaze(1_000_000 + i * 20_000, i, [0.5, 0.5]);
        glasses.send_to(d.as_bytes(), client_addr).unwrap();
    }
    pump(&mut client, &mut links, &|c| {
        c.status().gaze == LinkStatus::Up
    });
    assert_eq!(links.first(), Some(&(Stream::Gaze, LinkStatus::Up)));
}
