//! Starting threads without panicking.
//!
//! `std::thread::spawn` and `Scope::spawn` panic ("failed to spawn thread", exit 101) when the
//! system refuses a thread: each one reserves megabytes of address space for its stack, which a
//! tight `ulimit -v` does not leave, and counts against `ulimit -u`. rigidseg never panics, so
//! every thread is started here, through [`std::thread::Builder`]. A refusal is either an
//! [`Error`] saying what to do ([`spawn`], [`spawn_scoped`]) or, where the work can as well be
//! done on the calling thread ([`beside`], and the parallel helpers that use
//! [`spawn_scoped`]`.ok()`), done there: the same result, on fewer threads.

use crate::error::{Error, Result};
use std::thread::{Builder, JoinHandle, Scope, ScopedJoinHandle};

/// What the user reads when the system is out of threads, after "cannot start a thread".
const ADVICE: &str = "give fewer --threads, or more memory (ulimit -v) or processes (ulimit -u)";

/// The error for a thread the system would not start.
pub fn refused(err: &std::io::Error) -> Error {
    let reason = match err.raw_os_error() {
        Some(libc::EAGAIN) | Some(libc::ENOMEM) => "out of memory or processes".to_string(),
        _ => Error::reason(err),
    };
    Error::msg(format!("cannot start a thread ({reason}); {ADVICE}"))
}

/// Makes std's own failure to set up a thread it has started one line and exit 1 (the binary
/// calls this first thing; the library leaves panic hooks to the programs linking it).
///
/// Each new thread maps a small signal stack for stack-overflow reports before any of our code
/// runs on it; when even that mapping fails (the address space at its `ulimit -v` edge), std
/// panics there, outside any `catch_unwind`, and the process aborts. The hook sees that panic
/// first: it writes the same line as [`refused`] and exits ([`crate::oom::exit_with`], which
/// neither allocates nor races an out-of-memory line). Other panics go to the previous hook.
pub fn hook_setup_failures() {
    let previous = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        if info
            .location()
            .is_some_and(|l| l.file().ends_with("stack_overflow.rs"))
        {
            crate::oom::exit_with(&[
                b"rigidseg: error: cannot start a thread (out of memory or processes); ",
                ADVICE.as_bytes(),
                b"\n",
            ]);
        }
        previous(info)
    }));
}

/// [`std::thread::spawn`], a refusal being an error instead of a panic.
pub fn spawn<T, F>(f: F) -> Result<JoinHandle<T>>
where
    F: FnOnce() -> T + Send + 'static,
    T: Send + 'static,
{
    Builder::new().spawn(f).map_err(|e| refused(&e))
}

/// [`Scope::spawn`], a refusal being an error instead of a panic.
pub fn spawn_scoped<'scope, 'env, T, F>(
    scope: &'scope Scope<'scope, 'env>,
    f: F,
) -> Result<ScopedJoinHandle<'scope, T>>
where
    F: FnOnce() -> T + Send + 'scope,
    T: Send + 'scope,
{
    Builder::new()
        .spawn_scoped(scope, f)
        .map_err(|e| refused(&e))
}

/// `(side(), main())`: `side` on a thread of its own while `main` runs on this one, or, when no
/// thread can be started, both here one after the other. Either way the results are the same.
pub fn beside<S, M, RS, RM>(side: S, main: M) -> (RS, RM)
where
    S: Fn() -> RS + Sync,
    RS: Send,
    M: FnOnce() -> RM,
{
    let side = &side;
    std::thread::scope(|scope| match spawn_scoped(scope, side) {
        Ok(job) => {
            let main = main();
            let side = job.join().unwrap_or_else(|e| std::panic::resume_unwind(e));
            (side, main)
        }
        Err(_) => (side(), main()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_refusal_says_what_to_do_on_one_line() {
        let e = refused(&std::io::Error::from_raw_os_error(libc::EAGAIN));
        assert_eq!(
            e.message(),
            "cannot start a thread (out of memory or processes); give fewer --threads, or more \
             memory (ulimit -v) or processes (ulimit -u)"
        );
    }

    #[test]
    fn beside_gives_both_results() {
        let data = [1u64, 2, 3];
        let mut here = 0;
        let (side, main) = beside(
            || data.iter().sum::<u64>(),
            || {
                here += 1;
                data.len()
            },
        );
        assert_eq!((side, main, here), (6, 3, 1));
    }
}
