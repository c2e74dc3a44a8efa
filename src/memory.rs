//! What memory the system has and this process holds, read from `/proc`
//! (Linux; elsewhere unknown): the figures the build's estimate, its refusal
//! and the loader's size check are made against.

/// Memory the system reports as available, in bytes (None if unknown).
pub fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Resident memory of this process now, in bytes (0 if unknown).
pub fn current_resident_bytes() -> u64 {
    proc_status_kib("VmRSS:") * 1024
}

/// A `/proc/self/status` line's value in KiB (0 if unknown).
fn proc_status_kib(key: &str) -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|t| {
            t.lines().find(|l| l.starts_with(key)).and_then(|l| {
                l.split_whitespace()
                    .nth(1)
                    .and_then(|v| v.parse::<u64>().ok())
            })
        })
        .unwrap_or(0)
}

/// Peak resident memory of this process so far, in bytes (0 if unknown).
pub fn peak_resident_bytes() -> u64 {
    proc_status_kib("VmHWM:") * 1024
}
