//! The live client against the simulated glasses, over loopback (each test on its own
//! 127.0.0.N, the real port 49152). Waits are bounded; asserts are on behaviour.

use std::net::IpAddr;
use std::time::{Duration, Instant};

use dgui::gaze::{
    GazeEvent, GazeSource, LinkStatus, Next, Stream, TobiiConfig, TobiiGlasses, VideoTransport,
};
use dgui::sim::glasses::producers::read_index;
use dgui::sim::glasses::{ArucoFrames, ScriptedGaze, SimGlasses, SimGlassesConfig};

fn ip(n: u8) -> IpAddr {
    IpAddr::from([127, 0, 0, n])
}

fn client_cfg(n: u8, video: VideoTransport, w: i32, h: i32) -> TobiiConfig {
    TobiiConfig {
        address: ip(n),
        bind: ip(1),
        video,
        width: w,
        height: h,
        keepalive_ms: 300,
        link_timeout_ms: 1500,
        ..TobiiConfig::default()
    }
}

/// Pull events until `done` says so or `limit` passes; returns whether `done` was reached.
fn pump(src: &mut TobiiGlasses, limit: Duration, mut on: impl FnMut(GazeEvent) -> bool) -> bool {
    let end = Instant::now() + limit;
    while Instant::now() < end {
        if let Next::Event(e) = src.next_event(Duration::from_millis(100)) {
            if on(e) {
                return true;
            }
        }
    }
    false
}

#[test]
fn client_streams_gaze_and_frame_synced_video_from_simulated_glasses() {
    let (w, h) = (640, 360);
    let sim_cfg = SimGlassesConfig {
        listen: ip(61),
        width: w,
        height: h,
        sync_every: 5,
        ..Default::default()
    };
    let frames = ArucoFrames::default_layout(w, h).unwrap().with_stamp();
    let sim = SimGlasses::spawn(
        sim_cfg,
        Box::new(frames),
        Box::new(ScriptedGaze::fixed(0.3, 0.6)),
    )
    .unwrap();
    let mut client = TobiiGlasses::connect(&client_cfg(61, VideoTransport::Mpegts, w, h)).unwrap();

    let mut gaze = Vec::new();
    let mut frames = Vec::new(); // (stamp index, device_ts, t)
    let mut links = Vec::new();
    let mut misordered = 0;
    let mut last_frame_t = None;
    let done = pump(&mut client, Duration::from_secs(30), |e| {
        match e {
            GazeEvent::Gaze(s) => {
                if last_frame_t.is_some_and(|ft| s.t > ft) && client_video_up(&links) {
                    misordered += 1;
                }
                gaze.push(s);
            }
            GazeEvent::Frame {
                t,
                device_ts,
                image,
                ..
            } => {
                frames.push((read_index(&image), device_ts, t));
                last_frame_t = Some(t);
            }
            GazeEvent::Link { stream, status } => links.push((stream, status)),
        }
        frames.len() >= 50 && gaze.len() >= 100
    });
    let c = client.counters();
    let st = sim.stats();
    assert!(
        done,
        "got {} frames, {} gaze; client {c:?}; sim {st:?}",
        frames.len(),
        gaze.len()
    );

    assert!(
        st.keepalives_data >= 1 && st.keepalives_video >= 1,
        "{st:?}"
    );
    assert!(
        links.contains(&(Stream::Gaze, LinkStatus::Up))
            && links.contains(&(Stream::Video, LinkStatus::Up))
    );
    for s in &gaze {
        assert!(s.valid);
        let p = s.gp.unwrap();
        assert!((p[0] - 0.3).abs() < 1e-9 && (p[1] - 0.6).abs() < 1e-9);
    }
    assert!(gaze
        .windows(2)
        .all(|p| p[1].gidx > p[0].gidx && p[1].device_ts > p[0].device_ts));
    // The extra datagrams (gp3, per-eye, IMU) were tolerated, not rejected.
    assert_eq!(c.datagrams.rejected_total(), 0);
    assert!(c.datagrams.ignored >= 100);

    // Sync: each decoded frame's time equals its capture time within one frame period.
    let period_us = 40_000;
    let mut max_err = 0u64;
    for (index, device_ts, _) in &frames {
        let index = index.expect("frame stamp readable");
        let truth = st
            .truth
            .iter()
            .find(|f| f.index == index)
            .expect("frame known to the sim");
        max_err = max_err.max(device_ts.abs_diff(truth.device_us));
    }
    assert!(max_err < period_us, "sync error {max_err} µs");
    assert!(
        frames.windows(2).all(|p| p[1].1 > p[0].1),
        "frame times increase"
    );
    // A sample may only overtake its frame when the video stalls past max_gaze_hold_ms
    // (a loaded machine), and then it is counted.
    let unframed = client.counters().gaze_released_without_frame;
    assert!(misordered <= unframed, "gaze overtook its frame uncounted");
    eprintln!(
        "max gaze/frame sync error: {max_err} µs over {} frames",
        frames.len()
    );
    drop(client);
    sim.shutdown();
}

fn client_video_up(links: &[(Stream, LinkStatus)]) -> bool {
    links
        .iter()
        .rev()
        .find(|(s, _)| *s == Stream::Video)
        .is_some_and(|(_, st)| *st == LinkStatus::Up)
}

#[test]
fn glasses_vanishing_and_returning_reconnects_both_streams() {
    let (w, h) = (320, 240);
    let sim_cfg = SimGlassesConfig {
        listen: ip(62),
        width: w,
        height: h,
        extras: false,
        ..Default::default()
    };
    let frames = ArucoFrames::default_layout(w, h).unwrap();
    let sim = SimGlasses::spawn(sim_cfg, Box::new(frames), Box::new(ScriptedGaze::tour())).unwrap();
    let mut client = TobiiGlasses::connect(&client_cfg(62, VideoTransport::Mpegts, w, h)).unwrap();

    let (mut gaze_up, mut frame_seen) = (false, false);
    assert!(pump(&mut client, Duration::from_secs(20), |e| {
        match e {
            GazeEvent::Gaze(_) => gaze_up = true,
            GazeEvent::Frame { .. } => frame_seen = true,
            _ => {}
        }
        gaze_up && frame_seen
    }));

    sim.vanish(true);
    let (mut gaze_down, mut video_down) = (false, false);
    assert!(
        pump(&mut client, Duration::from_secs(20), |e| {
            if let GazeEvent::Link {
                stream,
                status: LinkStatus::Down,
            } = e
            {
                match stream {
                    Stream::Gaze => gaze_down = true,
                    Stream::Video => video_down = true,
                }
            }
            gaze_down && video_down
        }),
        "link never went down"
    );
    assert_eq!(client.status().gaze, LinkStatus::Down);
    // Keep-alives keep going while the glasses are away; the glasses send nothing.
    let ka = client.counters().keepalives_data;
    let sent = sim.stats().gaze_sent;
    pump(&mut client, Duration::from_millis(1200), |_| false);
    assert!(
        client.counters().keepalives_data > ka,
        "keep-alives stopped while down"
    );
    assert_eq!(sim.stats().gaze_sent, sent);

    sim.vanish(false);
    let (mut gaze_back, mut frame_back, mut up_events) = (false, false, 0);
    assert!(
        pump(&mut client, Duration::from_secs(30), |e| {
            match e {
                GazeEvent::Link {
                    status: LinkStatus::Up,
                    ..
                } => up_events += 1,
                GazeEvent::Gaze(_) => gaze_back = true,
                GazeEvent::Frame { .. } => frame_back = true,
                _ => {}
            }
            gaze_back && frame_back && up_events >= 2
        }),
        "did not reconnect: {:?}",
        client.counters()
    );
    assert_eq!(client.status().gaze, LinkStatus::Up);
    let c = client.counters();
    assert_eq!((c.gaze_link_downs, c.video_link_downs), (1, 1));
    drop(client);
    sim.shutdown();
}

#[test]
fn a_live_recording_replays_with_the_same_frame_times() {
    use dgui::gaze::{ReplayConfig, ReplaySource, ReplaySpeed};
    let (w, h) = (320, 240);
    let dir = std::env::temp_dir().join(format!("dgui-live-rec-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let sim_cfg = SimGlassesConfig {
        listen: ip(65),
        width: w,
        height: h,
        ..Default::default()
    };
    let frames = ArucoFrames::default_layout(w, h).unwrap().with_stamp();
    let sim = SimGlasses::spawn(sim_cfg, Box::new(frames), Box::new(ScriptedGaze::tour())).unwrap();
    let cfg = TobiiConfig {
        record_dir: Some(dir.clone()),
        ..client_cfg(65, VideoTransport::Mpegts, w, h)
    };
    let mut client = TobiiGlasses::connect(&cfg).unwrap();
    let mut live = Vec::new();
    pump(&mut client, Duration::from_secs(30), |e| {
        if let GazeEvent::Frame {
            device_ts, image, ..
        } = e
        {
            live.push((read_index(&image).unwrap(), device_ts));
        }
        live.len() >= 40
    });
    drop(client); // flushes the recording
    sim.shutdown();
    assert!(live.len() >= 40);
    // Live timing depends on how the sync and video sockets interleaved, so the
    // recording keeps the times it gave each frame; replay uses them.
    let times = dgui::gaze::record::read_frame_times(&dir.join(dgui::gaze::record::FRAME_TIMES));
    assert!(times.len() + 1 >= live.len(), "{} frame times", times.len());

    let mut src = ReplaySource::open(ReplayConfig::from_dir(&dir, ReplaySpeed::Max, w, h)).unwrap();
    let mut replayed = std::collections::HashMap::new();
    for _ in 0..100_000 {
        match src.next_event(Duration::from_secs(20)) {
            Next::Event(GazeEvent::Frame {
                device_ts, image, ..
            }) => {
                replayed.insert(read_index(&image).unwrap(), device_ts);
            }
            Next::Event(_) => {}
            Next::Idle => panic!("replay stalled"),
            Next::End => break,
        }
    }
    // Every frame seen live is in the recording, at the same device time.
    let mut matched = 0;
    for (index, ts) in &live {
        if let Some(r) = replayed.get(index) {
            assert_eq!(r, ts, "frame {index}");
            matched += 1;
        }
    }
    assert!(
        matched + 1 >= live.len(),
        "{matched} of {} live frames replayed",
        live.len()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn lost_video_datagrams_resync_the_decoder_without_mistiming_frames() {
    let (w, h) = (320, 240);
    let sim_cfg = SimGlassesConfig {
        listen: ip(66),
        width: w,
        height: h,
        extras: false,
        video_loss_every: 40,
        ..Default::default()
    };
    let frames = ArucoFrames::default_layout(w, h).unwrap().with_stamp();
    let sim = SimGlasses::spawn(sim_cfg, Box::new(frames), Box::new(ScriptedGaze::tour())).unwrap();
    let mut client = TobiiGlasses::connect(&client_cfg(66, VideoTransport::Mpegts, w, h)).unwrap();
    let mut got = Vec::new();
    pump(&mut client, Duration::from_secs(40), |e| {
        if let GazeEvent::Frame {
            device_ts, image, ..
        } = e
        {
            got.push((read_index(&image), device_ts));
        }
        got.len() >= 60
    });
    let c = client.counters();
    let st = sim.stats();
    assert!(got.len() >= 60, "{} frames; {c:?}", got.len());
    assert!(
        st.ts_datagrams_lost > 0 && c.ts.continuity_errors > 0,
        "{c:?}"
    );
    assert!(c.au_damaged > 0 && c.au_skipped_until_idr > 0, "{c:?}");
    // Every picture shown is the one its time says: the unit↔picture pairing never slipped.
    for (index, ts) in &got {
        let index = index.expect("stamp readable");
        let truth = st
            .truth
            .iter()
            .find(|f| f.index == index)
            .expect("known frame");
        assert_eq!(*ts, truth.device_us, "frame {index}");
    }
    drop(client);
    sim.shutdown();
}
