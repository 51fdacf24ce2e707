//! A team of threads that run one job at a time together, each on a state of its
//! own, and the deal that shares a job's items out between them: the DQN bank's
//! step and the SAC bank's phases; and the [`Rendezvous`] where a job's threads
//! meet between its phases (the shared-torso DQN's step).
//!
//! The threads other than the caller are spawned once, with the team, and wait
//! between jobs, so a job costs two channel messages per thread instead of a
//! thread spawned and joined. The states stay in the team, where the caller can
//! size or read them between jobs; during a job each thread has one of them.
//!
//! A job's items (a bank's members) are shared out by a [`Deal`]: each thread
//! has a run of them of its own to start on and, once that is done, takes what
//! the others have left, so a thread that a busy core slows does less of the
//! job instead of keeping the others waiting. [`Dealt`] hands out the items of
//! a slice that way, each to the one thread that takes it.

use std::any::Any;
use std::marker::PhantomData;
use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::sync::Mutex;
use std::thread::{JoinHandle, Thread};
use std::time::{Duration, Instant};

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

/// Sizes of `threads` contiguous runs of `n` items, as even as they can be (the
/// first `n % threads` one larger).
pub(crate) fn shares(n: usize, threads: usize) -> impl Iterator<Item = usize> {
    (0..threads).map(move |p| n / threads + usize::from(p < n % threads))
}

/// Items `0..n` of a job dealt out to its threads, each item to exactly one.
///
/// The items lie in contiguous runs, one per thread. Each thread takes the
/// items of its own run one at a time from the front and, when its run is done,
/// takes the remaining items of the others from the back, so a thread slowed by
/// something else on its core does less of the job instead of holding the
/// others up. An item is taken by one thread only (a compare-and-swap on its
/// run's counters); whatever is done with it should not depend on which.
#[derive(Debug, Default)]
pub(crate) struct Deal {
    runs: Vec<Run>,
}

/// One thread's run: its first item, and its items not yet taken, `lo..hi`
/// (counted from `first`) as `lo | hi << 32`.
#[derive(Debug)]
struct Run {
    first: usize,
    left: AtomicU64,
}

impl Clone for Deal {
    /// An empty deal: a deal is set afresh for every job.
    fn clone(&self) -> Deal {
        Deal::default()
    }
}

impl Deal {
    /// Runs of `sizes` items, one per thread in order, every item left to take.
    pub(crate) fn set(&mut self, sizes: impl IntoIterator<Item = usize>) {
        self.runs.clear();
        let mut first = 0;
        for k in sizes {
            self.runs.push(Run {
                first,
                left: AtomicU64::new((k as u64) << 32),
            });
            first += k;
        }
    }

    /// The next item for thread `me`: `(run, index within the run)`.
    #[inline(always)]
    pub(crate) fn take(&self, me: usize) -> Option<(usize, usize)> {
        let n = self.runs.len();
        if let Some(i) = take_end(&self.runs[me].left, true) {
            return Some((me, i));
        }
        (1..n).find_map(|d| {
            let p = (me + d) % n;
            take_end(&self.runs[p].left, false).map(|i| (p, i))
        })
    }
}

/// Takes the first (or last) item left in `lo..hi`.
#[inline(always)]
fn take_end(left: &AtomicU64, front: bool) -> Option<usize> {
    let mut cur = left.load(Ordering::Acquire);
    loop {
        let (lo, hi) = (cur & 0xffff_ffff, cur >> 32);
        if lo >= hi {
            return None;
        }
        let (next, got) = if front {
            (cur + 1, lo)
        } else {
            (lo | (hi - 1) << 32, hi - 1)
        };
        match left.compare_exchange_weak(cur, next, Ordering::AcqRel, Ordering::Acquire) {
            Ok(_) => return Some(got as usize),
            Err(seen) => cur = seen,
        }
    }
}

/// The items of a slice, each with its row of a second slice, as a [`Deal`]
/// hands them out to the threads of a job: each to the one thread that takes
/// it, mutably.
pub(crate) struct Dealt<'a, T, R> {
    items: *mut T,
    rows: *mut R,
    width: usize,
    deal: &'a Deal,
    _borrows: PhantomData<(&'a mut [T], &'a mut [R])>,
}

// SAFETY: a `Dealt` gives out each item and row once (the deal takes each
// index once), so sharing it between threads shares no `&mut` between them:
// it sends items and rows to other threads, which `T: Send` and `R: Send` allow.
unsafe impl<T: Send, R: Send> Sync for Dealt<'_, T, R> {}

impl<'a, T, R> Dealt<'a, T, R> {
    /// Deals out `items` on `threads` threads, item i with
    /// `rows[i·width..(i+1)·width]`, `deal` set afresh for them.
    ///
    /// # Panics
    /// If `threads` is 0 or `rows` holds fewer than `width` per item.
    pub(crate) fn new(
        deal: &'a mut Deal,
        threads: usize,
        items: &'a mut [T],
        rows: &'a mut [R],
        width: usize,
    ) -> Dealt<'a, T, R> {
        assert!(threads > 0, "a deal has one thread at least");
        assert!(rows.len() >= items.len() * width, "a row for every item");
        deal.set(shares(items.len(), threads));
        Dealt {
            items: items.as_mut_ptr(),
            rows: rows.as_mut_ptr(),
            width,
            deal,
            _borrows: PhantomData,
        }
    }

    /// The next item for thread `me` (below the `threads` of [`Dealt::new`]):
    /// its index, the item and its row.
    #[inline(always)]
    pub(crate) fn take(&self, me: usize) -> Option<(usize, &'a mut T, &'a mut [R])> {
        let (run, i) = self.deal.take(me)?;
        let at = self.deal.runs[run].first + i;
        // SAFETY: the deal covers the items (`Dealt::new`) and takes index `at`
        // once, so nothing else borrows item `at` or its row, which lie within
        // the slices borrowed for `'a`.
        unsafe {
            Some((
                at,
                &mut *self.items.add(at),
                std::slice::from_raw_parts_mut(self.rows.add(at * self.width), self.width),
            ))
        }
    }
}

/// Where the threads of one job meet between its phases: [`Rendezvous::wait`]
/// returns once every thread has called it, so what each wrote before it is
/// there for all to read after it. A thread waiting spins for a while (the
/// others are working on their cores and come soon), then sleeps until the
/// last one arrives, so that on a busy machine it leaves its core to them.
///
/// A thread that panics during the job marks the meeting broken (hold a
/// [`Rendezvous::guard`] while working): the others then stop waiting, and
/// [`Rendezvous::wait`] tells them to leave the job, so the panic reaches the
/// caller instead of leaving threads waiting for ever.
#[derive(Debug)]
pub(crate) struct Rendezvous {
    threads: usize,
    arrived: AtomicUsize,
    /// Meetings completed.
    passed: AtomicUsize,
    broken: AtomicBool,
    /// Threads that went to sleep waiting (some perhaps woken already).
    sleepers: Mutex<Vec<Thread>>,
}

/// Breaks its meeting if dropped while its thread panics.
pub(crate) struct BreakOnPanic<'a>(&'a Rendezvous);

impl Drop for BreakOnPanic<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.0.broken.store(true, Ordering::Release);
            self.0.wake();
        }
    }
}

impl Rendezvous {
    /// How long a waiting thread spins before it sleeps.
    const SPIN: Duration = Duration::from_micros(50);

    /// A meeting of `threads` threads.
    pub(crate) fn new(threads: usize) -> Rendezvous {
        Rendezvous {
            threads,
            arrived: AtomicUsize::new(0),
            passed: AtomicUsize::new(0),
            broken: AtomicBool::new(false),
            sleepers: Mutex::new(Vec::with_capacity(threads)),
        }
    }

    /// Ready for a new job (whatever the last one left), while no thread uses it.
    pub(crate) fn reset(&mut self) {
        *self.arrived.get_mut() = 0;
        *self.broken.get_mut() = false;
        self.sleepers
            .get_mut()
            .unwrap_or_else(|e| e.into_inner())
            .clear();
    }

    /// To hold while working on the job: breaks the meeting if the thread panics.
    pub(crate) fn guard(&self) -> BreakOnPanic<'_> {
        BreakOnPanic(self)
    }

    /// Wakes every sleeper.
    fn wake(&self) {
        let mut sleepers = self.sleepers.lock().unwrap_or_else(|e| e.into_inner());
        for t in sleepers.drain(..) {
            t.unpark();
        }
    }

    /// Whether the waiting should end: the meeting after `passed` is over, or
    /// broken.
    #[inline]
    fn over(&self, passed: usize) -> bool {
        self.passed.load(Ordering::Acquire) != passed || self.broken.load(Ordering::Acquire)
    }

    /// Waits for every thread of the job; `None` if one of them panicked (the
    /// caller should leave the job).
    #[inline]
    pub(crate) fn wait(&self) -> Option<()> {
        if self.threads > 1 {
            let passed = self.passed.load(Ordering::Acquire);
            if self.arrived.fetch_add(1, Ordering::AcqRel) + 1 == self.threads {
                // The last to arrive: every other thread is waiting for `passed`
                // to move, so none touches `arrived` before it has.
                self.arrived.store(0, Ordering::Relaxed);
                self.passed.fetch_add(1, Ordering::AcqRel);
                self.wake();
            } else {
                self.wait_for(passed);
            }
        }
        (!self.broken.load(Ordering::Acquire)).then_some(())
    }

    /// Spins, then sleeps, until the meeting after `passed` is over.
    fn wait_for(&self, passed: usize) {
        let start = Instant::now();
        while !self.over(passed) {
            for _ in 0..64 {
                std::hint::spin_loop();
            }
            if start.elapsed() > Self::SPIN {
                // Registered before the last look, so that a last arrival
                // after that look wakes this thread.
                let me = std::thread::current();
                self.sleepers
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .push(me);
                while !self.over(passed) {
                    std::thread::park();
                }
                return;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn a_thread_takes_its_own_run_from_the_front_then_the_others_from_the_back() {
        let mut deal = Deal::default();
        deal.set([3, 2, 4]);
        let order: Vec<_> = std::iter::from_fn(|| deal.take(1)).collect();
        let want = [
            (1, 0),
            (1, 1),
            (2, 3),
            (2, 2),
            (2, 1),
            (2, 0),
            (0, 2),
            (0, 1),
            (0, 0),
        ];
        assert_eq!(order, want);
        assert_eq!(deal.take(0), None);
    }

    #[test]
    fn threads_taking_at_once_take_every_item_exactly_once() {
        let mut deal = Deal::default();
        deal.set([250, 1, 249, 300]);
        let mut team = Team::new(vec![Vec::new(); 4]);
        team.run(&|me, taken: &mut Vec<(usize, usize)>| {
            taken.extend(std::iter::from_fn(|| deal.take(me)));
        });
        let mut all: Vec<_> = team.states().concat();
        all.sort_unstable();
        let mut want = Vec::new();
        for (p, k) in [250, 1, 249, 300].into_iter().enumerate() {
            want.extend((0..k).map(|i| (p, i)));
        }
        assert_eq!(all, want);
    }

    #[test]
    fn dealt_items_come_each_once_with_their_rows() {
        let mut deal = Deal::default();
        let mut items: Vec<usize> = vec![0; 7];
        let mut rows: Vec<usize> = vec![0; 14];
        let dealt = Dealt::new(&mut deal, 3, &mut items, &mut rows, 2);
        let mut team = Team::new(vec![0usize; 3]);
        team.run(&|me, n: &mut usize| {
            while let Some((i, item, row)) = dealt.take(me) {
                *item += 1 + i;
                row.fill(i);
                *n += 1;
            }
        });
        assert_eq!(team.states().iter().sum::<usize>(), 7);
        assert_eq!(items, (1..8).collect::<Vec<_>>());
        let want: Vec<usize> = (0..7).flat_map(|i| [i, i]).collect();
        assert_eq!(rows, want);
    }

    #[test]
    fn shares_are_as_even_as_they_can_be() {
        assert_eq!(shares(10, 3).collect::<Vec<_>>(), [4, 3, 3]);
        assert_eq!(shares(2, 2).collect::<Vec<_>>(), [1, 1]);
        assert_eq!(shares(5, 1).collect::<Vec<_>>(), [5]);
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

    #[test]
    fn threads_that_meet_see_what_the_others_wrote_before() {
        let meet = Rendezvous::new(2);
        let cells: Vec<AtomicUsize> = (0..2).map(|_| AtomicUsize::new(0)).collect();
        let mut team = Team::new(vec![Vec::new(); 2]);
        team.run(&|me, seen: &mut Vec<usize>| {
            for round in 1..=1000 {
                cells[me].store(round, Ordering::Relaxed);
                meet.wait().unwrap();
                seen.push(cells[1 - me].load(Ordering::Relaxed));
                meet.wait().unwrap();
            }
        });
        let want: Vec<usize> = (1..=1000).collect();
        assert_eq!(team.states(), &[want.clone(), want]);
    }

    #[test]
    fn a_panic_breaks_the_meeting_and_the_waiting_thread_leaves() {
        let mut meet = Rendezvous::new(2);
        let mut team = Team::new(vec![None; 2]);
        let got = catch_unwind(AssertUnwindSafe(|| {
            team.run(&|me, left: &mut Option<bool>| {
                let _guard = meet.guard();
                assert!(me != 1, "thread one fails");
                *left = Some(meet.wait().is_none());
            })
        }));
        assert!(got.is_err());
        assert_eq!(team.states(), &[Some(true), None]);
        meet.reset();
        team.run(&|_, left: &mut Option<bool>| *left = Some(meet.wait().is_none()));
        assert_eq!(team.states(), &[Some(false), Some(false)]);
    }
}
