//! Running the firmware where its megabyte-sized maps and planners fit: on a thread with a large
//! stack (the firmware keeps them by value, as on the robot, and the main thread's 8 MB is too
//! small in debug builds).

/// Stack for a thread that builds the firmware's maps and planner, bytes.
pub const FIRMWARE_STACK_BYTES: usize = 256 << 20;

/// Runs `f` on a scoped thread with a `stack_bytes` stack and returns what it returns; a panic in
/// `f` carries on in the caller. `what` names the thread in the one panic of its own: when the
/// operating system refuses the thread.
pub fn on_big_stack<T: Send>(stack_bytes: usize, what: &str, f: impl FnOnce() -> T + Send) -> T {
    std::thread::scope(|s| {
        std::thread::Builder::new()
            .stack_size(stack_bytes)
            .spawn_scoped(s, f)
            .map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            .unwrap_or_else(|e| panic!("cannot spawn the {what} thread: {e}"))
    })
}
