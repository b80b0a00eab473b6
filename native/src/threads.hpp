// The worker threads of a call, one way for every part: how many (resolve_threads) and
// running one part on each (on_threads).
#pragma once

#include <algorithm>
#include <system_error>
#include <thread>
#include <vector>

namespace di {

// `requested` threads, or one per hardware thread for 0 (or less); at least one.
inline int resolve_threads(int requested) {
  return requested > 0 ? requested : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

// Runs part(0) .. part(count - 1), part(0) on the caller's thread and each other part on a
// thread of its own. A thread the system refuses leaves its part to the caller's thread,
// so every part runs exactly once; all threads are joined before it returns or throws.
template <class Part>
void on_threads(int count, Part part) {
  std::vector<std::thread> pool;
  struct JoinAll {
    std::vector<std::thread>& pool;
    ~JoinAll() {
      for (auto& th : pool) th.join();
    }
  } join_all{pool};
  int started = 1;
  try {
    pool.reserve(count > 1 ? count - 1 : 0);
    for (; started < count; ++started) pool.emplace_back([&part, t = started] { part(t); });
  } catch (const std::system_error&) {
  }
  part(0);
  for (int t = started; t < count; ++t) part(t);
}

}  // namespace di
