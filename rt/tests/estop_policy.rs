//! The e-stop policy (`rt/src/estop_policy.rs`) as properties: each named for the rule it
//! proves, each failing when that rule is taken out of the executive.

mod common;

use common::{Plant, Spring};
use dgui_rt::estop_policy::Recovery;
use dgui_rt::executive::Event;
use dgui_rt::fci::errors::ReflexClass;
use dgui_rt::intent::Action;
use dgui_rt::mode::{EStopReason, Mode};
use dgui_rt::servo::tcp_velocity;
use proptest::prelude::*;

/// Ways to latch an e-stop from Armed, and then take the cause away.
#[derive(Copy, Clone, Debug)]
enum Cause {
    Operator,
    Force,
    LinkLoss,
    Reflex(ReflexClass),
}

fn cause() -> impl Strategy<Value = Cause> {
    prop_oneof![
        Just(Cause::Operator),
        Just(Cause::Force),
        Just(Cause::LinkLoss),
        Just(Cause::Reflex(ReflexClass::Collision)),
        Just(Cause::Reflex(ReflexClass::Communication)),
        Just(Cause::Reflex(ReflexClass::Other)),
    ]
}

/// A plant whose robot shows `reflex` on every state.
fn tick_with(p: &mut Plant, reflex: ReflexClass) {
    let mut r = p.input();
    r.reflex = reflex;
    r.robot_error = reflex != ReflexClass::None;
    let now = p.now();
    let out = p.exec.tick(&r, now);
    p.execute(Some(&out.dq_c));
}

fn latch(p: &mut Plant, c: Cause) {
    match c {
        Cause::Operator => p.exec.on_action(Action::EStop),
        Cause::Force => {
            p.f_ext[2] = 60.0;
            for _ in 0..5 {
                p.tick();
            }
            p.f_ext[2] = 0.0;
        }
        Cause::LinkLoss => p.exec.on_link_lost(),
        Cause::Reflex(r) => tick_with(p, r),
    }
    assert!(
        matches!(p.exec.mode(), Mode::EStop(_)),
        "{c:?}: {:?}",
        p.exec.mode()
    );
}

/// After `c`, wait until a reset would be accepted (hold-off over, cause gone): the robot
/// is taken to have recovered, as it does once the policy lets it.
fn settle(p: &mut Plant) {
    for _ in 0..1200 {
        p.tick();
    }
}

/// A random action that is not a reset.
fn not_a_reset() -> impl Strategy<Value = Action> {
    prop_oneof![
        Just(Action::Arm),
        Just(Action::Resume),
        Just(Action::TogglePause),
        Just(Action::Disarm),
        Just(Action::Pause),
        Just(Action::Stop),
        Just(Action::Home),
        Just(Action::GripperOpen),
        Just(Action::SpeedFast),
        Just(Action::None),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// Requirement (issue 12.4): Arm never clears an e-stop, whatever latched it and
    /// however long ago the cause went away; a reset then Arm does.
    #[test]
    fn arm_never_clears_an_estop(c in cause(), wait in 0u32..2500, tries in 1usize..20) {
        // Link stops are the policy's exception (`arm_clears`), proven below.
        prop_assume!(!matches!(c, Cause::LinkLoss | Cause::Reflex(ReflexClass::Communication)));
        let mut p = Plant::ready();
        p.arm();
        latch(&mut p, c);
        let latched = p.exec.mode();
        for k in 0..wait {
            if (k as usize).is_multiple_of(wait as usize / tries + 1) {
                p.exec.on_action(Action::Arm);
            }
            p.tick();
            prop_assert!(matches!(p.exec.mode(), Mode::EStop(_)), "{c:?} cleared by Arm after {k} ms");
        }
        p.exec.on_action(Action::Arm);
        p.tick();
        prop_assert_eq!(p.exec.mode(), latched);
        settle(&mut p);
        p.exec.on_action(Action::ResetEStop);
        p.tick();
        prop_assert_eq!(p.exec.mode(), Mode::Disarmed);
        p.exec.on_action(Action::Arm);
        p.tick();
        prop_assert_eq!(p.exec.mode(), Mode::Armed);
    }

    /// Requirement (issue 12.5): while a collision reflex is latched the robot link may
    /// not recover it, whatever else happens (arm, resume, time, the reflex going away
    /// and coming back); only the reset opens recovery.
    #[test]
    fn collision_is_never_recovered_without_reset(
        before in cause(),
        acts in proptest::collection::vec((not_a_reset(), 1u32..400), 1..10),
    ) {
        let mut p = Plant::ready();
        p.arm();
        if !matches!(before, Cause::Reflex(_)) {
            latch(&mut p, before);
        }
        // The collision reflex, seen while armed or during another latch.
        tick_with(&mut p, ReflexClass::Collision);
        prop_assert!(matches!(p.exec.mode(), Mode::EStop(_)));
        prop_assert!(!p.exec.recovery().allows(ReflexClass::Collision));
        for (a, ms) in acts {
            p.exec.on_action(a);
            for _ in 0..ms {
                tick_with(&mut p, ReflexClass::Collision);
                prop_assert!(!p.exec.recovery().allows(ReflexClass::Collision), "{:?}", p.exec.mode());
            }
        }
        for _ in 0..1100 { tick_with(&mut p, ReflexClass::Collision); }
        p.exec.on_action(Action::ResetEStop);
        tick_with(&mut p, ReflexClass::Collision);
        prop_assert_eq!(p.exec.mode(), Mode::Disarmed);
        prop_assert_eq!(p.exec.recovery(), Recovery::Any);
    }

    /// Requirement (issue 12.5): the software e-stop latches `operator` from any mode
    /// (a stricter latch already there stays), and is never refused.
    #[test]
    fn software_estop_latches_operator_from_any_mode(
        setup in 0usize..5, acts in proptest::collection::vec(not_a_reset(), 0..4),
    ) {
        let mut p = Plant::ready();
        p.tick();
        match setup {
            0 => {}
            1 => p.arm(),
            2 => { p.arm(); p.exec.on_action(Action::Pause); }
            3 => { p.arm(); p.exec.on_link_lost(); }
            _ => {
                // Retreat: pressed into a table, latched, reset with the contact there.
                p.arm();
                let t = p.tcp();
                p.contact = Some(Spring { point: [t[0], t[1], t[2] + 0.008], normal: [0.0, 0.0, 1.0], k: 5000.0 });
                for _ in 0..1100 { p.tick(); }
                p.exec.on_action(Action::ResetEStop);
                p.tick();
                prop_assert!(matches!(p.exec.mode(), Mode::Retreat(_)), "{:?}", p.exec.mode());
            }
        }
        for a in acts { p.exec.on_action(a); p.tick(); }
        let before = p.exec.mode();
        p.exec.on_action(Action::EStop);
        let after = p.exec.mode();
        let out = p.tick();
        prop_assert!(!out.events.iter().any(|e| matches!(e, Event::Refused(Action::EStop))));
        // (A contact still pressing then makes the latch stricter: force.)
        prop_assert!(matches!(p.exec.mode(), Mode::EStop(_)));
        match before {
            Mode::EStop(r) => prop_assert_eq!(after, Mode::EStop(r)),
            _ => prop_assert_eq!(after, Mode::EStop(EStopReason::Operator)),
        }
    }

    /// Requirement (issue 12.6): pushed out of the cage (by a person, a fault) beyond the
    /// tolerance, the arm latches `cage-breach` on that very state; within it, it does not.
    #[test]
    fn leaving_the_cage_beyond_tolerance_latches_cage_breach(
        joint in prop_oneof![Just(0usize), Just(1), Just(3)], sign in prop_oneof![Just(1.0f64), Just(-1.0)],
        speed in 0.05f64..0.5,
    ) {
        let mut p = Plant::ready();
        p.arm();
        let cage = p.exec.config().cage;
        let tol = p.exec.config().cage_breach_tolerance;
        for _ in 0..20_000 {
            p.q[joint] += sign * speed * 0.001;
            p.tick();
            let t = p.tcp();
            if cage.contains(&t, tol) {
                prop_assert!(!matches!(p.exec.mode(), Mode::EStop(EStopReason::CageBreach)), "within tolerance at {t:?}");
            } else {
                prop_assert_eq!(p.exec.mode(), Mode::EStop(EStopReason::CageBreach), "at {:?}", t);
                break;
            }
        }
    }

    /// Requirement (issue 12.7): an e-stop at any moment, from any pose in the cage at
    /// any speed up to the caps, keeps the TCP in the cage; every command stays within
    /// the rate limits and the stop ends at exactly zero.
    #[test]
    fn cage_holds_through_any_estop_at_any_speed(
        segs in proptest::collection::vec((proptest::array::uniform3(-0.8f64..0.8), 5u32..400), 1..10),
        at in 0u32..3000, by_force in any::<bool>(),
    ) {
        let mut p = Plant::ready();
        p.arm();
        let cage = p.exec.config().cage;
        let lim = p.exec.config().joints;
        let (mut v0, mut a0) = ([0.0; 7], [0.0; 7]);
        let mut k = 0u32;
        let mut check = |p: &Plant, dq: &[f64; 7]| -> Result<(), TestCaseError> {
            let t = p.tcp();
            prop_assert!(cage.contains(&t, 0.0), "left the cage at {:?}", t);
            for i in 0..7 {
                let a = (dq[i] - v0[i]) / 0.001;
                let j = (a - a0[i]) / 0.001;
                prop_assert!(a.abs() <= lim.ddq_max[i] * (1.0 + 1e-6) + 1e-6, "acc {}", a);
                prop_assert!(j.abs() <= lim.dddq_max[i] * (1.0 + 1e-6) + 1e-3, "jerk {}", j);
                a0[i] = a;
            }
            v0 = *dq;
            Ok(())
        };
        'outer: for (v, ms) in &segs {
            for j in 0..*ms {
                if j % 20 == 0 { p.intent(*v, Action::None); }
                if k == at { break 'outer; }
                k += 1;
                let out = p.tick();
                check(&p, &out.dq_c)?;
            }
        }
        if by_force { p.f_ext[2] = 80.0; } else { p.exec.on_action(Action::EStop); }
        for j in 0..1500 {
            if j % 20 == 0 { p.intent(segs[0].0, Action::None); }
            let out = p.tick();
            check(&p, &out.dq_c)?;
        }
        prop_assert!(matches!(p.exec.mode(), Mode::EStop(_)));
        prop_assert!(p.tick().at_rest);
    }

    /// Requirement (issue 12.6): in a retreat only slow motion that reduces the contact
    /// force moves the arm: whatever the user looks at and whatever the contact's
    /// direction, the force never rises, the TCP moves only along the contact normal, at
    /// most at the retreat speed.
    #[test]
    fn retreat_only_allows_motion_that_reduces_contact_force(
        n in proptest::array::uniform3(-1.0f64..1.0),
        looks in proptest::collection::vec((proptest::array::uniform3(-0.1f64..0.1), 20u32..800), 1..8),
    ) {
        let norm = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        prop_assume!(norm > 0.2);
        let n = n.map(|x| x / norm);
        let mut p = Plant::ready();
        p.arm();
        let t = p.tcp();
        let k = 5000.0;
        let d = 40.0 / k;
        p.contact = Some(Spring { point: [t[0] + n[0] * d, t[1] + n[1] * d, t[2] + n[2] * d], normal: n, k });
        for _ in 0..1100 { p.tick(); }
        prop_assert_eq!(p.exec.mode(), Mode::EStop(EStopReason::Force));
        p.exec.on_action(Action::ResetEStop);
        p.tick();
        prop_assert!(matches!(p.exec.mode(), Mode::Retreat(_)), "{:?}", p.exec.mode());
        let mut f_min = p.force_n();
        let speed = p.exec.config().retreat_speed;
        let tcp = p.exec.config().tcp;
        p.intent([0.0; 3], Action::None);
        let start = p.tcp();
        for (v, ms) in looks {
            for j in 0..ms {
                if !matches!(p.exec.mode(), Mode::Retreat(_)) { break; }
                if j % 20 == 0 { p.intent(v, Action::None); }
                let out = p.tick();
                let t1 = p.tcp();
                let d: [f64; 3] = core::array::from_fn(|i| t1[i] - start[i]);
                let along: f64 = (0..3).map(|i| d[i] * n[i]).sum();
                let lateral = (0..3).map(|i| (d[i] - along * n[i]).powi(2)).sum::<f64>().sqrt();
                let f = p.force_n();
                prop_assert!(f <= f_min + 0.05, "force rose {} → {}", f_min, f);
                f_min = f_min.min(f);
                prop_assert!(along >= -1e-6 && lateral <= 1e-3 + 0.05 * along, "moved {:?}: {} along the normal, {} across", d, along, lateral);
                let v = tcp_velocity(&p.q, &out.dq_c, &tcp);
                prop_assert!((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt() <= speed * 1.05 + 1e-4);
            }
        }
    }
}

/// Requirement (issue 12.6): pressing into a table latches Force; after the reset the
/// retreat frees the arm (straight up, the way the table pushes), and the session goes
/// on: arm, move.
#[test]
fn pressing_into_a_table_latches_force_and_the_retreat_frees_the_arm() {
    let mut p = Plant::ready();
    p.arm();
    let z0 = p.tcp()[2];
    p.contact = Some(Spring {
        point: [0.0, 0.0, z0 - 0.03],
        normal: [0.0, 0.0, 1.0],
        k: 5000.0,
    });
    p.drive([0.0, 0.0, -0.05], 3000);
    assert_eq!(p.exec.mode(), Mode::EStop(EStopReason::Force));
    assert!(p.force_n() > 30.0, "still pressing: {}", p.force_n());
    p.drive([0.0; 3], 1100);
    p.exec.on_action(Action::Arm);
    p.tick();
    assert_eq!(
        p.exec.mode(),
        Mode::EStop(EStopReason::Force),
        "arm refused"
    );
    p.exec.on_action(Action::ResetEStop);
    p.tick();
    assert_eq!(p.exec.mode(), Mode::Retreat(EStopReason::Force));
    // Looking sideways does nothing; looking up (or up-and-sideways) retreats.
    p.drive([0.0; 3], 100);
    let t = p.tcp();
    p.drive([0.0, 0.08, 0.0], 500);
    assert!((p.tcp()[1] - t[1]).abs() < 1e-4, "sideways moved it");
    p.drive([0.0, 0.05, 0.08], 3000);
    assert_eq!(p.exec.mode(), Mode::Disarmed, "force {}", p.force_n());
    assert!(p.force_n() < 20.0);
    p.drive([0.0; 3], 500);
    p.arm();
    assert_eq!(p.exec.mode(), Mode::Armed);
    let t = p.tcp();
    p.drive([0.0, 0.05, 0.0], 1000);
    assert!(p.tcp()[1] - t[1] > 0.02, "moves again after re-arming");
}

/// Requirement (policy table): a cage breach is the caregiver's to clear.
#[test]
fn only_the_caregiver_clears_caregiver_latches() {
    let mut p = Plant::ready();
    p.arm();
    for _ in 0..20_000 {
        p.q[0] += 0.3e-3;
        p.tick();
        if matches!(p.exec.mode(), Mode::EStop(_)) {
            break;
        }
    }
    assert_eq!(p.exec.mode(), Mode::EStop(EStopReason::CageBreach));
    for _ in 0..1500 {
        p.tick();
    }
    p.exec.on_action(Action::ResetEStop);
    p.tick();
    assert_eq!(p.exec.mode(), Mode::EStop(EStopReason::CageBreach));
    p.exec.on_action(Action::CaregiverReset);
    p.tick();
    assert_eq!(p.exec.mode(), Mode::Disarmed);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// Requirement (issue 12.7): an e-stop keeps the path: every joint reaches zero
    /// within a few ms of the others, and the TCP stops on the line it was moving along.
    #[test]
    fn estop_stops_every_joint_together_along_the_path(
        v in proptest::array::uniform3(-0.8f64..0.8), ms in 100u32..600,
    ) {
        let mut p = Plant::ready();
        p.arm();
        p.drive(v, ms);
        let tcp = p.exec.config().tcp;
        let d0 = tcp_velocity(&p.q, &p.dq, &tcp);
        let speed = (d0[0] * d0[0] + d0[1] * d0[1] + d0[2] * d0[2]).sqrt();
        prop_assume!(speed > 0.05);
        let p0 = p.tcp();
        p.exec.on_action(Action::EStop);
        let mut zero_at = [None; 7];
        for k in 0..1500u32 {
            let out = p.tick();
            for i in 0..7 {
                if out.dq_c[i] == 0.0 && zero_at[i].is_none() { zero_at[i] = Some(k); }
                if out.dq_c[i] != 0.0 { zero_at[i] = None; }
            }
        }
        let z: Vec<u32> = zero_at.iter().map(|z| z.unwrap_or(0)).collect();
        let moving: Vec<u32> = z.iter().copied().filter(|k| *k > 0).collect();
        if let (Some(lo), Some(hi)) = (moving.iter().min(), moving.iter().max()) {
            prop_assert!(hi - lo <= 5, "joints stopped at {:?}", z);
        }
        let t = p.tcp();
        let d: [f64; 3] = core::array::from_fn(|i| t[i] - p0[i]);
        let along: f64 = (0..3).map(|i| d[i] * d0[i] / speed).sum();
        let lateral = (0..3).map(|i| (d[i] - along * d0[i] / speed).powi(2)).sum::<f64>().sqrt();
        prop_assert!(lateral <= 0.5e-3 + 0.05 * along.abs(), "stopped {} off the line after {} along it", lateral, along);
    }
}

/// Requirement (policy `arm_clears`): a stop of the link alone (link loss, communication
/// reflex) is cleared by the user's deliberate Arm dwell too — but only once the cause is
/// gone: while states are missing or the robot still reports the reflex, Arm is refused.
#[test]
fn a_link_stop_is_cleared_by_arm_only_once_the_link_is_back() {
    let mut p = Plant::ready();
    p.arm();
    p.exec.on_link_lost();
    assert!(matches!(p.exec.mode(), Mode::EStop(_)));
    p.exec.on_action(Action::Arm);
    assert!(
        matches!(p.exec.mode(), Mode::EStop(_)),
        "armed with the link down"
    );
    p.tick();
    p.exec.on_action(Action::Arm);
    p.tick();
    assert_eq!(
        p.exec.mode(),
        Mode::Armed,
        "states are back: a deliberate Arm re-arms"
    );

    tick_with(&mut p, ReflexClass::Communication);
    assert!(matches!(p.exec.mode(), Mode::EStop(_)));
    for _ in 0..50 {
        p.exec.on_action(Action::Arm);
        tick_with(&mut p, ReflexClass::Communication);
        assert!(
            matches!(p.exec.mode(), Mode::EStop(_)),
            "armed while the robot is in reflex"
        );
    }
    p.tick();
    p.exec.on_action(Action::Arm);
    p.tick();
    assert_eq!(p.exec.mode(), Mode::Armed);
}
