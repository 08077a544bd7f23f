#include "sasc/monte_carlo.hpp"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <exception>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <string>
#include <system_error>
#include <thread>

#include "sasc/validate.hpp"

namespace sasc {

std::uint64_t episode_seed(std::uint64_t seed, long episode) noexcept {
  // Rng's constructor runs splitmix64 over this, so neighbouring episodes get unrelated streams.
  return seed ^ (0xD1B54A32D192ED03ULL * (static_cast<std::uint64_t>(episode) + 1));
}

double monte_carlo_memory_bytes(int N, long episodes, int threads, int nx, int nu, bool state_bounds) noexcept {
  const double per_episode = (state_bounds ? 3 : 2) * sizeof(double) + 2 * sizeof(std::uint8_t);
  const double chunk_sums = 2.0 * (N + 1) * nx * sizeof(double) + 2.0 * N * nu * sizeof(double);
  const double workspace = (N + 1.0) * nx * sizeof(double) + double(N) * nu * sizeof(double);
  const long window = 2L * std::max(1, threads);
  return episodes * per_episode + (window + 1) * chunk_sums + threads * workspace;
}

}  // namespace sasc
