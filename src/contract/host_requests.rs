//! The control socket's way to the vision side: user switches and macros are the vision
//! hook's business (it owns the pipeline, the profile and the macro player), so requests
//! wait in a small mailbox that the hook empties between gaze samples, and each carries
//! where its answer goes.

use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::sync::Mutex;
use std::time::Duration;

use dgui_wire::control::HostRequest;

pub type Reply = Result<String, String>;
/// A request and where its answer goes.
pub type Asked = (HostRequest, SyncSender<Reply>);

pub struct HostRequests {
    tx: SyncSender<Asked>,
    rx: Mutex<Option<Receiver<Asked>>>,
}

/// Longest a caller waits for the vision side (a profile switch reads and checks files).
pub const ANSWER_WITHIN: Duration = Duration::from_secs(3);

impl Default for HostRequests {
    fn default() -> Self {
        let (tx, rx) = sync_channel(8);
        HostRequests {
            tx,
            rx: Mutex::new(Some(rx)),
        }
    }
}

impl HostRequests {
    /// The one consumer (the vision hook) takes the receiving end.
    pub fn take_receiver(&self) -> Option<Receiver<Asked>> {
        self.rx.lock().ok()?.take()
    }

    /// Blocking: hand the request over and wait for the answer.
    pub fn ask(&self, r: HostRequest) -> Reply {
        let (rtx, rrx) = sync_channel(1);
        match self.tx.try_send((r, rtx)) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) => return Err("the vision side is busy".into()),
            Err(TrySendError::Disconnected(_)) => {
                return Err("no vision side is running to answer".into())
            }
        }
        rrx.recv_timeout(ANSWER_WITHIN).unwrap_or_else(|_| {
            Err("the vision side did not answer (no glasses loop running?)".into())
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_request_reaches_the_consumer_and_its_answer_comes_back() {
        let h = std::sync::Arc::new(HostRequests::default());
        let rx = h.take_receiver().unwrap();
        assert!(h.take_receiver().is_none(), "one consumer");
        let t = std::thread::spawn(move || {
            let (r, reply) = rx.recv().unwrap();
            assert_eq!(r, HostRequest::MacroPoint);
            reply.send(Ok("point 1".into())).unwrap();
        });
        assert_eq!(h.ask(HostRequest::MacroPoint), Ok("point 1".into()));
        t.join().unwrap();
    }
}
