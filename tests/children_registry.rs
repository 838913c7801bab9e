//! The child-process registry's end-of-run sweep kills the service's own children and
//! leaves a simulator's (run in the same process by `dgui sim` and `bench ycb`) alone, and
//! an owner never kills or waits for a pid the sweep already reaped. Its own test binary:
//! the registry is process-wide, and a sweep would kill other tests' decoders.

use std::process::Command;

use dgui::sys::children::{self, Owner};

fn alive(pid: u32) -> bool {
    // Signal 0: "could I signal it?" — false once it is gone and reaped.
    // SAFETY: kill(2) with signal 0 sends nothing.
    unsafe { libc::kill(pid as libc::pid_t, 0) == 0 }
}

#[test]
// The sweep under test reaps the service's child; waiting for it again is what must not happen.
#[allow(clippy::zombie_processes)]
fn the_services_sweep_kills_only_its_own_children_and_owners_skip_what_it_reaped() {
    let mut service = children::spawn(Command::new("sleep").arg("30")).unwrap();
    let mut sim = children::spawn_for(Owner::Sim, Command::new("sleep").arg("30")).unwrap();
    let (s_pid, m_pid) = (service.id(), sim.id());
    assert!(children::owned(s_pid) && children::owned(m_pid));

    assert_eq!(children::kill_service_children(), 1);
    assert!(!alive(s_pid), "the service's child outlived the sweep");
    assert!(
        !children::owned(s_pid),
        "a reaped pid is no longer ours to kill"
    );
    assert!(alive(m_pid), "the sweep killed the simulator's child");
    assert!(children::owned(m_pid));
    // What the owners' drops do: only for a pid still owned.
    if children::owned(s_pid) {
        let _ = service.kill();
    }
    let _ = sim.kill();
    let _ = sim.wait();
    children::reaped(m_pid);
    assert!(children::running().is_empty());
}
