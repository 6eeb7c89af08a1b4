//! A heap reserved at start (`replan.reserve_mib`): the real-time Linux recipe of
//! pre-faulting the memory a loop will use and never giving it back, for the replanner,
//! whose tree grows and shrinks every cycle.
//!
//! Without it the replanner's resident memory follows its tree: the allocator returns freed
//! pages and faults them in again as the tree regrows (73–103 MiB over a soak whose tree is
//! capped at 100 000 nodes). With it, glibc keeps one arena for every thread, never trims
//! it, serves large blocks from it too (no separate mappings), and the reserve is touched
//! once at start: the resident size is the reserve from the first cycle on, as long as the
//! heap fits in it ([`heap_end`] tells, and the replanner warns once when it does not), and
//! no cycle takes a page fault for a node. Why not a crate: the allocators on crates.io (mimalloc,
//! jemalloc) are C builds that return memory by design; this is three `mallopt` calls.

/// The end of the heap (the program break): with a reserve taken, every allocation comes
/// from there, so the heap outgrew its reserve once this passes what [`reserve`] returned.
/// A read of one variable, unlike `mallinfo2`, which walks every free chunk (9 ms a call
/// on a 160 MiB reserve); `None` where the C library is not glibc.
pub fn heap_end() -> Option<usize> {
    imp::heap_end()
}

/// Sets the allocator to keep freed memory in one arena and touches `bytes` of it.
/// Returns the heap's end after it (see [`heap_end`]), `None` where it cannot (glibc
/// only). Call it on the main thread before any other thread exists: a thread that has
/// allocated already keeps an arena of its own.
/// (Tested with the replanner process, `tests/tests/heap_reserve.rs`.)
pub fn reserve(bytes: usize) -> Option<usize> {
    imp::reserve(bytes)
}

#[cfg(all(target_os = "linux", target_env = "gnu"))]
#[allow(unsafe_code)]
mod imp {
    pub fn heap_end() -> Option<usize> {
        // SAFETY: sbrk(0) moves nothing; it returns the current program break.
        Some(unsafe { libc::sbrk(0) } as usize)
    }

    pub fn reserve(bytes: usize) -> Option<usize> {
        // SAFETY: mallopt changes allocator parameters; it is called before any other
        // thread of ours allocates, and each call is checked.
        let set = unsafe {
            libc::mallopt(libc::M_ARENA_MAX, 1) == 1
                // No block is mapped on its own (and so returned the moment it is freed):
                // a grid's cell table comes from the arena like everything else.
                && libc::mallopt(libc::M_MMAP_MAX, 0) == 1
                && libc::mallopt(libc::M_TRIM_THRESHOLD, libc::c_int::MAX) == 1
        };
        if !set {
            return None;
        }
        // Touch every page of the reserve, then free it: it stays in the arena as free
        // space that later allocations are carved from.
        let mut block = vec![0u8; bytes];
        for page in block.chunks_mut(4096) {
            page[0] = 1;
        }
        std::hint::black_box(&mut block);
        drop(block);
        heap_end()
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
mod imp {
    pub fn heap_end() -> Option<usize> {
        None
    }

    pub fn reserve(_bytes: usize) -> Option<usize> {
        None
    }
}
