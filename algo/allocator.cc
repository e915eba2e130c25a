#include "allocator.h"

#include <malloc.h>

namespace circdiag {

bool tune_malloc_for_analysis() {
  bool ok = true;
#if defined(M_MMAP_MAX) && defined(M_TRIM_THRESHOLD) && defined(M_ARENA_MAX)
  // Not even the largest buffer is mmapped: glibc caps the mmap threshold
  // at 32 MB, and a 1 M-row design (64 MB) was unmapped on free and
  // faulted in again, page by page, by the next fit. (When the heap cannot
  // grow, malloc still falls back to mmap.)
  ok = mallopt(M_MMAP_MAX, 0) == 1 && ok;
  ok = mallopt(M_TRIM_THRESHOLD, 256 << 20) == 1 && ok;
  ok = mallopt(M_ARENA_MAX, 1) == 1 && ok;
#else
  ok = false;
#endif
  return ok;
}

}  // namespace circdiag
