//! The RT requirement on the client: once connected and moving, a cycle
//! (`recv_state` + `send_command`) allocates nothing. Proven with a counting global
//! allocator that only counts on the client's thread.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

use common::*;
use dgui_rt::fci::MoveStatus;

struct Counting;

static ALLOCS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    static TRACK: Cell<bool> = const { Cell::new(false) };
}

fn tracked() -> bool {
    TRACK.try_with(|t| t.get()).unwrap_or(false)
}

// SAFETY: forwards every call to the system allocator unchanged; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if tracked() {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if tracked() {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

#[test]
fn client_cycle_does_not_allocate_once_moving() {
    let _sim = sim(38, |_| {});
    let mut c = connect(38);
    start_velocity_motion(&mut c);
    drive(&mut c, 50, |_, _| [0.0; 7]).unwrap();
    TRACK.with(|t| t.set(true));
    let result = drive(&mut c, 1000, |k, _| {
        let mut dq = [0.0; 7];
        dq[0] = 0.1 * profile(k, 1000, 300);
        dq
    });
    TRACK.with(|t| t.set(false));
    result.unwrap();
    assert_eq!(
        ALLOCS.load(Ordering::Relaxed),
        0,
        "allocations in 1000 client cycles"
    );
    assert_eq!(c.finish_motion(), Ok(MoveStatus::Success));
}

/// The same requirement at FCI v10: the f32 state decode and the 371-byte command encode
/// (transcoded at the socket) allocate nothing either.
#[test]
fn client_cycle_does_not_allocate_once_moving_at_v10() {
    use dgui::robot::{ConnectOptions, FciClient};
    use dgui::sim::panda::{SimConfig, SimPanda};
    use dgui_rt::fci::ProtocolVersion;
    let ip = std::net::IpAddr::V4(std::net::Ipv4Addr::new(127, 0, 7, 4));
    let _sim = SimPanda::spawn(SimConfig {
        listen: ip,
        server_version: 10,
        ..SimConfig::default()
    })
    .expect("simulator binds its loopback address");
    let mut c = FciClient::connect(
        ip,
        &ConnectOptions {
            version: ProtocolVersion::V10,
            ..opts()
        },
    )
    .expect("v10 client connects");
    // Two simulators and clients share two cores here: if the robot trips its 20-lost-
    // commands rule, show it, recover as the appliance does, and measure again.
    for attempt in 1..=3 {
        start_velocity_motion(&mut c);
        let warm = drive(&mut c, 50, |_, _| [0.0; 7]);
        let before = ALLOCS.load(Ordering::Relaxed);
        TRACK.with(|t| t.set(true));
        let result = warm.and_then(|_| {
            drive(&mut c, 1000, |k, _| {
                let mut dq = [0.0; 7];
                dq[0] = 0.1 * profile(k, 1000, 300);
                dq
            })
        });
        TRACK.with(|t| t.set(false));
        match result {
            Ok(_) => {
                assert_eq!(
                    ALLOCS.load(Ordering::Relaxed) - before,
                    0,
                    "allocations in 1000 v10 client cycles"
                );
                assert_eq!(c.finish_motion(), Ok(MoveStatus::Success));
                return;
            }
            Err(e) => {
                println!("attempt {attempt}: the robot ended the motion ({e:?}); recovering");
                c.automatic_error_recovery().expect("recovery");
                c.clear_ended_motion();
            }
        }
    }
    panic!("three motions in a row were stopped by the robot");
}
