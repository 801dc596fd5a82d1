//! How the player's heap behaves over months. Over a soak its live heap
//! stays flat (malloc's own count of bytes in use), but glibc's default
//! keeps freed memory: after the first large block is freed it raises its
//! mmap threshold to that block's size (up to 32 MiB), so later blocks of
//! that size (a character's tree, colours and staging, freed at each
//! switch) come from the heap and stay resident when freed. Hour soaks
//! showed one step of about 40 MiB, at 2 minutes in one run and at 36 in
//! another, all of it freed memory malloc kept. A fixed threshold maps
//! large blocks for themselves and unmaps them when freed, and trims the
//! heap's top past 256 KiB: the plateau is about 17 MiB lower. It does not
//! end the step, which smaller blocks make (a 64 KiB threshold did, at 360
//! mmap/munmap pairs a frame; see the README's soak figures).

/// Blocks from this size on are mapped for themselves (glibc's starting
/// value, fixed so it no longer rises).
pub const MMAP_THRESHOLD: usize = 128 << 10;
/// Free memory at the heap's top past this is given back.
pub const TRIM_THRESHOLD: usize = 256 << 10;

/// Fixes glibc's mmap and trim thresholds (they stop adapting), where the
/// C library is glibc; elsewhere nothing. Call at the start of `main`.
/// Returns whether both settings took.
pub fn tune_allocator() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // SAFETY: mallopt only sets glibc's allocator parameters; these
        // two take any positive size.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD as libc::c_int) == 1
                && libc::mallopt(libc::M_TRIM_THRESHOLD, TRIM_THRESHOLD as libc::c_int) == 1
        }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        false
    }
}

#[cfg(all(test, target_os = "linux", target_env = "gnu"))]
mod tests {
    use super::*;

    #[test]
    fn freed_large_blocks_go_back_to_the_kernel() {
        assert!(tune_allocator());
        let rss = || crate::headless::resident_bytes()[1] as i64;
        let block = |i: usize| vec![i as u8; 1 << 20];
        // Untuned, freeing one mapped 1 MiB block raises glibc's threshold
        // past 1 MiB, and the blocks below come from the heap.
        drop(block(0));
        let mut blocks: Vec<Vec<u8>> = (0..80).map(block).collect();
        let full = rss();
        // Every other one, so freed blocks cannot merge into the heap's
        // top and be trimmed from there.
        for b in blocks.iter_mut().step_by(2) {
            *b = Vec::new();
        }
        let freed = rss();
        drop(blocks);
        assert!(
            freed < full - 30_000_000,
            "40 MiB freed, RSS {full} -> {freed}: malloc kept it"
        );
    }
}
