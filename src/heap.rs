//! Process-wide tuning of the C heap that the planner's allocations come from.
//!
//! One plan of a 150k-point cloud allocates and frees several buffers of a few megabytes (the
//! voxel filter's sorted records, the grids of the outlier filter and the smoothing). glibc's
//! malloc gives such blocks back to the kernel when they are freed (above its dynamic mmap and
//! trim thresholds), so the next plan gets fresh pages that the kernel must fault in and zero
//! again: on every plan, a large part of the voxel step's time (the page faults and the time with
//! and without: docs/performance.md, appendix, 2026-12-13). Programs that plan many clouds in one
//! process (the CLI's campaign, the benchmarks) call [`keep_freed_memory`] once at start; the
//! library never changes the heap by itself.

/// Keeps freed heap memory in the process for reuse instead of returning it to the kernel
/// (glibc: blocks up to 32 MiB come from the heap and the heap is not trimmed). Costs the memory
/// of the largest plan for the process's life. Does nothing on other C libraries.
pub fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // 32 MiB is glibc's largest accepted mmap threshold on 64-bit systems.
        const MMAP_THRESHOLD: libc::c_int = 32 << 20;
        // SAFETY: mallopt only changes allocator parameters; any value is accepted or refused
        // (returning 0), and it is called before this process allocates concurrently.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD);
            libc::mallopt(libc::M_TRIM_THRESHOLD, libc::c_int::MAX);
        }
    }
}
