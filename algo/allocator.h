// The heap policy of circdiag's programs (the CLI, the HAL analyser, the
// bench). Call once at the top of main(), before any thread starts.
#pragma once

namespace circdiag {

// Keeps freed analysis buffers in the process instead of giving them back
// to the kernel at once. With glibc's defaults every buffer above the mmap
// threshold (a 37 700-row design matrix is 3 MB) was unmapped on free and
// page-faulted in afresh by the next analysis: ~2 000 page faults per
// standard test. Here: every allocation comes from the heap, the heap
// is trimmed only when 256 MB lie free at its top, and all threads share
// one arena (the ISO/recognition and suggestion threads' buffers are reused
// by the next test; the hot loops allocate nothing, so there is no lock
// contention). Measured: 9 000 instead of 90 000 page faults over 40
// standard tests. The cost: the resident size stays near the largest
// analysis's peak. Returns false when the C library refused a setting (the
// analysis works either way).
bool tune_malloc_for_analysis();

}  // namespace circdiag
