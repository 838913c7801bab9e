//! Robust selection for real eyes (issue 13): the fixation filter, capture with hysteresis
//! and the bounded online drift correction, as properties over random input.

use dgui::interface::{GazeRobust, VisionConfig};
use dgui::render::synth::Stage;
use dgui::sim::gaze_model::offset_pixel;
use dgui::vision::capture::{select, Margins, ZoneView};
use dgui::vision::drift::DriftEstimator;
use dgui::vision::filter::FixationFilter;
use dgui::vision::hit::{distance_to_edge, point_in_polygon};
use dgui::vision::pipeline::Pipeline;
use dgui_rt::time::Instant;
use proptest::prelude::*;

mod ideal_scene;
use ideal_scene::{centres, config, ideal};

/// The pixel of a button's true centre.
fn centre_of(cfg: &VisionConfig, stage: &Stage, id: &str) -> [f64; 2] {
    let i = cfg.interface.button_index(id).unwrap();
    cfg.camera.gaze_to_pixel(centres(cfg, stage)[i].unwrap())
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

fn square(button: usize, c: [f64; 2], half: f64) -> ZoneView {
    ZoneView {
        button,
        polygon: [
            [c[0] - half, c[1] - half],
            [c[0] + half, c[1] - half],
            [c[0] + half, c[1] + half],
            [c[0] - half, c[1] + half],
        ],
        centre: c,
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// After any history, a saccade to a new steady point shows in the output one sample
    /// late at most: within the saccade threshold of it from its second sample, exactly
    /// on it once the window has filled with it.
    #[test]
    fn the_fixation_filter_adds_at_most_one_sample_of_latency(
        history in prop::collection::vec(prop::option::weighted(0.9, (0.0..1000.0f64, 0.0..600.0f64)), 0..40),
        target in (0.0..1000.0f64, 0.0..600.0f64),
        window in 1usize..8,
        sacc in 5.0..60.0f64,
    ) {
        let mut f = FixationFilter::new(window, sacc);
        for h in &history {
            f.step(h.map(|(x, y)| [x, y]));
        }
        let c = [target.0, target.1];
        for k in 0..window + 3 {
            let o = f.step(Some(c)).unwrap();
            if k >= 1 {
                prop_assert!(dist(o.px, c) <= sacc + 1e-9, "sample {}: {:?} vs {:?}", k, o.px, c);
            }
            if k > window {
                prop_assert!(dist(o.px, c) < 1e-9, "sample {}: {:?}", k, o.px);
            }
        }
    }

    /// The filter and capture never select a button whose zone (plus the keep margin and
    /// the saccade threshold) the raw gaze never came near.
    #[test]
    fn filter_and_capture_never_select_a_zone_the_gaze_never_came_near(
        zones in prop::collection::vec((0.0..1600.0f64, 0.0..900.0f64, 20.0..80.0f64), 1..6),
        walk in prop::collection::vec((0.0..1920.0f64, 0.0..1080.0f64), 1..80),
        take in 0.0..30.0f64,
        extra in 0.0..30.0f64,
        sacc in 5.0..40.0f64,
    ) {
        let views: Vec<ZoneView> = zones
            .iter()
            .enumerate()
            .map(|(i, &(x, y, h))| square(i, [x, y], h))
            .collect();
        let m = Margins::all(take, take + extra);
        let reach = m.keep_px + sacc;
        // The zone the walk stays clear of: every sample farther than `reach` from it.
        let far = &views[0];
        let mut f = FixationFilter::new(5, sacc);
        let mut held = None;
        for &(x, y) in &walk {
            let p = [x, y];
            if point_in_polygon(p, &far.polygon) || distance_to_edge(p, &far.polygon) <= reach {
                continue;
            }
            let Some(o) = f.step(Some(p)) else { continue };
            held = select(o.px, &views, held, Some(m));
            prop_assert_ne!(held, Some(far.button), "at {:?} filtered {:?}", p, o.px);
        }
    }

    /// A point outside two zones and equally far from both selects neither, whichever of
    /// them was looked at before.
    #[test]
    fn a_gaze_point_equidistant_from_two_zones_selects_neither(
        gap in 0.5..80.0f64,
        half in 10.0..80.0f64,
        y in -200.0..200.0f64,
        angle in 0.0..std::f64::consts::TAU,
        held in prop::option::of(0usize..2),
        take in 0.1..40.0f64,
        extra in 0.0..40.0f64,
    ) {
        // Two squares mirrored about x = 0, rotated together about the origin.
        let (s, c) = angle.sin_cos();
        let rot = |p: [f64; 2]| [960.0 + c * p[0] - s * p[1], 540.0 + s * p[0] + c * p[1]];
        let zone = |button: usize, sign: f64| {
            let cx = sign * (gap / 2.0 + half);
            let corners = [[-half, -half], [half, -half], [half, half], [-half, half]]
                .map(|q| rot([cx + q[0], q[1]]));
            ZoneView { button, polygon: corners, centre: rot([cx, 0.0]) }
        };
        let views = [zone(0, -1.0), zone(1, 1.0)];
        let p = rot([0.0, y]);
        let m = Margins::all(take, take + extra);
        prop_assert_eq!(select(p, &views, held, Some(m)), None);
    }

    /// Whatever evidence it is fed (any residual, weight, timing, recalibration), the
    /// estimate never exceeds the recalibration's bound, never moves farther than the
    /// online bound from the last recalibration's result on online evidence, and so never
    /// exceeds the online bound before a recalibration has finished.
    #[test]
    fn the_drift_estimate_stays_within_its_bound_for_any_input(
        bound in 0.0..6.0f64,
        wider in 0.0..4.0f64,
        ops in prop::collection::vec(
            (0u8..4, prop_oneof![-1e6..1e6f64, -8.0..8.0f64], prop_oneof![-1e6..1e6f64, -8.0..8.0f64], -2.0..3.0f64, 0u64..100_000_000),
            1..60),
    ) {
        let recal_bound = bound + wider;
        let mut d = DriftEstimator::new(bound, recal_bound, 30.0);
        let mut t = 1_000_000u64;
        let mut recalibrated = false;
        for (op, x, y, w, dt) in ops {
            t += dt;
            let now = Instant::from_micros(t);
            match op {
                0 => d.observe([x, y], w, now),
                1 => d.start_recalibration(now),
                2 => recalibrated |= d.recal_fixation((x.abs() as usize) % 5, [x, y], now),
                _ => d.tick(now),
            }
            let v = d.value(now);
            let n = v[0].hypot(v[1]);
            prop_assert!(n <= recal_bound + 1e-9, "{:?} > {}", v, recal_bound);
            if !recalibrated {
                prop_assert!(n <= bound + 1e-9, "{:?} > {} with no recalibration", v, bound);
            }
            if op == 0 {
                let a = d.anchor(now);
                prop_assert!((v[0] - a[0]).hypot(v[1] - a[1]) <= bound + 1e-9, "{:?} from {:?}", v, a);
            }
        }
    }
}

const PERIOD_MS: u64 = 20;

/// Where looks at OPEN and at CLOSE land with the tracker `offset_deg` off (after the
/// pipeline's correction): 0 on OPEN, 1 on CLOSE, 2 on another button, `None` on none.
fn gripper_looks_land(
    cfg: &VisionConfig,
    stage: &Stage,
    p: &Pipeline,
    offset_deg: [f64; 2],
) -> (Option<usize>, Option<usize>) {
    let views: Vec<ZoneView> = p
        .zones()
        .iter()
        .enumerate()
        .filter_map(|(i, z)| {
            z.as_ref().map(|z| ZoneView {
                button: i,
                polygon: z.polygon,
                centre: z.polygon[0],
            })
        })
        .collect();
    let deg = |d: f64| cfg.camera.fx * d.to_radians().tan();
    let g = GazeRobust::ON;
    let m = Margins::all(deg(g.take_margin_deg), deg(g.keep_margin_deg));
    let ids = ["gripper_open", "gripper_close"].map(|id| cfg.interface.button_index(id).unwrap());
    let lands = |id: &str| {
        let c = centre_of(cfg, stage, id);
        select(
            offset_pixel(&cfg.camera, c, offset_deg),
            &views,
            None,
            Some(m),
        )
        .map(|b| ids.iter().position(|&i| i == b).unwrap_or(2))
    };
    (lands("gripper_open"), lands("gripper_close"))
}

/// Look at `id` for `ms` with the tracker `offset_deg` off, then at empty table for 1 s.
fn look(
    p: &mut Pipeline,
    cfg: &VisionConfig,
    stage: &Stage,
    t: &mut u64,
    at: [f64; 2],
    ms: u64,
    offset_deg: [f64; 2],
) -> usize {
    let det = ideal(cfg, stage);
    let mut rises = 0;
    for _ in 0..ms / PERIOD_MS {
        *t += PERIOD_MS;
        let now = Instant::from_millis(*t);
        if (*t / PERIOD_MS).is_multiple_of(2) {
            p.on_frame(now, &det);
        }
        let px = offset_pixel(&cfg.camera, at, offset_deg);
        p.on_gaze(now, Some(cfg.camera.pixel_to_gaze(px)));
        rises += p.robust_mut().take_rose().count_ones() as usize;
    }
    rises
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// With the correction on, a fixed tracker offset up to the bound is removed after K
    /// activations: alternating looks at the gripper buttons, each activating once.
    #[test]
    fn with_correction_on_a_fixed_offset_up_to_the_bound_is_removed_after_k_activations(
        mag in 0.0..3.0f64,
        dir in 0.0..std::f64::consts::TAU,
    ) {
        let cfg = config(GazeRobust::ON);
        let stage = Stage::looking_at_table();
        let mut p = Pipeline::from_config(&cfg);
        let offset = [mag * dir.cos(), mag * dir.sin()];
        let a = centre_of(&cfg, &stage, "gripper_open");
        let b = centre_of(&cfg, &stage, "gripper_close");
        let away = [a[0], (a[1] - 400.0).max(20.0)];
        // An offset that puts the gaze on a neighbouring button activates that one: no
        // correction can tell it from a real press (the bound and a recalibration are
        // the answer there). The property is about offsets that leave each look on its
        // own button or on none.
        p.on_frame(Instant::from_millis(0), &ideal(&cfg, &stage));
        let (la, lb) = gripper_looks_land(&cfg, &stage, &p, offset);
        prop_assume!(la.is_none_or(|x| x == 0) && lb.is_none_or(|x| x == 1));
        prop_assume!(la.is_some() || lb.is_some());
        let mut t = 0;
        let mut rises = 0;
        const K: usize = 6;
        // An offset toward the other button may take neither at first (between the two);
        // the look at the other one then lands beyond it and is captured.
        for i in 0..4 * K {
            if rises >= K {
                break;
            }
            rises += look(&mut p, &cfg, &stage, &mut t, if i % 2 == 0 { a } else { b }, 1300, offset);
            look(&mut p, &cfg, &stage, &mut t, away, 600, offset);
        }
        prop_assert!(rises >= K, "{} activations", rises);
        let e = p.robust().last_drift_deg().unwrap();
        let err = (e[0] - offset[0]).hypot(e[1] - offset[1]);
        prop_assert!(err < 0.25, "estimate {:?} vs offset {:?}: {:.2}°", e, offset, err);
    }

    /// A slip of the frame moves the offset by more than a single press may teach: the
    /// first press of a gripper button after it is refused, the press of the other one
    /// agreeing with it takes the estimate to the new offset.
    #[test]
    fn after_a_slip_of_the_frame_two_agreeing_presses_of_different_buttons_take_the_new_offset(
        before in (0.0..1.5f64, 0.0..std::f64::consts::TAU),
        slip in (1.7..2.5f64, 0.0..std::f64::consts::TAU),
    ) {
        let cfg = config(GazeRobust::ON);
        let stage = Stage::looking_at_table();
        let mut p = Pipeline::from_config(&cfg);
        let polar = |(m, a): (f64, f64)| [m * a.cos(), m * a.sin()];
        let old = polar(before);
        let s = polar(slip);
        let new = [old[0] + s[0], old[1] + s[1]];
        // Beyond the online bound it is the prompted recalibration's.
        prop_assume!(new[0].hypot(new[1]) <= GazeRobust::ON.drift_bound_deg);
        let t0 = Instant::from_millis(0);
        p.on_frame(t0, &ideal(&cfg, &stage));
        p.robust_mut().drift_mut().observe(old, 1.0, t0);
        // The corrected gaze still lands on each button (not on a neighbour): those
        // presses are the user's.
        let (la, lb) = gripper_looks_land(&cfg, &stage, &p, s);
        prop_assume!(la == Some(0) && lb == Some(1));
        let (a, b) = (centre_of(&cfg, &stage, "gripper_open"), centre_of(&cfg, &stage, "gripper_close"));
        let away = [a[0], (a[1] - 400.0).max(20.0)];
        let mut t = 0;
        prop_assert_eq!(look(&mut p, &cfg, &stage, &mut t, a, 1300, new), 1);
        let e = p.robust().last_drift_deg().unwrap();
        prop_assert!((e[0] - old[0]).hypot(e[1] - old[1]) < 0.3, "one far press moved it: {:?}", e);
        look(&mut p, &cfg, &stage, &mut t, away, 600, new);
        prop_assert_eq!(look(&mut p, &cfg, &stage, &mut t, b, 1300, new), 1);
        let e = p.robust().last_drift_deg().unwrap();
        let err = (e[0] - new[0]).hypot(e[1] - new[1]);
        prop_assert!(err < 0.5, "estimate {:?} vs new offset {:?}: {:.2}°", e, new, err);
    }

    /// With the correction on and any estimate within its bounds (up to a recalibration's),
    /// gaze that stays clear of every zone by the estimate's shift plus the margins never
    /// activates a button, moves the arm or fires an action.
    #[test]
    fn with_correction_on_a_look_at_empty_space_never_presses(
        est in (0.0..GazeRobust::ON.recal_bound_deg, 0.0..std::f64::consts::TAU),
        walk in prop::collection::vec((0.0..1920.0f64, 0.0..1080.0f64), 1..40),
        table in any::<bool>(),
    ) {
        let cfg = config(GazeRobust::ON);
        let stage = if table { Stage::looking_at_table() } else { Stage::looking_at_plate() };
        let mut p = Pipeline::from_config(&cfg);
        let t0 = Instant::from_millis(0);
        p.on_frame(t0, &ideal(&cfg, &stage));
        // Set as a finished recalibration sets it: beyond the online bound too.
        let v = [est.0 * est.1.cos(), est.0 * est.1.sin()];
        let d = p.robust_mut().drift_mut();
        d.start_recalibration(t0);
        for b in 0..3 {
            d.recal_fixation(b, v, t0);
        }
        prop_assert!(!d.recalibrating());
        let g = GazeRobust::ON;
        let deg = |d: f64| cfg.camera.fx * d.to_radians().tan();
        // The shift is largest at the image edge; 1.3 covers the lens's stretch.
        let reach = 1.3 * deg(est.0) + deg(g.keep_margin_deg) + deg(g.saccade_deg);
        let det = ideal(&cfg, &stage);
        let mut t = 0;
        for &(x, y) in &walk {
            let px = [x, y];
            let near = p.zones().iter().flatten().any(|z| {
                point_in_polygon(px, &z.polygon) || distance_to_edge(px, &z.polygon) <= reach
            });
            if near {
                continue;
            }
            // A steady look, as long as the longest dwell (2 s).
            for _ in 0..100 {
                t += PERIOD_MS;
                let now = Instant::from_millis(t);
                if (t / PERIOD_MS).is_multiple_of(2) {
                    p.on_frame(now, &det);
                }
                let o = p.on_gaze(now, Some(cfg.camera.pixel_to_gaze(px)));
                prop_assert!(o.buttons.iter().all(|b| !b.active), "at {:?}", px);
                prop_assert_eq!(o.intent.v, [0.0; 3]);
                prop_assert_eq!(o.intent.action, dgui_rt::intent::Action::None);
            }
        }
    }
}

#[test]
fn the_profile_reads_and_checks_its_gaze_table() {
    use dgui::interface::Profile;
    let p = Profile::from_toml_str(
        "u.toml",
        "[profile]\n[profile.gaze]\nfilter = true\ndrift = true\ndrift_bound_deg = 2.5\n",
    )
    .unwrap();
    assert!(p.gaze.filter && p.gaze.drift && !p.gaze.capture);
    assert_eq!(p.gaze.drift_bound_deg, 2.5);
    let e = Profile::from_toml_str(
        "u.toml",
        "[profile]\n[profile.gaze]\ndrift_bound_deg = 9\nkeep_margn_deg = 1\n",
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("u.toml:3:19: profile.gaze.drift_bound_deg"),
        "{e}"
    );
    assert!(e.contains("keep_margn_deg"), "{e}");
    // A recalibration is trusted at least as far as a press.
    let e = Profile::from_toml_str(
        "u.toml",
        "[profile]\n[profile.gaze]\ndrift = true\nrecal_bound_deg = 2\n",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("profile.gaze.recal_bound_deg"), "{e}");
    assert!(e.contains("at least drift_bound_deg"), "{e}");
}

#[test]
fn a_recalibration_re_estimates_the_offset_from_three_buttons_and_presses_nothing() {
    let cfg = config(GazeRobust::ON);
    let stage = Stage::looking_at_table();
    let mut p = Pipeline::from_config(&cfg);
    let t0 = Instant::from_millis(0);
    p.on_frame(t0, &ideal(&cfg, &stage));
    // A wrong estimate learnt before (the glasses slipped since).
    p.robust_mut().drift_mut().observe([-2.0, 0.5], 1.0, t0);
    let offset = [1.2, 0.9];
    assert!(p.recalibrate(Instant::from_millis(20)));
    assert!(p.robust().recalibrating());
    let det = ideal(&cfg, &stage);
    let mut t = 20;
    // The prompts' order, as `ctl recalibrate` says it.
    assert_eq!(
        p.recal_prompt_ids(),
        ["gripper_open", "gripper_close", "arm"]
    );
    for id in ["gripper_open", "gripper_close", "arm"] {
        let c = centre_of(&cfg, &stage, id);
        for _ in 0..60 {
            t += PERIOD_MS;
            let now = Instant::from_millis(t);
            p.on_frame(now, &det);
            let px = offset_pixel(&cfg.camera, c, offset);
            let o = p.on_gaze(now, Some(cfg.camera.pixel_to_gaze(px)));
            if p.robust().recalibrating() {
                assert!(o.buttons.iter().all(|b| !b.active), "{id} pressed");
                assert_eq!(o.intent.action, dgui_rt::intent::Action::None);
            }
        }
    }
    assert!(!p.robust().recalibrating(), "three buttons end it");
    let e = p.robust().last_drift_deg().unwrap();
    let err = (e[0] - offset[0]).hypot(e[1] - offset[1]);
    assert!(err < 0.1, "estimate {e:?} vs {offset:?}");
}

/// An offset beyond half the spacing of the card's buttons (and beyond the online bound)
/// puts every look nearer a neighbour's centre than the prompted one's; the recalibration
/// attributes each look to its prompt, so it still finds the offset (up to its own
/// bound), and the presses after it keep it there.
#[test]
fn a_recalibration_finds_an_offset_that_puts_the_gaze_on_the_neighbouring_button() {
    let cfg = config(GazeRobust::ON);
    let stage = Stage::looking_at_table();
    let mut p = Pipeline::from_config(&cfg);
    let t0 = Instant::from_millis(0);
    let det = ideal(&cfg, &stage);
    p.on_frame(t0, &det);
    let open = centre_of(&cfg, &stage, "gripper_open");
    let close = centre_of(&cfg, &stage, "gripper_close");
    let ang = |px| dgui::vision::drift::pixel_angles(&cfg.camera, px);
    let (a, b) = (ang(open), ang(close));
    let spacing = (b[0] - a[0]).hypot(b[1] - a[1]);
    // 70 % of the way to the neighbour, within the recalibration's bound.
    let k = (0.7 * spacing).min(GazeRobust::ON.recal_bound_deg - 0.1) / spacing;
    let offset = [k * (b[0] - a[0]), k * (b[1] - a[1])];
    assert!(
        offset[0].hypot(offset[1]) > (0.5 * spacing).max(GazeRobust::ON.drift_bound_deg),
        "spacing {spacing}°: the offset must pass half of it and the online bound"
    );
    assert!(p.recalibrate(Instant::from_millis(20)));
    let mut t = 20;
    for id in ["gripper_open", "gripper_close", "arm"] {
        let c = centre_of(&cfg, &stage, id);
        for _ in 0..60 {
            t += PERIOD_MS;
            let now = Instant::from_millis(t);
            p.on_frame(now, &det);
            let px = offset_pixel(&cfg.camera, c, offset);
            p.on_gaze(now, Some(cfg.camera.pixel_to_gaze(px)));
        }
    }
    assert!(!p.robust().recalibrating(), "three prompted looks end it");
    let e = p.robust().last_drift_deg().unwrap();
    let err = (e[0] - offset[0]).hypot(e[1] - offset[1]);
    assert!(err < 0.1, "estimate {e:?} vs {offset:?}");
    // A press of OPEN now lands on OPEN and teaches the estimate around the
    // recalibration's result, not back inside the online bound.
    assert_eq!(look(&mut p, &cfg, &stage, &mut t, open, 1300, offset), 1);
    let e = p.robust().last_drift_deg().unwrap();
    let err = (e[0] - offset[0]).hypot(e[1] - offset[1]);
    assert!(err < 0.3, "after a press: estimate {e:?} vs {offset:?}");
}
