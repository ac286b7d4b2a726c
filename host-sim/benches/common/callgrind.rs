//! Callgrind's client requests (valgrind.h's documented magic instruction sequence), so a bench
//! can zero and dump callgrind's counters around exactly the code it measures. Outside valgrind
//! the sequence is a no-op (the rotations of `rdi` add up to 128 bits) and costs a few cycles.
#![allow(dead_code)]

use std::path::Path;
use std::process::Command;

/// `VG_USERREQ_TOOL_BASE('C', 'T')`: callgrind's request numbers start here.
const CALLGRIND_BASE: u64 = (b'C' as u64) << 24 | (b'T' as u64) << 16;
const DUMP_STATS: u64 = CALLGRIND_BASE;
const ZERO_STATS: u64 = CALLGRIND_BASE + 1;
const START_INSTRUMENTATION: u64 = CALLGRIND_BASE + 4;
const STOP_INSTRUMENTATION: u64 = CALLGRIND_BASE + 5;

#[cfg(target_arch = "x86_64")]
fn request(code: u64) {
    let args: [u64; 6] = [code, 0, 0, 0, 0, 0];
    let mut result: u64 = 0;
    // SAFETY: the sequence only rotates rdi by a full 128 bits and exchanges rbx with itself,
    // so natively it changes nothing; valgrind recognises it and reads `args` (six u64s).
    unsafe {
        core::arch::asm!(
            "rol rdi, 3",
            "rol rdi, 13",
            "rol rdi, 61",
            "rol rdi, 51",
            "xchg rbx, rbx",
            inout("rdx") result,
            in("rax") args.as_ptr(),
            inout("rdi") 0u64 => _,
            options(nostack),
        );
    }
    let _ = result;
}

#[cfg(not(target_arch = "x86_64"))]
fn request(_code: u64) {}

/// Sets callgrind's event counters to zero (`CALLGRIND_ZERO_STATS`).
pub fn zero_stats() {
    request(ZERO_STATS);
}

/// Writes callgrind's counters since the last zeroing or dump to a new file part and zeroes
/// them (`CALLGRIND_DUMP_STATS`).
pub fn dump_stats() {
    request(DUMP_STATS);
}

/// Turns instrumentation on (`CALLGRIND_START_INSTRUMENTATION`; with `--instr-atstart=no` the
/// code between measurements runs several times faster under valgrind).
pub fn start_instrumentation() {
    request(START_INSTRUMENTATION);
}

/// Turns instrumentation off (`CALLGRIND_STOP_INSTRUMENTATION`).
pub fn stop_instrumentation() {
    request(STOP_INSTRUMENTATION);
}

/// Runs `f` with instrumentation on and returns its result; its instructions go to a dump part
/// of their own.
pub fn measure<T>(f: impl FnOnce() -> T) -> T {
    start_instrumentation();
    zero_stats();
    let out = f();
    dump_stats();
    stop_instrumentation();
    out
}

/// The instruction counts of callgrind's per-call dumps in `dir` (prefix `cg.out`), in dump order.
pub fn read_dumps(dir: &Path) -> Vec<u64> {
    let mut parts: Vec<(u32, u64)> = Vec::new();
    for entry in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let Ok(text) = std::fs::read_to_string(entry.path()) else {
            continue;
        };
        let mut part = None;
        let mut total = None;
        let mut after = false;
        for line in text.lines() {
            if let Some(v) = line.strip_prefix("part: ") {
                part = v.trim().parse::<u32>().ok();
            } else if let Some(v) = line.strip_prefix("summary: ") {
                total = v
                    .split_whitespace()
                    .next()
                    .and_then(|v| v.parse::<u64>().ok());
            } else if let Some(v) = line.strip_prefix("totals: ") {
                total = total.or(v.split_whitespace().next().and_then(|v| v.parse().ok()));
            } else if line.starts_with("desc: Trigger:") {
                after = line.contains("Client Request");
            }
        }
        if let (Some(p), Some(t), true) = (part, total, after) {
            parts.push((p, t));
        }
    }
    parts.sort();
    parts.into_iter().map(|(_, t)| t).collect()
}

/// True when `valgrind` runs here.
pub fn valgrind_available() -> bool {
    Command::new("valgrind")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}
