//! Running out of memory is one line and exit status 1, like any other error.
//!
//! Rust's default reaction to a failed allocation prints "memory allocation of N bytes failed"
//! and aborts (SIGABRT, status 134, often a core dump), and stable Rust has no hook to change
//! it. [`Allocator`] is the system allocator with one difference: when it returns null, the
//! process writes `rigidseg: error: out of memory …` to standard error and exits with status 1.
//! The binary registers it as its `#[global_allocator]`; the library does not, so programs
//! linking it keep their own.
//!
//! Nothing on that path may allocate: the message is built in a stack buffer, written with
//! `write(2)` and followed by `_exit(2)` (no destructors or atexit handlers, which could
//! allocate). Output directories are only swapped in once complete, so an exit here leaves
//! OUTDIR as it was; the next run removes the hidden siblings this one left.

use std::alloc::{GlobalAlloc, Layout, System};

/// The system allocator, exiting with one line and status 1 when memory runs out.
pub struct Allocator;

// SAFETY: every call is forwarded to `System`, which upholds the `GlobalAlloc` contract; the
// only addition, on a null result, never returns.
unsafe impl GlobalAlloc for Allocator {
    #[inline]
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = System.alloc(layout);
        if p.is_null() {
            out_of_memory(layout.size());
        }
        p
    }

    #[inline]
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let p = System.alloc_zeroed(layout);
        if p.is_null() {
            out_of_memory(layout.size());
        }
        p
    }

    #[inline]
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }

    #[inline]
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = System.realloc(ptr, layout, new_size);
        if p.is_null() {
            out_of_memory(new_size);
        }
        p
    }
}

/// The line written when `bytes` could not be allocated, into `buf`; returns its length.
/// No allocation: digits are written into the caller's buffer.
pub fn message(bytes: usize, buf: &mut [u8; 256]) -> usize {
    const HEAD: &[u8] = b"rigidseg: error: out of memory (";
    // Memory grows with the mesh (and the threads' buffers), not with the frame count.
    const TAIL: &[u8] = b" bytes more were needed); give the job more memory (it grows with \
the mesh, not the frames) or use fewer --threads\n";
    let mut digits = [0u8; 20];
    let mut n = bytes;
    let mut i = digits.len();
    loop {
        i -= 1;
        digits[i] = b'0' + (n % 10) as u8;
        n /= 10;
        if n == 0 {
            break;
        }
    }
    let mut len = 0;
    for part in [HEAD, &digits[i..], TAIL] {
        let take = part.len().min(buf.len() - len);
        buf[len..len + take].copy_from_slice(&part[..take]);
        len += take;
    }
    len
}

#[cold]
#[inline(never)]
fn out_of_memory(bytes: usize) -> ! {
    let mut buf = [0u8; 256];
    let len = message(bytes, &mut buf);
    exit_with(&[&buf[..len]])
}

/// Set by the first thread to call [`exit_with`]: threads short of memory at once (the workers
/// of one step) would each write their line.
static EXITING: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Writes `parts` (one line) to standard error and exits with status 1, without allocating,
/// unwinding or running destructors. Only the first caller writes; the others wait for its exit.
pub fn exit_with(parts: &[&[u8]]) -> ! {
    // SAFETY: pause(2), write(2) from the caller's buffers and _exit(2); none allocates or
    // unwinds.
    unsafe {
        if EXITING.swap(true, std::sync::atomic::Ordering::SeqCst) {
            // Another thread is writing its line; its _exit ends this one too.
            loop {
                libc::pause();
            }
        }
        for part in parts {
            let mut done = 0;
            while done < part.len() {
                let n = libc::write(2, part[done..].as_ptr().cast(), part.len() - done);
                if n <= 0 {
                    break;
                }
                done += n as usize;
            }
        }
        libc::_exit(1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_message_is_one_line_with_the_size() {
        let mut buf = [0u8; 256];
        for (bytes, shown) in [
            (0, "(0 bytes"),
            (6291456, "(6291456 bytes"),
            (usize::MAX, "(18446744073709551615 bytes"),
        ] {
            let len = message(bytes, &mut buf);
            let text = std::str::from_utf8(&buf[..len]).unwrap();
            assert!(
                text.starts_with("rigidseg: error: out of memory "),
                "{text}"
            );
            assert!(text.contains(shown), "{text}");
            assert!(text.ends_with("--threads\n"), "{text}");
            assert_eq!(text.lines().count(), 1);
        }
    }
}
