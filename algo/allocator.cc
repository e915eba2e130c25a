#include "allocator.h"

#include <malloc.h>

namespace circdiag {

bool tune_malloc_for_analysis() {
  bool ok = true;
#if defined(M_MMAP_THRESHOLD) && defined(M_TRIM_THRESHOLD) && defined(M_ARENA_MAX)
  ok = mallopt(M_MMAP_THRESHOLD, 32 << 20) == 1 && ok;
  ok = mallopt(M_TRIM_THRESHOLD, 256 << 20) == 1 && ok;
  ok = mallopt(M_ARENA_MAX, 1) == 1 && ok;
#else
  ok = false;
#endif
  return ok;
}

}  // namespace circdiag
