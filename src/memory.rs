//! What memory the system has and this process holds, read from `/proc`
//! (Linux; elsewhere unknown): the figures the build's estimate, its refusal
//! and the loader's size check are made against.

/// `b` bytes in B, KiB, MiB or GiB.
pub fn human_bytes(b: u64) -> String {
    if b < 1024 {
        return format!("{b} B");
    }
    let b = b as f64;
    if b >= 1024.0 * 1024.0 * 1024.0 {
        format!("{:.2} GiB", b / (1024.0 * 1024.0 * 1024.0))
    } else if b >= 1024.0 * 1024.0 {
        format!("{:.1} MiB", b / (1024.0 * 1024.0))
    } else {
        format!("{:.1} KiB", b / 1024.0)
    }
}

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

/// Memory this process may still take, in bytes: the memory the system
/// reports available, bounded by each memory cgroup limit it runs under
/// (cgroup v2 `memory.max`, v1 `memory.limit_in_bytes`, on its own cgroup
/// and every one above it) less that cgroup's usage, and by its data-size
/// limit (`prlimit --data`) less its data now. `None` if none is known.
pub fn memory_headroom() -> Option<u64> {
    let cgroups = cgroup_dirs().into_iter().filter_map(|(dir, v2)| {
        let read = |f: &str| -> Option<u64> {
            std::fs::read_to_string(dir.join(f))
                .ok()?
                .trim()
                .parse()
                .ok()
        };
        let (limit, usage) = if v2 {
            (read("memory.max")?, read("memory.current")?)
        } else {
            (
                read("memory.limit_in_bytes")?,
                read("memory.usage_in_bytes")?,
            )
        };
        Some(limit.saturating_sub(usage))
    });
    let data = data_limit().map(|l| l.saturating_sub(proc_status_kib("VmData:") * 1024));
    available_memory()
        .into_iter()
        .chain(cgroups)
        .chain(data)
        .min()
}

/// The soft data-size limit (`Max data size` in `/proc/self/limits`), if set.
fn data_limit() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/self/limits").ok()?;
    let line = text.lines().find(|l| l.starts_with("Max data size"))?;
    line.split_whitespace().nth(3)?.parse().ok()
}

/// The directories of the memory cgroups this process runs in, its own
/// and those above it up to each hierarchy's mount, with whether each is
/// cgroup v2 (from `/proc/self/cgroup` and `/proc/self/mountinfo`).
fn cgroup_dirs() -> Vec<(std::path::PathBuf, bool)> {
    let (Ok(groups), Ok(mounts)) = (
        std::fs::read_to_string("/proc/self/cgroup"),
        std::fs::read_to_string("/proc/self/mountinfo"),
    ) else {
        return Vec::new();
    };
    let mut dirs = Vec::new();
    for line in mounts.lines() {
        let fields: Vec<&str> = line.split_whitespace().collect();
        let Some(dash) = fields.iter().position(|&f| f == "-") else {
            continue;
        };
        let (root, point) = (fields.get(3), fields.get(4));
        let (fstype, options) = (fields.get(dash + 1), fields.get(dash + 3));
        let v2 = match (fstype, options) {
            (Some(&"cgroup2"), _) => true,
            (Some(&"cgroup"), Some(o)) if o.split(',').any(|o| o == "memory") => false,
            _ => continue,
        };
        let (Some(root), Some(point)) = (root, point) else {
            continue;
        };
        // This process's path in that hierarchy: `0::PATH` (v2), `N:...memory...:PATH` (v1).
        let path = groups.lines().find_map(|g| {
            let mut parts = g.splitn(3, ':');
            let (_, controllers, path) = (parts.next()?, parts.next()?, parts.next()?);
            let wanted = if v2 {
                controllers.is_empty()
            } else {
                controllers.split(',').any(|c| c == "memory")
            };
            wanted.then_some(path)
        });
        let Some(rel) = path.and_then(|p| p.strip_prefix(root.trim_end_matches('/'))) else {
            continue;
        };
        let mut dir = std::path::Path::new(point).join(rel.trim_start_matches('/'));
        loop {
            dirs.push((dir.clone(), v2));
            if dir.as_path() == std::path::Path::new(point) || !dir.pop() {
                break;
            }
        }
    }
    dirs
}
