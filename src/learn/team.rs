//! A team of threads that run one job at a time together, each on a state of its
//! own: the DQN bank's step and the SAC bank's phases.
//!
//! The threads other than the caller are spawned once, with the team, and wait
//! between jobs, so a job costs two channel messages per thread instead of a
//! thread spawned and joined. The states stay in the team, where the caller can
//! size or read them between jobs; during a job each thread has one of them.

use std::any::Any;
use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::thread::JoinHandle;

/// Threads `0..n` of a job, thread 0 the caller, with the states `states[i]`.
pub(crate) struct Team<S> {
    states: Vec<S>,
    /// Threads `1..n`.
    helpers: Vec<Helper>,
}

/// What a job's panic leaves: its payload.
type Outcome = Result<(), Box<dyn Any + Send>>;

/// One thread's share of a job: `call(job, me, state)` runs the job (`&F`) on
/// thread `me`'s state (`&mut S`), both behind pointers whose types `call` knows.
struct Share {
    call: unsafe fn(*const (), usize, *mut ()),
    job: *const (),
    me: usize,
    state: *mut (),
}

// SAFETY: a share is sent to the one thread that runs it, and what its pointers
// address outlives it: `Team::run` waits for every thread it sent a share to
// before it returns or unwinds. The job is `Sync` and the state `Send`
// (`Team::run`'s bounds).
unsafe impl Send for Share {}

/// Runs the job `job` (an `F`) on thread `me`'s state (an `S`).
///
/// # Safety
/// `job` points to a live `F` and `state` to an `S` that nothing else uses
/// while this runs.
unsafe fn call<S, F: Fn(usize, &mut S)>(job: *const (), me: usize, state: *mut ()) {
    // SAFETY: as the caller promises.
    let (job, state) = unsafe { (&*(job as *const F), &mut *(state as *mut S)) };
    job(me, state);
}

/// A waiting thread of the team.
struct Helper {
    tx: SyncSender<Share>,
    rx: Receiver<Outcome>,
    handle: JoinHandle<()>,
}

impl Helper {
    fn spawn() -> Helper {
        let (tx, shares) = sync_channel::<Share>(1);
        let (done, rx) = sync_channel::<Outcome>(1);
        let handle = std::thread::Builder::new()
            .name("lpopl-team".into())
            .spawn(move || {
                while let Ok(s) = shares.recv() {
                    // SAFETY: `Team::run` keeps the job and the state alive, and
                    // the state this thread's alone, until it hears back.
                    let outcome = catch_unwind(AssertUnwindSafe(|| unsafe {
                        (s.call)(s.job, s.me, s.state)
                    }));
                    if done.send(outcome).is_err() {
                        break;
                    }
                }
            })
            .expect("failed to spawn a worker thread");
        Helper { tx, rx, handle }
    }
}

impl<S> Drop for Team<S> {
    fn drop(&mut self) {
        for Helper { tx, handle, .. } in self.helpers.drain(..) {
            drop(tx); // closes the channel: the thread leaves its loop
            let _ = handle.join();
        }
    }
}

impl<S: Send> Team<S> {
    /// A team of one thread per state: the caller, and `states.len() − 1` threads
    /// spawned now.
    ///
    /// # Panics
    /// If `states` is empty.
    pub(crate) fn new(states: Vec<S>) -> Team<S> {
        assert!(!states.is_empty(), "a team has one thread at least");
        let helpers = (1..states.len()).map(|_| Helper::spawn()).collect();
        Team { states, helpers }
    }

    /// The threads' states, the caller's first.
    pub(crate) fn states(&self) -> &[S] {
        &self.states
    }

    /// The threads' states, to be changed between jobs.
    pub(crate) fn states_mut(&mut self) -> &mut [S] {
        &mut self.states
    }

    /// Runs `job(i, &mut states[i])` on every thread i at once (the caller is
    /// thread 0) and returns when all are done. If a thread's share panics, the
    /// others still finish, and the first panic (the caller's own first) then
    /// carries on in the caller.
    pub(crate) fn run<F: Fn(usize, &mut S) + Sync>(&mut self, job: &F) {
        let died = || Box::new("a worker thread died") as Box<dyn Any + Send>;
        let (own, others) = self.states.split_first_mut().expect("one state at least");
        let mut started = 0;
        let mut panic = None;
        for (i, (h, state)) in self.helpers.iter().zip(others).enumerate() {
            let share = Share {
                call: call::<S, F>,
                job: job as *const F as *const (),
                me: i + 1,
                state: state as *mut S as *mut (),
            };
            if h.tx.send(share).is_err() {
                panic = Some(died());
                break;
            }
            started += 1;
        }
        // The caller's share is caught, so that every thread started is waited
        // for before this returns or unwinds: none is left using the job or its
        // state.
        if panic.is_none() {
            panic = catch_unwind(AssertUnwindSafe(|| job(0, own))).err();
        }
        for h in &self.helpers[..started] {
            if let Err(p) = h.rx.recv().unwrap_or_else(|_| Err(died())) {
                panic.get_or_insert(p);
            }
        }
        if let Some(p) = panic {
            resume_unwind(p);
        }
    }
}

impl<S: Clone + Send> Clone for Team<S> {
    /// A team of as many threads, with copies of the states.
    fn clone(&self) -> Team<S> {
        Team::new(self.states.clone())
    }
}

impl<S> std::fmt::Debug for Team<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Team({} threads)", self.states.len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    #[test]
    fn every_thread_runs_each_job_on_its_own_state() {
        let mut team = Team::new(vec![Vec::<usize>::new(); 3]);
        for round in 0..4 {
            team.run(&|me, s: &mut Vec<usize>| s.push(10 * round + me));
        }
        let want: Vec<Vec<usize>> = (0..3)
            .map(|me| (0..4).map(|r| 10 * r + me).collect())
            .collect();
        assert_eq!(team.states(), &want[..]);
    }

    #[test]
    fn a_job_borrows_from_the_caller_and_threads_share_its_work() {
        let mut team = Team::new(vec![0usize; 2]);
        let left = AtomicUsize::new(1000);
        let taken = |_: usize, s: &mut usize| {
            while left
                .fetch_update(Ordering::AcqRel, Ordering::Acquire, |n| n.checked_sub(1))
                .is_ok()
            {
                *s += 1;
            }
        };
        team.run(&taken);
        assert_eq!(left.load(Ordering::Acquire), 0);
        assert_eq!(team.states().iter().sum::<usize>(), 1000);
    }

    #[test]
    fn a_helpers_panic_reaches_the_caller_and_the_team_goes_on() {
        let mut team = Team::new(vec![0u32; 2]);
        let got = catch_unwind(AssertUnwindSafe(|| {
            team.run(&|me, s: &mut u32| {
                *s += 1;
                assert!(me != 1, "thread one fails");
            })
        }));
        let payload = got.expect_err("the helper's panic is the caller's");
        let msg = payload
            .downcast_ref::<&str>()
            .copied()
            .or_else(|| payload.downcast_ref::<String>().map(String::as_str));
        assert_eq!(msg, Some("thread one fails"));
        assert_eq!(team.states(), &[1, 1]);
        team.run(&|_, s: &mut u32| *s += 1);
        assert_eq!(team.states(), &[2, 2]);
    }

    #[test]
    fn a_clone_has_its_own_threads_and_states() {
        let mut team = Team::new(vec![1u8, 2]);
        let mut copy = team.clone();
        copy.run(&|_, s: &mut u8| *s *= 10);
        team.run(&|_, s: &mut u8| *s += 1);
        assert_eq!(copy.states(), &[10, 20]);
        assert_eq!(team.states(), &[2, 3]);
    }
}
