//! One OpenBLAS thread inside the semidefinite solves.
//!
//! Clarabel's SDP cones call LAPACK/BLAS (OpenBLAS here). With more than one thread OpenBLAS
//! splits its reductions differently, so the GHV gains came out different in the last digits
//! (334 lines of `hac gen` output differed, up to 8e-5 relative, between
//! `OPENBLAS_NUM_THREADS=1` and `2`). The SDPs are tiny, so threads buy nothing: pinning the
//! count to one before every solve makes every design independent of the environment.

use std::os::raw::c_int;

extern "C" {
    /// OpenBLAS's own setter (the library is linked through `openblas-src`).
    fn openblas_set_num_threads(num_threads: c_int);
}

/// Pins OpenBLAS to one thread (cheap; called before each solve, in case the host process
/// changed it in between).
pub(crate) fn single_threaded() {
    // SAFETY: `openblas_set_num_threads` takes a plain integer, has no preconditions and is
    // exported by the OpenBLAS library that clarabel's `sdp-openblas` feature links.
    unsafe { openblas_set_num_threads(1) }
}
