#pragma once

#include <cstddef>
#include <functional>

namespace alper {

// Threads to use for `threads` <= 0: all cores (at least 1).
int DefaultThreads(int threads);

// Calls body(i) for i in [0, n) on `threads` threads (<= 0: all cores), items
// handed out in increasing order. The first exception stops the handing out
// and is rethrown once every thread has finished its item. The order in
// which items finish is not fixed: body must write only its own results.
void ParallelFor(size_t n, int threads, const std::function<void(size_t)>& body);

}  // namespace alper
