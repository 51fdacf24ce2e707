//! The persistent worker thread that takes its share of each step: it holds its
//! own scratch, and receives the step's description through a channel.

use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::sync::Arc;
use std::thread::JoinHandle;

use super::part::Layout;
use super::step::{run, Scratch, Work};

/// A persistent thread that runs thread `me`'s share of one step per message.
pub(super) struct Worker {
    tx: Option<SyncSender<Arc<Work>>>,
    rx: Receiver<()>,
    handle: Option<JoinHandle<()>>,
}

impl Worker {
    /// A worker that is thread `me` of every step, its scratch shaped by `lay`.
    pub(super) fn spawn(me: usize, lay: &Layout, cap: usize) -> Worker {
        let (tx, job_rx) = sync_channel::<Arc<Work>>(1);
        let (done_tx, rx) = sync_channel::<()>(1);
        let mut scratch = Scratch::new(lay, cap);
        let handle = std::thread::Builder::new()
            .name("lpopl-bank".into())
            .spawn(move || {
                while let Ok(work) = job_rx.recv() {
                    run(&work, me, &mut scratch);
                    // The step's description is let go before the caller hears
                    // that this share is done, so that it can reuse it.
                    drop(work);
                    if done_tx.send(()).is_err() {
                        break;
                    }
                }
            })
            .expect("failed to spawn the bank's worker thread");
        Worker {
            tx: Some(tx),
            rx,
            handle: Some(handle),
        }
    }

    /// Starts this worker's share of `work`.
    pub(super) fn start(&self, work: Arc<Work>) {
        self.tx
            .as_ref()
            .expect("worker channel open")
            .send(work)
            .expect("bank worker thread died");
    }

    /// Waits for the share started last; false if the thread died instead.
    pub(super) fn wait(&self) -> bool {
        self.rx.recv().is_ok()
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        self.tx = None; // closes the channel; the thread leaves its loop
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

impl std::fmt::Debug for Worker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Worker")
    }
}
