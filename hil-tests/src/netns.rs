//! Run code inside a fresh network namespace (needs root and `ip` from iproute2).
//!
//! [`in_netns`] creates `ip netns add NAME`, runs the closure on a new thread that has joined
//! the namespace with `setns(2)` (threads it spawns inherit it; sockets it opens belong to it),
//! and deletes the namespace afterwards. When namespaces are unavailable it returns `Err(reason)` so
//! the caller can print one line and skip.
#![allow(unsafe_code)]

use std::os::fd::AsRawFd;
use std::process::Command;
use std::sync::atomic::{AtomicU32, Ordering};

static COUNTER: AtomicU32 = AtomicU32::new(0);

/// Run `ip ARGS...` (inside the current thread's namespace); true on success.
pub fn ip(args: &[&str]) -> bool {
    Command::new("ip")
        .args(args)
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
}

/// A name unique to this process and call.
pub fn unique_name(prefix: &str) -> String {
    format!(
        "{prefix}{}x{}",
        std::process::id() % 100_000,
        COUNTER.fetch_add(1, Ordering::SeqCst)
    )
}

/// Create a namespace, run `f` inside it (on a new thread), delete the namespace.
///
/// # Errors
/// The reason, when the namespace cannot be created or joined.
///
/// # Panics
/// Re-raises a panic of `f` (after deleting the namespace).
pub fn in_netns<R: Send + 'static>(
    f: impl FnOnce(&str) -> R + Send + 'static,
) -> Result<R, String> {
    let name = unique_name("mtshil");
    if !ip(&["netns", "add", &name]) {
        return Err("`ip netns add` failed (needs root and iproute2)".to_string());
    }
    let path = format!("/var/run/netns/{name}");
    let n2 = name.clone();
    let out = std::thread::spawn(move || -> Result<R, String> {
        let file = std::fs::File::open(&path).map_err(|e| format!("open {path}: {e}"))?;
        // SAFETY: setns(2) with a valid namespace fd owned by `file` for the call; it only
        // changes the calling thread's network namespace.
        let r = unsafe { libc::setns(file.as_raw_fd(), libc::CLONE_NEWNET) };
        if r != 0 {
            return Err(format!("setns: {}", std::io::Error::last_os_error()));
        }
        ip(&["link", "set", "lo", "up"]);
        Ok(f(&n2))
    })
    .join();
    ip(&["netns", "del", &name]);
    match out {
        Ok(r) => r,
        Err(p) => std::panic::resume_unwind(p),
    }
}
